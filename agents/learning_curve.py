"""Learning curves: a training run's checkpoints played on its validation columns.

``validation_curve(run_dir)`` loads every ``checkpoints/rl_model_<steps>_steps.zip`` (and
the final ``model.zip``) of a ``shakenv train`` folder, plays each deterministically for
one episode on each validation column recorded in its ``train_config.json`` (drawn with
``VALIDATION_COLUMN_SEED``, disjoint from the training pool and from the leaderboard's test
columns), and scores the episodes against each column's simulated minimum of Gamma_c
(``agents.score.simulated_minimum``, periodic model, cached). ``plot_curves`` draws
trials against the median (and mean) best / simulated minimum.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from agents.env_kwargs import build_env_kwargs
from agents.score import score_episode, simulated_minimum
from shakenv.column import Column
from shakenv.env import BeadColumnEnv

__all__ = ["eval_callback_curve", "plot_curves", "validation_curve"]


def _checkpoints(run: Path) -> list[tuple[int, Path]]:
    from agents.sb3.training import checkpoints

    found = checkpoints(run)
    cfg = json.loads((run / "train_config.json").read_text())
    if (run / "model.zip").is_file():
        found.append((int(cfg["num_timesteps"]), run / "model.zip"))
    return sorted(dict(found).items())


def validation_curve(run_dir: str | Path, *, cache_dir: str | Path = "out/cache",
                     max_columns: int | None = None, env_kwargs: dict | None = None,
                     every: int = 1) -> list[dict]:
    """One row per checkpoint (every ``every``-th, and the last): timesteps, median and
    mean best / simulated minimum, and the per-column ratios (see the module docstring).
    ``env_kwargs`` (JSON-style) replace the training env's for the play, e.g.
    ``{}`` to play a policy trained on the linear model in the default exact env."""
    from agents.sb3.policy import SB3Agent

    run = Path(run_dir)
    cfg = json.loads((run / "train_config.json").read_text())
    cols = [Column(**c) for c in cfg.get("validation_columns", [])][:max_columns]
    if not cols:
        raise ValueError(f"{run} records no validation columns")
    raw = cfg.get("env_kwargs", {}) if env_kwargs is None else env_kwargs
    kw = build_env_kwargs(raw, defaults=False)
    kw.pop("column_distribution", None)
    kw.pop("column", None)
    env = BeadColumnEnv(**kw)
    g_floor, g_none = env.gamma_range
    minima = [simulated_minimum(c, omega_range=env.omega_range, criterion=env.criterion,
                                cache_dir=cache_dir) for c in cols]
    rows = []
    points = _checkpoints(run)
    points = [p for i, p in enumerate(points) if i % every == 0 or i == len(points) - 1]
    for steps, path in points:
        agent = SB3Agent(path)
        ratios = []
        for j, (col, m) in enumerate(zip(cols, minima, strict=True)):
            rec = agent.run(env, seed=j, column=col)
            sc = score_episode([t.gamma for t in rec.trials], [t.separated for t in rec.trials],
                               simulated_min=m.gamma, theory_min=m.theory_gamma,
                               gamma_floor=g_floor, gamma_none=g_none)
            ratios.append(sc.ratio_simulated)
        rows.append({"timesteps": steps, "median": float(np.median(ratios)),
                     "mean": float(np.mean(ratios)), "ratios": ratios, "path": str(path)})
    return rows


def plot_curves(curves: dict[str, list[dict]], path: str | Path, *,
                ylabel: str = "best separating Gamma / simulated minimum",
                title: str = "Validation columns (seed 10000), budget 32, deterministic policy"):
    """Trials against median (solid) and mean (dashed) best / minimum."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), dpi=120, layout="constrained")
    ax = fig.subplots()
    for name, rows in curves.items():
        x = [r["timesteps"] for r in rows]
        line, = ax.plot(x, [r["median"] for r in rows], marker="o", label=f"{name} median")
        ax.plot(x, [r["mean"] for r in rows], ls="--", color=line.get_color(),
                label=f"{name} mean")
    ax.axhline(1.05, color="0.5", ls=":", lw=0.8, label="target median 1.05")
    ax.set_xlabel("training trials (env steps)")
    ax.set_ylabel(ylabel)
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def eval_callback_curve(run_dir: str | Path, config: str | Path | None = None) -> list[dict]:
    """The training's own evaluations (``eval/evaluations.npz`` of SB3's EvalCallback on
    the validation columns, in the training env) as best / that env's minimum.

    An episode's return is ln(Gmax / b) - c budget (the env's telescoping reward; a
    failed search counts b = Gmax), so b = Gmax exp(-(R + c budget)). Evaluation k plays
    episode i on validation column ((n + 1) k + i) mod n of its n columns (the callback
    plays one episode per column; ``HeldOutColumns`` advances once per reset: one reset
    before the episodes and one after each; the mapping checked with SB3's
    ``evaluate_policy`` on a logging wrapper, tests/test_agents.py). For a
    linear-model training env the minimum is the linear model's, min_w 1 / |W_N(w)| on
    a 4001-point log grid over the env's range, floored at Gmin. ``config``: a
    ``train_config.json`` with the same validation columns and env, for a run stopped
    before it wrote its own.
    """
    from shakenv.models.bounds import linear_threshold

    run = Path(run_dir)
    cfg = json.loads(Path(config or run / "train_config.json").read_text())
    cols = [Column(**c) for c in cfg["validation_columns"]]
    kw = build_env_kwargs(cfg.get("env_kwargs", {}), defaults=False)
    if kw.get("model") != "linear":
        raise ValueError("eval_callback_curve needs a linear-model training env")
    env = BeadColumnEnv(**{k: v for k, v in kw.items() if k != "column_distribution"})
    g_min, g_max = env.gamma_range
    om = np.geomspace(*env.omega_range, 4001)
    mins = [max(float(np.min(linear_threshold(c, om))), g_min) for c in cols]
    data = np.load(run / "eval" / "evaluations.npz")
    n = len(cols)
    if data["results"].ndim != 2 or data["results"].shape[1] != n:
        raise ValueError(f"{run / 'eval' / 'evaluations.npz'}: {data['results'].shape} "
                         f"results, not one episode per validation column ({n} columns)")
    rows = []
    for k, (steps, res) in enumerate(zip(data["timesteps"], data["results"], strict=True)):
        ratios = []
        for i, ret in enumerate(res):
            b = min(g_max * math.exp(-(float(ret) + env.trial_cost * env.budget)), g_max)
            # evaluation k starts after (n + 1) k resets (one before its n episodes and
            # one after each), so its episode i plays column ((n + 1) k + i) mod n
            ratios.append(b / mins[((n + 1) * k + i) % n])
        rows.append({"timesteps": int(steps), "median": float(np.median(ratios)),
                     "mean": float(np.mean(ratios)), "ratios": ratios})
    return rows
