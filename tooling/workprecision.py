"""Work-precision diagrams and cost scaling (``shakenv bench work-precision``).

Two questions on the paper's scene (N = 60, beta = 127 m²/s, w0 = 120 rad/s):

(a) R^{-1} at small amplitude (A0 = 1e-8 m). Reference: the discrete linear model, the
    exact small-amplitude limit of the same equations (the nonlinear correction to the
    fundamental is O(strain²) ~ 1e-9 at this amplitude).
(b) Gamma_c (geometric criterion). Reference: shakenv imex at 1/8 of the auto time step,
    brent to rtol 1e-7; its distance to the run at 1/4 of the auto step is printed as the
    reference's own convergence.

Every method runs at a range of settings (dt for shakenv's integrators, rtol for
scipy.integrate.solve_ivp); each point is (wall time, relative error). The linear model and
the continuum theory answer without time integration: one point each.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.critical import critical_froude, linear_threshold
from shakenv import Column, Drive, linear_response
from shakenv.models.continuum import inverse_response as continuum_inverse_response
from shakenv.models.timedomain.simulate import plan_simulation, stability_limits
from tooling.bench import (
    SCIPY_METHODS,
    ScipyModel,
    machine_line,
    scipy_response,
    shakenv_response,
)

__all__ = ["WorkPoint", "best_of", "plot_work_precision", "work_precision", "scaling",
           "write_report"]

OMEGA = 120.0


@dataclass(frozen=True)
class WorkPoint:
    question: str  # "response" or "gamma_c"
    method: str
    setting: str
    error: float
    wall_time: float
    cost: int  # steps, nfev or simulations


def best_of(fn, repeat: int):
    """(the last result of ``fn()``, the shortest of ``repeat`` wall times in s)."""
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def _response_points(col: Column, quick: bool, bar) -> list[WorkPoint]:
    drive = Drive(1e-8, OMEGA)
    ref = abs(linear_response(col, OMEGA))
    lim = stability_limits(col)
    ex = min(lim["elastic"], lim["damping"])
    pts = []
    fr_ex = (0.9, 0.3, 0.1) if quick else (0.9, 0.5, 0.25, 0.125, 0.0625)
    fr_im = (0.9, 0.3, 0.1) if quick else (0.9, 0.5, 0.25, 0.125, 0.0625, 0.03125)
    runs = [("shakenv verlet", f * ex, "verlet") for f in fr_ex]
    runs += [("shakenv imex", f * lim["elastic"], "imex") for f in fr_im]
    shakenv_response(col, drive, "imex", None)  # JIT warm-up
    shakenv_response(col, drive, "verlet", 0.5 * ex)
    for name, dt, m in runs:
        (resp, _, steps), wall = best_of(
            lambda dt=dt, m=m: shakenv_response(col, drive, m, dt), 3)
        pts.append(WorkPoint("response", name, f"dt={dt:.2e}", abs(ref / abs(resp) - 1),
                             wall, steps))
        bar.update(1)
    methods = ("Radau",) if quick else SCIPY_METHODS
    rtols = (1e-3, 1e-5) if quick else (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
    for m in methods:
        for rt in rtols:
            if m in ("RK45", "DOP853") and rt < 1e-6:
                continue  # explicit RK at this stiffness: minutes per point, no new information
            (resp, _, nfev), wall = best_of(
                lambda m=m, rt=rt: scipy_response(col, drive, m, rt), 1)
            pts.append(WorkPoint("response", f"scipy {m}", f"rtol={rt:g}",
                                 abs(ref / abs(resp) - 1), wall, nfev))
            bar.update(1)
    _, wall = best_of(lambda: linear_response(col, OMEGA), 20)
    pts.append(WorkPoint("response", "linear model", "-", 1e-16, wall, 0))
    _, wall = best_of(lambda: continuum_inverse_response(col, OMEGA), 20)
    pts.append(WorkPoint("response", "continuum theory", "-",
                         abs(continuum_inverse_response(col, OMEGA) * ref - 1), wall, 0))
    return pts


def _gamma_points(col: Column, quick: bool, bar) -> tuple[list[WorkPoint], float, float]:
    dt_auto = plan_simulation(col, Drive(1e-5, OMEGA)).dt
    # fixed steps (their difference is the reference's check): no step refinement here
    ref = critical_froude(col, OMEGA, rtol=1e-7, sim_options={"dt": dt_auto / 8},
                          check_discretisation=False).gamma
    ref4 = critical_froude(col, OMEGA, rtol=1e-7, sim_options={"dt": dt_auto / 4},
                           check_discretisation=False).gamma
    lim = stability_limits(col)
    ex = min(lim["elastic"], lim["damping"])
    pts = []
    search_rtol = 1e-6  # far below the method errors shown, so the search does not blur them
    runs = [("shakenv auto", None, "auto")]
    runs += [("shakenv imex", f * lim["elastic"], "imex")
             for f in ((0.9, 0.25) if quick else (0.9, 0.5, 0.25, 0.125))]
    runs += [("shakenv verlet", f * ex, "verlet") for f in ((0.5,) if quick else (0.5, 0.25))]
    for name, dt, m in runs:
        opts = {"method": m} if dt is None else {"method": m, "dt": dt}
        # each point's setting is its step: the search must not refine it
        r = critical_froude(col, OMEGA, rtol=search_rtol, sim_options=opts,
                            check_discretisation=False)
        pts.append(WorkPoint("gamma_c", name, "auto dt" if dt is None else f"dt={dt:.2e}",
                             abs(r.gamma / ref - 1), r.wall_time, r.n_simulations))
        bar.update(1)
    # the default search at the default tolerance: what a user gets
    r = critical_froude(col, OMEGA)
    pts.append(WorkPoint("gamma_c", "shakenv default (rtol 1e-3)", "auto dt",
                         abs(r.gamma / ref - 1), r.wall_time, r.n_simulations))
    plan = plan_simulation(col, Drive(1e-5, OMEGA))
    methods = ("Radau",) if quick else SCIPY_METHODS
    rtols = (1e-4,) if quick else (1e-3, 1e-4, 1e-5, 1e-6)
    for m in methods:
        for rt in rtols:
            if m in ("RK45", "DOP853") and rt < 1e-4:
                continue  # each search would take minutes: stiff problem, explicit RK
            model = ScipyModel(method=m, rtol=rt, transient=plan.transient,
                               periods=plan.periods, samples_per_period=plan.steps_per_period)
            try:
                r = critical_froude(col, OMEGA, rtol=search_rtol, model=model)
                pts.append(WorkPoint("gamma_c", f"scipy {m}", f"rtol={rt:g}",
                                     abs(r.gamma / ref - 1), r.wall_time, r.n_simulations))
            except RuntimeError:
                pass
            bar.update(1)
    for name, fn in (("linear model", lambda: linear_threshold(col, OMEGA)),
                     ("continuum theory", lambda: continuum_inverse_response(col, OMEGA))):
        val, wall = best_of(fn, 20)
        pts.append(WorkPoint("gamma_c", name, "-", abs(val / ref - 1), wall, 0))
    return pts, ref, abs(ref4 / ref - 1)


def work_precision(quick: bool = False, progress: bool = True):
    """All work-precision points for both questions, plus the reference Gamma_c."""
    from analysis.progress import progress_bar

    col = Column.paper()
    with progress_bar(desc="work-precision", unit="point", enabled=progress) as bar:
        pa = _response_points(col, quick, bar)
        pb, g_ref, g_conv = _gamma_points(col, quick, bar)
    return pa, pb, g_ref, g_conv


def scaling(quick: bool = False, progress: bool = True) -> tuple[list[dict], dict]:
    """Wall time per simulated second and per Gamma_c (rtol 1e-3) against N.

    Paper's material (kappa, beta = 127, L = 0.6 m) with N beads, w0 = 120 rad/s, drive at
    Gamma = 0.05 for the per-second cost. Scenes whose estimated cost is over ~2e9
    bead-steps are skipped (the explicit scheme at large N: its damping limit shrinks
    like N^-2). Returns (rows, fitted exponents p of cost ~ N^p).
    """
    from analysis.progress import progress_bar

    sizes = (10, 30, 100, 300) if quick else (10, 30, 100, 300, 1000, 3000, 5000)
    rows = []
    budget = 2e8 if quick else 2e9
    for n in progress_bar(sizes, desc="scaling", enabled=progress):
        col = Column.paper(n_beads=n)
        d = Drive.from_froude(0.05, OMEGA)
        row = {"N": n}
        lim = stability_limits(col)
        for name, m, dt in (("verlet", "verlet", 0.5 * min(lim["elastic"], lim["damping"])),
                            ("imex", "imex", None)):
            steps = d.period / (dt or 0.5 * lim["elastic"] / 1.0)
            if steps * n > budget:
                row[f"{name}_per_s"] = math.nan
                continue
            def once(col=col, d=d, m=m, dt=dt):
                return shakenv_response(col, d, m, dt, transient_periods=0, periods=1)

            once()  # JIT warm-up
            _, wall = best_of(once, 2)
            row[f"{name}_per_s"] = wall / d.period
        if n <= (300 if quick else 1000):
            _, wall, _ = scipy_response(col, d, "Radau", 1e-4, transient_periods=0, periods=1)
            row["radau_per_s"] = wall / d.period
        else:
            row["radau_per_s"] = math.nan
        if n <= (100 if quick else 1000):  # ~10 runs of N x 0.6 s / dt each: minutes beyond
            r = critical_froude(col, OMEGA, max_gamma=5.0,
                                sim_options={"max_bead_steps": 4 * budget})
            row["gamma_c_wall"] = r.wall_time
            row["gamma_c_sims"] = r.n_simulations
            row["gamma_c"] = r.gamma
        else:
            row["gamma_c_wall"] = math.nan
        rows.append(row)
    fits = {}
    for key in ("verlet_per_s", "imex_per_s", "radau_per_s", "gamma_c_wall"):
        ns = np.array([r["N"] for r in rows if np.isfinite(r.get(key, math.nan))], float)
        ts = np.array([r[key] for r in rows if np.isfinite(r.get(key, math.nan))], float)
        big = ns >= 30  # below ~30 beads fixed per-call overheads dominate
        if big.sum() >= 2:
            fits[key] = float(np.polyfit(np.log(ns[big]), np.log(ts[big]), 1)[0])
    return rows, fits


def plot_work_precision(points: list[WorkPoint], title: str, path: Path) -> None:
    """Error against wall time, one line per method (log-log), saved as ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    methods = list(dict.fromkeys(p.method for p in points))
    markers = "os^vD<>ph*x+"
    for i, m in enumerate(methods):
        ps = sorted((p for p in points if p.method == m), key=lambda p: p.wall_time)
        err = [max(p.error, 1e-16) for p in ps]
        ax.loglog([p.wall_time for p in ps], err, marker=markers[i % len(markers)],
                  linestyle="-" if len(ps) > 1 else "none", label=m)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("relative error")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _table(points: list[WorkPoint]) -> list[str]:
    out = ["| method | setting | relative error | wall time (s) | steps / nfev / sims |",
           "|---|---|---:|---:|---:|"]
    for p in points:
        out.append(f"| {p.method} | {p.setting} | {p.error:.1e} | {p.wall_time:.3g} | "
                   f"{p.cost} |")
    return out


def write_report(out_dir: str | Path, quick: bool = False, progress: bool = True) -> str:
    """Run everything, write PNGs into ``out_dir``, return the markdown report."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pa, pb, g_ref, g_conv = work_precision(quick, progress)
    plot_work_precision(pa, "R^-1 at small amplitude, paper's scene, w0 = 120 rad/s",
                        out / "work_precision_response.png")
    plot_work_precision(pb, "Gamma_c (geometric), paper's scene, w0 = 120 rad/s",
                        out / "work_precision_gamma_c.png")
    lines = [f"Machine: {machine_line()}", "",
             "(a) R^-1 at A0 = 1e-8 m; reference: discrete linear model (exact limit).", ""]
    lines += _table(pa)
    lines += ["", f"(b) Gamma_c, geometric criterion; reference {g_ref:.7f} (imex, dt = auto/8, "
              f"rtol 1e-7; distance to dt = auto/4: {g_conv:.1e}).", ""]
    lines += _table(pb)
    (out / "work_precision.md").write_text("\n".join(lines) + "\n")  # kept if scaling is cut
    rows, fits = scaling(quick, progress)
    lines += ["", "Scaling with N (wall seconds per simulated second, and per Gamma_c to 1e-3):",
              "", "| N | verlet | imex | scipy Radau (rtol 1e-4) | Gamma_c (s) | sims |",
              "|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        def f(k, r=r):
            v = r.get(k, math.nan)
            return "skipped" if not np.isfinite(v) else f"{v:.3g}"
        lines.append(f"| {r['N']} | {f('verlet_per_s')} | {f('imex_per_s')} | "
                     f"{f('radau_per_s')} | {f('gamma_c_wall')} | {r.get('gamma_c_sims', '')} |")
    lines += ["", "Fitted exponents (cost ~ N^p, N >= 30): " + ", ".join(
        f"{k} p = {v:.2f}" for k, v in fits.items())]
    _scaling_plot(rows, out / "scaling.png")
    report = "\n".join(lines)
    (out / "work_precision.md").write_text(report + "\n")
    return report


def _scaling_plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    ns = np.array([r["N"] for r in rows], float)
    for key, label in (("verlet_per_s", "verlet, per simulated s"),
                       ("imex_per_s", "imex, per simulated s"),
                       ("radau_per_s", "scipy Radau, per simulated s"),
                       ("gamma_c_wall", "Gamma_c to 1e-3 (auto)")):
        ts = np.array([r.get(key, math.nan) for r in rows], float)
        ok = np.isfinite(ts)
        if ok.any():
            ax.loglog(ns[ok], ts[ok], marker="o", label=label)
    ax.set_xlabel("number of beads N")
    ax.set_ylabel("wall time (s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title("Cost against N (paper's material, w0 = 120 rad/s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
