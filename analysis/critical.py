"""The critical drive: the smallest Froude number at which the top bead separates.

``critical_froude(column, omega, model=...)`` takes any model of ``shakenv.models``
(by name, class or instance) and asks it for its threshold: the closed forms and the
periodic orbit solve their onsets directly; for the time-domain model (and any model
without a direct threshold) this module searches the signed margin of
``Model.evaluate`` over the amplitude: ``search="bisect"`` is the paper's procedure (an
upper bound with separation, a lower bound without, halving until (A+ - A-) / A+ < rtol);
``search="brent"`` (default) finds the root of the signed, continuous margin with scipy's
brentq and then closes a sign-change bracket of the same relative width: same
tolerance, far fewer runs. ``model="auto"`` (default) takes the cheapest model whose
a-priori error bound meets rtol (``shakenv.models.auto``) and says which model answered.

``critical_curve`` does this over many frequencies: by continuation in w0 for the
periodic model (each onset warm-started from its neighbour), on a thread pool otherwise.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import brentq

from analysis.machine import available_cores
from analysis.progress import progress_bar
from shakenv import Column, Drive, linear_response
from shakenv.column import (
    check_bool,
    check_instance,
    check_int,
    check_positive,
    check_rtol,
    show,
)
from shakenv.models import MODELS, Model, get_model
from shakenv.models.base import Answer, check_criterion
from shakenv.models.bounds import hertz_deviation as _hertz_deviation  # noqa: F401
from shakenv.models.bounds import linear_threshold, model_error_bounds
from shakenv.models.linear import check_omega, eigenfrequencies
from shakenv.models.timedomain import SIM_OPTIONS
from shakenv.models.timedomain.simulate import check_options

__all__ = ["CriticalResult", "critical_froude", "critical_curve", "linear_threshold",
           "model_error_bounds", "MODELS", "SEARCHES", "amplitude_scale", "check_sim_options"]

SEARCHES = ("brent", "bisect")
SECANT_OVERSHOOT = 0.02  # relative overshoot of the bracketing secant steps
SECANT_MIN_STEP = 0.01  # smallest bracketing step, relative to the amplitude
# Above Gamma = 1 the table out-accelerates gravity, the column leaves it and the margin can
# jump (a subcritical onset: +0.4 to -300 between Gamma 2.75 and 2.8 at N = 20,
# beta = 3000, w0 = 100 rad/s) or come back above 0 (the same column holds again near
# Gamma = 4.9): a secant extrapolation must not step over such a window, so bracketing
# steps there grow the amplitude by at most this fraction.
FLYING_STEP = 0.25
#: The simulations of a search judge their margins to this fraction of rtol (the margin
#: falls from 1 at A0 = 0 to 0 at onset, so a margin error e moves Gamma_c by ~e relative).
MARGIN_TOL_PER_RTOL = 0.1
#: The discretisation check of a search (``Model.refined``): the change of the margin at
#: each bracket end when the step is halved, beyond the two runs' own margin errors,
#: times this factor is taken as the coarse run's discretisation error. A method
#: of order p has 2^p / (2^p - 1) times the change: 4/3 for the second-order integrators
#: of the time-domain model; 2 holds down to order 1 (a user's model).
DISCRETISATION_FACTOR = 2.0
#: A margin change across a closed bracket beyond the runs' errors larger than both this
#: (margin units) and JUMP_FACTOR times the local slope's prediction is a jump, not a
#: crossing (``_start_dependence``). Above the onset the time-domain margin dives 4-70x
#: more steeply than below it (``_Counter.local_slope``): 1000 leaves room for that.
JUMP_MIN = 0.05
JUMP_FACTOR = 1000.0
#: Halvings of the step a search makes at most when that error alone exceeds rtol (each
#: doubles the cost of a run); beyond them the search says so (converged=False).
MAX_REFINEMENTS = 3


@dataclass(frozen=True)
class CriticalResult:
    """The critical drive at one frequency.

    Attributes
    ----------
    gamma : float
        Critical Froude number Gamma_c = A0 w0² / g (dimensionless). Where ``converged``
        is False it is the search's best estimate, except: max_gamma where nothing
        separated up to it (a lower bound: Gamma_c > max_gamma), NaN where a given
        ``bracket`` holds no sign change or the model found no onset at all.
    amplitude : float
        Critical amplitude A0 in m (as ``gamma``).
    bracket : (float, float)
        (A-, A+) in m: no separation at A-, separation at A+ (nonlinear model); for the
        linear and continuum models both equal ``amplitude``.
    n_simulations : int
        Time integrations run (0 for the closed forms and the periodic model).
    simulated_time : float
        Physical time integrated, summed over the runs (s).
    wall_time : float
        Wall-clock time of the whole search (s).
    converged : bool
        A search: the error bound is below rtol, every run was stable and converged where
        it mattered (see ``critical_froude``). A direct threshold: the model's own
        convergence (the periodic model: its truncation error meets rtol, the orbit is
        stable and every contact holds; the closed forms: the value is finite and at most
        max_gamma, ``error_bound`` says how far it may be from the nonlinear onset).
    model : str
        The model that answered ("timedomain", "periodic", "linear", "continuum", or
        the name of a user's model class).
    criterion : str
        "geometric" or "force".
    error_bound : float
        Relative error bound of ``gamma``: for a search the bracket width (A+ - A-) / A+
        (the model's own threshold lies inside), widened where a bracket end's margin is
        uncertain by its margin error over the margin's slope, plus
        ``discretisation_error``; the periodic model's
        estimate of its truncation error; for the closed forms the derived bound of
        ``model_error_bounds`` against the nonlinear onset.
    search : str
        "brent", "bisect" or "none".
    omega : float
        Drive angular frequency (rad/s).
    message : str
        How the search ended (with ``auto``: which model answered and why).
    n_evaluations : int
        Model evaluations: time integrations of a search; for a direct threshold what
        the model counts (``Threshold.evaluations``: 1 onset solve for the periodic
        model, 0 for the closed forms, which evaluate nothing).
    detail : object
        The model's own threshold result (``shakenv.models.periodic.orbit.OnsetOrbit``) or None.
    discretisation_error : float
        A search's estimate of the relative error of ``gamma`` from the model's
        discretisation (the time-domain model's step: both bracket ends run again at half
        the step, ``Model.refined``), included in ``error_bound``; 0 where the model has
        no such check.
    refined_model : Model or None
        Where the discretisation check refined the step, or the search tightened its
        runs' margin tolerance (docs/physics.md 5.9): the model whose runs gave
        ``bracket`` (``TimeDomainModel(dt=..., method=..., margin_tol=...)``; re-run its
        ends with its options, not the coarse ones). None otherwise.
    """

    gamma: float
    amplitude: float
    bracket: tuple[float, float]
    n_simulations: int
    simulated_time: float
    wall_time: float
    converged: bool
    model: str
    criterion: str
    error_bound: float
    search: str
    omega: float
    message: str = ""
    n_evaluations: int = 0
    detail: Any = None
    discretisation_error: float = 0.0
    refined_model: Any = None

    @property
    def gamma_bracket(self) -> tuple[float, float]:
        """(Gamma-, Gamma+) of the bracket."""
        f = self.gamma / self.amplitude if self.amplitude > 0 else 0.0
        return (self.bracket[0] * f, self.bracket[1] * f)


def check_sim_options(sim_options: dict | None) -> dict:
    """Names, types and ranges of the time-domain options (``SIM_OPTIONS``), checked before
    any run (``shakenv.simulate.check_options``)."""
    return check_options(sim_options, where="simulation option",
                         allowed=tuple(sorted(SIM_OPTIONS)))


class _BracketClosed(Exception):
    """Raised inside the root finder once the evaluated points bracket the root to rtol."""


#: A margin error e moves Gamma_c by e over -dm/d ln A0 (the margin's local slope at the
#: onset): where a search's bound misses rtol because runs hold or separate only within
#: their errors and that slope is below 1, the runs' margin tolerance is tightened by it
#: (``_tighten``), by at most this factor in all (each e-fold of it costs the runs one
#: e-fold more of transient) and at most ``MAX_TIGHTENINGS`` times in a search. At N = 28,
#: beta = 12.2 m²/s, 105.5 rad/s the slope is 0.067: margin errors of 0.1 rtol left the
#: bracket's ends uncertain and the search unconverged at every rtol tried.
MAX_TIGHTENING = 100.0
MAX_TIGHTENINGS = 3
#: a tolerance is tightened only when it is this factor above what the slope asks
TIGHTEN_MARGIN = 2.0


def _close(cnt: _Counter, root: float, rtol: float) -> float:
    """Probe beside ``root`` (at most 8 runs, on the side where the bracket is wide,
    doubling the distance) until the bound meets rtol or the bracket is 0.1 rtol wide;
    returns ``root`` clamped into the bracket."""
    step = 0.4 * rtol * root
    for _ in range(8):
        lo, hi = cnt.bracket()
        if cnt.error_bound()[0] < rtol or (hi - lo) / hi < 0.1 * rtol:
            break
        a = root - step if root - lo > hi - root else root + step
        cnt.margin(min(max(a, lo), hi))
        step *= 2
    lo, hi = cnt.bracket()
    return min(max(root, lo), hi) if lo <= hi else root


def _rerun_loose(cnt: _Counter) -> None:
    """Run again, under the search's current margin tolerance, every run at or below the
    bracket's upper end whose verdict was uncertain (finite error >= |margin|) under a
    looser one, until none is left (a rerun can make another such run an end)."""
    while True:
        top = cnt.bracket()[1]
        if not top > 0.0:
            top = math.inf  # no separating run left: every uncertain one
        loose = [a for a, m in cnt.points
                 if 0.0 < a <= top and abs(m) <= cnt.errors.get(a, 0.0) < math.inf
                 and cnt.tol_of.get(a, math.inf) > cnt.margin_tol]
        if not loose:
            return
        for a in loose:
            cnt.rerun(a)


def _tighten(active: list, cnt: _Counter, answers: dict, rtol: float) -> bool:
    """Tighten the margin tolerance of the search's runs (``active[0]``, replaced in
    place) to ``MARGIN_TOL_PER_RTOL`` rtol times the margin's local slope where that
    is below 1; True if it did. Needs a bracket with a run at its upper end (whose step
    and method the tighter runs keep; the model declines where that run's tolerance was
    no looser). The tolerance falls only where it would by more than ``TIGHTEN_MARGIN``
    (the first time: against the tolerance of that run, where its result says,
    ``margin_tol``)."""
    lo, hi = cnt.bracket()
    if not (math.isfinite(lo) and math.isfinite(hi) and hi in answers):
        return False
    slope = cnt.local_slope(max(lo, 0.0), hi)
    if not (math.isfinite(slope) and 0.0 < slope < 1.0):
        return False
    floor = MARGIN_TOL_PER_RTOL * rtol / MAX_TIGHTENING
    want = max(MARGIN_TOL_PER_RTOL * rtol * slope, floor)
    used = min(cnt.margin_tol, getattr(answers[hi].detail, "margin_tol", math.inf))
    if cnt.tightenings >= MAX_TIGHTENINGS or not used > TIGHTEN_MARGIN * want:
        return False
    tight = active[0].tightened(answers[hi], want)
    if tight is None:
        return False
    active[0] = tight
    cnt.tightenings += 1
    cnt.margin_tol = want
    return True


#: The margin's local slope at the onset comes from the nearest this many runs up to the
#: bracket's upper end, within this distance in ln A0 below it (the margin is concave in
#: ln A0 below the onset: the nearest runs give the smallest slope, the largest error).
LOCAL_SLOPE_RUNS = 4
LOCAL_SLOPE_WINDOW = 0.05


class _Counter:
    """Evaluates the margin for one search and keeps the bookkeeping.

    ``run(amplitude)`` does one integration and returns ``(margin, simulated_time,
    stable)`` or ``(margin, simulated_time, stable, margin_error)`` (the estimated error
    of the margin, 0 when the caller vouches for it).
    """

    def __init__(self, run, omega: float, gravity: float, bar):
        self.run, self.omega, self.gravity, self.bar = run, omega, gravity, bar
        self.n = 0
        self.sim_time = 0.0
        self.all_stable = True
        self.points: list[tuple[float, float]] = []  # (amplitude, margin)
        self.errors: dict[float, float] = {0.0: 0.0}  # amplitude -> margin error
        self.notes: dict[float, str] = {}  # amplitude -> why its run did not converge
        self.tightenings = 0  # times the runs' margin tolerance was tightened (``_tighten``)
        self.margin_tol = math.inf  # the tolerance it was tightened to
        self.tol_of: dict[float, float] = {}  # amplitude -> margin_tol of its run

    def margin(self, amp: float) -> float:
        for a, m in self.points:  # scipy re-evaluates the bracket ends: never twice
            if a == amp:
                return m
        out = self.run(amp)
        m, sim_time, stable = out[0], out[1], out[2]
        err = float(out[3]) if len(out) > 3 else 0.0
        if len(out) > 4 and out[4]:
            self.notes[amp] = str(out[4])
        m = float(m)
        if not math.isfinite(m):
            raise ValueError(f"the margin function returned {m!r} at amplitude {amp!r} m")
        self.count(sim_time, stable)
        self.points.append((amp, m))
        self.errors[amp] = err if math.isfinite(err) else math.inf
        self.tol_of[amp] = self.margin_tol
        if self.bar is not None:
            self.bar.set_postfix(gamma=f"{amp * self.omega**2 / self.gravity:.5g}")
        return m

    def rerun(self, amp: float) -> float:
        """The margin at ``amp`` evaluated again (a tighter run), replacing the old point."""
        self.points = [(a, m) for a, m in self.points if a != amp]
        self.errors.pop(amp, None)
        self.notes.pop(amp, None)
        return self.margin(amp)

    def count(self, sim_time: float, stable: bool) -> None:
        """Book a run: its cost, its stability, the progress bar (``margin``'s points, and
        the discretisation check's run, which is not a point of the search)."""
        self.n += 1
        self.sim_time += float(sim_time)
        self.all_stable &= bool(stable)
        if self.bar is not None:
            self.bar.update(1)

    def bracket(self) -> tuple[float, float]:
        """Tightest (A-, A+) among the evaluated points (margin >= 0 at A-, < 0 at A+)."""
        lo = max((a for a, m in self.points if m >= 0), default=math.nan)
        hi = min((a for a, m in self.points if m < 0), default=math.nan)
        return lo, hi

    def _slope(self, lo: float, hi: float) -> float:
        """-dm/dA near the threshold (> 0), from the nearest runs on either side whose margins
        exceed three times their errors (their secant is not dominated by the errors); the
        static column (A0 = 0, margin exactly 1) is such a run."""
        pts = [(0.0, 1.0)] + [(a, m) for a, m in self.points
                              if abs(m) > 3.0 * self.errors.get(a, 0.0)]
        below = [(a, m) for a, m in pts if a <= lo and m > 0]
        above = [(a, m) for a, m in pts if a >= hi and m < 0]
        a1, m1 = max(below)
        if above:
            a2, m2 = min(above)
        else:  # no certain separating run: the bracket's own end
            a2, m2 = hi, dict(self.points)[hi]
        slope = (m1 - m2) / (a2 - a1) if a2 > a1 else 0.0
        return slope if slope > 0.0 else (1.0 - m2) / a2

    def local_slope(self, lo: float, hi: float) -> float:
        """-dm / d ln A0 at the onset: the least-squares slope of the ``LOCAL_SLOPE_RUNS``
        nearest runs up to the bracket's upper end within ``LOCAL_SLOPE_WINDOW`` below it (two
        runs at least), or the secant of ``_slope`` if smaller. Beyond the onset the
        time-domain margin of a separating column dives (the clamped top force), so runs
        above it would steepen the slope and understate the error: that secant, which reaches
        the nearest runs whose margins exceed their errors, gave 26 against 0.37 near the
        onset on N = 10, beta = 30 m²/s, 50 rad/s; at 120 rad/s a fit reaching 0.5 % above
        the onset gave 0.83, one over the runs 5 % below it 0.34, the nearest four 0.18. The
        smaller of the fit and the secant is kept."""
        far = self._slope(lo, hi) * hi
        near = self.fitted_slope(hi)
        return min(near, far) if near > 0 else far

    def fitted_slope(self, upper: float) -> float:
        """-dm / d ln A0 by least squares over the ``LOCAL_SLOPE_RUNS`` nearest runs at or
        below ``upper`` within ``LOCAL_SLOPE_WINDOW`` of it (NaN with fewer than two)."""
        pts = sorted(((math.log(a), m) for a, m in self.points
                      if 0 < a <= upper and math.log(upper / a) <= LOCAL_SLOPE_WINDOW),
                     reverse=True)[:LOCAL_SLOPE_RUNS]
        if len({x for x, _ in pts}) < 2:
            return math.nan
        x, y = np.array(pts).T
        # centred: runs 1e-12 apart in ln A0 (rtol near its floor) leave [x, 1] collinear
        return -float(np.polyfit(x - x.mean(), y, 1)[0])

    def error_bound(self) -> tuple[float, float, str]:
        """(relative error bound of the threshold, bracket width, what is uncertain).

        The bracket width (A+ - A-) / A+, widened where a verdict is uncertain (a margin
        error at least |margin|): an uncertain end moves by its error over the secant slope
        of the margin across the bracket; an uncertain run below A- (it might separate)
        moves the lower end down to it, and further by its error over the slope. A run
        below the bracket whose margin error is infinite makes the bound infinite: the
        margin need not be monotone there (a multistable, chaotic or undamped column).
        """
        lo, hi = self.bracket()
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return math.inf, math.inf, "no bracket"
        width = (hi - lo) / hi
        ms = dict(self.points)
        gam = self.omega**2 / self.gravity
        if lo > hi:
            return math.inf, width, (f"the margin is not monotone: the column holds at Gamma = "
                                     f"{lo * gam:.5g} above a separating Gamma = {hi * gam:.5g}")
        m_hi = ms[hi]
        # the local slope where smaller than the secant (``local_slope``): the secant alone
        # can reach runs far above the onset, where the margin dives, and shrink the
        # widening (N = 10, beta = 10 m²/s, 114 rad/s: an end with margin -3.5e-6 +- 9.7e-5
        # counted as separating, and a longer run of it held)
        slope = self.local_slope(lo, hi) / hi
        lo_eff, hi_eff, why = lo, hi, ""
        e_hi = self.errors.get(hi, 0.0)
        if e_hi >= -m_hi:
            hi_eff = hi + e_hi / slope
            why = f"the margin at A+ is uncertain (error {e_hi:.2g})"
        for a, m in self.points:
            e = self.errors.get(a, 0.0)
            if a <= lo and e >= m and e > 0.0:  # this run might separate
                low = a + (m - e) / slope if a < lo or e < math.inf else -math.inf
                if low < lo_eff:
                    lo_eff = low
                    why = (f"the run at Gamma = {a * gam:.5g}"
                           + (", below the bracket," if a < lo else " (A-)")
                           + f" holds only within its margin error ({m:.3g} +- {e:.2g}"
                           + (f"; {self.notes[a]}" if a in self.notes else "") + ")")
                    if not math.isfinite(e):
                        why += (", so the margin may not be monotone (a multistable, chaotic "
                                "or undamped column) and Gamma_c may be lower")
        if not (math.isfinite(lo_eff) and math.isfinite(hi_eff)):
            return math.inf, width, why
        return (hi_eff - max(lo_eff, 0.0)) / hi_eff, width, why


def _initial_bracket(cnt: _Counter, guess: float, amp_max: float,
                     amp_flying: float = math.inf) -> tuple[float, float] | None:
    """A sign-change bracket of the margin, grown by secant steps from the linear guess.

    The margin is exactly 1 at A0 = 0 (the static column), a free first point, and close
    to linear in A0 below the threshold; each secant step overshoots by a little so that
    the sign change is usually found by the second simulation. Beyond ``amp_flying``
    (Gamma = 1) a step grows the amplitude by at most ``FLYING_STEP``.
    """
    a_prev, m_prev = 0.0, 1.0
    a = min(guess, amp_max)
    if not a > 0.0:  # a zero (or non-finite) linear threshold: start from a small drive
        a = min(1e-3 * amp_flying, amp_max)
    while True:
        m = cnt.margin(a)
        if m < 0:
            return a_prev, a
        if a >= amp_max:
            return None
        slope = (m - m_prev) / (a - a_prev)
        step = -m / slope * (1.0 + SECANT_OVERSHOOT) if slope < 0 else math.inf
        a_prev, m_prev = a, m
        nxt = a + min(max(step, SECANT_MIN_STEP * a), a)
        if nxt > amp_flying:
            nxt = min(nxt, max(amp_flying, (1.0 + FLYING_STEP) * a))
        a = min(nxt, amp_max)


def _model(model, model_options: dict | None, sim_options: dict | None,
           rtol: float) -> Model:
    """The model of a search; ``sim_options`` configure its time-domain part, whose runs
    judge their margins to ``MARGIN_TOL_PER_RTOL`` rtol unless told otherwise."""
    opts = dict(model_options or {})
    sim = check_sim_options(sim_options)
    if isinstance(model, Model):
        if sim:
            raise ValueError("sim_options cannot be combined with a model instance; "
                             "configure the instance instead")
        return get_model(model, **opts)
    name = model if isinstance(model, str) else getattr(model, "name", "")
    name = {"nonlinear": "timedomain"}.get(name, name)
    if name in ("timedomain", "auto"):
        sim.setdefault("margin_tol", MARGIN_TOL_PER_RTOL * rtol)
    if name == "timedomain":
        opts = {**opts, **sim}
    elif name == "auto":
        per = dict(opts.get("model_options") or {})
        per["timedomain"] = {**sim, **per.get("timedomain", {})}
        opts["model_options"] = per
    elif sim:
        raise ValueError(f"sim_options apply to the time-domain model, not to {model!r}")
    return get_model(model, **opts)


def _search(mdl: Model, column: Column, omega: float, *, rtol: float, criterion: str,
            search: str, progress: bool, max_gamma: float,
            bracket: tuple[float, float] | None, t0: float,
            refinements: int = MAX_REFINEMENTS) -> CriticalResult:
    """Bracketing search on the margin of ``mdl.evaluate`` (models without a threshold).

    Each evaluation gives the margin, its error (``Answer.error_bound``: the time-domain
    run's margin error) and whether the computation was stable; uncertain verdicts widen
    the error bound instead of failing the search (``_Counter.error_bound``); where they
    leave the bound above rtol and the margin falls slowly, the runs' margin tolerance is
    tightened by its slope and those runs are run again (``_tighten``). Once the bracket
    is narrower than rtol (closed, or with uncertain ends), the discretisation check
    (``_discretisation_error``) adds the error of the model's step to the bound; where
    that alone misses rtol the search is redone around the bracket with the step halved,
    at most ``refinements`` times (negative: no check).
    """
    g = column.gravity
    amp_of = amplitude_scale(omega, g)
    bar = progress_bar(desc=f"Gamma_c at {omega:g} rad/s", unit="run", leave=False,
                       enabled=progress)
    try:
        answers: dict[float, Answer] = {}
        active = [mdl]  # the model of the runs: ``_tighten`` may replace it

        def run(amp: float) -> tuple:
            ans = active[0].evaluate(column, Drive(amp, omega), criterion)
            answers[amp] = ans
            note = "" if ans.converged else ans.message
            return ans.margin, ans.cost, ans.stable, ans.error_bound, note

        cnt = _Counter(run, omega, g, bar)
        with np.errstate(all="ignore"):
            guess = linear_threshold(column, omega) * amp_of
        amp_max = max_gamma * amp_of
        if bracket is not None:
            b_lo, b_hi = (check_positive("bracket", b, allow_zero=True) for b in bracket)
            if not b_lo < b_hi:
                raise ValueError(f"bracket must be (Gamma-, Gamma+) with Gamma- < Gamma+, "
                                 f"got ({show(b_lo)}, {show(b_hi)})")
            a_lo, a_hi = b_lo * amp_of, b_hi * amp_of
            ok = (a_lo == 0 or cnt.margin(a_lo) >= 0) and cnt.margin(a_hi) < 0
            br = (a_lo, a_hi) if ok else None
        else:
            br = _initial_bracket(cnt, min(guess, amp_max) if math.isfinite(guess) else 0.0,
                                  amp_max, amp_flying=amp_of)
        if br is None:
            # no sign change: from the linear guess up, Gamma_c > max_gamma (a lower
            # bound, kept as gamma); in a given bracket, nothing is known of Gamma_c
            return CriticalResult(
                gamma=max_gamma if bracket is None else math.nan,
                amplitude=amp_max if bracket is None else math.nan,
                bracket=cnt.bracket(), n_simulations=cnt.n, simulated_time=cnt.sim_time,
                wall_time=time.perf_counter() - t0, converged=False, model=mdl.name,
                criterion=criterion, error_bound=math.inf, search=search, omega=omega,
                message=f"no separation up to Gamma = max_gamma = {max_gamma:g}"
                if bracket is None else f"the bracket {bracket!r} holds no sign change",
                n_evaluations=cnt.n)
        def solve(lo: float, hi: float) -> tuple[float, float, float]:
            """(root, A-, A+): the search on the bracket (lo, hi)."""
            if search == "bisect":
                while (hi - lo) / hi >= rtol:
                    mid = 0.5 * (lo + hi)
                    if cnt.margin(mid) < 0:
                        hi = mid
                    else:
                        lo = mid
                return 0.5 * (lo + hi), lo, hi

            # brentq to well inside the tolerance, then close a sign-change bracket
            def f(a: float) -> float:
                if a == 0.0:
                    return 1.0
                m = cnt.margin(a)
                if cnt.error_bound()[0] < rtol:
                    raise _BracketClosed(a)
                return m

            try:
                root = brentq(f, lo, hi, xtol=0.45 * rtol * max(lo, 0.5 * hi),
                              rtol=4 * np.finfo(float).eps, maxiter=100)
            except _BracketClosed:
                b_lo, b_hi = cnt.bracket()
                # linear interpolation of the margin inside the closed bracket
                m_lo = dict(cnt.points).get(b_lo, 1.0)
                m_hi = dict(cnt.points)[b_hi]
                root = b_lo + (b_hi - b_lo) * m_lo / (m_lo - m_hi)
            root = _close(cnt, root, rtol)
            return (root, *cnt.bracket())

        root, lo, hi = solve(*br)

        def again() -> bool:
            """Search the bracket that is left (True), or give up (False) where no run
            separates any more."""
            nonlocal root, lo, hi
            b_lo, b_hi = cnt.bracket()
            if not b_hi > 0.0:  # every separating run holds when judged tighter
                lo, hi, root = b_lo, b_hi, b_lo
                return False
            root, lo, hi = solve(b_lo if b_lo > 0.0 else 0.0, b_hi)
            return True

        for _ in range(MAX_TIGHTENINGS):
            # the bound misses rtol because runs hold or separate only within their margin
            # errors, and the margin's slope says their tolerance was too loose: tighten
            # it, run those runs again, search the bracket that is left again
            b_now, _, why_now = cnt.error_bound()
            if not (rtol <= b_now < math.inf and why_now) \
                    or not _tighten(active, cnt, answers, rtol):
                break
            _rerun_loose(cnt)
            if not again():
                break
            _rerun_loose(cnt)  # a run of the search before may have become an end
            if cnt.bracket() != (lo, hi) and not again():
                break
        bound, width, why = cnt.error_bound()
        disc, fine, disc_note = 0.0, None, ""
        start_note = ""
        mdl = active[0]
        if bound < rtol and cnt.all_stable:
            start_note = _start_dependence(mdl, cnt, answers, column, omega, criterion)
        # the step's error is measured on an unconverged search too (its bound is a
        # claim either way): at N = 28, beta = 12.2 m²/s, 105.5 rad/s the margins at the
        # bracket's lower end were uncertain from the transient, the search stopped short
        # of the step check and its bound (2.2e-4 at rtol 1e-4) hid the step's error of
        # Gamma_c (1.2e-3 at the default step, against the periodic onset)
        if refinements >= 0 and cnt.all_stable and not start_note and math.isfinite(bound) \
                and width < rtol:
            disc, fine, disc_note = _discretisation_error(mdl, cnt, answers, column,
                                                          omega, criterion)
    finally:
        if bar is not None:
            bar.close()
    # refine the step where its error alone decides: the bracket's bound met rtol, or
    # the step's error misses rtol by itself
    if (bound < rtol or disc >= rtol) and rtol <= bound + disc < math.inf \
            and fine is not None and refinements > 0 and cnt.all_stable:
        return _refined_search(fine, cnt, column, omega, rtol=rtol, criterion=criterion,
                               search=search, progress=progress, max_gamma=max_gamma,
                               t0=t0, refinements=refinements,
                               width=(width if bound < rtol else bound) + disc,
                               note=disc_note)
    plain, bound = bound, bound + disc
    converged = bool(bound < rtol and cnt.all_stable and not start_note)
    if converged:
        msg = "converged"
    elif not cnt.all_stable:
        msg = "an unstable run"
    elif start_note:
        msg = f"not converged: {start_note}"
    elif disc > 0 and plain < rtol:
        msg = (f"not converged: the discretisation error {disc:.2g} of Gamma_c (the "
               f"bracket's {plain:.2g}) misses rtol {rtol:g}: {disc_note}")
    elif why:
        msg = f"not converged: {why}"
        if disc > 0:
            msg += (f"; the bound {bound:.2g} includes the discretisation error {disc:.2g}"
                    f" ({disc_note})")
    else:
        msg = f"not converged: bracket width {width:.2g} >= rtol {rtol:g}"
    notes = [cnt.notes[a] for a in (lo, hi) if a in cnt.notes]
    if not converged and notes and not why.startswith("the run at"):
        msg += f" (bracket end: {notes[0]})"
    if not converged and column.beta == 0.0:
        msg += "; " + _undamped_note(column, omega)
    if cnt.tightenings:
        msg += (f" (the runs' margin tolerance tightened to {cnt.margin_tol:.2g} for the "
                f"margin's slope: {active[0]!r})")
    return CriticalResult(gamma=root / amp_of, amplitude=root, bracket=(lo, hi),
                          n_simulations=cnt.n, simulated_time=cnt.sim_time,
                          wall_time=time.perf_counter() - t0, converged=converged,
                          model=mdl.name, criterion=criterion, error_bound=bound,
                          search=search, omega=omega, message=msg, n_evaluations=cnt.n,
                          discretisation_error=disc,
                          refined_model=active[0] if cnt.tightenings else None)


def _start_dependence(mdl: Model, cnt: _Counter, answers: dict, column: Column,
                      omega: float, criterion: str) -> str:
    """Why the closed bracket's verdict depends on the runs' start ("" where it does not
    or cannot be checked).

    A margin that crosses zero continuously changes across the bracket by about its local
    slope times the bracket's width. Where it instead jumps (by more than ``JUMP_MIN`` and
    ``JUMP_FACTOR`` times that, beyond the two runs' margin errors) the separating run
    has reached another state, and the separating end is run again from the state the
    holding end's run settled in (``mdl.restarted``), as a slow ramp of the drive would
    reach it. If the column then holds, the onset found depends on the start: on a
    weakly damped column (N = 6, L = 0.355 m, kappa = 1.22e5 m²/s², beta = 19 m²/s,
    62.5 rad/s) the runs from the linear steady state hold up to Gamma = 0.870 (margin
    +0.0215) and separate from 0.872 on (margin -3.8, a bouncing state), while from the
    orbit (stable, Floquet multiplier 0.67, every contact loaded by 2 % of its static
    force) and from rest the column holds up to the orbit's onset at 0.8887. Where the
    column separates from the ramped state too, the branch it was on ends inside the
    bracket (a subcritical onset) and the claim stands.
    """
    lo, hi = cnt.bracket()
    if not (lo > 0 and hi in answers and lo in answers):
        return ""
    ms = dict(cnt.points)
    e_lo, e_hi = cnt.errors.get(lo, 0.0), cnt.errors.get(hi, 0.0)
    # the slope below the bracket, from the holding runs only (``local_slope`` may reach
    # the separating end, whose jump would hide itself), at least the secant from A0 = 0
    fit = cnt.fitted_slope(lo)
    slope = max(1.0 - ms[lo], fit) if fit > 0 else 1.0 - ms[lo]
    smooth = slope * math.log(hi / lo)
    jump = ms[lo] - ms[hi] - e_lo - e_hi
    if not jump > max(JUMP_MIN, JUMP_FACTOR * smooth):
        return ""
    alt = mdl.restarted(answers[lo])
    if alt is None:
        return ""
    ans = alt.evaluate(column, Drive(hi, omega), criterion)
    cnt.count(ans.cost, ans.stable)
    g_lo, g_hi = (a * omega**2 / column.gravity for a in (lo, hi))
    if ans.stable and ans.margin > ans.error_bound:
        return (f"the margin jumps from {ms[lo]:+.3g} at Gamma = {g_lo:.6g} to {ms[hi]:+.3g} "
                f"at {g_hi:.6g}, and started from the state the run at {g_lo:.6g} settled "
                f"in (a slow ramp) the column holds at {g_hi:.6g} (margin {ans.margin:+.3g} "
                f"+- {ans.error_bound:.2g}): the separated state was reached from the runs' "
                f"start and coexists with a holding one, so this onset depends on the start "
                f"(the periodic model answers for the small-amplitude orbit)")
    return ""


def _discretisation_error(mdl: Model, cnt: _Counter, answers: dict, column: Column,
                          omega: float, criterion: str) -> tuple[float, Model | None, str]:
    """(relative error of Gamma_c from the model's discretisation, the refined model or
    None, what was measured).

    Both ends of the closed bracket are evaluated again by ``mdl.refined`` (the
    time-domain model: half the step). At each, the margins' change beyond the two runs'
    margin errors, times ``DISCRETISATION_FACTOR``, is the coarse margin's discretisation
    error; over the margin's local slope in ln A0 (``_Counter.local_slope``) it is the
    error of Gamma_c; the larger of the two is returned. The time-domain error bound
    otherwise counts the transient only: on N = 10, beta = 30 m²/s, 120 rad/s (the margin
    falls only 0.16 per unit ln Gamma there) a search at rtol 1e-4 said converged 1.6e-4
    below the periodic model's onset; with one halving it came within 4.8e-5.

    Both ends, because the step error need not be smooth in Gamma: on an overdamped column
    (N = 24, L = 0.056 m, kappa = 7091 m²/s², beta = 317 m²/s, 131.5 rad/s) the upper
    contacts all unload together near Gamma = 1, the implicit (imex) step at dt lambda ~
    500 lets one of them dip below zero for a step (clamped) at some drives and not at
    others, and the top force margin at the default step jumps by up to 1e-2 between
    Gamma's 1e-4 apart
    (+4.15e-4 at 0.9966, correct to 3e-6; -2.09e-4 at 0.9968, where the orbit and dt / 8
    give +2.175e-4). Checking only the end nearest the onset (the holding one, clean)
    passed a search 4.2e-4 below the periodic onset with a bound of 9.5e-5.
    """
    lo, hi = cnt.bracket()
    ends = [a for a in (lo, hi) if a in answers]
    if not ends:
        return 0.0, None, ""
    slope = cnt.local_slope(lo, hi)
    worst: tuple[float, Model | None, str] = (0.0, None, "")
    for a in ends:
        coarse = answers[a]
        fine = mdl.refined(coarse)
        if fine is None:
            return 0.0, None, ""
        ans = fine.evaluate(column, Drive(a, omega), criterion)
        cnt.count(ans.cost, ans.stable)
        gam = a * omega**2 / column.gravity
        if not (ans.stable and math.isfinite(ans.margin) and math.isfinite(ans.error_bound)):
            return math.inf, fine, (f"refined ({fine!r}), the run at Gamma = {gam:.6g} did "
                                    f"not converge: {ans.message}")
        change = abs(ans.margin - coarse.margin)
        excess = max(0.0, change - coarse.error_bound - ans.error_bound)
        disc = DISCRETISATION_FACTOR * excess / slope if slope > 0 else math.inf
        if worst[1] is None or disc > worst[0]:
            worst = (disc, fine, f"refined ({fine!r}), the margin at Gamma = {gam:.6g} "
                                 f"moved by {change:.2g} (margin errors "
                                 f"{coarse.error_bound:.2g}, {ans.error_bound:.2g})")
    return worst


def _refined_search(fine: Model, cnt: _Counter, column: Column, omega: float, *,
                    rtol: float, criterion: str, search: str, progress: bool,
                    max_gamma: float, t0: float, refinements: int, width: float,
                    note: str) -> CriticalResult:
    """The search again with the refined model, in a bracket around the coarse one
    (widened by twice its width and discretisation error; from the linear guess if that
    holds no sign change), its runs booked with the coarse search's."""
    lo, hi = cnt.bracket()
    gam = omega**2 / column.gravity
    grow = 2.0 * width
    near = (max(lo, 0.0) * gam * max(0.0, 1.0 - grow), hi * gam * (1.0 + grow))
    def again(bracket):
        return _search(fine, column, omega, rtol=rtol, criterion=criterion, search=search,
                       progress=progress, max_gamma=max_gamma, bracket=bracket, t0=t0,
                       refinements=refinements - 1)

    sub = again(near)
    n_extra, t_extra = cnt.n, cnt.sim_time
    if not math.isfinite(sub.error_bound) and "holds no sign change" in sub.message:
        n_extra += sub.n_simulations
        t_extra += sub.simulated_time
        sub = again(None)
    return replace(sub, n_simulations=sub.n_simulations + n_extra,
                   n_evaluations=sub.n_evaluations + n_extra,
                   simulated_time=sub.simulated_time + t_extra,
                   wall_time=time.perf_counter() - t0,
                   message=f"{sub.message} (the step halved: {note})",
                   refined_model=sub.refined_model or fine)


def _undamped_note(column: Column, omega: float) -> str:
    """What to say about a search on an undamped column (and near which resonance)."""
    note = ("no damping (beta = 0): transients never decay, so the simulated onset depends "
            "on the run's start and length")
    w_k = eigenfrequencies(column)
    k = int(np.argmin(np.abs(w_k - omega)))
    dist = abs(omega / w_k[k] - 1.0)
    with np.errstate(all="ignore"):
        lin = float(1.0 / np.abs(linear_response(column, omega)))
    if lin < 1e-2:
        note = (f"omega = {omega:.8g} rad/s is {dist:.1e} from the undamped resonance "
                f"w_{k + 1} = {w_k[k]:.8g} rad/s (linear threshold {lin:.2g}): no steady "
                f"state there; " + note)
    return note


def _from_threshold(thr, t0: float, max_gamma: float) -> CriticalResult:
    """A model's direct threshold as a result; converged only within max_gamma."""
    res = CriticalResult(
        gamma=thr.gamma, amplitude=thr.amplitude, bracket=thr.bracket, n_simulations=0,
        simulated_time=0.0, wall_time=time.perf_counter() - t0, converged=thr.converged,
        model=thr.model, criterion=thr.criterion, error_bound=thr.error_bound,
        search="none", omega=thr.omega, message=thr.message,
        n_evaluations=thr.evaluations, detail=thr.detail)
    if res.converged and not res.gamma <= max_gamma:
        # not an estimate of the onset where the search would give up too
        res = replace(res, converged=False, message=(
            f"{res.model} model: Gamma = {res.gamma:.3g} is beyond max_gamma = "
            f"{max_gamma:g}: not an estimate of the onset"))
    return res


def amplitude_scale(omega: float, gravity: float, where: str = "") -> float:
    """A0 per unit Gamma, g / omega² (m); ValueError (prefixed by ``where``) where it is
    not a representable, positive float: every search over Gamma needs it."""
    w2 = omega * omega
    amp_of = gravity / w2 if w2 > 0.0 else math.inf
    if not (math.isfinite(amp_of) and amp_of > 0.0):
        raise ValueError(f"{where}omega = {show(omega)} rad/s: g / omega² = {show(amp_of)} m "
                         "is not a representable amplitude scale")
    return amp_of


def _check_search_arguments(column, rtol, criterion, search, max_gamma,
                            check_discretisation) -> tuple[float, float]:
    """The checks ``critical_froude`` and ``critical_curve`` share; (rtol, max_gamma)."""
    check_instance("column", column, Column)
    rtol = check_rtol(rtol)
    check_criterion(criterion)
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    check_bool("check_discretisation", check_discretisation)
    return rtol, check_positive("max_gamma", max_gamma)


def critical_froude(column: Column, omega: float, *, rtol: float = 1e-3,
                    criterion: str = "geometric", model: Any = "auto",
                    search: str = "brent", progress: bool = False, max_gamma: float = 20.0,
                    bracket: tuple[float, float] | None = None,
                    sim_options: dict | None = None,
                    model_options: dict | None = None,
                    check_discretisation: bool = True) -> CriticalResult:
    """The critical Froude number Gamma_c at drive frequency ``omega``.

    Parameters
    ----------
    column : Column
    omega : float
        Drive angular frequency in rad/s (> 0).
    rtol : float
        Relative tolerance of Gamma_c, in [1e-12, 1): the bracket width of a search, the
        truncation tolerance of the periodic model, and for ``auto`` the bound a cheaper
        model must meet.
    criterion : {"geometric", "force"}
        Separation criterion (see ``shakenv.simulate``).
    model : str, Model subclass or instance
        A name of ``shakenv.models.MODELS`` ("continuum", "linear", "periodic",
        "timedomain" (alias "nonlinear"), "curve", "auto", the default), or a model.
    search : {"brent", "bisect"}
        The search for models without a direct threshold (the time-domain model).
    progress : bool
        Show a progress bar of the search's model runs.
    max_gamma : float
        A search gives up (converged=False) if nothing separates below this Froude number.
    bracket : (float, float), optional
        A starting bracket (Gamma-, Gamma+) for the search instead of the secant bracketing
        from the linear model's guess (the paper's procedure starts from a coarse bracket).
        Both ends are run; if they do not bracket a separation the result says so.
    sim_options : dict, optional
        Options of the time-domain model (``shakenv.simulate``'s periods, method, dt,
        start, transient, max_bead_steps, margin_tol; default margin_tol
        ``MARGIN_TOL_PER_RTOL`` rtol), also when ``auto`` falls back on it; unknown keys
        raise ValueError. Where the margin falls slowly through zero and runs' verdicts
        stay within their errors, a search tightens margin_tol by the margin's slope
        (``_tighten``, docs/physics.md 5.9).
    model_options : dict, optional
        Options of the model itself (e.g. ``{"harmonics": 32}`` for "periodic").
    check_discretisation : bool
        A search (the time-domain model) runs both bracket ends again at half the step
        and counts the larger margin change in ``error_bound``
        (``CriticalResult.discretisation_error``); where that misses rtol it searches
        again at half the step (at most ``MAX_REFINEMENTS`` times). False skips the check:
        two runs fewer, but the error bound then counts the transient only (on a weakly
        damped short column, N = 10, beta = 30 m²/s, 120 rad/s, such a search at rtol
        1e-4 said converged 1.6e-4 below the periodic model's onset). The check of a
        margin that jumps across the bracket (``_start_dependence``: the separating end
        run again from the holding end's settled state) runs either way.

    Returns
    -------
    CriticalResult
        ``model`` says which model answered. A search is ``converged`` only if its error
        bound is below rtol, every run was stable, the runs at the bracket ends judged their
        margins well enough for it (their ``SimResult.margin_error``) and every run below
        the bracket holds beyond its margin error; ``message`` says which condition failed.
        A search in a multistable or chaotic regime (beads flying, Gamma >~ 1) finds a sign
        change of the margin; where runs below it do not converge it says so, but it cannot
        rule out separating windows it never probed.
    """
    omega = check_positive("omega", omega, unit="rad/s")
    rtol, max_gamma = _check_search_arguments(column, rtol, criterion, search, max_gamma,
                                              check_discretisation)
    amplitude_scale(omega, column.gravity)
    mdl = _model(model, model_options, sim_options, rtol)
    t0 = time.perf_counter()
    cands = mdl.threshold_candidates(column, omega, criterion, rtol)
    tried: list[str] = []
    res = None
    for cand in cands:
        if cand.supports(column, omega, criterion) is not None and cand is not cands[-1]:
            continue
        cand.require(column, omega, criterion)
        thr = cand.threshold(column, omega, criterion, rtol)
        if thr is None:
            res = _search(cand, column, omega, rtol=rtol, criterion=criterion, search=search,
                          progress=progress, max_gamma=max_gamma, bracket=bracket, t0=t0,
                          refinements=MAX_REFINEMENTS if check_discretisation else -1)
        else:
            res = _from_threshold(thr, t0, max_gamma)
        if res.converged:
            break
        tried.append(f"{cand.name}: {res.message}")
    assert res is not None
    if cands != [mdl]:  # a policy (auto) chose: say which model answered and why
        failed = tried[:-1] if not res.converged else tried
        why = (f"{mdl.name}: {res.model} answered (its a-priori bound "
               f"{cand.error_bound(column, omega, criterion, rtol):.2g}, rtol {rtol:g})")
        if failed:
            why += "; not converged before it: " + "; ".join(failed)
        res = replace(res, message=f"{why}; {res.message}")
    return res


#: the keyword arguments of ``critical_froude`` that ``critical_curve`` passes on
_CURVE_KEYWORDS = ("rtol", "criterion", "model", "search", "max_gamma", "bracket",
                   "sim_options", "model_options", "check_discretisation")


def critical_curve(column: Column, omegas: Sequence[float], *, workers: int | None = None,
                   progress: bool = True, **kw) -> list[CriticalResult]:
    """``critical_froude`` over many frequencies, with a progress bar.

    Where the model (or ``auto``'s choice) solves its thresholds directly and can continue
    them (``Model.threshold_curve``: the periodic model), the frequencies are swept in
    order in runs of consecutive frequencies, each onset warm-started from its
    neighbour, the runs on ``workers`` forked processes (Linux; the curve does not depend
    on their number); points that do not converge there are redone by
    ``critical_froude``. Otherwise the searches are independent and run in a thread pool
    (the numba kernel releases the GIL), ``workers`` threads. ``workers`` defaults to the
    number of cores. Keyword arguments go to ``critical_froude``. Results are in the
    order of ``omegas``.
    """
    om = np.atleast_1d(check_omega(omegas, allow_zero=False, name="omegas")).astype(float)
    if om.ndim != 1:
        raise ValueError(f"omegas must be a 1-d sequence of frequencies (rad/s), got an "
                         f"array of shape {om.shape}")
    kw.pop("progress", None)
    unknown = set(kw) - set(_CURVE_KEYWORDS)
    if unknown:
        raise TypeError(f"critical_curve got unknown keyword argument(s) "
                        f"{', '.join(sorted(unknown))}; allowed: "
                        f"{', '.join(_CURVE_KEYWORDS)} (those of critical_froude)")
    defaults = {k: p.default for k, p in inspect.signature(critical_froude).parameters.items()
                if k in _CURVE_KEYWORDS}
    args = {**defaults, **kw}
    rtol, max_gamma = _check_search_arguments(column, args["rtol"], args["criterion"],
                                              args["search"], args["max_gamma"],
                                              args["check_discretisation"])
    criterion = args["criterion"]
    out: list[CriticalResult | None] = [None] * om.size
    mdl = _model(args["model"], args["model_options"], args["sim_options"], rtol)
    bar = progress_bar(total=om.size, desc="critical curve", unit="omega", enabled=progress)
    workers = available_cores() if workers is None else check_int(
        "workers", workers, minimum=1, what="processes or threads for the curve")
    curve = mdl.threshold_curve(column, om, criterion, rtol, progress=bar, workers=workers)
    if curve is not None:
        t_share = 0.0
        for i, thr in enumerate(curve):
            if thr is not None and thr.converged:
                out[i] = _from_threshold(thr, time.perf_counter() - thr.wall_time, max_gamma)
                t_share += thr.wall_time
    todo = [i for i, r in enumerate(out) if r is None]
    if todo:
        kw2 = {**kw, "model": mdl}
        kw2.pop("model_options", None)
        kw2.pop("sim_options", None)
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(critical_froude, column, float(om[i]), **kw2): i for i in todo}
            for f in as_completed(futs):
                out[futs[f]] = f.result()
                if curve is None:
                    bar.update(1)
    bar.close()
    return out  # type: ignore[return-value]
