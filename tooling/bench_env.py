"""Throughput of the Gymnasium env ``shakenv/BeadColumn-v0`` (``shakenv bench env``).

Nothing here asserts a time. The scene is the env's default (the paper's column, N = 60,
drives log-uniform over Gamma 0.05..3 and w0 5..500 rad/s); the actions are uniform
random in the action box from a fixed seed, the same sequence for every model, so the
rows differ only in who answers. The cost of a simulated trial varies by two orders of
magnitude with the drive (low frequencies need many more steps), so these are averages
over that mix, not per-simulation costs (``shakenv bench sim`` gives those).
"""

from __future__ import annotations

import time

import numpy as np

from shakenv.env.bead_column import MODELS, BeadColumnEnv
from shakenv.env.vector import BeadColumnVectorEnv
from tooling.bench import machine_line

__all__ = ["bench_env"]

VECTOR_SIZES = (1, 2, 8, 32)


def _time_single(model: str, actions: np.ndarray) -> tuple[float, float, int]:
    """(wall s, summed model wall time s, trials answered by the simulator)."""
    env = BeadColumnEnv(model=model, budget=len(actions) + 1)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))  # JIT (cache load) and first-call costs, untimed
    env.reset(seed=0)
    model_time, n_sim = 0.0, 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, info = env.step(a)
        model_time += info["wall_time"]
        n_sim += info["model"] == "nonlinear"
        if term or trunc:
            env.reset()
    return time.perf_counter() - t0, model_time, n_sim


def _time_vector(num_envs: int, actions: np.ndarray) -> float:
    """Wall s to run ``actions`` (n_steps, num_envs, 2) through the batched vector env."""
    venv = BeadColumnVectorEnv(num_envs=num_envs, budget=len(actions) + 1)
    venv.reset(seed=0)
    venv.step(np.zeros((num_envs, 2), np.float32))  # warm-up of the parallel kernel, untimed
    venv.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    return time.perf_counter() - t0


def bench_env(quick: bool = False, progress: bool = True) -> str:
    """``shakenv bench env``: env steps per second per model, and of the batched vector env.

    One pool of random trials (32 quick, 128 full) is run by every configuration, so the
    rows do the same work. Single env: each model (nonlinear, linear, continuum, auto) on
    the pool in order; "model time" is the answering model's own wall time per step (the
    rest is env overhead). Vector env: the nonlinear model at num_envs in (1, 2, 8, 32),
    the same pool dealt out num_envs trials per step, one ``simulate_batch`` per step on
    all cores; env steps/s counts sub-env steps. JIT warm-up is excluded everywhere (one
    untimed step first).

    Returns
    -------
    str
        A Markdown table with a machine line.
    """
    from analysis.progress import progress_bar

    n_pool = 32 if quick else 128
    pool = np.random.default_rng(2024).uniform(-1, 1, (n_pool, 2)).astype(np.float32)
    lines = [f"Machine: {machine_line()}", "",
             f"Env throughput: paper's column (N = 60), the same {n_pool} uniform random "
             "actions for every row, JIT warm", "",
             "| env | model | num_envs | env steps | wall (s) | env steps/s | "
             "model time/step (ms) | simulated | vs single nonlinear |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    base = None
    for model in progress_bar(MODELS, desc="single env", enabled=progress):
        wall, mt, n_sim = _time_single(model, pool)
        base = wall if model == "nonlinear" else base
        lines.append(f"| single | {model} | 1 | {n_pool} | {wall:.3f} | {n_pool / wall:,.1f} | "
                     f"{mt / n_pool * 1e3:.3g} | {n_sim}/{n_pool} | {base / wall:.1f}x |")
    for n in progress_bar(VECTOR_SIZES, desc="vector env", enabled=progress):
        wall = _time_vector(n, pool.reshape(n_pool // n, n, 2))
        lines.append(f"| vector (batched) | nonlinear | {n} | {n_pool} | {wall:.3f} | "
                     f"{n_pool / wall:,.1f} | | {n_pool}/{n_pool} | {base / wall:.1f}x |")
    lines += ["", "A batch step lasts as long as its slowest simulation (low w0 costs up to "
              "~30x a resonant drive), so the batch gains less than the core count."]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(bench_env(quick=True))
