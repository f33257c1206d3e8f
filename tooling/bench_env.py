"""Throughput of the Gymnasium env ``shakenv/BeadColumn-v0`` (``shakenv bench env``).

Nothing here asserts a time. Actions are uniform random over the whole action box (the
env's default box, Gamma 0.002..3 x w0 20..500 rad/s, log scales) from a fixed seed.

* Paper's column, model "curve" (the default): *cold* (a fresh model: the per-column
  onset curve is built on the way, its nodes counted), *warm, same actions* (the same
  model and actions again: everything cached) and *warm, new actions* (the same model on
  another action stream: the grid is cached, in-band onsets are not), and for comparison
  the cheap closed forms.
* Randomized columns: a fresh ``ColumnDistribution()`` draw every 32 trials (one
  episode), a fresh model per column, so the per-column setup is included, amortised
  over the episode: the curve model (which builds the column's onset nodes), the
  periodic model at rtol 1e-3 (each drive's orbit, the onset only where no orbit holds)
  and ``auto``.
* Vector env: ``BeadColumnVectorEnv`` with num_envs sub-envs sharing one model, warm.
"""

from __future__ import annotations

import time

import numpy as np

from shakenv.env.bead_column import BeadColumnEnv
from shakenv.env.distribution import ColumnDistribution
from shakenv.env.vector import BeadColumnVectorEnv
from shakenv.models import get_model
from tooling.bench import machine_line

__all__ = ["bench_env", "box_coverage"]

VECTOR_SIZES = (1, 2, 8, 32)


def _run(env: BeadColumnEnv, actions: np.ndarray, seed: int = 0) -> tuple[float, dict]:
    env.reset(seed=seed)
    counts: dict[str, int] = {}
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, info = env.step(a)
        counts[info["model"]] = counts.get(info["model"], 0) + 1
        if term or trunc:
            env.reset()
    return time.perf_counter() - t0, counts


def _randomized(actions: np.ndarray, n_cols: int, model: str, options: dict | None
                ) -> tuple[float, dict]:
    """One 32-trial episode on each of ``n_cols`` fresh ``ColumnDistribution`` draws (the
    same draws, seed 7, for every model), a fresh model per column."""
    dist = ColumnDistribution()
    crng = np.random.default_rng(7)
    n = len(actions)
    counts: dict[str, int] = {}
    wall = 0.0
    for j in range(n_cols):
        col = dist.sample(crng)
        e = BeadColumnEnv(column=col, model=model, model_options=options)
        w, c = _run(e, actions[(32 * j) % n:][:32])
        wall += w
        for k, v in c.items():
            counts[k] = counts.get(k, 0) + v
    return wall, counts


def _mix(counts: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


def box_coverage(n: int = 10_000, seed: int = 0) -> str:
    """Fraction of ``n`` default ``ColumnDistribution`` draws whose continuum minimum
    min_w R^{-1} (``analysis.theory.response_minimum``) lies outside the default box."""
    from analysis.theory import response_minimum

    env = BeadColumnEnv(model="linear")
    (g0, g1), (w0, w1) = env.gamma_range, env.omega_range
    rng = np.random.default_rng(seed)
    dist = ColumnDistribution()
    g, w = np.empty(n), np.empty(n)
    for i in range(n):
        m = response_minimum(dist.sample(rng))
        g[i], w[i] = m.value, m.omega
    out = (g < g0) | (g > g1) | (w < w0) | (w > w1)
    return (f"{n} draws (seed {seed}): min R^-1 in [{g.min():.4g}, {g.max():.4g}] at w0 in "
            f"[{w.min():.4g}, {w.max():.4g}] rad/s; outside the box Gamma {g0:g}..{g1:g} x "
            f"w0 {w0:g}..{w1:g}: {out.mean():.2%}; below the old floor 0.05: "
            f"{(g < 0.05).mean():.1%}")


def bench_env(quick: bool = False, progress: bool = True, echo: bool = False) -> str:
    """``shakenv bench env`` (module docstring). Returns a Markdown table; ``echo`` prints
    each row as it is measured."""
    n = 500 if quick else 3000
    n_cols = 2 if quick else 4
    rng = np.random.default_rng(2024)
    pool = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    class _Lines(list):
        def append(self, row: str) -> None:
            super().append(row)
            if echo:
                print(row, flush=True)

    lines = _Lines()
    for row in (f"Machine: {machine_line()}", "",
                "| env | column | model | trials | wall (s) | env steps/s | answered by |",
                "|---|---|---|---:|---:|---:|---|"):
        lines.append(row)
    model = get_model("curve")
    env = BeadColumnEnv(model=model, budget=32)
    wall, c = _run(env, pool)
    nodes = model.stats["nodes"]
    lines.append(f"| single, cold | paper | curve | {n} | {wall:.2f} | {n / wall:,.0f} | "
                 f"{_mix(c)}; {nodes} onsets computed |")
    wall, c = _run(env, pool, seed=1)
    lines.append(f"| single, warm, same actions | paper | curve | {n} | {wall:.2f} | "
                 f"{n / wall:,.0f} | {_mix(c)}; {model.stats['nodes'] - nodes} more onsets |")
    # the same warm model on actions it has not seen: its grid is built, but the onsets at
    # in-band drives' own frequencies (and the fallback's answers) are new
    nodes = model.stats["nodes"]
    fresh = np.random.default_rng(2025).uniform(-1, 1, (n, 2)).astype(np.float32)
    wall, c = _run(env, fresh, seed=2)
    lines.append(f"| single, warm, new actions | paper | curve | {n} | {wall:.2f} | "
                 f"{n / wall:,.0f} | {_mix(c)}; {model.stats['nodes'] - nodes} more onsets |")
    for name in ("linear", "continuum"):
        wall, c = _run(BeadColumnEnv(model=name), pool)
        lines.append(f"| single | paper | {name} | {n} | {wall:.2f} | {n / wall:,.0f} | "
                     f"{_mix(c)} |")
    # randomized: a fresh column and a fresh model every 32 trials; the curve (the
    # default) builds each column's nodes, the periodic model (rtol 1e-3, its margin the
    # orbit's top force) and auto answer each drive by itself
    for name, opts in (("curve", None), ("periodic", {"rtol": 1e-3}), ("auto", None)):
        wall, counts = _randomized(pool, n_cols, name, opts)
        label = name + (" (rtol 1e-3)" if opts else "")
        lines.append(f"| single, fresh model per column | {n_cols} random | {label} | "
                     f"{32 * n_cols} | {wall:.2f} | {32 * n_cols / wall:,.1f} | "
                     f"{_mix(counts)} |")
    for k in VECTOR_SIZES:
        steps = max(n // k, 1)
        acts = np.random.default_rng(k).uniform(-1, 1, (steps, k, 2)).astype(np.float32)
        venv = BeadColumnVectorEnv(num_envs=k, model=model)
        venv.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            venv.step(a)
        wall = time.perf_counter() - t0
        lines.append(f"| vector, warm | paper | curve | {steps * k} | {wall:.2f} | "
                     f"{steps * k / wall:,.0f} | num_envs = {k} |")
    lines += ["", "Cold: the onset curve of the paper's column is built on the way (one "
              "onset per grid node, ln-w0 spacing 0.03, each ~10-600 ms); warm: answered "
              "from the cache except drives within the interpolant's band (same actions: "
              "their in-band onsets are cached too; new actions: they are solved)."]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(bench_env(quick=True, echo=True))
