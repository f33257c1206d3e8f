"""The critical drive: the smallest Froude number at which the top bead separates.

``critical_froude`` answers one frequency with one of three models:

* ``"nonlinear"``: time integration (``shakenv.simulate``) inside a search on A0:
  ``search="bisect"`` is the paper's procedure (an upper bound with separation, a lower
  bound without, halving until (A+ - A-) / A+ < rtol); ``search="brent"`` (default) finds
  the root of the signed, continuous separation margin with scipy's brentq and then
  closes a sign-change bracket of the same relative width: same tolerance, far fewer runs.
* ``"linear"``: the discrete linear model, no time integration: Gamma = 1 / |W_N|, the
  drive at which the top bead's acceleration amplitude reaches g (``linear_threshold``).
* ``"continuum"``: the paper's theory, Gamma = R^{-1}(w).

``model="auto"`` answers with the cheapest model whose error bound meets ``rtol`` and says
which model answered and with what bound (see ``model_error_bounds``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from analysis.progress import progress_bar
from shakenv import Column, Drive, linear_response, simulate
from shakenv.column import ParameterTypeError, check_positive, show
from shakenv.continuum import inverse_response as continuum_inverse_response
from shakenv.linear import check_omega, eigenfrequencies
from shakenv.simulate import check_options

__all__ = ["CriticalResult", "critical_froude", "critical_curve", "linear_threshold",
           "model_error_bounds", "MODELS", "SEARCHES"]

MODELS = ("nonlinear", "linear", "continuum", "auto")
SEARCHES = ("brent", "bisect")
_SIM_OPTIONS = {"periods", "method", "dt", "start", "transient", "max_bead_steps",
                "margin_tol"}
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


@dataclass(frozen=True)
class CriticalResult:
    """The critical drive at one frequency.

    Attributes
    ----------
    gamma : float
        Critical Froude number Gamma_c = A0 w0² / g (dimensionless).
    amplitude : float
        Critical amplitude A0 in m.
    bracket : (float, float)
        (A-, A+) in m: no separation at A-, separation at A+ (nonlinear model); for the
        linear and continuum models both equal ``amplitude``.
    n_simulations : int
        Time integrations run (0 for linear and continuum).
    simulated_time : float
        Physical time integrated, summed over the runs (s).
    wall_time : float
        Wall-clock time of the whole search (s).
    converged : bool
        Nonlinear model: the error bound is below rtol, every run was stable and converged
        where it mattered (see ``critical_froude``). Linear and continuum: the answer is
        finite and at most max_gamma (``error_bound`` says how good it is).
    model : str
        The model that answered ("nonlinear", "linear" or "continuum").
    criterion : str
        "geometric" or "force".
    error_bound : float
        Relative error bound of ``gamma``: the bracket width (A+ - A-) / A+ for the
        nonlinear model (the model's own threshold lies inside), widened where a bracket
        end's margin is uncertain by its margin error over the margin's slope; the derived
        bound of ``model_error_bounds`` against the nonlinear onset for linear and
        continuum.
    search : str
        "brent", "bisect" or "none".
    omega : float
        Drive angular frequency (rad/s).
    message : str
        How the search ended.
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

    @property
    def gamma_bracket(self) -> tuple[float, float]:
        """(Gamma-, Gamma+) of the bracket."""
        f = self.gamma / self.amplitude if self.amplitude > 0 else 0.0
        return (self.bracket[0] * f, self.bracket[1] * f)


def linear_threshold(column: Column, omega):
    """Critical Froude number of the discrete linear model: 1 / |W_N| (dimensionless).

    The drive at which the top bead's acceleration amplitude reaches g, i.e. where the
    top Hertz contact unloads. The linear model has only this threshold: linearised, the
    top overlap would reach zero only at 1.5 times that drive, an artefact of linearising
    xi^{3/2} about a point where it vanishes (in the nonlinear column the force and the
    geometric criteria differ by ~1 %). Both criteria therefore share it; the geometric
    one carries the larger error bound (``model_error_bounds``).
    """
    om = check_omega(omega, allow_zero=False)
    with np.errstate(divide="ignore", over="ignore"):
        val = 1.0 / np.abs(linear_response(column, om))
    return float(val) if np.ndim(val) == 0 else val


def _hertz_deviation(strain: np.ndarray) -> np.ndarray:
    """max over |e| <= strain of |(1+e)^{3/2} - 1 - 3e/2| / (3 strain / 2): the relative
    deviation of the Hertz force from its linearisation over the visited strain range.
    The worst e is -strain (compression release is the most nonlinear; open contact: 0)."""
    e = np.minimum(strain, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        lo = np.abs(np.maximum(1.0 - e, 0.0) ** 1.5 - 1.0 + 1.5 * e)
        hi = np.abs((1.0 + strain) ** 1.5 - 1.0 - 1.5 * strain)
        out = np.maximum(lo, hi) / (1.5 * np.maximum(strain, 1e-300))
    return np.where(np.isfinite(out), out, np.inf)


def model_error_bounds(column: Column, omega: float, criterion: str = "geometric"
                       ) -> dict[str, float]:
    """Relative error bounds of the linear and continuum answers against the nonlinear onset.

    Derivation (first order in the nonlinearity). At the linear threshold drive, contact k
    oscillates with strain amplitude eps_k = A0 |W_k - W_{k+1}| / Xi_k. Over that range the
    Hertz force deviates from its linearisation by at most delta = max_k
    ``_hertz_deviation(eps_k)`` relative to the linear force swing, i.e. the column acts as
    one whose stiffnesses are off by up to delta. A relative stiffness change delta moves
    every frequency by delta/2, so it changes the threshold by at most
    delta (1 + |d ln Gamma_lin / d ln w| / 2): the first term for the forces, the second
    for the shifted response curve (the slope is large near a resonance).
    The continuum answer adds its exact distance to the discrete linear model, and for
    the geometric criterion the distance between the linear force and geometric thresholds.

    Both bounds are estimates of the size of the neglected physics, not rigorous
    inequalities; ``tests/test_critical.py`` checks them against simulated onsets.
    """
    omega = float(check_omega(omega, allow_zero=False))
    g_lin = linear_threshold(column, omega)
    unknown = {"linear": math.inf, "continuum": math.inf, "max_strain": math.inf,
               "hertz_deviation": math.inf, "log_slope": math.inf}
    if not (math.isfinite(g_lin) and g_lin > 0.0):
        return unknown  # an undamped resonance (0) or no response at all (inf): no bound
    with np.errstate(all="ignore"):
        amp = g_lin * (column.gravity / omega / omega)
        full = linear_response(column, omega, full=True)
        strain = amp * np.abs(full[:-1] - full[1:]) / column.static_compressions
        delta = float(np.max(_hertz_deviation(strain)))
        h = 1e-4
        slope = abs(math.log(linear_threshold(column, omega * (1 + h))
                             / linear_threshold(column, omega * (1 - h)))) / (2 * h)
        lin = delta * (1.0 + 0.5 * slope)
        if criterion == "geometric":
            # the top overlap must open, not only unload: the contact's strain swing goes
            # from ~1/3 of Xi_top in the linearised picture to 1 (a full Hertz deviation)
            lin += float(_hertz_deviation(np.array([1.0]))[0])
        cont = continuum_inverse_response(column, omega)
        cont_extra = abs(cont - g_lin) / g_lin
    out = {"linear": lin, "continuum": lin + cont_extra, "max_strain": float(np.max(strain)),
           "hertz_deviation": delta, "log_slope": slope}
    if not all(math.isfinite(v) for v in out.values()):
        return unknown
    return out


def _check_options(sim_options: dict | None) -> dict:
    """Names, types and ranges of the simulate options, checked before any run."""
    return check_options(sim_options, where="simulation option",
                         allowed=tuple(sorted(_SIM_OPTIONS)))


class _BracketClosed(Exception):
    """Raised inside the root finder once the evaluated points bracket the root to rtol."""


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
        self.n += 1
        self.sim_time += float(sim_time)
        self.all_stable &= bool(stable)
        self.points.append((amp, m))
        self.errors[amp] = err if math.isfinite(err) else math.inf
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(gamma=f"{amp * self.omega**2 / self.gravity:.5g}")
        return m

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
        slope = self._slope(lo, hi)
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


def critical_froude(column: Column, omega: float, *, rtol: float = 1e-3,
                    criterion: str = "geometric", model: str = "nonlinear",
                    search: str = "brent", progress: bool = False, max_gamma: float = 20.0,
                    bracket: tuple[float, float] | None = None,
                    sim_options: dict | None = None,
                    margin_function: Callable[[float], tuple] | None = None
                    ) -> CriticalResult:
    """The critical Froude number Gamma_c at drive frequency ``omega``.

    Parameters
    ----------
    column : Column
    omega : float
        Drive angular frequency in rad/s (> 0).
    rtol : float
        Relative tolerance: the search stops once its error bound (the bracket's relative
        width (A+ - A-) / A+, widened where a bracket end's margin is uncertain) is below
        rtol; for ``auto`` the error bound a cheaper model must meet. In (0, 1).
    criterion : {"geometric", "force"}
        Separation criterion (see ``shakenv.simulate``).
    model : {"nonlinear", "linear", "continuum", "auto"}
    search : {"brent", "bisect"}
        Search on the nonlinear model (ignored by the others).
    progress : bool
        Show a progress bar of the simulations.
    max_gamma : float
        Give up (converged=False) if no separation is found below this Froude number.
    bracket : (float, float), optional
        A starting bracket (Gamma-, Gamma+) instead of the secant bracketing from the
        linear model's guess (the paper's procedure starts from a coarse bracket). Both
        ends are simulated; if they do not bracket a separation the result says so.
    sim_options : dict, optional
        Passed to ``shakenv.simulate`` (periods, method, dt, start, transient,
        max_bead_steps, margin_tol; default margin_tol ``MARGIN_TOL_PER_RTOL`` rtol);
        unknown keys raise ValueError.
    margin_function : callable, optional
        ``amplitude (m) -> (margin, simulated time (s), stable[, margin error])`` replacing
        ``shakenv.simulate`` in the nonlinear search (the benchmarks search with scipy's
        integrators through it). Its margin must follow ``SimResult.margin``'s convention;
        without a margin error the caller vouches for its margins (error 0).

    Returns
    -------
    CriticalResult
        ``converged`` is True only if the error bound is below rtol, every run was stable,
        the runs at the bracket ends judged their margins well enough for it (their
        ``SimResult.margin_error``) and every run below the bracket holds beyond its margin
        error; ``message`` says which condition failed. For ``model="linear"`` or
        ``"continuum"`` it is True unless Gamma is beyond ``max_gamma`` (where the
        nonlinear search gives up too) or not finite: the value is exact for that model,
        ``error_bound`` (``model_error_bounds``) says how far it may be from the nonlinear
        onset. A search in a multistable or chaotic regime
        (beads flying, Gamma >~ 1) finds a sign change of the margin; where runs below it
        do not converge it says so, but it cannot rule out separating windows it never
        probed.
    """
    if not isinstance(column, Column):
        raise ParameterTypeError(f"column must be a shakenv.Column, got "
                                 f"{type(column).__name__}")
    omega = check_positive("omega", omega, unit="rad/s")
    rtol = check_positive("rtol", rtol)
    if rtol >= 1:
        raise ValueError(f"rtol must lie in (0, 1), got {show(rtol)}")
    if criterion not in ("geometric", "force"):
        raise ValueError(f"criterion must be 'geometric' or 'force', got {criterion!r}")
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    max_gamma = check_positive("max_gamma", max_gamma)
    opts = _check_options(sim_options)
    opts.setdefault("margin_tol", MARGIN_TOL_PER_RTOL * rtol)
    t0 = time.perf_counter()
    g = column.gravity
    w2 = omega * omega
    amp_of = g / w2 if w2 > 0.0 else math.inf  # A0 per unit Gamma, m
    if not (math.isfinite(amp_of) and amp_of > 0.0):
        raise ValueError(f"omega = {omega!r} rad/s: g / omega² = {amp_of!r} m is not a "
                         "representable amplitude scale")

    if model in ("auto", "linear", "continuum"):
        bounds = model_error_bounds(column, omega, criterion)
        chosen = model
        if model == "auto":
            chosen = next((m for m in ("continuum", "linear") if bounds[m] <= rtol),
                          "nonlinear")
        if chosen != "nonlinear":
            gam = (continuum_inverse_response(column, omega) if chosen == "continuum"
                   else linear_threshold(column, omega))
            amp = gam * amp_of
            bound = bounds[chosen]
            # the model's value is exact for the model; not "converged" where the nonlinear
            # search would give up too (beyond max_gamma) or where it is not a number
            ok = bool(math.isfinite(amp) and gam <= max_gamma and math.isfinite(bound))
            if model == "auto":
                why = f"auto: {chosen} model, bound {bound:.2g} <= rtol {rtol:g}"
            elif not ok:
                why = (f"{chosen} model: Gamma = {gam:.3g} is beyond max_gamma = {max_gamma:g} "
                       f"(bound {bound:.2g}): not an estimate of the onset")
            else:
                why = (f"{chosen} model, bound {bound:.2g} against the nonlinear onset"
                       + (f" (above rtol {rtol:g})" if bound > rtol else ""))
            return CriticalResult(gamma=gam, amplitude=amp, bracket=(amp, amp),
                                  n_simulations=0, simulated_time=0.0,
                                  wall_time=time.perf_counter() - t0, converged=ok,
                                  model=chosen, criterion=criterion,
                                  error_bound=bound, search="none", omega=omega,
                                  message=why)

    bar = progress_bar(desc=f"Gamma_c at {omega:g} rad/s", unit="sim", leave=False,
                       enabled=progress)
    try:
        if margin_function is None:
            def margin_function(amp: float) -> tuple:
                res = simulate(column, Drive(amp, omega), criterion=criterion, **opts)
                note = "" if res.converged else res.convergence
                return (res.margin, res.n_steps * res.dt, res.stable, res.margin_error, note)

        cnt = _Counter(margin_function, omega, g, bar)
        with np.errstate(all="ignore"):
            guess = linear_threshold(column, omega) * amp_of
        amp_max = max_gamma * amp_of
        if bracket is not None:
            b_lo, b_hi = (check_positive("bracket", b, allow_zero=True) for b in bracket)
            if not b_lo < b_hi:
                raise ValueError(f"bracket must be (Gamma-, Gamma+) with Gamma- < Gamma+, "
                                 f"got {tuple(show(b) for b in bracket)}")
            a_lo, a_hi = b_lo * amp_of, b_hi * amp_of
            ok = (a_lo == 0 or cnt.margin(a_lo) >= 0) and cnt.margin(a_hi) < 0
            br = (a_lo, a_hi) if ok else None
        else:
            br = _initial_bracket(cnt, min(guess, amp_max) if math.isfinite(guess) else 0.0,
                                  amp_max, amp_flying=amp_of)
        if br is None:
            return CriticalResult(
                gamma=max_gamma, amplitude=amp_max,
                bracket=cnt.bracket(), n_simulations=cnt.n, simulated_time=cnt.sim_time,
                wall_time=time.perf_counter() - t0, converged=False, model="nonlinear",
                criterion=criterion, error_bound=math.inf, search=search, omega=omega,
                message=f"no separation up to Gamma = max_gamma = {max_gamma:g}"
                if bracket is None else f"the bracket {bracket!r} holds no sign change")
        lo, hi = br
        if search == "bisect":
            while (hi - lo) / hi >= rtol:
                mid = 0.5 * (lo + hi)
                if cnt.margin(mid) < 0:
                    hi = mid
                else:
                    lo = mid
            root = 0.5 * (lo + hi)
        else:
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
            step = 0.4 * rtol * root
            for _ in range(8):
                lo, hi = cnt.bracket()
                if cnt.error_bound()[0] < rtol or (hi - lo) / hi < 0.1 * rtol:
                    break
                # probe just beside the root estimate, on the side where the bracket is wide
                a = root - step if root - lo > hi - root else root + step
                cnt.margin(min(max(a, lo), hi))
                step *= 2
            lo, hi = cnt.bracket()
            root = min(max(root, lo), hi)
    finally:
        if bar is not None:
            bar.close()
    bound, width, why = cnt.error_bound()
    converged = bool(bound < rtol and cnt.all_stable)
    if converged:
        msg = "converged"
    elif not cnt.all_stable:
        msg = "an unstable run"
    elif why:
        msg = f"not converged: {why}"
    else:
        msg = f"not converged: bracket width {width:.2g} >= rtol {rtol:g}"
    notes = [cnt.notes[a] for a in (lo, hi) if a in cnt.notes]
    if not converged and notes and not why.startswith("the run at"):
        msg += f" (bracket end: {notes[0]})"
    if not converged and column.beta == 0.0:
        msg += "; " + _undamped_note(column, omega)
    return CriticalResult(gamma=root / amp_of, amplitude=root, bracket=(lo, hi),
                          n_simulations=cnt.n, simulated_time=cnt.sim_time,
                          wall_time=time.perf_counter() - t0, converged=converged,
                          model="nonlinear", criterion=criterion,
                          error_bound=bound,
                          search=search, omega=omega, message=msg)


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


def critical_curve(column: Column, omegas: Sequence[float], *, workers: int | None = None,
                   progress: bool = True, **kw) -> list[CriticalResult]:
    """``critical_froude`` over many frequencies, on all cores, with a progress bar.

    The searches are independent; they run in a thread pool (the numba kernel releases the
    GIL), ``workers`` threads (default: the number of cores). Keyword arguments go to
    ``critical_froude``.
    """
    om = np.atleast_1d(check_omega(omegas, allow_zero=False))
    if workers is None:
        import os

        workers = max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else (os.cpu_count() or 1))
    kw.pop("progress", None)
    out: list[CriticalResult | None] = [None] * om.size
    bar = progress_bar(total=om.size, desc="critical curve", unit="omega", enabled=progress)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futs = {pool.submit(critical_froude, column, float(w), **kw): i
                for i, w in enumerate(om)}
        from concurrent.futures import as_completed

        for f in as_completed(futs):
            out[futs[f]] = f.result()
            bar.update(1)
    bar.close()
    return out  # type: ignore[return-value]
