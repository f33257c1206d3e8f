"""How often the periodic onset's error estimate errs low, on random columns.

Usage: ``python -m tooling.estimate_audit [--seed S] [--columns C] [--freqs F]
[--rtol R] [--jsonl PATH] [--paper] [--margins [--near] | --curve-band]`` (4 columns x
60 frequencies: ~5 minutes on 2 cores).

Draws ``columns`` columns from the env's default ``ColumnDistribution`` with
``numpy.random.default_rng(seed)`` (``--paper``: the paper's column instead), and at
``freqs`` log-spaced frequencies over 40-400 rad/s solves the force onset three ways:
continued along the curve (``PeriodicModel.threshold_curve``, as ``critical_curve`` does),
independently (``onset_orbit``), both at ``rtol``, and a reference at rtol 1e-8. Prints,
for the continued and the independent onsets, how many converged, how many of those
lie beyond rtol and beyond their own ``error_bound`` (the claim a converged onset makes),
and the worst cases. The reference's own error is ~1e-8, far below the errors judged.
Run it on seeds that did not choose a rule before trusting the rule (docs/physics.md 6.5).

``--margins [--near]``: the orbit's margins instead (``periodic_orbit``'s
``truncation_error``): on each of ``columns`` draws, 12 drives at random w0 over
40-400 rad/s and Gamma a random fraction 0.3-0.98 (``--near``: 0.9-0.999) of the onset
there, the orbit at rtol 1e-4 against the orbit at rtol 1e-9.

``--curve-band``: the ``curve`` model's interpolation band instead (the env's default
answer path: a drive is answered from the interpolant only where |ln Gamma - ln
Gamma_c| exceeds the band): on each of ``columns`` draws, ``freqs`` random w0 over
20-500 rad/s (the env's box; from the column's lowest node up), the interpolated ln
Gamma_c and its band against the onset there at rtol 1e-6.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import time

import numpy as np

from analysis.machine import available_cores, machine_line
from shakenv import Column
from shakenv.env.distribution import ColumnDistribution
from shakenv.models.periodic import PeriodicModel
from shakenv.models.periodic.orbit import onset_orbit

REF_RTOL = 1e-8
W_LOW, W_HIGH = 40.0, 400.0


def _record(on, wall: float) -> dict:
    return {"g": on.gamma, "eb": on.error_bound, "conv": bool(on.converged),
            "H": on.orbit.harmonics, "cal": on.calibration, "fact": on.factorizations,
            "t": wall}


def audit_column(args: tuple[int, Column, np.ndarray, float]) -> list[dict]:
    """One column's records: continued, independent and reference onsets per frequency."""
    index, col, omegas, rtol = args
    t0 = time.perf_counter()
    curve = PeriodicModel().threshold_curve(col, omegas, "force", rtol, workers=1)
    t_curve = time.perf_counter() - t0
    out = []
    for w, thr in zip(omegas, curve, strict=True):
        rec = {"column": index, "N": col.n_beads, "L": col.length, "kappa": col.kappa,
               "beta": col.beta, "w": float(w)}
        if thr is None:
            continue
        rec["continued"] = _record(thr.detail, thr.wall_time)
        t1 = time.perf_counter()
        rec["independent"] = _record(onset_orbit(col, float(w), rtol=rtol, stability=False),
                                     time.perf_counter() - t1)
        ref = onset_orbit(col, float(w), rtol=REF_RTOL, stability=False)
        rec["ref"] = {"g": ref.gamma, "eb": ref.error_bound, "conv": bool(ref.converged)}
        rec["curve_wall"] = t_curve
        out.append(rec)
    return out


def _usable(ref: dict, rtol: float) -> bool:
    """A reference judges an onset at rtol where its own estimate is below rtol / 100
    (weakly damped columns reach the H cap before 1e-8; their references to ~1e-6 still
    resolve the errors judged, ~1e-5..1e-4)."""
    return bool(np.isfinite(ref["g"]) and ref["eb"] <= rtol / 100)


def _error(rec: dict, kind: str) -> float:
    """|Gamma_c / reference - 1| less the reference's own estimate (the part of the
    difference the reference cannot account for)."""
    return max(0.0, abs(rec[kind]["g"] / rec["ref"]["g"] - 1) - rec["ref"]["eb"])


def summary(records: list[dict], rtol: float) -> list[str]:
    n_ref = sum(_usable(r["ref"], rtol) for r in records)
    lines = [f"{n_ref} of {len(records)} frequencies have a usable reference (its estimate "
             f"<= rtol / 100); over those:", "",
             "| onsets | converged | beyond rtol | beyond own estimate | worst err/est | "
             "largest error |", "|---|---|---|---|---|---|"]
    for kind in ("continued", "independent"):
        ok = [r for r in records if r[kind]["conv"] and _usable(r["ref"], rtol)]
        err = np.array([_error(r, kind) for r in ok])
        est = np.array([r[kind]["eb"] for r in ok])
        if not ok:
            lines.append(f"| {kind} | 0 | | | | |")
            continue
        lines.append(f"| {kind} | {len(ok)}/{n_ref} | {int(np.sum(err > rtol))} | "
                     f"{int(np.sum(err > est))} | {np.max(err / est):.2f} | "
                     f"{err.max():.2e} |")
    lines.append("")
    lines.append("Worst ratios error / estimate (converged):")
    rows = []
    for r in records:
        for kind in ("continued", "independent"):
            x = r[kind]
            if x["conv"] and _usable(r["ref"], rtol):
                e = _error(r, kind)
                rows.append((e / x["eb"], e, kind, r, x))
    rows.sort(key=lambda t: -t[0])
    for ratio, e, kind, r, x in rows[:8]:
        lines.append(f"  {ratio:5.2f}x  err {e:.2e} est {x['eb']:.2e}  {kind:11s} N={r['N']} "
                     f"L={r['L']:.4f} kappa={r['kappa']:.0f} beta={r['beta']:.2f} "
                     f"w0={r['w']:.1f} H={x['H']} cal={x['cal']:.3g}")
    for kind in ("continued", "independent"):
        t = sum(r[kind]["t"] for r in records)
        f = sum(r[kind]["fact"] for r in records)
        lines.append(f"{kind}: {t:.1f} s of onsets, {f} eliminations")
    return lines


MARGIN_DRIVES = 12


def audit_margins(args: tuple[int, Column, tuple[float, float], float]) -> list[dict]:
    """One column's margin records: MARGIN_DRIVES drives below onset, each orbit at rtol
    against the orbit at rtol 1e-9 (drives whose onset does not converge are skipped)."""
    from shakenv import Drive
    from shakenv.models.periodic.orbit import periodic_orbit

    seed, col, (lo, hi), rtol = args
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(MARGIN_DRIVES):
        w = math.exp(rng.uniform(math.log(W_LOW), math.log(W_HIGH)))
        on = onset_orbit(col, w, rtol=1e-3, stability=False)
        frac = rng.uniform(lo, hi)
        if not on.converged:
            continue
        d = Drive.from_froude(frac * on.gamma, w)
        o = periodic_orbit(col, d, rtol=rtol, stability=False)
        ref = periodic_orbit(col, d, rtol=1e-9, stability=False)
        out.append({"N": col.n_beads, "beta": col.beta, "w": w, "frac": frac,
                    "m": o.margin_force, "est": o.truncation_error, "conv": o.converged,
                    "m_ref": ref.margin_force, "est_ref": ref.truncation_error})
    return out


def margin_summary(records: list[dict], rtol: float) -> list[str]:
    ok = [r for r in records if r["conv"] and math.isfinite(r["m_ref"])
          and r["est_ref"] <= rtol / 100]
    err = [max(0.0, abs(r["m"] - r["m_ref"]) - r["est_ref"]) for r in ok]
    beyond = [(e / r["est"], e, r) for e, r in zip(err, ok, strict=True) if e > r["est"]]
    lines = [f"{len(records)} drives, {len(ok)} converged with a usable reference: "
             f"{sum(e > rtol for e in err)} beyond rtol, {len(beyond)} beyond their own "
             f"estimate" + (f" (up to {max(b[0] for b in beyond):.1f}x)" if beyond else "")
             + (f"; largest error {max(err):.2e} (g)" if err else "")]
    for ratio, e, r in sorted(beyond, key=lambda b: -b[0])[:8]:
        lines.append(f"  {ratio:5.2f}x  err {e:.2e} est {r['est']:.2e}  N={r['N']} "
                     f"beta={r['beta']:.1f} w0={r['w']:.1f} Gamma/Gamma_c={r['frac']:.3f}")
    return lines


BAND_LOW, BAND_HIGH = 20.0, 500.0  # the env's default w0 box, rad/s
BAND_REF_RTOL = 1e-6


def audit_band(args: tuple[int, Column, int]) -> list[dict]:
    """One column's band records: ``count`` random w0, each the curve model's (ln
    Gamma_c, band) against ``onset_orbit`` at BAND_REF_RTOL (frequencies where the curve
    cannot interpolate, or the reference does not converge, are skipped)."""
    from shakenv.models.curve import CurveModel

    seed, col, count = args
    rng = np.random.default_rng(seed)
    model = CurveModel()
    lo = max(BAND_LOW, model.node_range(col))
    out = []
    for w in np.exp(rng.uniform(math.log(lo), math.log(BAND_HIGH), count)):
        got = model.interpolate(col, float(w))
        if got is None:
            continue
        ref = onset_orbit(col, float(w), rtol=BAND_REF_RTOL, stability=False)
        if not (ref.converged and math.isfinite(ref.gamma)):
            continue
        out.append({"N": col.n_beads, "beta": col.beta, "w": float(w), "q": got[0],
                    "band": got[1], "ref": math.log(ref.gamma), "ref_eb": ref.error_bound})
    return out


def band_summary(records: list[dict]) -> list[str]:
    err = [max(0.0, abs(r["q"] - r["ref"]) - r["ref_eb"]) for r in records]
    ratio = [e / r["band"] for e, r in zip(err, records, strict=True)]
    beyond = [(x, r) for x, r in zip(ratio, records, strict=True) if x > 1.0]
    bands = [r["band"] for r in records]
    lines = [f"{len(records)} interpolated onsets: {len(beyond)} beyond their band"
             + (f"; error / band at most {max(ratio):.3f}, median "
                f"{float(np.median(ratio)):.3f}; band median {float(np.median(bands)):.2e} "
                "(ln Gamma)" if records else "")]
    for x, r in sorted(beyond, key=lambda b: -b[0])[:8]:
        lines.append(f"  {x:5.2f}x  N={r['N']} beta={r['beta']:.1f} w0={r['w']:.1f} "
                     f"band {r['band']:.2e}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--columns", type=int, default=4)
    ap.add_argument("--freqs", type=int, default=60)
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--paper", action="store_true", help="the paper's column only")
    ap.add_argument("--jsonl", default=None, help="write one JSON record per onset here")
    ap.add_argument("--margins", action="store_true",
                    help="audit the orbit's margins (periodic_orbit) instead of onsets")
    ap.add_argument("--near", action="store_true",
                    help="--margins: drives at 0.9-0.999 of the onset (else 0.3-0.98)")
    ap.add_argument("--curve-band", action="store_true",
                    help="audit the curve model's interpolation band instead of onsets")
    ap.add_argument("--summary", default=None, metavar="JSONL",
                    help="only summarise the records of an earlier run")
    a = ap.parse_args(argv)
    if a.summary:
        with open(a.summary) as fh:
            print("\n".join(summary([json.loads(x) for x in fh], a.rtol)))
        return 0
    om = np.geomspace(W_LOW, W_HIGH, a.freqs)
    if a.paper:
        cols = [Column()]
    else:
        rng = np.random.default_rng(a.seed)
        dist = ColumnDistribution()
        cols = [dist.sample(rng) for _ in range(a.columns)]
    t0 = time.perf_counter()
    if a.curve_band:
        func = audit_band
        jobs = [(1000 * a.seed + i, c, a.freqs) for i, c in enumerate(cols)]
    elif a.margins:
        span = (0.9, 0.999) if a.near else (0.3, 0.98)
        func = audit_margins
        jobs = [(1000 * a.seed + i, c, span, a.rtol) for i, c in enumerate(cols)]
    else:
        func = audit_column
        jobs = [(i, c, om, a.rtol) for i, c in enumerate(cols)]
    procs = min(available_cores(), len(jobs))
    if procs > 1:
        with multiprocessing.get_context("fork").Pool(procs) as pool:
            parts = pool.map(func, jobs, chunksize=1)
    else:
        parts = [func(j) for j in jobs]
    records = [r for p in parts for r in p]
    if a.curve_band:
        print(machine_line())
        print(f"Curve band: {len(cols)} column(s) (seed {a.seed}), {a.freqs} random w0 "
              f"each over {BAND_LOW:g}-{BAND_HIGH:g} rad/s, against onsets at rtol "
              f"{BAND_REF_RTOL:g}: {time.perf_counter() - t0:.0f} s")
        print("\n".join(band_summary(records)))
        return 0
    if a.margins:
        print(machine_line())
        print(f"Margins: {len(cols)} column(s) (seed {a.seed}), {MARGIN_DRIVES} drives each "
              f"at Gamma / Gamma_c in {span}, rtol {a.rtol:g} against rtol 1e-9: "
              f"{time.perf_counter() - t0:.0f} s")
        print("\n".join(margin_summary(records, a.rtol)))
        return 0
    print(machine_line())
    print(f"{len(cols)} column(s) ({'paper' if a.paper else f'seed {a.seed}'}), "
          f"{a.freqs} frequencies over {W_LOW:g}-{W_HIGH:g} rad/s, rtol {a.rtol:g}, "
          f"reference rtol {REF_RTOL:g}: {time.perf_counter() - t0:.0f} s")
    for c in cols:
        print(f"  N={c.n_beads} L={c.length:.4f} kappa={c.kappa:.0f} beta={c.beta:.2f}")
    print("\n".join(summary(records, a.rtol)))
    if a.jsonl:
        with open(a.jsonl, "w") as fh:
            for r in records:
                fh.write(json.dumps(r) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
