"""Time-domain simulation of the shaken bead column: validation, planning, result.

The physics lives in ``shakenv.models.timedomain.kernels``; this module validates input, chooses the
integrator and time step, prepares the initial state, calls the kernel and wraps its
diagnostics in a frozen ``SimResult``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from shakenv.column import (
    Column,
    ParameterTypeError,
    check_instance,
    check_int,
    check_positive,
    show,
)
from shakenv.drive import Drive
from shakenv.models.linear import eigenfrequencies, linear_response, slowest_decay_rate
from shakenv.models.timedomain import kernels as K

__all__ = ["SimResult", "simulate", "simulate_batch", "plan_simulation", "SimPlan",
           "stability_limits", "passing_energy", "check_options", "METHODS", "CRITERIA",
           "STARTS", "OPTIONS"]

METHODS = ("auto", "verlet", "imex")
CRITERIA = ("geometric", "force")
STARTS = ("linear", "rest", "periodic")
_METHOD_CODE = {"verlet": 0, "imex": 1}
_CRITERION_CODE = {"geometric": 0, "force": 1}

# Auto time step: this fraction of the stability limit ...
STABILITY_SAFETY = 0.5
# ... and at least this many steps per drive period (second-order schemes: the phase error
# per period is ~ (2 pi / STEPS_PER_PERIOD)² / 24, about 1e-5 here).
MIN_STEPS_PER_PERIOD = 256
# Refuse drives whose period needs more steps than this (a very low omega on a stiff column):
# the budget would refuse them anyway, after the planning arithmetic.
MAX_STEPS_PER_PERIOD = 10**9
#: Most judged periods (the per-period record holds (baseline + 1) x periods rows).
MAX_JUDGED_PERIODS = 10_000
# Transients (docs/physics.md §5). The run integrates at least MIN_TRANSIENT_PERIODS (and at
# least one judged window) before judging, then goes on period by period until the judged
# margin has converged (``shakenv.models.timedomain.kernels.window_error``), for up to
# MAX_TRANSIENT_EFOLDS e-folds of the slowest linear transient (residual e^-20 ~ 2e-9) or
# NONLINEAR_TRANSIENT_PERIODS, whichever is longer, never beyond MAX_TRANSIENT_PERIODS
# periods or max_bead_steps.
MIN_TRANSIENT_PERIODS = 2
MAX_TRANSIENT_EFOLDS = 20.0
MAX_TRANSIENT_PERIODS = 2000
NONLINEAR_TRANSIENT_PERIODS = 400
#: Default absolute tolerance of the judged margin (margins are O(1): 1 at rest, 0 at onset;
#: below -1, where beads fly, it is relative: margin_tol |margin|).
DEFAULT_MARGIN_TOL = 1e-6
RAMP_PERIODS = 2
DEFAULT_MAX_BEAD_STEPS = 2e9
MAX_RETRIES = 4
#: Validity range of the implicit damping step: dt lambda_max (the damping matrix's
#: Gershgorin bound times the step) at most this. The trapezoidal rule is A-stable but not
#: L-stable: a stiff damped component decays by (1 - z/2) / (1 + z/2) ~ -(1 - 4/z) per step
#: at z = dt lambda, so beyond z ~ 1e6 whatever excites it (an unloading contact's clamp)
#: rings for ~z/4 steps and the contact forces come out wrong by orders of magnitude while
#: the run looks stable (measured: wrong margins from z ~ 3e6 at N = 10, 500 rad/s, and from
#: 8e7 at N = 200; right to 1e-5 up to z ~ 1e6 everywhere tried). 1e5 keeps a factor 30.
#: At the auto step z ~ 2 beta w_max / (3 kappa), twice the damping ratio of the column's
#: highest mode: beta up to ~4e5 m²/s on the paper's column (N = 60), ~3000 times its value.
DAMPING_RATIO_MAX = 1e5
MAX_RECORD_VALUES = 5e7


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
        margin there is indicative only; ``separated`` is robust. ``converged`` and
        ``margin_error`` say how far the margin can be trusted.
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
        implicit-damping scheme the first < 1 and the second <= ``DAMPING_RATIO_MAX``
        (its validity range).
    energy_initial, energy_final, max_energy : float
        Excess energy per unit mass about the static state (m²/s²), sampled.
    max_overlap_fraction : float
        Max overlap / bead diameter; >= 1 would mean a bead passed its neighbour.
    min_contact_force : float
        Min over all contacts and steps of the (clamped) contact force: >= 0.
    transient : float
        Time (s) integrated before the judged window (whole periods).
    transient_residual : float
        exp(-rate (transient - ramp)), the surviving fraction of the slowest linear
        transient (``decay_rate``) at the start of the judged window.
    converged : bool
        The judged margin has converged: the estimated error ``margin_error`` is at most
        ``margin_tol`` (times |margin| below -1), the run was stable and completed. This
        is a check, not a promise of the linear decay: see ``margin_error``.
    convergence : str
        Why the run is (not) converged, in words: the drift between the last windows, the
        estimated error and the tolerance; or the reason (no damping, a transient capped by
        the budget, a user ``transient`` too short to compare windows, an unstable run).
    margin_error : float
        Estimated error of ``margin`` (margin units; inf when it cannot be estimated):
        the judged window's minimum is compared with those of the windows of ``periods``
        periods before it; with q = exp(-decay_rate periods T) the decay per window, the
        transient still in it is |m_0 - m_k| q^k / (1 - q^k) for each earlier window k
        (up to one e-fold back), never less than the drift |m_0 - m_1| (see
        ``shakenv.models.timedomain.kernels.window_error``). At beta = 0 (q = 1) any drift
        makes it inf.
    margin_tol : float
        The tolerance ``converged`` was judged against.
    decay_rate : float
        The slowest decay rate of the damped linearised column, 1/s
        (``shakenv.models.linear.slowest_decay_rate``; 0 at beta = 0).
    final_state : (ndarray, ndarray)
        (w, v) of the table and beads (N + 1 each, m and m/s) when the run ended, after
        ``n_steps`` steps of ``dt`` (a whole number of drive periods): pass it as
        ``simulate(..., state=...)`` to go on from there (a sweep up and down in Gamma).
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
    converged: bool = False
    convergence: str = ""
    margin_error: float = math.inf
    margin_tol: float = DEFAULT_MARGIN_TOL
    decay_rate: float = 0.0
    final_state: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)
    t: np.ndarray | None = field(default=None, repr=False)
    w: np.ndarray | None = field(default=None, repr=False)
    v: np.ndarray | None = field(default=None, repr=False)
    energy: np.ndarray | None = field(default=None, repr=False)

    @property
    def inverse_response(self) -> float | None:
        """1 / |A_N / A0| (dimensionless), the simulated R^{-1}; None without a response
        or where the top does not move measurably (1 / |A_N / A0| beyond a float)."""
        if self.response is None or self.response == 0:
            return None
        inv = 1.0 / abs(self.response)
        return inv if math.isfinite(inv) else None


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
    min_steps: int = 0
    decay_rate: float = 0.0
    decay_q: float = 1.0
    baseline: int = 1
    margin_tol: float = DEFAULT_MARGIN_TOL
    capped: str = ""  # why the run may not reach MAX_TRANSIENT_EFOLDS ("" if it can)
    claim_transient: float = 0.0  # the shortest transient (s) after which to claim convergence

    @property
    def ring_rows(self) -> int:
        """Rows of the kernel's per-period record: the judged window and its baseline."""
        return (self.baseline + 1) * self.periods


@lru_cache(maxsize=256)
def _column_limits(column: Column) -> tuple[float, float, float, float]:
    """(Gershgorin omega_max (rad/s), lambda_max (1/s), slowest linear decay rate (1/s),
    lowest eigenfrequency (rad/s))."""
    s = column.linear_stiffnesses
    d = column.linear_dampings
    s_hi = np.append(s[1:], 0.0)
    d_hi = np.append(d[1:], 0.0)
    om_max = math.sqrt(float(np.max(2.0 * (s + s_hi))))
    lam_max = float(np.max(2.0 * (d + d_hi)))
    om1 = float(eigenfrequencies(column, "extremes")[0])
    return om_max, lam_max, slowest_decay_rate(column), om1


def stability_limits(column: Column) -> dict[str, float]:
    """Static stability limits of the integrators (s), from Gershgorin bounds.

    Returns ``{"elastic": 2 / omega_max, "damping": 1 / lambda_max}``: the explicit
    ``verlet`` needs dt below both, ``imex`` only below the elastic one. Large amplitudes
    stiffen the contacts (s ~ xi^{1/2}); the run monitors the actual ratios.
    """
    check_instance("column", column, Column)
    om_max, lam_max, _, _ = _column_limits(column)
    return {"elastic": 2.0 / om_max, "damping": 1.0 / lam_max if lam_max > 0 else math.inf}


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise ParameterTypeError(f"{name} must be one of {', '.join(map(repr, allowed))}; "
                                 f"got {show(value)}")
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


#: The keyword options of ``simulate`` (and ``simulate_batch``, which lacks ``record``).
OPTIONS = ("periods", "method", "dt", "criterion", "start", "record", "transient",
           "max_bead_steps", "margin_tol")


def check_options(options, *, where: str = "option", allowed=OPTIONS) -> dict:
    """Validate ``simulate`` options without a column or drive; return them normalised.

    Every check that does not depend on the scene (names, types, ranges) happens here, so
    that the env, the critical search and sweeps refuse bad options up front with the same
    messages as ``simulate``; what depends on the scene (a dt beyond the stability limit,
    the budget) is decided when a run is planned. ``where`` prefixes the messages
    (e.g. "sim_options").
    """
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ParameterTypeError(f"{where} must be a dict of simulate options, got "
                                 f"{type(options).__name__}")
    unknown = sorted(set(options) - set(allowed), key=str)
    if unknown:
        raise ValueError(f"unknown {where} name(s) {unknown}; allowed: {sorted(allowed)}")
    out = dict(options)
    name = (lambda k: f"{where}[{k!r}]") if where != "option" else (lambda k: k)
    for k, v in options.items():
        if k == "periods":
            out[k] = check_int(name(k), v, minimum=1, maximum=MAX_JUDGED_PERIODS,
                               what="judged drive periods")
        elif k == "record":
            out[k] = None if v is None else check_int(name(k), v, minimum=1,
                                                      what="samples per period, or None")
        elif k in ("method", "criterion", "start"):
            out[k] = _choice(name(k), v, {"method": METHODS, "criterion": CRITERIA,
                                          "start": STARTS}[k])
        elif k == "dt":
            out[k] = None if v is None else check_positive(name(k), v, unit="s")
        elif k == "transient":
            out[k] = None if v is None else check_positive(name(k), v, allow_zero=True,
                                                           unit="s")
        elif k in ("max_bead_steps", "margin_tol"):
            out[k] = check_positive(name(k), v)
    return out


def plan_simulation(column: Column, drive: Drive, *, periods: int = 4,
                    method: str = "auto", dt: float | None = None,
                    criterion: str = "geometric", start: str = "linear",
                    record: int | None = None, transient: float | None = None,
                    max_bead_steps: float = DEFAULT_MAX_BEAD_STEPS,
                    margin_tol: float = DEFAULT_MARGIN_TOL,
                    state: tuple[np.ndarray, np.ndarray] | None = None) -> SimPlan:
    """Validate the options and plan a run (see ``simulate`` for the parameters)."""
    check_instance("column", column, Column)
    check_instance("drive", drive, Drive)
    o = check_options(dict(periods=periods, method=method, dt=dt, criterion=criterion,
                           start=start, record=record, transient=transient,
                           max_bead_steps=max_bead_steps, margin_tol=margin_tol))
    periods, method, dt, criterion, start = (o[k] for k in ("periods", "method", "dt",
                                                            "criterion", "start"))
    record, transient, max_bead_steps, margin_tol = (
        o[k] for k in ("record", "transient", "max_bead_steps", "margin_tol"))
    user_dt = dt is not None

    # a lower bound on the cost before any O(N) work: at least MIN_STEPS_PER_PERIOD steps
    # per period over the shortest run
    floor_steps = (max(MIN_TRANSIENT_PERIODS, 2 * periods) + periods) * MIN_STEPS_PER_PERIOD
    if transient is not None:
        floor_steps = (math.ceil(transient / drive.period - 1e-9) + periods) \
            * MIN_STEPS_PER_PERIOD
    if float(floor_steps) * column.n_beads > max_bead_steps:
        raise ValueError(
            f"this scene needs at least {floor_steps:.3g} steps x {column.n_beads} beads = "
            f"{float(floor_steps) * column.n_beads:.3g} bead-steps, over the budget "
            f"max_bead_steps = {max_bead_steps:.3g}; raise max_bead_steps (a simulate option; "
            "sim_options={\"max_bead_steps\": ...} of critical_froude and the env) to run "
            "it")
    om_max, lam_max, rate, om1 = _column_limits(column)
    dt_el = 2.0 / om_max
    # see shakenv.models.timedomain.kernels, verlet
    dt_damp = 1.0 / lam_max if lam_max > 0 else math.inf
    period = drive.period
    amp = drive.amplitude
    n = column.n_beads

    # Initial state: the linear steady state, when it is meaningful.
    w0 = np.zeros(n + 1)
    v0 = np.zeros(n + 1)
    start_used = start
    strain = 0.0
    if start == "linear" and amp > 0:
        with np.errstate(all="ignore"):  # inf at an undamped resonance: handled below
            wk = linear_response(column, drive.omega, full=True)
            wr = amp * wk
            strain_k = np.abs(wr[:-1] - wr[1:]) / column.static_compressions
        # |W| beyond 1e8 is a singular solve (an undamped resonance within rounding), not a
        # steady state: start from rest there
        if np.all(np.isfinite(wr)) and np.max(np.abs(wk)) < 1e8 and np.max(strain_k) < 20.0:
            w0 = wr.real.copy()
            v0 = (-drive.omega * wr.imag).copy()
            strain = float(np.max(strain_k))
        else:  # at an undamped resonance, or far beyond the linear regime
            start_used = "rest"
    elif start == "periodic" and amp > 0:
        start_used, w0, v0, strain = _orbit_start(column, drive)
    if state is not None:
        w0, v0 = _check_state(state, n)
        _check_overlaps(column, w0)
        start_used = "state"
        strain = float(np.max(np.abs(w0[:-1] - w0[1:]) / column.static_compressions))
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
    if steps_per_period > MAX_STEPS_PER_PERIOD:
        raise ValueError(
            f"this drive period ({period:.3g} s) needs {steps_per_period:.3g} steps of at most "
            f"{min(limit, period):.3g} s, over {MAX_STEPS_PER_PERIOD:.0e}: omega = "
            f"{drive.omega:.3g} rad/s is too low for this column (raise omega or shorten "
            "the step's limit with a softer column)")
    dt_used = period / steps_per_period
    if method == "imex" and dt_used * lam_max > DAMPING_RATIO_MAX:
        ratio = dt_used * lam_max
        raise ValueError(
            f"beta = {column.beta:.3g} m²/s is outside the simulator's validity range for "
            f"this column at dt = {dt_used:.3g} s: dt lambda_max = {ratio:.3g} exceeds "
            f"{DAMPING_RATIO_MAX:.0e}, beyond which the trapezoidal damping step rings and "
            f"the contact forces come out wrong; here beta <= "
            f"{column.beta * DAMPING_RATIO_MAX / ratio:.3g} m²/s (or a dt "
            f"{ratio / DAMPING_RATIO_MAX:.3g} times smaller)")

    ramp_periods = RAMP_PERIODS if start_used == "rest" else 0
    ramp_time = ramp_periods * period
    capped = ""
    # the slowest mode's period in drive periods: windows compared over less than one of
    # its cycles cannot see it evolve (a rest start's wave may not even have reached the top)
    mode1 = (drive.omega / om1) if om1 > 0 else 1.0
    if transient is None:
        # two windows before the judged one (the least ``window_error`` can judge), and
        # two cycles of the slowest mode
        tr_min = ramp_periods + max(MIN_TRANSIENT_PERIODS, 2 * periods, math.ceil(2 * mode1))
        if rate > 0.0:
            # the linear rate does not bound a strongly nonlinear transient (flying beads
            # decay far more slowly): never stop before NONLINEAR_TRANSIENT_PERIODS either
            need = MAX_TRANSIENT_EFOLDS / rate / period
            tr_max = ramp_periods + math.ceil(
                max(min(need, 10.0 * MAX_TRANSIENT_PERIODS), NONLINEAR_TRANSIENT_PERIODS))
            if need > MAX_TRANSIENT_PERIODS:
                capped = (f"{MAX_TRANSIENT_EFOLDS:g} e-folds of the slowest linear transient "
                          f"(rate {rate:.3g} 1/s) need {need * period:.3g} s; the cap is "
                          f"{MAX_TRANSIENT_PERIODS} periods")
                tr_max = ramp_periods + MAX_TRANSIENT_PERIODS
        else:
            tr_max = tr_min  # beta = 0: nothing decays, a longer run would not converge
        tr_max = max(tr_max, tr_min)
    else:
        tr_min = tr_max = math.ceil(transient / period - 1e-9)
    min_steps = (tr_min + periods) * steps_per_period
    n_steps = (tr_max + periods) * steps_per_period
    cost = float(min_steps) * n
    if cost > max_bead_steps:
        raise ValueError(
            f"this scene needs at least {min_steps:.3g} steps x {n} beads = {cost:.3g} "
            f"bead-steps (dt = {dt_used:.3g} s, method {method}, "
            f"{float(tr_min):.6g} transient + {periods} judged periods of {period:.3g} s), "
            f"over the budget max_bead_steps = {max_bead_steps:.3g}; raise max_bead_steps (a "
            "simulate option; sim_options={\"max_bead_steps\": ...} of critical_froude and the "
            "env) to run it")
    fit = math.floor(max_bead_steps / (n * steps_per_period)) - periods
    if tr_max > fit:
        capped = (f"the budget max_bead_steps = {max_bead_steps:.3g} allows {fit} transient "
                  f"periods" + (f" ({capped})" if capped else ""))
        tr_max = fit
        n_steps = (tr_max + periods) * steps_per_period

    rec_every = 0
    if record is not None:
        rec_every = max(1, steps_per_period // int(record))
        per_period = steps_per_period // rec_every
        if min_steps // rec_every * (n + 1) > MAX_RECORD_VALUES:
            raise ValueError(f"record={record} would store {min_steps // rec_every} x {n + 1} "
                             "values; record fewer samples per period")
        fit = math.floor(MAX_RECORD_VALUES / (per_period * (n + 1))) - periods
        if tr_max > fit:
            capped = f"the record ({record} per period) allows {fit} transient periods"
            tr_max = fit
            n_steps = (tr_max + periods) * steps_per_period

    q = math.exp(-rate * periods * period)
    if q >= 1.0:
        baseline = K.MAX_BASELINE
    else:  # windows reaching one e-fold of the slowest linear transient back, at least 2
        baseline = min(K.MAX_BASELINE, max(2, math.ceil(1.0 / (rate * periods * period))))
    # and at least one cycle of the slowest mode
    baseline = min(K.MAX_BASELINE, max(baseline, math.ceil(mode1 / periods)))
    transient_time = tr_min * steps_per_period * dt_used
    residual = math.exp(-rate * max(transient_time - ramp_time, 0.0))
    return SimPlan(column=column, drive=drive, method=method, dt=dt_used,
                   steps_per_period=steps_per_period, n_steps=n_steps,
                   judge_start=tr_min * steps_per_period + 1,
                   resp_start=n_steps - periods * steps_per_period + 1,
                   transient=transient_time, transient_residual=residual,
                   ramp_time=ramp_time, start=start_used, criterion=criterion, periods=periods,
                   w0=w0, v0=v0, rec_every=rec_every, user_dt=user_dt,
                   max_bead_steps=max_bead_steps, min_steps=min_steps, decay_rate=rate,
                   decay_q=q, baseline=baseline, margin_tol=margin_tol, capped=capped,
                   claim_transient=(ramp_periods + max(2 * periods, math.ceil(2 * mode1)))
                   * period * (1.0 - 1e-9))


#: truncation tolerance of the orbit a "periodic" start is taken from: the run corrects
#: what remains, so the start needs the steady state only to about the judged tolerance
ORBIT_START_RTOL = 1e-4


def _check_state(state, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(w, v) of a given initial state: two finite arrays of N + 1 values (table first)."""
    try:
        w, v = state
        w = np.array(w, dtype=np.float64)
        v = np.array(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("state must be a pair (w, v) of arrays of N + 1 numbers (m, m/s), "
                         f"got {type(state).__name__}") from None
    if w.shape != (n + 1,) or v.shape != (n + 1,):
        raise ValueError(f"state must hold N + 1 = {n + 1} displacements and velocities, got "
                         f"shapes {w.shape} and {v.shape}")
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v))):
        raise ValueError("state must be finite")
    return w, v


def _check_overlaps(column: Column, w: np.ndarray) -> None:
    """Refuse a start state in which two neighbours (or bead 1 and the table) overlap by a
    bead diameter or more: the beads would already have passed each other, which no
    contact law describes (Xi_k + w_k - w_{k+1}, k = 0 the table)."""
    overlap = column.static_compressions + w[:-1] - w[1:]
    k = int(np.argmax(overlap))
    if overlap[k] >= 2.0 * column.radius:
        below = "the table" if k == 0 else f"bead {k}"
        raise ValueError(f"state: bead {k + 1} overlaps {below} by {overlap[k]:.4g} m, at "
                         f"least a bead diameter (2 r = {2.0 * column.radius:.4g} m): the "
                         "beads would have passed each other")


def _orbit_start(column: Column, drive: Drive):
    """(start used, w0, v0, max strain) from the periodic orbit of this drive.

    The orbit (``shakenv.models.periodic``, all contacts closed, unclamped) is the steady
    state below the force criterion's onset, and close to it a little above: starting on
    it leaves almost no transient. Where the periodic model cannot answer (drive frequency
    below its range, no closed-contact orbit) the start falls back to the linear steady
    state, and ``SimResult.start`` says which start ran.
    """
    from shakenv.models.periodic.orbit import lowest_supported_omega, periodic_orbit

    n = column.n_beads
    if drive.omega >= lowest_supported_omega(column):
        try:
            orbit = periodic_orbit(column, drive, rtol=ORBIT_START_RTOL, stability=False,
                                   samples=True)
        except ValueError:
            orbit = None
        if orbit is not None and orbit.found:
            w0 = np.ascontiguousarray(orbit.w[0])
            v0 = np.ascontiguousarray(orbit.v[0])
            strain = float(np.max(np.abs(orbit.w[:, :-1] - orbit.w[:, 1:])
                                  / column.static_compressions[None, :]))
            return "periodic", w0, v0, strain
    with np.errstate(all="ignore"):
        wr = drive.amplitude * linear_response(column, drive.omega, full=True)
    if np.all(np.isfinite(wr)):
        strain = float(np.max(np.abs(wr[:-1] - wr[1:]) / column.static_compressions))
        return "linear", wr.real.copy(), (-drive.omega * wr.imag).copy(), strain
    return "rest", np.zeros(n + 1), np.zeros(n + 1), 0.0


def _kernel_args(column: Column):
    xi = np.ascontiguousarray(column.static_compressions, dtype=np.float64)
    load = np.ascontiguousarray(column.static_loads, dtype=np.float64)
    damp = np.ascontiguousarray(column.linear_dampings, dtype=np.float64)
    return xi, load, damp, 2.0 * column.radius


_STATUS_TEXT = {K.STATUS_OK: "ok", K.STATUS_NONFINITE: "non-finite state",
                K.STATUS_PASSED: "a bead passed its neighbour"}


def _result(plan: SimPlan, diag: np.ndarray, wall: float, retries: int,
            rec=None, final=None) -> SimResult:
    status = int(diag[K.D_STATUS])
    stiff = float(diag[K.D_STIFF_RATIO])
    damp = float(diag[K.D_DAMP_RATIO])
    stable_region = stiff < 1.0 and (damp < 1.0 if plan.method == "verlet"
                                     else damp <= DAMPING_RATIO_MAX)
    stable = status == K.STATUS_OK and stable_region
    msg = _STATUS_TEXT[status]
    if status == K.STATUS_OK and not stable_region:
        msg = (f"left the {plan.method} stability region (stiffness ratio {stiff:.3g}, "
               f"damping ratio {damp:.3g}; verlet needs both < 1, imex the first < 1 and "
               f"the second <= {DAMPING_RATIO_MAX:.0e})")
    mg = float(diag[K.D_MARGIN_GEOMETRIC])
    mf = float(diag[K.D_MARGIN_FORCE])
    margin = mg if plan.criterion == "geometric" else mf
    sep_t = float(diag[K.D_SEP_TIME_GEOMETRIC if plan.criterion == "geometric"
                       else K.D_SEP_TIME_FORCE])
    amp = plan.drive.amplitude
    stop = int(diag[K.D_STOP])
    completed = status == K.STATUS_OK and stop != K.STOP_ABORTED
    measured = amp > 0 and completed  # the judged window was reached
    response = complex(diag[K.D_RESPONSE_RE], diag[K.D_RESPONSE_IM]) if measured else None
    t = w = v = e = None
    if rec is not None:
        n_rec, rt, rw, rv, re_ = rec
        t, w, v, e = rt[:n_rec], rw[:n_rec], rv[:n_rec], re_[:n_rec]
    err = float(diag[K.D_MARGIN_ERROR])
    transient = float(diag[K.D_TRANSIENT_END]) if completed else plan.transient
    converged = bool(diag[K.D_CONVERGED] == 1.0) and stable \
        and transient >= plan.claim_transient
    residual = math.exp(-plan.decay_rate * max(transient - plan.ramp_time, 0.0))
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
        transient=transient, transient_residual=residual,
        periods=plan.periods, wall_time=wall, retries=retries, converged=converged,
        convergence=_convergence_text(plan, diag, stable, msg, margin, err, transient),
        margin_error=err, margin_tol=plan.margin_tol, decay_rate=plan.decay_rate,
        t=t, w=w, v=v, energy=e, final_state=final)


def _convergence_text(plan: SimPlan, diag: np.ndarray, stable: bool, status: str,
                      margin: float, err: float, transient: float) -> str:
    """Why a run is (not) converged, in one short sentence."""
    tol = plan.margin_tol * max(1.0, abs(margin))
    stop = int(diag[K.D_STOP])
    where = f"after {transient:.3g} s ({transient / plan.drive.period:.0f} periods)"
    if not stable or stop == K.STOP_ABORTED:
        return f"not converged: the run was not stable ({status})"
    if transient < plan.claim_transient:
        return (f"not converged: the transient ({transient:.3g} s) is shorter than "
                f"{plan.claim_transient:.3g} s, two windows of {plan.periods} periods and two "
                "cycles of the slowest mode (and the ramp) to compare the judged one with")
    numbers = f"margin error {err:.2g}, tolerance {tol:.2g}"
    if diag[K.D_CONVERGED] == 1.0 and stable:
        return f"converged {where}: {numbers}"
    if plan.decay_rate == 0.0:
        return (f"not converged: no damping (beta = 0), transients never decay; "
                f"drift {float(diag[K.D_WINDOW_DRIFT]):.2g} between the last windows")
    if stop == K.STOP_FAR_SEPARATED:
        return (f"not converged: far above onset (margin {margin:.3g}), only the verdict is "
                f"certain ({numbers})")
    fixed = plan.judge_start - 1 == plan.n_steps - plan.periods * plan.steps_per_period
    if fixed:
        why = "the transient was fixed"
    elif plan.capped:
        why = f"the cap: {plan.capped}"
    else:
        why = (f"the longest run, max({MAX_TRANSIENT_EFOLDS:g} e-folds at "
               f"{plan.decay_rate:.3g} 1/s, {NONLINEAR_TRANSIENT_PERIODS} periods)")
    return f"not converged {where}, {why}: {numbers}"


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
    ring = np.empty((plan.ring_rows, K.N_PERIOD_COLS))
    t0 = time.perf_counter()
    got = K.run_column_adaptive(
        _METHOD_CODE[plan.method], xi, load, damp, two_r, plan.drive.amplitude,
        plan.drive.omega, plan.ramp_time, plan.dt, plan.n_steps, plan.judge_start,
        plan.resp_start, w, v, plan.rec_every, rt, rw, rv, re_, diag, plan.steps_per_period,
        plan.min_steps, plan.periods, _CRITERION_CODE[plan.criterion], plan.decay_q,
        plan.margin_tol, plan.baseline, ring)
    wall = time.perf_counter() - t0
    rec = (got, rt, rw, rv, re_) if plan.rec_every else None
    return _result(plan, diag, wall, retries, rec, (w, v))


def _halve(plan: SimPlan) -> SimPlan:
    """The same run with twice the steps per period (auto mode's retry)."""
    spp = plan.steps_per_period * 2
    n_steps = plan.n_steps * 2
    capped = plan.capped
    fit = math.floor(plan.max_bead_steps / (plan.column.n_beads * spp)) * spp
    if n_steps > fit >= plan.min_steps * 2:  # the retry's longer run respects the budget
        n_steps = fit
        capped = f"the budget max_bead_steps = {plan.max_bead_steps:.3g} at the halved step"
    return SimPlan(**{**plan.__dict__, "dt": plan.dt / 2, "steps_per_period": spp,
                      "n_steps": n_steps, "min_steps": plan.min_steps * 2, "capped": capped,
                      "judge_start": (plan.judge_start - 1) * 2 + 1,
                      "resp_start": n_steps - plan.periods * spp + 1,
                      "rec_every": plan.rec_every * 2 if plan.rec_every else 0})


def passing_energy(column: Column) -> float:
    """Energy per unit bead mass (m²/s²) a Hertz contact stores when its overlap reaches
    the bead diameter 2r: (2/5) c (2r)^{5/2}, c = S_k / Xi_k^{3/2} (the same for every
    contact). A column whose excess energy exceeds it can drive a contact through within
    the model itself (a necessary condition, not a sufficient one: the energy is shared
    by the beads)."""
    c = column.static_loads[0] / column.static_compressions[0] ** 1.5
    return 0.4 * c * (2.0 * column.radius) ** 2.5


def _finish(plan: SimPlan, res: SimResult, rerun) -> SimResult:
    """Retry unstable auto runs at half the step; warn on unstable user-dt runs."""
    retries = 0
    while not res.stable and not plan.user_dt and retries < MAX_RETRIES:
        finer = _halve(plan)
        need = finer.min_steps * plan.column.n_beads
        if need > plan.max_bead_steps:
            # the retries respect the budget too: say so, and what the retry needs (an
            # undamped column shaken into flight, N = 80, Gamma = 1 at 2 rad/s, needs
            # dt / 4: its impacts speed up as the table pumps energy in)
            res = replace(res, status=(
                f"{res.status}; not retried at half the step (dt = {finer.dt:.3g} s): "
                f"that needs max_bead_steps >= {need:.3g} (given "
                f"{plan.max_bead_steps:.3g})"))
            break
        retries += 1
        plan = finer
        res = rerun(plan, retries)
    e_pass = passing_energy(plan.column)
    if (not res.stable and res.status.startswith(_STATUS_TEXT[K.STATUS_PASSED])
            and res.max_energy >= e_pass):
        # measured: one bead, beta = 0.125, Gamma = 3.16 at 3.16 rad/s: the bouncing bead
        # gains energy to 11,400 m²/s² (~150 m/s) and passes the table at every step
        # down to dt / 16, its contact resolved (h w / 2 = 0.035)
        res = replace(res, status=(
            f"{res.status} (the column's excess energy reached {res.max_energy:.3g} m²/s², "
            f"above the {e_pass:.3g} m²/s² a contact stores at full overlap: the impacts "
            "may outgrow the Hertz model itself)"))
    if not res.stable:
        warnings.warn(f"simulation unstable: {res.status} (dt = {res.dt:.3g} s, method "
                      f"{res.method}); its numbers are not to be trusted", RuntimeWarning,
                      stacklevel=3)
    return res


def simulate(column: Column, drive: Drive, *, periods: int = 4, method: str = "auto",
             dt: float | None = None, criterion: str = "geometric", start: str = "linear",
             record: int | None = None, transient: float | None = None,
             max_bead_steps: float = DEFAULT_MAX_BEAD_STEPS,
             margin_tol: float = DEFAULT_MARGIN_TOL,
             state: tuple[np.ndarray, np.ndarray] | None = None) -> SimResult:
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
        Integrator (see ``shakenv.models.timedomain.kernels``). "auto" takes explicit
        Verlet where the damping limit does not bind (beta = 0 or weak damping) and the
        implicit-damping "imex" scheme otherwise; ``SimResult.method`` says which ran.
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
    state : (ndarray, ndarray), optional
        The initial state (w, v) of the table and beads (N + 1 values each, m and m/s) at
        drive phase 0, e.g. the ``final_state`` of an earlier run; overrides ``start``
        (``SimResult.start`` is then "state").
    start : {"linear", "rest", "periodic"}
        Start on the discrete linear steady state (short transient), from the static
        column with the drive ramped smoothly over ``RAMP_PERIODS`` periods (the paper's),
        or on the periodic orbit of this drive (``shakenv.periodic_orbit``: the steady
        state itself below the force onset; an orbit solve of a few ms on the paper's
        column). "linear" falls back to "rest" at an undamped resonance, "periodic" to
        "linear" where the periodic model has no orbit; ``SimResult.start`` says.
    record : int, optional
        Record w, v and the excess energy this many times per period (None: no record).
    transient : float, optional
        Seconds integrated before judging, rounded up to whole periods; the run then has
        exactly this length. Default: adaptive. The run integrates at least
        ``MIN_TRANSIENT_PERIODS`` (and one judged window) before the judged window, then
        period by period until the judged margin has converged to ``margin_tol`` (see
        ``SimResult.margin_error``), at most ``MAX_TRANSIENT_EFOLDS`` e-folds of the
        slowest decay rate of the damped linearised column (exact, over- and underdamped
        modes: ``shakenv.models.linear.slowest_decay_rate``), at most ``MAX_TRANSIENT_PERIODS``
        periods and within ``max_bead_steps``. It also stops once the column is far above
        onset (margin < -1), where only the verdict is meaningful. At beta = 0 nothing
        decays: the shortest run, reported not converged.
    max_bead_steps : float
        Budget on steps x beads; a scene whose shortest run exceeds it is refused up front
        with the estimate in the message; the adaptive transient stays within it.
    margin_tol : float
        Tolerance of the judged margin (> 0; margin units, relative below margin -1):
        ``SimResult.converged`` says whether the run met it, ``convergence`` why not.

    Returns
    -------
    SimResult

    Raises
    ------
    ValueError
        A bad option (named, with the allowed range), a scene over the budget, or a beta
        outside the simulator's validity range (``DAMPING_RATIO_MAX``: dt lambda_max
        <= 1e5 for the implicit damping step; ~4e5 m²/s on the paper's column).
    TypeError
        A column or drive of the wrong type, or a bool or str where a number belongs
        (the exception is also a ValueError).
    """
    plan = plan_simulation(column, drive, periods=periods, method=method, dt=dt,
                           criterion=criterion, start=start, record=record,
                           transient=transient, max_bead_steps=max_bead_steps,
                           margin_tol=margin_tol, state=state)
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
    if isinstance(drives, Drive) or not isinstance(drives, Iterable):
        raise ParameterTypeError(f"drives must be a sequence of shakenv.Drive (a list of one "
                                 f"for a single drive), got {type(drives).__name__}")
    drives = list(drives)
    bad = [type(d).__name__ for d in drives if not isinstance(d, Drive)]
    if bad:
        raise ParameterTypeError(f"drives must hold shakenv.Drive objects only, got {bad[0]}")
    if isinstance(columns, Column):
        columns = [columns] * len(drives)
    columns = list(columns)
    if len(columns) != len(drives):
        raise ValueError(f"columns and drives must have the same length, got {len(columns)} "
                         f"and {len(drives)}")
    if "record" in options and options["record"] is not None:
        raise ValueError("record is not supported by simulate_batch; use simulate")
    options = check_options(options, where="option for simulate_batch")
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
    amp, omega, ramp, dts, q, tol = (np.empty(b) for _ in range(6))
    n_steps, judge, resp, spp, min_steps, window, crit, baseline, rows = (
        np.empty(b, dtype=np.int64) for _ in range(9))
    for i, p in enumerate(plans):
        n = p.column.n_beads
        x_, l_, d_, tr = _kernel_args(p.column)
        xi[i, :n], load[i, :n], damp[i, :n], two_r[i] = x_, l_, d_, tr
        w[i, :n + 1], v[i, :n + 1] = p.w0, p.v0
        n_beads[i] = n
        method[i] = _METHOD_CODE[p.method]
        amp[i], omega[i], ramp[i], dts[i] = p.drive.amplitude, p.drive.omega, p.ramp_time, p.dt
        n_steps[i], judge[i], resp[i] = p.n_steps, p.judge_start, p.resp_start
        spp[i], min_steps[i], window[i] = p.steps_per_period, p.min_steps, p.periods
        crit[i], q[i], tol[i] = _CRITERION_CODE[p.criterion], p.decay_q, p.margin_tol
        baseline[i], rows[i] = p.baseline, p.ring_rows
    diag = np.zeros((b, K.N_DIAG))
    t0 = time.perf_counter()
    K.run_batch(method, n_beads, xi, load, damp, two_r, amp, omega, ramp, dts, n_steps, judge,
                resp, w, v, diag, spp, min_steps, window, crit, q, tol, baseline, rows)
    wall = (time.perf_counter() - t0) / b  # amortised per run
    out = []
    for i, p in enumerate(plans):
        n = p.column.n_beads
        res = _result(p, diag[i], wall, 0,
                      final=(w[i, :n + 1].copy(), v[i, :n + 1].copy()))
        out.append(_finish(p, res, _run_plan) if not res.stable else res)
    return out
