"""Time-domain simulation of the shaken bead column: validation, planning, result.

The physics lives in ``shakenv.kernels``; this module validates input, chooses the
integrator and time step, prepares the initial state, calls the kernel and wraps its
diagnostics in a frozen ``SimResult``.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.linalg import eigh_tridiagonal

from shakenv import kernels as K
from shakenv.column import Column, check_positive
from shakenv.drive import Drive
from shakenv.linear import linear_response

__all__ = ["SimResult", "simulate", "simulate_batch", "plan_simulation", "SimPlan",
           "stability_limits", "METHODS", "CRITERIA", "STARTS"]

METHODS = ("auto", "verlet", "imex")
CRITERIA = ("geometric", "force")
STARTS = ("linear", "rest")
_METHOD_CODE = {"verlet": 0, "imex": 1}

# Auto time step: this fraction of the stability limit ...
STABILITY_SAFETY = 0.5
# ... and at least this many steps per drive period (second-order schemes: the phase error
# per period is ~ (2 pi / STEPS_PER_PERIOD)² / 24, about 1e-5 here).
MIN_STEPS_PER_PERIOD = 256
# e-folds of the slowest transient waited out before judging (residual e^-8 ~ 3e-4).
TRANSIENT_EFOLDS = {"linear": 8.0, "rest": 10.0}
MIN_TRANSIENT_PERIODS = 2
MAX_TRANSIENT_PERIODS = 200
RAMP_PERIODS = 2.0
DEFAULT_MAX_BEAD_STEPS = 2e9
MAX_RETRIES = 4


@dataclass(frozen=True)
class SimResult:
    """Outcome of one simulation. Units SI; forces per unit bead mass (m/s²).

    Attributes
    ----------
    separated : bool
        The top contact opened during the judged window, by ``criterion``.
    separation_time : float or None
        First judged time (s) at which the criterion fired.
    margin : float
        Signed, continuous distance from separation, minimum over the judged window:

        * ``criterion="geometric"``: min of xi_top(t) / Xi_top, the top overlap in units of
          its static value: 1 at rest, > 0 while the top contact holds, < 0 once it opens
          (the opening gap, in units of Xi_top).
        * ``criterion="force"``: min of f_top(t) / (g), the unclamped top contact force
          (c xi^{3/2} + d xi^{1/2} dxi/dt) in units of its static value g, continued by
          xi_top / Xi_top (<= 0) while the contact is open. Zero when the top bead's
          acceleration first reaches -g.

        Both are continuous through the threshold (the two branches meet at 0). Far above
        the threshold (beads flying, Gamma >~ 1) the column need not settle into a periodic
        state within the transient (a bouncing column can be chaotic), so a deep negative
        margin there is indicative only; ``separated`` is robust.
    margin_geometric, margin_force : float
        Both margins (``margin`` is the one of ``criterion``). A run that ended early
        (``stable`` False) before its judged window reports the margins, min_top_force and
        separation time over the steps it took instead.
    min_top_force : float
        Min over the judged window of the unclamped top contact force (m/s²; 0 when open).
    response : complex or None
        A_N / A0: w_N projected on e^{i w t} over the whole periods of the judged window
        (None when the amplitude is 0, or when the run ended early, unstable, before it
        completed that window).
    stable : bool
        The run stayed inside the integrator's stability region, the state stayed finite
        and no bead passed its neighbour.
    stiffness_ratio, damping_ratio : float
        Max over steps of dt omega_max / 2 and dt lambda_max (Gershgorin bounds of the
        tangent stiffness and damping matrices). The explicit scheme needs both < 1, the
        implicit-damping scheme the first.
    energy_initial, energy_final, max_energy : float
        Excess energy per unit mass about the static state (m²/s²), sampled.
    max_overlap_fraction : float
        Max overlap / bead diameter; >= 1 would mean a bead passed its neighbour.
    min_contact_force : float
        Min over all contacts and steps of the (clamped) contact force: >= 0.
    transient : float
        Time (s) integrated before judging started.
    transient_residual : float
        Estimated surviving fraction of the slowest transient, exp(-gamma_1 transient).
    """

    separated: bool
    separation_time: float | None
    margin: float
    margin_geometric: float
    margin_force: float
    min_top_force: float
    response: complex | None
    stable: bool
    status: str
    stiffness_ratio: float
    damping_ratio: float
    energy_initial: float
    energy_final: float
    max_energy: float
    max_overlap_fraction: float
    min_contact_force: float
    n_steps: int
    dt: float
    method: str
    criterion: str
    start: str
    transient: float
    transient_residual: float
    periods: int
    wall_time: float
    retries: int = 0
    t: np.ndarray | None = field(default=None, repr=False)
    w: np.ndarray | None = field(default=None, repr=False)
    v: np.ndarray | None = field(default=None, repr=False)
    energy: np.ndarray | None = field(default=None, repr=False)

    @property
    def inverse_response(self) -> float | None:
        """1 / |A_N / A0| (dimensionless), the simulated R^{-1}."""
        if self.response is None or self.response == 0:
            return None
        return 1.0 / abs(self.response)


@dataclass(frozen=True)
class SimPlan:
    """Everything the kernel needs for one run (built by ``plan_simulation``)."""

    column: Column
    drive: Drive
    method: str
    dt: float
    steps_per_period: int
    n_steps: int
    judge_start: int
    resp_start: int
    transient: float
    transient_residual: float
    ramp_time: float
    start: str
    criterion: str
    periods: int
    w0: np.ndarray
    v0: np.ndarray
    rec_every: int
    user_dt: bool
    max_bead_steps: float = DEFAULT_MAX_BEAD_STEPS


@lru_cache(maxsize=256)
def _column_limits(column: Column) -> tuple[float, float, float]:
    """(Gershgorin omega_max (rad/s), lambda_max (1/s), lowest eigenfrequency (rad/s))."""
    s = column.linear_stiffnesses
    d = column.linear_dampings
    s_hi = np.append(s[1:], 0.0)
    d_hi = np.append(d[1:], 0.0)
    om_max = math.sqrt(float(np.max(2.0 * (s + s_hi))))
    lam_max = float(np.max(2.0 * (d + d_hi)))
    diag = s + s_hi
    off = -s[1:]
    if column.n_beads == 1:
        om1 = math.sqrt(float(diag[0]))
    else:
        om1 = math.sqrt(float(eigh_tridiagonal(diag, off, eigvals_only=True,
                                               select="i", select_range=(0, 0))[0]))
    return om_max, lam_max, om1


def stability_limits(column: Column) -> dict[str, float]:
    """Static stability limits of the integrators (s), from Gershgorin bounds.

    Returns ``{"elastic": 2 / omega_max, "damping": 1 / lambda_max}``: the explicit
    ``verlet`` needs dt below both, ``imex`` only below the elastic one. Large amplitudes
    stiffen the contacts (s ~ xi^{1/2}); the run monitors the actual ratios.
    """
    om_max, lam_max, _ = _column_limits(column)
    return {"elastic": 2.0 / om_max, "damping": 1.0 / lam_max if lam_max > 0 else math.inf}


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


def plan_simulation(column: Column, drive: Drive, *, periods: int = 4,
                    method: str = "auto", dt: float | None = None,
                    criterion: str = "geometric", start: str = "linear",
                    record: int | None = None, transient: float | None = None,
                    max_bead_steps: float = DEFAULT_MAX_BEAD_STEPS) -> SimPlan:
    """Validate the options and plan a run (see ``simulate`` for the parameters)."""
    if not isinstance(column, Column):
        raise ValueError(f"column must be a shakenv.Column, got {type(column).__name__}")
    if not isinstance(drive, Drive):
        raise ValueError(f"drive must be a shakenv.Drive, got {type(drive).__name__}")
    if isinstance(periods, bool) or not isinstance(periods, int | np.integer) or periods < 1:
        raise ValueError(f"periods must be an integer >= 1 (judged drive periods), got {periods!r}")
    periods = int(periods)
    method = _choice("method", method, METHODS)
    criterion = _choice("criterion", criterion, CRITERIA)
    start = _choice("start", start, STARTS)
    if record is not None and (isinstance(record, bool) or not isinstance(record, int | np.integer)
                               or record < 1):
        raise ValueError(f"record must be None or an integer >= 1 (samples per period), "
                         f"got {record!r}")
    max_bead_steps = check_positive("max_bead_steps", max_bead_steps)
    user_dt = dt is not None
    if user_dt:
        dt = check_positive("dt", dt, unit="s")
    if transient is not None:
        transient = check_positive("transient", transient, allow_zero=True, unit="s")

    om_max, lam_max, om1 = _column_limits(column)
    dt_el = 2.0 / om_max
    dt_damp = 1.0 / lam_max if lam_max > 0 else math.inf  # see shakenv.kernels, verlet
    period = drive.period
    amp = drive.amplitude

    # Initial state: the linear steady state, when it is meaningful.
    w0 = np.zeros(column.n_beads + 1)
    v0 = np.zeros(column.n_beads + 1)
    start_used = start
    strain = 0.0
    if start == "linear" and amp > 0:
        with np.errstate(all="ignore"):  # inf at an undamped resonance: handled below
            wk = linear_response(column, drive.omega, full=True)
            wr = amp * wk
            strain_k = np.abs(wr[:-1] - wr[1:]) / column.static_compressions
        if np.all(np.isfinite(wr)) and np.max(strain_k) < 20.0:
            w0 = wr.real.copy()
            v0 = (-drive.omega * wr.imag).copy()
            strain = float(np.max(strain_k))
        else:  # at an undamped resonance, or far beyond the linear regime
            start_used = "rest"
    # Contacts stiffen like (1 + strain)^{1/2}; hard landings at large Gamma more so.
    gamma = drive.froude(column.gravity)
    stiffen = math.sqrt(1.0 + min(strain, 20.0)) * (1.0 + 0.5 * min(max(gamma - 1.0, 0.0), 10.0))

    if method == "auto":
        if column.beta == 0.0 or dt_damp >= 0.5 * dt_el:
            method = "verlet"
        else:
            method = "imex"
    limit = dt_el if method == "imex" else min(dt_el, dt_damp)
    if user_dt:
        if dt > limit:
            raise ValueError(
                f"dt = {dt:.3g} s exceeds the {method} stability limit {limit:.3g} s for this "
                f"column (elastic {dt_el:.3g} s, explicit damping {dt_damp:.3g} s); "
                "choose a smaller dt or method='imex'/'auto'")
        steps_per_period = max(1, math.ceil(period / dt - 1e-9))
    else:
        target = min(STABILITY_SAFETY * limit / stiffen, period / MIN_STEPS_PER_PERIOD)
        steps_per_period = max(MIN_STEPS_PER_PERIOD, math.ceil(period / target))
    dt_used = period / steps_per_period

    gamma1 = om1 * om1 * column.beta / (3.0 * column.kappa)
    ramp_time = RAMP_PERIODS * period if start_used == "rest" else 0.0
    if transient is None:
        efolds = TRANSIENT_EFOLDS[start_used]
        if gamma1 > 0 and efolds / gamma1 < MAX_TRANSIENT_PERIODS * period:
            n_tr = max(MIN_TRANSIENT_PERIODS, math.ceil(efolds / gamma1 / period))
        else:  # undamped (or nearly): transients never decay; the linear start avoids most
            n_tr = MAX_TRANSIENT_PERIODS if start_used == "rest" else MIN_TRANSIENT_PERIODS
        transient_steps = n_tr * steps_per_period + (
            math.ceil(ramp_time / dt_used) if ramp_time else 0)
    else:
        transient_steps = math.ceil(transient / dt_used)
    judge_start = transient_steps + 1
    n_steps = transient_steps + periods * steps_per_period
    resp_start = n_steps - periods * steps_per_period + 1
    transient_time = transient_steps * dt_used
    residual = math.exp(-gamma1 * max(transient_time - ramp_time, 0.0)) if gamma1 > 0 else 1.0

    cost = float(n_steps) * column.n_beads
    if cost > max_bead_steps:
        raise ValueError(
            f"this scene needs about {n_steps:.3g} steps x {column.n_beads} beads = {cost:.3g} "
            f"bead-steps (dt = {dt_used:.3g} s, method {method}, "
            f"{transient_time:.3g} s transient + {periods} periods of {period:.3g} s), over the "
            f"budget max_bead_steps = {max_bead_steps:.3g}; raise max_bead_steps to run it")

    rec_every = 0
    if record is not None:
        rec_every = max(1, steps_per_period // int(record))
        n_rec = n_steps // rec_every
        if n_rec * (column.n_beads + 1) > 5e7:
            raise ValueError(f"record={record} would store {n_rec} x {column.n_beads + 1} "
                             "values; record fewer samples per period")
    return SimPlan(column=column, drive=drive, method=method, dt=dt_used,
                   steps_per_period=steps_per_period, n_steps=n_steps, judge_start=judge_start,
                   resp_start=resp_start, transient=transient_time, transient_residual=residual,
                   ramp_time=ramp_time, start=start_used, criterion=criterion, periods=periods,
                   w0=w0, v0=v0, rec_every=rec_every, user_dt=user_dt,
                   max_bead_steps=max_bead_steps)


def _kernel_args(column: Column):
    xi = np.ascontiguousarray(column.static_compressions, dtype=np.float64)
    load = np.ascontiguousarray(column.static_loads, dtype=np.float64)
    damp = np.ascontiguousarray(column.linear_dampings, dtype=np.float64)
    return xi, load, damp, 2.0 * column.radius


_STATUS_TEXT = {K.STATUS_OK: "ok", K.STATUS_NONFINITE: "non-finite state",
                K.STATUS_PASSED: "a bead passed its neighbour"}


def _result(plan: SimPlan, diag: np.ndarray, wall: float, retries: int,
            rec=None) -> SimResult:
    status = int(diag[K.D_STATUS])
    stiff = float(diag[K.D_STIFF_RATIO])
    damp = float(diag[K.D_DAMP_RATIO])
    stable_region = stiff < 1.0 and (plan.method == "imex" or damp < 1.0)
    stable = status == K.STATUS_OK and stable_region
    msg = _STATUS_TEXT[status]
    if status == K.STATUS_OK and not stable_region:
        msg = (f"left the {plan.method} stability region (stiffness ratio {stiff:.3g}, "
               f"damping ratio {damp:.3g}; both must stay < 1 for verlet, the first for imex)")
    mg = float(diag[K.D_MARGIN_GEOMETRIC])
    mf = float(diag[K.D_MARGIN_FORCE])
    margin = mg if plan.criterion == "geometric" else mf
    sep_t = float(diag[K.D_SEP_TIME_GEOMETRIC if plan.criterion == "geometric"
                       else K.D_SEP_TIME_FORCE])
    amp = plan.drive.amplitude
    measured = amp > 0 and int(diag[K.D_STEPS]) == plan.n_steps  # the window was reached
    response = complex(diag[K.D_RESPONSE_RE], diag[K.D_RESPONSE_IM]) if measured else None
    t = w = v = e = None
    if rec is not None:
        n_rec, rt, rw, rv, re_ = rec
        t, w, v, e = rt[:n_rec], rw[:n_rec], rv[:n_rec], re_[:n_rec]
    return SimResult(
        separated=bool(margin < 0.0), separation_time=sep_t if sep_t >= 0 else None,
        margin=margin, margin_geometric=mg, margin_force=mf,
        min_top_force=float(diag[K.D_MIN_TOP_FORCE]), response=response, stable=stable,
        status=msg, stiffness_ratio=stiff, damping_ratio=damp,
        energy_initial=float(diag[K.D_ENERGY_FIRST]), energy_final=float(diag[K.D_ENERGY_LAST]),
        max_energy=float(diag[K.D_ENERGY_MAX]),
        max_overlap_fraction=float(diag[K.D_MAX_OVERLAP]),
        min_contact_force=float(diag[K.D_MIN_FORCE]), n_steps=int(diag[K.D_STEPS]),
        dt=plan.dt, method=plan.method, criterion=plan.criterion, start=plan.start,
        transient=plan.transient, transient_residual=plan.transient_residual,
        periods=plan.periods, wall_time=wall, retries=retries, t=t, w=w, v=v, energy=e)


def _run_plan(plan: SimPlan, retries: int) -> SimResult:
    xi, load, damp, two_r = _kernel_args(plan.column)
    w = plan.w0.copy()
    v = plan.v0.copy()
    diag = np.zeros(K.N_DIAG)
    n = plan.column.n_beads
    if plan.rec_every:
        n_rec = plan.n_steps // plan.rec_every
        rt, rw, rv, re_ = np.empty(n_rec), np.empty((n_rec, n + 1)), np.empty((n_rec, n + 1)), \
            np.empty(n_rec)
    else:
        rt, rw, rv, re_ = np.empty(0), np.empty((0, 1)), np.empty((0, 1)), np.empty(0)
    t0 = time.perf_counter()
    got = K.run_column(_METHOD_CODE[plan.method], xi, load, damp, two_r, plan.drive.amplitude,
                       plan.drive.omega, plan.ramp_time, plan.dt, plan.n_steps, plan.judge_start,
                       plan.resp_start, w, v, plan.rec_every, rt, rw, rv, re_, diag)
    wall = time.perf_counter() - t0
    rec = (got, rt, rw, rv, re_) if plan.rec_every else None
    return _result(plan, diag, wall, retries, rec)


def _halve(plan: SimPlan) -> SimPlan:
    """The same run with twice the steps per period (auto mode's retry)."""
    spp = plan.steps_per_period * 2
    tr_steps = (plan.judge_start - 1) * 2
    n_steps = tr_steps + plan.periods * spp
    return SimPlan(**{**plan.__dict__, "dt": plan.dt / 2, "steps_per_period": spp,
                      "n_steps": n_steps, "judge_start": tr_steps + 1,
                      "resp_start": n_steps - plan.periods * spp + 1,
                      "rec_every": plan.rec_every * 2 if plan.rec_every else 0})


def _finish(plan: SimPlan, res: SimResult, rerun) -> SimResult:
    """Retry unstable auto runs at half the step; warn on unstable user-dt runs."""
    retries = 0
    while not res.stable and not plan.user_dt and retries < MAX_RETRIES:
        finer = _halve(plan)
        if finer.n_steps * plan.column.n_beads > plan.max_bead_steps:
            break  # the retries respect the budget too
        retries += 1
        plan = finer
        res = rerun(plan, retries)
    if not res.stable:
        warnings.warn(f"simulation unstable: {res.status} (dt = {res.dt:.3g} s, method "
                      f"{res.method}); its numbers are not to be trusted", RuntimeWarning,
                      stacklevel=3)
    return res


def simulate(column: Column, drive: Drive, *, periods: int = 4, method: str = "auto",
             dt: float | None = None, criterion: str = "geometric", start: str = "linear",
             record: int | None = None, transient: float | None = None,
             max_bead_steps: float = DEFAULT_MAX_BEAD_STEPS) -> SimResult:
    """Simulate the nonlinear, dissipative bead column under a table drive.

    Parameters
    ----------
    column : Column
        The column (N, L, kappa, beta, g).
    drive : Drive
        Table motion A0 cos(w0 t).
    periods : int
        Drive periods judged (separation, margin) and projected (response) after the
        transient; default 4.
    method : {"auto", "verlet", "imex"}
        Integrator (see ``shakenv.kernels``). "auto" takes explicit Verlet where the
        damping limit does not bind (beta = 0 or weak damping) and the implicit-damping
        "imex" scheme otherwise; ``SimResult.method`` says which ran.
    dt : float, optional
        Time step in s. Default: ``STABILITY_SAFETY`` of the stability limit, reduced for
        stiffening at large amplitude, at least ``MIN_STEPS_PER_PERIOD`` per period, and
        rounded so that a period is a whole number of steps. A user dt beyond the method's
        stability limit raises ValueError; a run that leaves the stability region anyway
        warns (RuntimeWarning) and reports ``stable=False``. Auto runs retry at half the
        step instead.
    criterion : {"geometric", "force"}
        Separation by the opening of the top overlap (the paper's simulation) or by the
        unclamped top force reaching 0 (the theory's criterion).
    start : {"linear", "rest"}
        Start on the discrete linear steady state (short transient) or from the static
        column with the drive ramped smoothly over ``RAMP_PERIODS`` periods (the paper's).
        "linear" falls back to "rest" at an undamped resonance; ``SimResult.start`` says.
    record : int, optional
        Record w, v and the excess energy this many times per period (None: no record).
    transient : float, optional
        Seconds integrated before judging; default: ``TRANSIENT_EFOLDS`` e-folds of the
        slowest mode's decay rate omega_1² beta / (3 kappa), between 2 and 200 periods.
    max_bead_steps : float
        Budget on steps x beads; a scene estimated above it is refused up front with the
        estimate in the message.

    Returns
    -------
    SimResult
    """
    plan = plan_simulation(column, drive, periods=periods, method=method, dt=dt,
                           criterion=criterion, start=start, record=record,
                           transient=transient, max_bead_steps=max_bead_steps)
    res = _run_plan(plan, 0)
    return _finish(plan, res, _run_plan)


def simulate_batch(columns, drives, **options) -> list[SimResult]:
    """Simulate many independent (column, drive) pairs at once on all cores (numba prange).

    Parameters
    ----------
    columns : Column or sequence of Column
        One column for all drives, or one per drive.
    drives : sequence of Drive
    **options
        As for ``simulate`` except ``record`` (not supported in batches).

    Returns
    -------
    list of SimResult, in the order of ``drives``; each is what ``simulate`` returns for
    the same arguments (the same kernel runs).
    """
    drives = list(drives)
    if isinstance(columns, Column):
        columns = [columns] * len(drives)
    columns = list(columns)
    if len(columns) != len(drives):
        raise ValueError(f"columns and drives must have the same length, got {len(columns)} "
                         f"and {len(drives)}")
    if "record" in options and options["record"] is not None:
        raise ValueError("record is not supported by simulate_batch; use simulate")
    unknown = set(options) - {"periods", "method", "dt", "criterion", "start", "transient",
                              "max_bead_steps", "record"}
    if unknown:
        raise ValueError(f"unknown option(s) for simulate_batch: {', '.join(sorted(unknown))}")
    if not drives:
        return []
    plans = [plan_simulation(c, d, **options) for c, d in zip(columns, drives, strict=True)]
    return _run_batch_plans(plans)


def _run_batch_plans(plans: list[SimPlan]) -> list[SimResult]:
    b = len(plans)
    nmax = max(p.column.n_beads for p in plans)
    xi = np.ones((b, nmax))
    load = np.zeros((b, nmax))
    damp = np.zeros((b, nmax))
    w = np.zeros((b, nmax + 1))
    v = np.zeros((b, nmax + 1))
    n_beads = np.empty(b, dtype=np.int64)
    two_r = np.empty(b)
    method = np.empty(b, dtype=np.int64)
    amp, omega, ramp, dts = (np.empty(b) for _ in range(4))
    n_steps, judge, resp = (np.empty(b, dtype=np.int64) for _ in range(3))
    for i, p in enumerate(plans):
        n = p.column.n_beads
        x_, l_, d_, tr = _kernel_args(p.column)
        xi[i, :n], load[i, :n], damp[i, :n], two_r[i] = x_, l_, d_, tr
        w[i, :n + 1], v[i, :n + 1] = p.w0, p.v0
        n_beads[i] = n
        method[i] = _METHOD_CODE[p.method]
        amp[i], omega[i], ramp[i], dts[i] = p.drive.amplitude, p.drive.omega, p.ramp_time, p.dt
        n_steps[i], judge[i], resp[i] = p.n_steps, p.judge_start, p.resp_start
    diag = np.zeros((b, K.N_DIAG))
    t0 = time.perf_counter()
    K.run_batch(method, n_beads, xi, load, damp, two_r, amp, omega, ramp, dts, n_steps, judge,
                resp, w, v, diag)
    wall = (time.perf_counter() - t0) / b  # amortised per run
    out = []
    for i, p in enumerate(plans):
        res = _result(p, diag[i], wall, 0)
        out.append(_finish(p, res, _run_plan) if not res.stable else res)
    return out
