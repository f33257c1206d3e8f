"""Benchmarks that print figures: throughput, time-to-accuracy, the critical-drive search.

Nothing here asserts a time. Every table says how its reference was made. The scipy
baseline integrates the same equations with a right-hand side jitted from the same
kernel functions (``shakenv.kernels``: one copy of the physics), so that solve_ivp is not
handicapped by Python overhead, and the implicit methods get the Jacobian's band
structure.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp
from scipy.sparse import diags as sparse_diags

from analysis.machine import machine_line
from shakenv import Column, Drive, linear_response, simulate
from shakenv.models import Answer, Model
from shakenv.models.timedomain import kernels as K
from shakenv.models.timedomain.simulate import stability_limits

__all__ = ["scipy_run", "ScipyRun", "scipy_response", "bench_sim", "bench_critical", "machine_line",
           "SCIPY_METHODS", "shakenv_response"]

SCIPY_METHODS = ("RK45", "DOP853", "Radau", "BDF", "LSODA")


# --------------------------------------------------------------------------- scipy baseline
@njit(cache=True)
def _rhs(t, y, xi_static, load, damp_static, amp, omega, w, v, elastic, damping, stiffness,
         force, acc, out):
    """dy/dt for y = (w_1..w_N, v_1..v_N), from the same force functions as the kernels."""
    n = xi_static.shape[0]
    w[0], v[0] = K.table_motion(amp, omega, 0.0, t)
    for j in range(n):
        w[j + 1] = y[j]
        v[j + 1] = y[n + j]
    K.elastic_state(w, xi_static, load, damp_static, np.inf, elastic, damping, stiffness)
    K.total_forces(v, load, elastic, damping, force)
    K.accelerations(force, acc)
    for j in range(n):
        out[j] = v[j + 1]
        out[n + j] = acc[j + 1]
    return out


def _make_rhs(column: Column, drive: Drive):
    n = column.n_beads
    xi = np.ascontiguousarray(column.static_compressions)
    load = np.ascontiguousarray(column.static_loads)
    damp = np.ascontiguousarray(column.linear_dampings)
    bufs = [np.empty(n + 1), np.empty(n + 1), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n), np.zeros(n + 1)]

    def rhs(t, y):
        return _rhs(t, y, xi, load, damp, drive.amplitude, drive.omega, *bufs, np.empty(2 * n))

    return rhs


def _sparsity(n: int):
    """Jacobian sparsity of (w, v): dw/dt = v; dv/dt depends on w_{j-1..j+1}, v_{j-1..j+1}."""
    tri = sparse_diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(n, n))
    eye = sparse_diags([1.0], [0], shape=(n, n))
    from scipy.sparse import bmat

    return bmat([[None, eye], [tri, tri]]).tocsc()


@dataclass(frozen=True)
class ScipyRun:
    """One solve_ivp integration: response, geometric margin and cost."""

    response: complex
    margin: float
    wall_time: float
    nfev: int
    simulated_time: float


def scipy_run(column: Column, drive: Drive, method: str, rtol: float, *,
              transient: float, periods: int, samples_per_period: int = 512) -> ScipyRun:
    """Integrate with scipy.integrate.solve_ivp from the linear steady state.

    Same start, span, projection and margin as ``shakenv.simulate``: ``transient`` seconds,
    then ``periods`` whole periods in which the response is projected (rectangle rule) and
    the geometric margin min xi_top / Xi_top taken, both on ``samples_per_period`` points
    per period of the dense output. atol is rtol x 1e-3 of the static overlaps (and of
    their rate at w0), the scale on which separation is decided.
    """
    n = column.n_beads
    wk = drive.amplitude * linear_response(column, drive.omega, full=True)
    y0 = np.concatenate([wk.real[1:], -drive.omega * wk.imag[1:]])
    rhs = _make_rhs(column, drive)
    rhs(0.0, y0)  # compile outside the timing
    period = drive.period
    t_end = transient + periods * period
    m = periods * samples_per_period
    t_eval = transient + period * np.arange(1, m + 1) / samples_per_period
    scale = np.concatenate([column.static_compressions,
                            column.static_compressions * drive.omega])
    kw: dict = {"rtol": rtol, "atol": 1e-3 * rtol * scale}
    if method in ("Radau", "BDF"):
        kw["jac_sparsity"] = _sparsity(n)
    elif method == "LSODA":
        kw["lband"] = kw["uband"] = n + 1  # banded in this (w, v) ordering
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, **kw)
    wall = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp {method} failed: {sol.message}")
    w_top = sol.y[n - 1]
    w_below = sol.y[n - 2] if n > 1 else drive.amplitude * np.cos(drive.omega * sol.t)
    xi_top = column.static_compressions[-1]
    margin = float(np.min(1.0 + (w_below - w_top) / xi_top))
    resp = 2.0 / (drive.amplitude * m) * np.sum(w_top * np.exp(-1j * drive.omega * sol.t))
    return ScipyRun(complex(resp), margin, wall, int(sol.nfev), t_end)


class ScipyModel(Model):
    """scipy.integrate.solve_ivp on the same equations, as one more model (benchmarks).

    Geometric criterion only (``scipy_run``'s margin min xi_top / Xi_top). Options:
    ``method`` and ``rtol`` of solve_ivp, and the ``transient`` (s), ``periods`` and
    ``samples_per_period`` of the run (set them from ``shakenv.simulate``'s plan to
    compare like with like). Cost is the simulated time; ``detail`` the ``ScipyRun``.
    """

    name = "scipy"
    options = {"method": "Radau", "rtol": 1e-4, "transient": 0.5, "periods": 4,
               "samples_per_period": 512}
    criteria = ("geometric",)

    def evaluate(self, column: Column, drive: Drive, criterion: str = "geometric") -> Answer:
        self.require(column, drive.omega, criterion)
        c = self.config
        r = scipy_run(column, drive, c["method"], c["rtol"], transient=c["transient"],
                      periods=c["periods"], samples_per_period=c["samples_per_period"])
        return Answer(model=self.name, criterion=criterion, separated=r.margin < 0,
                      margin=r.margin, response=r.response, error_bound=math.inf,
                      converged=True, message=f"solve_ivp {c['method']}",
                      wall_time=r.wall_time, cost=r.simulated_time, detail=r)


def scipy_response(column: Column, drive: Drive, method: str, rtol: float, *,
                   transient_periods: int = 1, periods: int = 2) -> tuple[complex, float, int]:
    """(A_N / A0, wall time s, nfev) by solve_ivp over the span of ``shakenv_response``."""
    r = scipy_run(column, drive, method, rtol, transient=transient_periods * drive.period,
                  periods=periods, samples_per_period=256)
    return r.response, r.wall_time, r.nfev


def shakenv_response(column: Column, drive: Drive, method: str, dt: float | None, *,
                     transient_periods: int = 1, periods: int = 2) -> tuple[complex, float, int]:
    """A_N / A0 by ``shakenv.simulate`` over the same span. Returns (response, wall, steps)."""
    t0 = time.perf_counter()
    res = simulate(column, drive, method=method, dt=dt, periods=periods,
                   transient=transient_periods * drive.period)
    return res.response, time.perf_counter() - t0, res.n_steps


# --------------------------------------------------------------------------- bench sim
def _throughput(column: Column, method: str, n_steps: int) -> float:
    """Bead-steps per second of one kernel at 0.5 x its stability limit (warm JIT)."""
    lim = stability_limits(column)
    dt = 0.5 * (lim["elastic"] if method == "imex" else min(lim["elastic"], lim["damping"]))
    n = column.n_beads
    xi, load, damp = (np.ascontiguousarray(a) for a in (
        column.static_compressions, column.static_loads, column.linear_dampings))
    omega = 120.0
    amp = 0.05 * column.gravity / omega**2
    wk = amp * linear_response(column, omega, full=True)
    e = np.empty(0)
    e2 = np.empty((0, 1))
    best = math.inf
    for _ in range(3):
        w, v = wk.real.copy(), -omega * wk.imag.copy()
        d = np.zeros(K.N_DIAG)
        t0 = time.perf_counter()
        K.run_column({"verlet": 0, "imex": 1}[method], xi, load, damp, 2 * column.radius, amp,
                     omega, 0.0, dt, n_steps, n_steps + 1, n_steps + 1, w, v, 0, e, e2, e2, e, d)
        best = min(best, time.perf_counter() - t0)
    return n * n_steps / best


def _time_to_accuracy(solve, settings, reference: complex, target: float, repeat: int = 3):
    """First setting (coarse to fine) whose |R^{-1}| error <= target: (setting, err, wall, cost)."""
    rows = []
    for s in settings:
        try:
            runs = [solve(s) for _ in range(repeat)]  # best of `repeat` wall times
            resp, _, cost = runs[0]
            wall = min(r[1] for r in runs)
        except (ValueError, RuntimeError) as exc:
            rows.append((s, math.nan, math.nan, 0, str(exc)[:40]))
            continue
        err = abs(abs(reference) / abs(resp) - 1.0)
        rows.append((s, err, wall, cost, ""))
        if err <= target:
            return rows, (s, err, wall, cost)
    return rows, None


def bench_sim(quick: bool = False, progress: bool = True) -> str:
    """``shakenv bench sim``: throughput per integrator, and time to 1e-3 in R^{-1}.

    Reference for the accuracy part: the paper's scene (N = 60, beta = 127) at w0 = 120 rad/s
    and an amplitude of 1e-8 m (top-contact strain ~3e-5), where the discrete linear model
    is exact to O(strain) ~ 1e-5, far below the 1e-3 target: every method is scored
    against 1 / |W_N| of ``shakenv.linear_response``.
    """
    from analysis.progress import progress_bar

    lines = [f"Machine: {machine_line()}", ""]
    sizes = (10, 60, 500) if quick else (10, 60, 500, 5000)
    lines += ["Throughput (million bead-steps per second, dt = 0.5 x stability limit, "
              "JIT warm, best of 3)", "",
              "| N | verlet | imex |", "|---:|---:|---:|"]
    for n in progress_bar(sizes, desc="throughput", enabled=progress):
        col = Column.paper(n_beads=n)
        steps = int(max(200, (2e5 if quick else 2e6) / n))
        tv = _throughput(col, "verlet", steps)
        ti = _throughput(col, "imex", steps)
        lines.append(f"| {n} | {tv / 1e6:.1f} | {ti / 1e6:.1f} |")
    col = Column.paper()
    drive = Drive(1e-8, 120.0)
    ref = linear_response(col, drive.omega)
    target = 1e-3
    lines += ["", f"Time to |R^-1 error| <= {target:g}: paper's scene, w0 = 120 rad/s, "
              "A0 = 1e-8 m, 1 transient + 2 projected periods from the linear steady state; "
              "error against the discrete linear model (exact at this amplitude).", "",
              "| method | setting | error | wall time (ms) | steps or nfev | "
              "ratio to shakenv auto |", "|---|---|---:|---:|---:|---:|"]
    lim = stability_limits(col)
    results = []
    dt_ex = [min(lim["elastic"], lim["damping"]) * f for f in (0.9, 0.5, 0.25)]
    dt_im = [lim["elastic"] * f for f in (0.9, 0.5, 0.25, 0.125)]
    solvers = [("shakenv auto", [None], lambda s: shakenv_response(col, drive, "auto", s)),
               ("shakenv verlet", dt_ex, lambda s: shakenv_response(col, drive, "verlet", s)),
               ("shakenv imex", dt_im, lambda s: shakenv_response(col, drive, "imex", s))]
    rtols = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7] if not quick else [1e-3, 1e-4]
    for m in (("Radau", "LSODA") if quick else SCIPY_METHODS):
        solvers.append((f"scipy {m}", rtols,
                        lambda s, m=m: scipy_response(col, drive, m, s)))
    for name, settings, solve in progress_bar(solvers, desc="time to accuracy",
                                              enabled=progress):
        solve(settings[0]) if name.startswith("shakenv") else None  # JIT warm-up
        _, hit = _time_to_accuracy(solve, settings, ref, target)
        results.append((name, hit))
    base = next(h for n_, h in results if n_ == "shakenv auto")
    for name, hit in results:
        if hit is None:
            lines.append(f"| {name} | none reached the target | | | | |")
            continue
        s, err, wall, cost = hit
        setting = "auto dt" if s is None else (f"dt={s:.2e} s" if name.startswith("shakenv")
                                               else f"rtol={s:g}")
        ratio = wall / base[2] if base else math.nan
        lines.append(f"| {name} | {setting} | {err:.1e} | {wall * 1e3:.1f} | {cost} | "
                     f"{ratio:.1f} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- bench critical
@dataclass(frozen=True)
class _Row:
    name: str
    gamma: float
    n_sim: int
    sim_time: float
    wall: float


def paper_procedure_options(column: Column) -> dict:
    """The paper's procedure: start from rest (ramped), a fixed explicit time step (half the
    explicit stability limit) and the rest-start transient wait, bisection from (0, 1)."""
    lim = stability_limits(column)
    return {"search": "bisect", "bracket": (0.0, 1.0),
            "sim_options": {"start": "rest", "method": "verlet",
                            "dt": 0.5 * min(lim["elastic"], lim["damping"])}}


def bench_critical(omega: float = 120.0, quick: bool = False, progress: bool = True) -> str:
    """``shakenv bench critical``: the searches on the paper's scene at ``omega``.

    Reference: brent at rtol 1e-5 with half the auto time step (the default search's
    Gamma_c moves by less than rtol/3 when dt is halved: tests/test_critical.py).
    """
    from analysis.critical import critical_froude

    col = Column.paper()
    critical_froude(col, omega, rtol=1e-2)  # JIT warm-up
    t0 = time.perf_counter()
    from shakenv.models.timedomain.simulate import plan_simulation

    dt_auto = plan_simulation(col, Drive(1e-5, omega)).dt
    ref = critical_froude(col, omega, rtol=1e-5, sim_options={"dt": dt_auto / 2},
                          check_discretisation=False)
    ref_wall = time.perf_counter() - t0
    g_ref = ref.gamma
    rows = []
    cases = [("brent (default)", {}), ("bisect", {"search": "bisect"}),
             ("linear model", {"model": "linear"}), ("continuum theory", {"model": "continuum"}),
             ("auto (rtol 1e-3)", {"model": "auto"})]
    if not quick:
        cases.append(("paper's procedure", paper_procedure_options(col)))
    for name, kw in cases:
        r = critical_froude(col, omega, rtol=1e-3, progress=progress, **kw)
        rows.append((name, r))
    lines = [f"Machine: {machine_line()}", "",
             f"Critical Froude number, paper's scene (N = 60, beta = 127 m^2/s), "
             f"w0 = {omega:g} rad/s, geometric criterion, rtol = 1e-3.",
             f"Reference: Gamma_c = {g_ref:.6f} (brent, rtol 1e-5, dt = {dt_auto / 2:.3g} s; "
             f"{ref.n_simulations} runs, {ref_wall:.1f} s).", "",
             "| search | model | Gamma_c | error vs reference | simulations | simulated time (s) "
             "| wall time (s) |", "|---|---|---:|---:|---:|---:|---:|"]
    for name, r in rows:
        lines.append(f"| {name} | {r.model} | {r.gamma:.5f} | {r.gamma - g_ref:+.1e} | "
                     f"{r.n_simulations} | {r.simulated_time:.2f} | {r.wall_time:.3f} |")
    by = dict(rows)
    if "paper's procedure" in by:
        ratio = by["paper's procedure"].wall_time / by["brent (default)"].wall_time
        ok = [abs(by[k].gamma - g_ref) <= 1e-3 for k in ("paper's procedure", "brent (default)")]
        lines += ["", f"Wall-time ratio paper's procedure / default search: {ratio:.1f}x "
                  f"(both within |dGamma_c| <= 1e-3 of the reference: {all(ok)})."]
    return "\n".join(lines)
