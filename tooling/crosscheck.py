"""Random cross-check of the force onset: the periodic model against the time-domain search.

Usage: ``python -m tooling.crosscheck [--seed S] [--n N] [--rtol R] [--jsonl PATH]``
(seed 1 or 2, 150 scenes, rtol 1e-4: 10-20 minutes on one core). Draws ``n`` scenes,
each parameter log-uniform (N 2..120, L 0.05..1.5 m, kappa 3e3..3e5 m²/s², beta
3..3000 m²/s, w0 30..400 rad/s; columns the ``Column`` refuses are skipped), and runs
``critical_froude(criterion="force", rtol=...)`` with ``model="periodic"`` and
``model="timedomain"``. Two independent methods on the same equations: where both claim
convergence, their difference should lie within the sum of their error bounds (and
within rtol). Prints a summary table and every scene that misses; ``--jsonl`` keeps one
JSON record per scene. This is how the trust fixes of docs/physics.md 5.6-5.8 were found.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from analysis.critical import critical_froude
from analysis.machine import machine_line
from shakenv import Column

RANGES = {"n_beads": (2, 120), "length": (0.05, 1.5), "kappa": (3e3, 3e5),
          "beta": (3.0, 3000.0), "omega": (30.0, 400.0)}


def draw_scenes(seed: int, n: int) -> list[tuple[int, Column, float]]:
    """(index, column, w0) for the draws of ``numpy.random.default_rng(seed)`` that make a
    valid column (five log-uniforms per draw, in the order of ``RANGES``)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        x = {k: math.exp(rng.uniform(math.log(lo), math.log(hi)))
             for k, (lo, hi) in RANGES.items()}
        try:
            col = Column(n_beads=int(round(x["n_beads"])), length=x["length"],
                         kappa=x["kappa"], beta=x["beta"])
        except ValueError:
            continue
        out.append((i, col, x["omega"]))
    return out


def check_scene(col: Column, omega: float, rtol: float) -> dict:
    """Both models' onsets at one scene, and the verdict on their agreement."""
    rec: dict = {"N": col.n_beads, "L": col.length, "kappa": col.kappa, "beta": col.beta,
                 "w": omega}
    for model in ("periodic", "timedomain"):
        t0 = time.perf_counter()
        try:
            r = critical_froude(col, omega, criterion="force", model=model, rtol=rtol)
            rec[model] = {"g": r.gamma, "conv": bool(r.converged), "eb": r.error_bound,
                          "msg": r.message[:300], "t": time.perf_counter() - t0}
        except ValueError as e:
            rec[model] = {"err": str(e)[:300], "t": time.perf_counter() - t0}
    p, td = rec["periodic"], rec["timedomain"]
    rec["both"] = bool(p.get("conv") and td.get("conv"))
    if rec["both"]:
        d = abs(p["g"] / td["g"] - 1)
        rec["diff"] = d
        rec["outside"] = d > p["eb"] + td["eb"]
        rec["beyond_rtol"] = d > rtol
    return rec


def summary(records: list[dict], rtol: float) -> list[str]:
    both = [r for r in records if r["both"]]
    lines = ["| scenes | both converged | periodic only | time domain only | neither | "
             "differ > sum of bounds | differ > rtol | largest difference | "
             "wall periodic / time domain (s) |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    only_p = sum(1 for r in records if r["periodic"].get("conv") and not r["both"])
    only_t = sum(1 for r in records if r["timedomain"].get("conv") and not r["both"])
    neither = len(records) - len(both) - only_p - only_t
    big = max((r["diff"] for r in both), default=math.nan)
    tp = sum(r["periodic"]["t"] for r in records)
    tt = sum(r["timedomain"]["t"] for r in records)
    lines.append(f"| {len(records)} | {len(both)} | {only_p} | {only_t} | {neither} | "
                 f"{sum(r['outside'] for r in both)} | {sum(r['beyond_rtol'] for r in both)}"
                 f" | {big:.1e} | {tp:.0f} / {tt:.0f} |")
    misses = [r for r in both if r["outside"] or r["beyond_rtol"]]
    if misses:
        lines += ["", "| # | N | beta (m^2/s) | w0 (rad/s) | periodic Gamma_c | bound | "
                      "time-domain Gamma_c | bound | difference |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in misses:
            p, t = r["periodic"], r["timedomain"]
            lines.append(f"| {r['i']} | {r['N']} | {r['beta']:.4g} | {r['w']:.4g} | "
                         f"{p['g']:.7f} | {p['eb']:.1e} | {t['g']:.7f} | {t['eb']:.1e} | "
                         f"{r['diff']:.1e} |")
    why = {}
    for r in records:
        if r["periodic"].get("conv") and not r["timedomain"].get("conv"):
            msg = r["timedomain"].get("msg", r["timedomain"].get("err", ""))
            kind = ("depends on the start" if "margin jumps" in msg else
                    "discretisation" if "discretisation error" in msg else
                    "margin error" if "margin error" in msg else "other")
            why[kind] = why.get(kind, 0) + 1
    if why:
        lines += ["", "Time domain not converged where the periodic model is: " + ", ".join(
            f"{k} {v}" for k, v in sorted(why.items()))]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--n", type=int, default=150)
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--jsonl", default=None, help="write one JSON record per scene here")
    args = ap.parse_args(argv)
    print(f"Machine: {machine_line()}\n")
    records = []
    out = open(args.jsonl, "w") if args.jsonl else None  # noqa: SIM115
    try:
        for i, col, omega in draw_scenes(args.seed, args.n):
            rec = {"i": i, **check_scene(col, omega, args.rtol)}
            records.append(rec)
            if out is not None:
                out.write(json.dumps(rec) + "\n")
                out.flush()
    finally:
        if out is not None:
            out.close()
    print(f"Force onset, periodic model against the time-domain search, rtol {args.rtol:g}, "
          f"seed {args.seed}:\n")
    print("\n".join(summary(records, args.rtol)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
