"""A scripted rollout of ``shakenv/BeadColumn-v0``: a hand-written search for the smallest
drive that fluidizes the column, printed trial by trial, the last trial rendered to a PNG.

    python examples/scripted_rollout.py                  # the paper's column, 32 trials
    python examples/scripted_rollout.py --random-column --seed 3 --out out/rollout
    python examples/scripted_rollout.py --quick          # 6 trials (what the tests run)

(``SHAKENV_EXAMPLE_QUICK=1`` in the environment does the same as ``--quick``.)

Each env step is one drive trial: the action (two numbers in [-1, 1]) sets the Froude number
Gamma = A0 w0² / g and the frequency w0 on log scales, the env answers whether the top bead
separated (``info["separated"]``), and the episode ends after ``budget`` trials. This script
uses only that public interface: ``reset``, ``step``, ``render`` and the info keys
``gamma``, ``omega``, ``separated``, ``best_gamma`` (and ``failure`` when a trial fails).

The policy, "beat the best":

1. scan a few frequencies over the env's range, highest first; at each, try 3 % below the
   best separating Gamma so far (at first: the top of the range). If the column holds,
   this frequency cannot beat the best: move on. If it separates, step Gamma down by a
   factor 0.8 while it keeps separating, then bisect (in log Gamma) between the last
   holding and the last separating drive;
2. then a pattern search in log w0 around the best frequency, its step halving (in log)
   each round, with the same "beat the best" probe at each frequency.

It needs no model of the column; an agent that knows the theory starts next to the answer
(``agents.baselines.ScriptedAgent``), and a learned one is trained in
``examples/rl_experiment.py``.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import shakenv  # noqa: F401  (registers shakenv/BeadColumn-v0 with Gymnasium)
from shakenv.models.continuum import inverse_response

QUICK_BUDGET = 6


class BudgetSpent(Exception):
    """The episode is over (budget used up, or a trial failed)."""


class Rollout:
    """Steps the env, prints every trial and keeps the best separating drive."""

    def __init__(self, env: gym.Env):
        self.env = env
        base = env.unwrapped
        self.gamma_range = tuple(base.gamma_range)  # (Gmin, Gmax)
        self.omega_range = tuple(base.omega_range)  # (w_min, w_max), rad/s
        self.trials = 0
        self.best_gamma = math.inf
        self.best_omega = math.nan
        self.done = False

    def action(self, gamma: float, omega: float) -> np.ndarray:
        """The action in [-1, 1]² of a drive: the env's log mapping, inverted."""
        def unit(x, lo, hi):
            return 2.0 * (math.log(x) - math.log(lo)) / (math.log(hi) - math.log(lo)) - 1.0

        a = [unit(gamma, *self.gamma_range), unit(omega, *self.omega_range)]
        return np.clip(np.array(a, dtype=np.float32), -1.0, 1.0)

    def separates(self, gamma: float, omega: float) -> bool:
        """Run one trial; True if the top bead separated. Raises BudgetSpent when over."""
        if self.done:
            raise BudgetSpent
        _, _, terminated, truncated, info = self.env.step(self.action(gamma, omega))
        self.trials += 1
        self.done = terminated or truncated
        sep = bool(info["separated"])
        if sep and info["gamma"] < self.best_gamma:
            self.best_gamma, self.best_omega = float(info["gamma"]), float(info["omega"])
        verdict = "separated" if sep else "holds    "
        failure = f"  trial failed: {info['failure']}" if "failure" in info else ""
        print(f"trial {self.trials:2d}: w0 = {info['omega']:7.2f} rad/s  Gamma = "
              f"{info['gamma']:.4f}  {verdict}  best so far {info['best_gamma']:.4f}{failure}",
              flush=True)
        return sep


def probe(ro: Rollout, omega: float, shrink: float = 0.8, bisections: int = 2) -> None:
    """Try to beat the best Gamma at ``omega``; where that separates, close in on the onset."""
    g_lo, g_hi = ro.gamma_range
    hi = min(0.97 * ro.best_gamma, g_hi)
    if hi < g_lo or not ro.separates(hi, omega):
        return  # this frequency does not beat the best
    while True:  # step down while it keeps separating
        lo = max(shrink * hi, g_lo)
        if lo >= hi or not ro.separates(lo, omega):
            break
        hi = lo
    if lo >= hi:
        return  # separates at the floor of the range: nothing lower to find
    for _ in range(bisections):  # lo holds, hi separates
        mid = math.sqrt(lo * hi)
        if ro.separates(mid, omega):
            hi = mid
        else:
            lo = mid


def search(ro: Rollout, n_scan: int = 4) -> None:
    """The whole policy (see the module docstring), until the budget is spent."""
    w_lo, w_hi = ro.omega_range
    try:
        for omega in np.geomspace(w_hi, w_lo, n_scan):  # 1. the scan, highest w0 first
            probe(ro, float(omega))
        step = (w_hi / w_lo) ** (1.0 / (n_scan - 1))  # 2. pattern search around the best
        while True:
            step = math.sqrt(step)
            center = ro.best_omega if math.isfinite(ro.best_omega) else math.sqrt(w_lo * w_hi)
            for omega in (center / step, center * step):
                probe(ro, min(max(omega, w_lo), w_hi))
    except BudgetSpent:
        pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=int, default=None,
                        help="trials per episode (default: the env's, 32)")
    parser.add_argument("--model", default=None,
                        help="the env's model (default: the env's default)")
    parser.add_argument("--random-column", action="store_true",
                        help="draw the column from the default ColumnDistribution")
    parser.add_argument("--seed", type=int, default=0, help="seed of env.reset")
    parser.add_argument("--out", type=Path, default=Path("out/examples"),
                        help="folder of the PNG (default out/examples)")
    parser.add_argument("--quick", action="store_true",
                        help=f"a {QUICK_BUDGET}-trial budget (also SHAKENV_EXAMPLE_QUICK=1)")
    args = parser.parse_args(argv)
    quick = args.quick or os.environ.get("SHAKENV_EXAMPLE_QUICK", "") not in ("", "0")

    kwargs: dict = {"render_mode": "rgb_array"}
    if args.budget is not None or quick:
        kwargs["budget"] = QUICK_BUDGET if quick else args.budget
    if args.model is not None:
        kwargs["model"] = args.model
    if args.random_column:
        kwargs["column_distribution"] = True
    env = gym.make("shakenv/BeadColumn-v0", **kwargs)

    t0 = time.perf_counter()
    _, info = env.reset(seed=args.seed)
    column = env.unwrapped.active_column
    print(f"column: {column.describe()}; budget {env.unwrapped.budget} trials, "
          f"Gamma in {env.unwrapped.gamma_range}, w0 in {env.unwrapped.omega_range} rad/s")
    ro = Rollout(env)
    search(ro)

    # the last trial, as the env draws it: the beads' motion and the top overlap
    frame = env.render()
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / "scripted_rollout_last_trial.png"
    import matplotlib.image

    matplotlib.image.imsave(png, frame)
    env.close()

    if math.isfinite(ro.best_gamma):
        rinv = inverse_response(column, ro.best_omega)
        print(f"best separating drive: Gamma = {ro.best_gamma:.4f} at w0 = "
              f"{ro.best_omega:.2f} rad/s (the continuum theory's linear onset R^-1 there: "
              f"{rinv:.4f})")
    else:
        print("no trial separated the top bead")
    print(f"{ro.trials} trials in {time.perf_counter() - t0:.1f} s; last trial drawn in {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
