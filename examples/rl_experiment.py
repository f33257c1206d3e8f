"""An RL experiment: train a small stable-baselines3 agent for about a minute to find the
minimal fluidizing drive of a column, evaluate it against the baselines, plot the result.

    python examples/rl_experiment.py                    # ~40 s of PPO, then evaluation
    python examples/rl_experiment.py --seconds 120 --algo sac --out out/rl
    python examples/rl_experiment.py --quick            # seconds (what the tests run)

(``SHAKENV_EXAMPLE_QUICK=1`` in the environment does the same as ``--quick``.)

What it does, and with which library pieces:

1. **Train** with ``agents.sb3.train`` (PPO or SAC from stable-baselines3, the
   zoo-style hyperparameters of ``agents/hyperparams``, for PPO ``ppo_tuned.yml``, whose
   larger learning rate and narrower initial policy learn faster here; VecNormalize; an
   evaluation callback) on ``shakenv/BeadColumn-v0`` with one fixed column, the paper's,
   so that a minute is enough to learn something: the best drive is then one point of the
   drive plane, as in stable-baselines3's own identity tests.
2. **The reference**: the minimum over w0 of Gamma_c(w0) under the env's model, from
   ``shakenv.testing.onset_minimum`` (the curve on a grid, refined), and the theory's
   min R^{-1} (``analysis.theory.response_minimum``).
3. **Evaluate** the trained policy (``agents.sb3.SB3Agent``) and the baselines of
   ``agents.baselines`` (random search, the paper's scan, the theory-guided scripted
   search) for a few episodes each; score each episode with ``agents.score``.
4. **Plot** the agents' trials in the drive plane over Gamma_c(w0), and the learning
   curve (the evaluation callback's best Gamma against training trials).

This script's env model is the discrete linear model (``--model linear``): it answers a
trial in ~0.5 ms, so a minute buys ~10^5 trials, and its minimum is exact for itself. That
is the physics only to first order: the nonlinear onset lies 0-20 % above it near the
resonance (docs/physics.md section 4). The env's own default, the exact "curve" model
(periodic onsets cached per column), answers ~400 trials/s once a column's curve is built,
but building it costs minutes per fresh column (README, "The environment"); the
time-domain model ("timedomain") costs ~10-100 ms per trial. Their minimum comes from
``agents.score.simulated_minimum`` (cached under ``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from pathlib import Path

import numpy as np

from agents.baselines import make_baseline
from agents.sb3 import HYPERPARAMS_DIR, SB3Agent, train
from agents.score import aggregate_scores, score_episode, simulated_minimum
from analysis.theory import inverse_response, response_minimum
from shakenv import Column
from shakenv.env import BeadColumnEnv
from shakenv.testing import onset_minimum

QUICK = {"seconds": 5.0, "timesteps": 512, "episodes": 1}


def env_minimum(column: Column, env: BeadColumnEnv, cache: Path):
    """(gamma, omega, omegas, gammas) of the env model's minimum of Gamma_c(w0)."""
    try:  # models that solve their onset directly: milliseconds
        m = onset_minimum(column, env.omega_range, n=96, model=env.model)
        return m.gamma, m.omega, np.array(m.omegas), np.array(m.gammas)
    except ValueError:  # the time-domain model: a dense curve of critical searches
        opts = {k: v for k, v in env.sim_options.items() if k != "criterion"}
        m = simulated_minimum(column, omega_range=env.omega_range,
                              criterion=env.sim_options.get("criterion", "force"),
                              sim_options=opts, cache_dir=cache)
        return m.gamma, m.omega, np.array(m.omegas), np.array(m.gammas)


def plot(path: Path, column: Column, env: BeadColumnEnv, curve, records, learning) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.4), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, width_ratios=(1.4, 1))
    omegas, gammas = curve
    ws = np.geomspace(*env.omega_range, 400)
    ax.plot(ws, inverse_response(column, ws), color="0.6", lw=1, label="theory $R^{-1}$")
    ok = np.isfinite(gammas)
    ax.plot(omegas[ok], gammas[ok], "k-", lw=1.2, label=f"$\\Gamma_c$ ({env.model} model)")
    for i, (name, recs) in enumerate(records.items()):
        rec, color = recs[0], f"C{i}"
        g = np.array([t.gamma for t in rec.trials])
        w = np.array([t.omega for t in rec.trials])
        s = np.array([t.separated for t in rec.trials], dtype=bool)
        ax.scatter(w[s], g[s], s=14, color=color, label=name)
        ax.scatter(w[~s], g[~s], s=14, facecolors="none", edgecolors=color)
        if rec.success:
            ax.scatter([rec.best_omega], [rec.best_gamma], marker="*", s=160, color=color,
                       edgecolors="k", zorder=5)
    ax.set(xscale="log", yscale="log", xlabel=r"$\omega_0$ (rad/s)",
           ylabel=r"$\Gamma = A_0\omega_0^2/g$", ylim=(0.8 * env.gamma_range[0],
                                                    1.25 * env.gamma_range[1]),
           title="trials of each agent's first episode (filled: separated, star: best)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="lower left")
    steps, ratio = learning
    if len(steps):
        ax2.plot(steps, ratio, "o-", ms=3)
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set(xlabel="training trials (env steps)", ylabel="best Gamma / minimum",
            yscale="log", title="learning curve (deterministic policy, evaluation callback)")
    ax2.title.set_fontsize(9)
    fig.suptitle(f"{column.describe()}", fontsize=9)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    parser.add_argument("--hyperparams", type=Path, default=None,
                        help="zoo-style YAML (default: agents/hyperparams/ppo_tuned.yml for "
                             "ppo, sac.yml for sac)")
    parser.add_argument("--seconds", type=float, default=40.0,
                        help="wall-clock seconds of training (default 40)")
    parser.add_argument("--timesteps", type=int, default=1_000_000,
                        help="at most this many training trials (default 1e6: the clock stops "
                             "first)")
    parser.add_argument("--model", default="linear",
                        help="the env's model (default linear; see the module docstring)")
    parser.add_argument("--episodes", type=int, default=4, help="evaluation episodes per agent")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/examples/rl"))
    parser.add_argument("--quick", action="store_true",
                        help="a tiny budget (also SHAKENV_EXAMPLE_QUICK=1)")
    args = parser.parse_args(argv)
    if args.quick or os.environ.get("SHAKENV_EXAMPLE_QUICK", "") not in ("", "0"):
        args.seconds, args.timesteps, args.episodes = (QUICK["seconds"], QUICK["timesteps"],
                                                       QUICK["episodes"])
    t_start = time.perf_counter()
    column = Column.paper()
    env_kwargs = {"model": args.model, "column": dataclasses.asdict(column)}
    args.out.mkdir(parents=True, exist_ok=True)

    # 1. train: the clock (max_minutes) or the timesteps stop it, whichever comes first
    print(f"training {args.algo} for {args.seconds:g} s on {column.describe()} "
          f"(model {args.model!r}) ...", flush=True)
    hyperparams = args.hyperparams or (HYPERPARAMS_DIR / "ppo_tuned.yml" if args.algo == "ppo"
                                       else None)
    run = train(args.algo, out_dir=args.out / args.algo, timesteps=args.timesteps,
                env_kwargs=env_kwargs, seed=args.seed, hyperparams=hyperparams,
                eval_freq=2000, eval_columns=1, checkpoint_freq=0, progress=False,
                max_minutes=args.seconds / 60.0)
    print(f"  {run.num_timesteps} trials in {run.wall_time:.1f} s "
          f"({run.steps_per_second:.0f} trials/s)")

    # 2. the reference: the env model's minimum of Gamma_c(w0), and the theory's
    env = BeadColumnEnv(**{**env_kwargs, "column": column}, timing=False)
    g_min, w_min, omegas, gammas = env_minimum(column, env, args.out / "cache")
    theory = response_minimum(column)
    print(f"minimum of Gamma_c ({args.model} model): {g_min:.4f} at {w_min:.1f} rad/s; "
          f"theory min R^-1 {theory.value:.4f} at {theory.omega:.1f} rad/s")

    # 3. evaluate the trained agent and the baselines on the same env and column
    agents = [make_baseline("random"), make_baseline("scan"), make_baseline("scripted"),
              SB3Agent(run.model_path, name=args.algo)]
    records: dict[str, list] = {}
    table = ["| agent | episodes | best / min: median | mean | within 5 % | median trials "
             "to 5 % |", "|---|---:|---:|---:|---:|---:|"]
    g_lo, g_hi = env.gamma_range
    for agent in agents:
        recs = [agent.run(env, seed=args.seed + k) for k in range(args.episodes)]
        records[agent.name] = recs
        scores = [score_episode([t.gamma for t in r.trials], [t.separated for t in r.trials],
                                simulated_min=g_min, theory_min=theory.value,
                                gamma_floor=g_lo, gamma_none=g_hi) for r in recs]
        agg = aggregate_scores(scores)
        r, mt = agg["ratio_simulated"], agg["median_trials_to_within"]
        table.append(f"| {agent.name} | {len(recs)} | {r.median:.3f} | {r.mean:.3f} | "
                     f"{agg['within_rate']:.0%} | {'never' if math.isinf(mt) else f'{mt:g}'} |")
    table.append(f"\nbest / min: the episode's best separating Gamma over the {args.model} "
                 f"model's minimum {g_min:.4g} (floored at Gmin = {g_lo:g}; no separation "
                 f"counts as Gmax = {g_hi:g}); {run.num_timesteps} training trials, seed "
                 f"{args.seed}")
    print("\n" + "\n".join(table))
    (args.out / "rl_experiment.md").write_text("\n".join(table) + "\n")

    # 4. plot: the trials, and the learning curve from the evaluation callback's log
    steps, ratio = np.array([]), np.array([])
    log = args.out / args.algo / "eval" / "evaluations.npz"
    if log.is_file():
        data = np.load(log)
        steps = data["timesteps"]
        # the return telescopes to ln(Gmax / best) - cost x budget (env docstring, Rewards)
        best = g_hi * np.exp(-(data["results"].mean(axis=1) + env.trial_cost * env.budget))
        ratio = best / max(g_min, g_lo)
    png = args.out / "rl_experiment.png"
    plot(png, column, env, (omegas, gammas), records, (steps, ratio))
    print(f"\nwrote {png} ({time.perf_counter() - t_start:.0f} s in all)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
