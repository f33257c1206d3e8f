"""``shakenv bench periodic``: the periodic-orbit model's speed against error.

Tables (no timed asserts; every ratio against a baseline measured in the same process):

1. Gamma_c (force criterion) on the paper's scene at w0 = 120 rad/s: the periodic model at
   several rtol against the time-domain search (brent on ``shakenv.simulate``'s margin),
   errors against a periodic reference at rtol 1e-10 that the time-domain search
   confirms to its own accuracy.
2. The critical curve at 200 frequencies over 40-400 rad/s by continuation in w0 (in one
   process, and on every core), and
   apart the frequencies of the issue's grid (200 over 5-400 rad/s) between 10 and
   40 rad/s, where the onset orbit needs 55-200 harmonics (under ~9 rad/s more than
   200: the time domain's range, see the README).
3. Gamma_c against N (10 .. 10^4) at 120 rad/s, with the fitted exponent of cost ~ N^p.
4. Work-precision of Gamma_c (force): the periodic model at fixed harmonics H, the
   time-domain search at several time steps.
5. The geometric criterion's time-domain search started from the linear steady state
   (the default) and from the periodic orbit (``start="periodic"``): simulated and wall
   time per Gamma_c, and the two answers' difference.
6. Low drive frequencies (5-30 rad/s on the paper's column): one force onset by the
   periodic model (rtol 1e-4, Floquet check on) against the time-domain search at the
   same rtol, each with the harmonics or simulated time it needed.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm.auto import tqdm

from analysis.critical import critical_curve, critical_froude
from analysis.machine import available_cores
from shakenv import Column, Drive
from shakenv.models.periodic.orbit import onset_orbit
from shakenv.models.timedomain.simulate import plan_simulation, stability_limits
from tooling.bench import machine_line
from tooling.workprecision import best_of

__all__ = ["bench_periodic"]

OMEGA = 120.0
CURVE_FROM = 40.0  # rad/s: the lowest frequency of the critical-curve table
LOW_CURVE_FROM = 10.0  # rad/s: the low-frequency part of the curve, reported apart


def _speed_table(col: Column, quick: bool) -> tuple[list[str], float]:
    ref = onset_orbit(col, OMEGA, rtol=1e-10, stability=False).gamma
    onset_orbit(col, OMEGA, rtol=1e-3)  # JIT warm-up
    lines = ["| model | rtol | Gamma_c | error vs reference | wall time (ms) | ratio to the "
             "time-domain search at rtol 1e-5 |", "|---|---:|---:|---:|---:|---:|"]
    # the plain search (no step check: one run fewer), the strongest baseline; its error
    # against the reference is in the table
    td, td_wall = best_of(lambda: critical_froude(col, OMEGA, rtol=1e-5, criterion="force",
                                                model="timedomain",
                                                check_discretisation=False),
                          1 if quick else 2)
    rows = [("time-domain search (brent)", 1e-5, td.gamma, td_wall)]
    for rtol in ((1e-3, 1e-5) if quick else (1e-3, 1e-5, 1e-8)):
        for stab in (False, True):
            r, wall = best_of(lambda rtol=rtol, stab=stab: onset_orbit(
                col, OMEGA, rtol=rtol, stability=stab), 3 if quick else 7)
            name = "periodic (onset_orbit)" + (", with Floquet check" if stab else "")
            rows.append((name, rtol, r.gamma, wall))
    for name, rtol, gam, wall in rows:
        lines.append(f"| {name} | {rtol:g} | {gam:.8f} | {abs(gam / ref - 1):.1e} | "
                     f"{wall * 1e3:.1f} | {td_wall / wall:.1f}x |")
    return lines, ref


def _timed_curve(col: Column, om, workers: int) -> tuple[list, float]:
    t0 = time.perf_counter()
    res = critical_curve(col, om, criterion="force", model="periodic", rtol=1e-4,
                         progress=False, workers=workers)
    return res, time.perf_counter() - t0


def _curve_table(col: Column, quick: bool) -> list[str]:
    """The curve in one process and on every core (``critical_curve``'s forked runs of
    continuation; the same answers, bit for bit)."""
    cores = available_cores()
    n = 40 if quick else 200
    om = np.geomspace(CURVE_FROM, 400.0, n)
    res, wall = _timed_curve(col, om, 1)
    _, wall_par = _timed_curve(col, om, cores)
    ok = sum(r.converged for r in res)
    i = int(np.argmin([r.gamma if r.converged else np.inf for r in res]))
    lines = [f"Critical curve (force criterion, periodic model, rtol 1e-4): {n} frequencies "
             f"over {CURVE_FROM:g}-400 rad/s (log-spaced) by continuation in w0 in "
             f"{wall:.2f} s in one process, {wall_par:.2f} s on {cores} worker processes; "
             f"{ok}/{n} converged; minimum Gamma_c = {res[i].gamma:.5f} at "
             f"{res[i].omega:.1f} rad/s."]
    # each continued onset against an independent one at rtol 1e-8
    ref = [onset_orbit(col, float(w), rtol=1e-8, stability=False).gamma for w in om]
    err = np.array([abs(r.gamma / g - 1) for r, g in zip(res, ref, strict=True)])
    est = np.array([r.error_bound for r in res])
    lines.append(f"Against independent onsets at rtol 1e-8: largest error {err.max():.1e}, "
                 f"{int(np.sum(err > 1e-4))} beyond rtol; {int(np.sum(err > est))} beyond "
                 f"their own error estimate, by up to {np.max(err / est):.1f}x.")
    # below CURVE_FROM, at the density of 200 frequencies over 5-400 rad/s (the issue's
    # grid), from 10 rad/s: under ~9 rad/s onsets need more than 200 harmonics
    low = [w for w in np.geomspace(5.0, 400.0, 200) if LOW_CURVE_FROM <= w < CURVE_FROM]
    low = low[::8] if quick else low
    res, wall = _timed_curve(col, low, 1)
    _, wall_par = _timed_curve(col, low, cores)
    ok = sum(r.converged for r in res)
    lines.append(f"The same below {CURVE_FROM:g} rad/s: {len(low)} frequencies over "
                 f"{LOW_CURVE_FROM:g}-{CURVE_FROM:g} rad/s (those of 200 log-spaced over "
                 f"5-400 rad/s) in {wall:.2f} s in one process, {wall_par:.2f} s on "
                 f"{cores} workers; {ok}/{len(low)} converged.")
    return lines


def _scaling_table(quick: bool) -> list[str]:
    ns = (10, 30, 100, 300) if quick else (10, 30, 100, 300, 1000, 3000, 10000)
    lines = ["| N | Gamma_c | H | eliminations | wall time (s) |", "|---:|---:|---:|---:|---:|"]
    walls = []
    for n in tqdm(ns, desc="Gamma_c vs N", leave=False, disable=quick):
        col = Column.paper(n)
        onset_orbit(col, OMEGA, rtol=1e-4, stability=False) if n <= 100 else None
        r, wall = best_of(lambda col=col: onset_orbit(col, OMEGA, rtol=1e-4, stability=False),
                        3 if n <= 1000 else 1)
        walls.append(wall)
        lines.append(f"| {n} | {r.gamma:.6f} | {r.orbit.harmonics} | {r.factorizations} | "
                     f"{wall:.4f} |")
    big = np.array(ns) >= 30
    p = float(np.polyfit(np.log(np.array(ns)[big]), np.log(np.array(walls)[big]), 1)[0])
    lines += ["", f"Fitted exponent (wall ~ N^p, N >= 30): p = {p:.2f}"]
    return lines


def _work_precision(col: Column, ref: float, quick: bool) -> tuple[list[str], list]:
    from tooling.workprecision import WorkPoint

    lines = ["| method | setting | relative error | wall time (s) | eliminations / runs |",
             "|---|---|---:|---:|---:|"]
    points = []
    for h in ((6, 12, 24) if quick else (6, 8, 12, 16, 24, 32, 48)):
        r, wall = best_of(lambda h=h: onset_orbit(col, OMEGA, harmonics=h, stability=False), 3)
        points.append(WorkPoint("gamma_c_force", "periodic (setting: H)", f"H = {h}",
                                abs(r.gamma / ref - 1), wall, r.factorizations))
    lim = stability_limits(col)["elastic"]
    dt_auto = plan_simulation(col, Drive(1e-5, OMEGA)).dt
    for f in ((1.0,) if quick else (1.0, 0.5, 0.25)):
        dt = dt_auto * f
        if dt > lim:
            continue
        r = critical_froude(col, OMEGA, rtol=1e-6, criterion="force", model="timedomain",
                            sim_options={"dt": dt}, check_discretisation=False)
        points.append(WorkPoint("gamma_c_force", "time-domain search (setting: dt)",
                                f"dt = {dt:.2e} s", abs(r.gamma / ref - 1), r.wall_time,
                                r.n_simulations))
    for p in points:
        lines.append(f"| {p.method.split(' (')[0]} | {p.setting} | {p.error:.1e} | "
                     f"{p.wall_time:.4f} | {p.cost} |")
    return lines, points


START_SCENES = [(60, 127.0, 120.0), (60, 127.0, 50.0), (60, 10.0, 120.0), (30, 500.0, 100.0)]


def _start_table(quick: bool) -> list[str]:
    lines = ["| N | beta (m^2/s) | w0 (rad/s) | Gamma_c (linear start) | Gamma_c (periodic start) "
             "| simulated time (s): linear / periodic | wall time (s): linear / periodic |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    for n, beta, omega in (START_SCENES[:1] if quick else START_SCENES):
        col = Column.paper(n).replace(beta=beta)
        runs = {}
        for start in ("linear", "periodic"):
            opts = {"start": start}
            critical_froude(col, omega, rtol=1e-2, criterion="geometric", model="timedomain",
                            sim_options=opts)  # JIT warm-up of this path
            runs[start] = critical_froude(col, omega, rtol=1e-3, criterion="geometric",
                                          model="timedomain", sim_options=opts,
                                          check_discretisation=False)
        a, b = runs["linear"], runs["periodic"]
        lines.append(f"| {n} | {beta:g} | {omega:g} | {a.gamma:.5f} | {b.gamma:.5f} | "
                     f"{a.simulated_time:.2f} / {b.simulated_time:.2f} | "
                     f"{a.wall_time:.3f} / {b.wall_time:.3f} |")
    return lines


LOW_OMEGAS = (5.0, 10.0, 15.0, 20.0, 30.0)


def _low_frequency_table(col: Column, quick: bool) -> list[str]:
    lines = ["| w0 (rad/s) | periodic Gamma_c | H | eliminations | periodic wall (s) | "
             "time-domain Gamma_c | simulated time (s) | time-domain wall (s) | "
             "relative difference |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for w in (LOW_OMEGAS[-1:] if quick else LOW_OMEGAS):
        t0 = time.perf_counter()
        p = critical_froude(col, w, criterion="force", model="periodic", rtol=1e-4)
        tp = time.perf_counter() - t0
        t = critical_froude(col, w, criterion="force", model="timedomain", rtol=1e-4,
                            check_discretisation=False)
        h = p.detail.orbit.harmonics if p.detail is not None else 0
        cost = p.detail.factorizations if p.detail is not None else 0
        flag = "" if p.converged and t.converged else " (not converged: " + (
            "periodic" if not p.converged else "time domain") + ")"
        lines.append(f"| {w:g} | {p.gamma:.6f} | {h} | {cost} | {tp:.3f} | {t.gamma:.6f} | "
                     f"{t.simulated_time:.1f} | {t.wall_time:.3f} | "
                     f"{abs(p.gamma / t.gamma - 1):.1e}{flag} |")
    return lines


def bench_periodic(quick: bool = False, out_dir=None) -> str:
    """All tables as markdown (``quick``: reduced sizes for the test suite); with
    ``out_dir``, table (4) is also drawn as ``work_precision_gamma_c_force.png`` there."""
    col = Column.paper()
    speed, ref = _speed_table(col, quick)
    out = [f"Machine: {machine_line()}", "",
           "(1) Gamma_c (force criterion), paper's scene, w0 = 120 rad/s. Reference: periodic "
           f"model at rtol 1e-10, Gamma_c = {ref:.10f}.", ""] + speed
    out += ["", "(2) " + "\n".join(_curve_table(col, quick)), "",
            "(3) Gamma_c (force, rtol 1e-4, periodic) against N, w0 = 120 rad/s:", ""]
    out += _scaling_table(quick)
    out += ["", "(4) Work-precision of Gamma_c (force), paper's scene, w0 = 120 rad/s:", ""]
    wp_lines, wp_points = _work_precision(col, ref, quick)
    out += wp_lines
    if out_dir is not None:
        from pathlib import Path

        from tooling.workprecision import plot_work_precision

        path = Path(out_dir) / "work_precision_gamma_c_force.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        plot_work_precision(wp_points, "Gamma_c (force criterion), paper's scene, "
                            "w0 = 120 rad/s", path)
        out += ["", f"(figure: {path})"]
    out += ["", "(5) The geometric criterion (time-domain search, rtol 1e-3) from the linear "
            "steady state and from the periodic orbit:", ""]
    out += _start_table(quick)
    out += ["", "(6) Low drive frequencies, paper's column: one force onset (rtol 1e-4), the "
            "periodic model with its Floquet check against the time-domain search:", ""]
    out += _low_frequency_table(col, quick)
    return "\n".join(out)
