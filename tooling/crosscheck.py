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

``--env [--columns C --drives D]``: the env's own answers instead (``env_check``): the
separated verdicts of the models an env uses against the time domain's at random drives.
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


ENV_MODELS = ("curve", "auto", "periodic")


def env_check(seed: int, n_columns: int, n_drives: int) -> list[str]:
    """The env's verdicts against the time domain's: ``n_columns`` draws of the default
    ``ColumnDistribution`` (``numpy.random.default_rng(seed)``), on each ``n_drives``
    drives log-uniform over the default env's action box, answered by each of
    ``ENV_MODELS`` (a fresh model per column, as a fresh env builds it) and by
    ``TimeDomainModel.evaluate``; a table of where both claim convergence and whether their
    separated verdicts differ."""
    import warnings

    from shakenv import Drive
    from shakenv.env.bead_column import BeadColumnEnv
    from shakenv.env.distribution import ColumnDistribution
    from shakenv.models import get_model

    env = BeadColumnEnv(model="linear")
    (g0, g1), (w0, w1) = env.gamma_range, env.omega_range
    rng = np.random.default_rng(seed)
    dist = ColumnDistribution()
    td = get_model("timedomain")
    stats = {m: {"both": 0, "differ": 0, "model_only": 0, "td_only": 0, "t": 0.0}
             for m in ENV_MODELS}
    t_td = 0.0
    differ = []
    for _ in range(n_columns):
        col = dist.sample(rng)
        models = {m: get_model(m) for m in ENV_MODELS}
        for _ in range(n_drives):
            g = math.exp(rng.uniform(math.log(g0), math.log(g1)))
            w = math.exp(rng.uniform(math.log(w0), math.log(w1)))
            drive = Drive.from_froude(g, w, col.gravity)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                t0 = time.perf_counter()
                ref = td.evaluate(col, drive, "force")
                t_td += time.perf_counter() - t0
                for name, mdl in models.items():
                    t0 = time.perf_counter()
                    try:
                        ans = mdl.evaluate(col, drive, "force")
                    except ValueError:
                        ans = None
                    st = stats[name]
                    st["t"] += time.perf_counter() - t0
                    ok = ans is not None and ans.converged
                    if ok and ref.converged:
                        st["both"] += 1
                        if ans.separated != ref.separated:
                            st["differ"] += 1
                            differ.append(f"{name}: N = {col.n_beads}, beta = {col.beta:.4g}, "
                                          f"Gamma = {g:.5g}, w0 = {w:.5g} rad/s")
                    elif ok:
                        st["model_only"] += 1
                    elif ref.converged:
                        st["td_only"] += 1
    n = n_columns * n_drives
    lines = ["| model | drives | both converged | verdicts differ | only the model "
             "converged | only the time domain converged | wall (s) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for name, st in stats.items():
        lines.append(f"| {name} | {n} | {st['both']} | {st['differ']} | {st['model_only']} | "
                     f"{st['td_only']} | {st['t']:.1f} |")
    lines.append(f"| timedomain (the reference) | {n} | | | | | {t_td:.1f} |")
    return lines + ([""] + differ if differ else [])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--n", type=int, default=150)
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--jsonl", default=None, help="write one JSON record per scene here")
    ap.add_argument("--env", action="store_true", help="instead: the env's models' verdicts "
                    "at random drives against the time domain's (env_check)")
    ap.add_argument("--columns", type=int, default=6, help="--env: columns drawn")
    ap.add_argument("--drives", type=int, default=24, help="--env: drives per column")
    args = ap.parse_args(argv)
    print(f"Machine: {machine_line()}\n")
    if args.env:
        print(f"Env verdicts (force criterion) against the time domain, seed {args.seed}, "
              f"{args.columns} columns x {args.drives} drives:\n")
        print("\n".join(env_check(args.seed, args.columns, args.drives)))
        return 0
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
