"""Survey of the periodic onset search on the env's own columns: how many onsets converge,
at what cost.

Usage: ``python -m tooling.onset_survey [--seed S] [--columns C] [--freqs F]
[--budget B] [--jsonl PATH]`` (defaults: seed 7, 8 columns, 6 frequencies: 108 onsets,
~35 s on one core). The paper's column and ``columns`` draws of ``ColumnDistribution()``
from ``numpy.random.default_rng(seed)``, each at ``freqs`` log-uniform frequencies in
5-500 rad/s drawn from the same generator after the columns, and ``onset_orbit`` at rtol
1e-3 and 1e-5 with a ``budget`` of block-elimination flops (default 3e10, the env's
onset lookups' cap; 0: none). Prints the counts by outcome, the total time, the eliminations, and
every onset that did not converge. To compare two versions of the search, run it in
each (e.g. an earlier commit in a ``git worktree``) with ``--jsonl`` and compare the
records: the draws depend on the seed only.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from analysis.machine import machine_line
from shakenv import Column
from shakenv.env.distribution import ColumnDistribution
from shakenv.models.periodic.orbit import onset_orbit

RTOLS = (1e-3, 1e-5)
OMEGA_RANGE = (5.0, 500.0)  # rad/s: the env's default drive range


def draw(seed: int, columns: int, freqs: int) -> list[tuple[int, Column, list[float]]]:
    """(index, column, frequencies in rad/s): index 0 is the paper's column."""
    rng = np.random.default_rng(seed)
    dist = ColumnDistribution()
    cols = [Column.paper()] + [dist.sample(rng) for _ in range(columns)]
    lo, hi = (math.log(x) for x in OMEGA_RANGE)
    return [(i, c, [float(w) for w in np.exp(rng.uniform(lo, hi, freqs))])
            for i, c in enumerate(cols)]


def survey(seed: int, columns: int, freqs: int, budget: float | None) -> list[dict]:
    """One record per (column, frequency, rtol); ``budget`` in flops, None: no cap."""
    onset_orbit(Column.paper(10), 100.0, rtol=1e-3)  # compile outside the timings
    records = []
    for i, col, omegas in draw(seed, columns, freqs):
        for omega in omegas:
            for rtol in RTOLS:
                t0 = time.perf_counter()
                try:
                    on = onset_orbit(col, omega, rtol=rtol, budget_flops=budget)
                    rec = {"converged": bool(on.converged), "gamma": on.gamma,
                           "error_bound": on.error_bound,
                           "eliminations": on.factorizations, "message": on.message}
                except ValueError as exc:  # a frequency the model refuses
                    rec = {"converged": False, "gamma": math.nan, "error_bound": math.nan,
                           "eliminations": 0, "message": f"refused: {exc}"}
                rec.update(column=i, n_beads=col.n_beads, beta=col.beta, omega=omega,
                           rtol=rtol, wall_time=time.perf_counter() - t0)
                records.append(rec)
    return records


def report(records: list[dict]) -> list[str]:
    conv = [r for r in records if r["converged"]]
    budget = [r for r in records if "exceeded its budget" in r["message"]]
    refused = [r for r in records if r["message"].startswith("refused")]
    lines = ["| onsets | converged | over budget | refused | other | total wall (s) | "
             "eliminations |", "|---:|---:|---:|---:|---:|---:|---:|",
             f"| {len(records)} | {len(conv)} | {len(budget)} | {len(refused)} | "
             f"{len(records) - len(conv) - len(budget) - len(refused)} | "
             f"{sum(r['wall_time'] for r in records):.1f} | "
             f"{sum(r['eliminations'] for r in records)} |", ""]
    for r in records:
        if not r["converged"]:
            lines.append(f"column {r['column']} (N = {r['n_beads']}, beta = {r['beta']:.3g}"
                         f" m²/s) {r['omega']:.2f} rad/s rtol {r['rtol']:g}: "
                         f"{r['message'][:90]}")
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--columns", type=int, default=8, help="default draws (plus the paper's)")
    ap.add_argument("--freqs", type=int, default=6, help="frequencies per column")
    ap.add_argument("--budget", type=float, default=3e10, help="flops per onset (0: none)")
    ap.add_argument("--jsonl", default=None, help="write one JSON record per onset here")
    args = ap.parse_args(argv)
    if args.seed < 0 or args.columns < 0 or args.freqs < 1 or not args.budget >= 0:
        ap.error("--seed and --columns must be >= 0, --freqs >= 1 and --budget >= 0")
    print(machine_line())
    records = survey(args.seed, args.columns, args.freqs, args.budget or None)
    print("\n".join(report(records)))
    if args.jsonl:
        with open(args.jsonl, "w") as fh:
            for r in records:
                fh.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
