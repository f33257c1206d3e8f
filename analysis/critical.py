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

import math
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import brentq
from tqdm.auto import tqdm

from shakenv import Column, Drive
from shakenv.column import check_positive
from shakenv.linear import check_omega
from shakenv.models import MODELS, Model, get_model
from shakenv.models.base import check_criterion
from shakenv.models.bounds import hertz_deviation as _hertz_deviation  # noqa: F401
from shakenv.models.bounds import linear_threshold, model_error_bounds
from shakenv.models.timedomain import SIM_OPTIONS

__all__ = ["CriticalResult", "critical_froude", "critical_curve", "linear_threshold",
           "model_error_bounds", "MODELS", "SEARCHES", "check_sim_options"]

SEARCHES = ("brent", "bisect")
SECANT_OVERSHOOT = 0.02  # relative overshoot of the bracketing secant steps
SECANT_MIN_STEP = 0.01  # smallest bracketing step, relative to the amplitude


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
        Time integrations run (0 for the closed forms and the periodic model).
    simulated_time : float
        Physical time integrated, summed over the runs (s).
    wall_time : float
        Wall-clock time of the whole search (s).
    converged : bool
        The bracket met rtol and every run was stable.
    model : str
        The model that answered ("timedomain", "periodic", "linear", "continuum", or
        the name of a user's model class).
    criterion : str
        "geometric" or "force".
    error_bound : float
        Relative error bound of ``gamma``: the bracket width (A+ - A-) / A+ for the
        nonlinear model (the model's own threshold lies inside), the derived bound of
        ``model_error_bounds`` against the nonlinear onset for linear and continuum.
    search : str
        "brent", "bisect" or "none".
    omega : float
        Drive angular frequency (rad/s).
    message : str
        How the search ended (with ``auto``: which model answered and why).
    n_evaluations : int
        Model evaluations: time integrations of a search, or 1 for a direct threshold.
    detail : object
        The model's own threshold result (``shakenv.periodic.OnsetOrbit``) or None.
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

    @property
    def gamma_bracket(self) -> tuple[float, float]:
        """(Gamma-, Gamma+) of the bracket."""
        f = self.gamma / self.amplitude if self.amplitude > 0 else 0.0
        return (self.bracket[0] * f, self.bracket[1] * f)


def check_sim_options(sim_options: dict | None) -> dict:
    """The time-domain options of a search (keys of ``SIM_OPTIONS``); unknown keys raise."""
    opts = dict(sim_options or {})
    unknown = set(opts) - set(SIM_OPTIONS)
    if unknown:
        raise ValueError(f"unknown simulation option(s) {sorted(unknown)}; allowed: "
                         f"{sorted(SIM_OPTIONS)}")
    return opts


class _BracketClosed(Exception):
    """Raised inside the root finder once the evaluated points bracket the root to rtol."""


class _Counter:
    """Evaluates the margin for one search and keeps the bookkeeping.

    ``run(amplitude) -> (margin, simulated_time, stable)`` does one integration.
    """

    def __init__(self, run, omega: float, gravity: float, bar):
        self.run, self.omega, self.gravity, self.bar = run, omega, gravity, bar
        self.n = 0
        self.sim_time = 0.0
        self.all_stable = True
        self.points: list[tuple[float, float]] = []  # (amplitude, margin)

    def margin(self, amp: float) -> float:
        for a, m in self.points:  # scipy re-evaluates the bracket ends: never twice
            if a == amp:
                return m
        m, sim_time, stable = self.run(amp)
        self.n += 1
        self.sim_time += sim_time
        self.all_stable &= bool(stable)
        self.points.append((amp, m))
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(gamma=f"{amp * self.omega**2 / self.gravity:.5g}")
        return m

    def bracket(self) -> tuple[float, float]:
        """Tightest (A-, A+) among the evaluated points (margin >= 0 at A-, < 0 at A+)."""
        lo = max((a for a, m in self.points if m >= 0), default=math.nan)
        hi = min((a for a, m in self.points if m < 0), default=math.nan)
        return lo, hi


def _initial_bracket(cnt: _Counter, guess: float, amp_max: float) -> tuple[float, float] | None:
    """A sign-change bracket of the margin, grown by secant steps from the linear guess.

    The margin is exactly 1 at A0 = 0 (the static column), a free first point, and close
    to linear in A0 below the threshold; each secant step overshoots by a little so that
    the sign change is usually found by the second simulation.
    """
    a_prev, m_prev = 0.0, 1.0
    a = min(guess, amp_max)
    while True:
        m = cnt.margin(a)
        if m < 0:
            return a_prev, a
        if a >= amp_max:
            return None
        slope = (m - m_prev) / (a - a_prev)
        step = -m / slope * (1.0 + SECANT_OVERSHOOT) if slope < 0 else math.inf
        a_prev, m_prev = a, m
        a = min(a + min(max(step, SECANT_MIN_STEP * a), a), amp_max)


def _model(model, model_options: dict | None, sim_options: dict | None) -> Model:
    """The model of a search; ``sim_options`` configure its time-domain part."""
    opts = dict(model_options or {})
    sim = check_sim_options(sim_options)
    if sim:
        if isinstance(model, Model):
            raise ValueError("sim_options cannot be combined with a model instance; "
                             "configure the instance instead")
        name = model if isinstance(model, str) else getattr(model, "name", "")
        name = {"nonlinear": "timedomain"}.get(name, name)
        if name == "timedomain":
            opts = {**opts, **sim}
        elif name == "auto":
            per = dict(opts.get("model_options") or {})
            per["timedomain"] = {**per.get("timedomain", {}), **sim}
            opts["model_options"] = per
        else:
            raise ValueError(f"sim_options apply to the time-domain model, not to {model!r}")
    return get_model(model, **opts)


def _search(mdl: Model, column: Column, omega: float, *, rtol: float, criterion: str,
            search: str, progress: bool, max_gamma: float,
            bracket: tuple[float, float] | None, t0: float) -> CriticalResult:
    """Bracketing search on the margin of ``mdl.evaluate`` (models without a threshold)."""
    g = column.gravity
    bar = tqdm(desc=f"Gamma_c at {omega:g} rad/s", unit="run", leave=False) if progress else None
    try:
        def run(amp: float) -> tuple[float, float, bool]:
            ans = mdl.evaluate(column, Drive(amp, omega), criterion)
            return ans.margin, ans.cost, ans.converged

        cnt = _Counter(run, omega, g, bar)
        guess = linear_threshold(column, omega) * g / omega**2
        amp_max = max_gamma * g / omega**2
        if bracket is not None:
            b_lo, b_hi = (check_positive("bracket", b, allow_zero=True) for b in bracket)
            if not b_lo < b_hi:
                raise ValueError(f"bracket must be (Gamma-, Gamma+) with Gamma- < Gamma+, "
                                 f"got {bracket!r}")
            a_lo, a_hi = b_lo * g / omega**2, b_hi * g / omega**2
            ok = (a_lo == 0 or cnt.margin(a_lo) >= 0) and cnt.margin(a_hi) < 0
            br = (a_lo, a_hi) if ok else None
        else:
            br = _initial_bracket(cnt, min(guess, amp_max), amp_max)
        if br is None:
            return CriticalResult(
                gamma=max_gamma, amplitude=amp_max,
                bracket=cnt.bracket(), n_simulations=cnt.n, simulated_time=cnt.sim_time,
                wall_time=time.perf_counter() - t0, converged=False, model=mdl.name,
                criterion=criterion, error_bound=math.inf, search=search, omega=omega,
                message=f"no separation up to Gamma = max_gamma = {max_gamma:g}"
                if bracket is None else f"the bracket {bracket!r} holds no sign change",
                n_evaluations=cnt.n)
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
                b_lo, b_hi = cnt.bracket()
                if (b_hi - b_lo) / b_hi < rtol:
                    raise _BracketClosed(a)
                return m

            try:
                root = brentq(f, lo, hi, xtol=0.45 * rtol * max(lo, 0.5 * hi),
                              rtol=4 * np.finfo(float).eps, maxiter=100)
            except _BracketClosed:
                b_lo, b_hi = cnt.bracket()
                # linear interpolation of the margin inside the closed bracket
                m_lo = dict(cnt.points)[b_lo]
                m_hi = dict(cnt.points)[b_hi]
                root = b_lo + (b_hi - b_lo) * m_lo / (m_lo - m_hi)
            step = 0.4 * rtol * root
            for _ in range(8):
                lo, hi = cnt.bracket()
                if (hi - lo) / hi < rtol:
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
    width = (hi - lo) / hi
    converged = bool(width < rtol and cnt.all_stable)
    msg = "converged" if converged else (
        "a run that did not converge" if not cnt.all_stable
        else f"bracket width {width:.2g} >= rtol")
    return CriticalResult(gamma=root * omega**2 / g, amplitude=root, bracket=(lo, hi),
                          n_simulations=cnt.n, simulated_time=cnt.sim_time,
                          wall_time=time.perf_counter() - t0, converged=converged,
                          model=mdl.name, criterion=criterion, error_bound=width,
                          search=search, omega=omega, message=msg, n_evaluations=cnt.n)


def _from_threshold(thr, t0: float) -> CriticalResult:
    return CriticalResult(
        gamma=thr.gamma, amplitude=thr.amplitude, bracket=thr.bracket, n_simulations=0,
        simulated_time=0.0, wall_time=time.perf_counter() - t0, converged=thr.converged,
        model=thr.model, criterion=thr.criterion, error_bound=thr.error_bound,
        search="none", omega=thr.omega, message=thr.message,
        n_evaluations=thr.evaluations, detail=thr.detail)


def critical_froude(column: Column, omega: float, *, rtol: float = 1e-3,
                    criterion: str = "geometric", model: Any = "auto",
                    search: str = "brent", progress: bool = False, max_gamma: float = 20.0,
                    bracket: tuple[float, float] | None = None,
                    sim_options: dict | None = None,
                    model_options: dict | None = None) -> CriticalResult:
    """The critical Froude number Gamma_c at drive frequency ``omega``.

    Parameters
    ----------
    column : Column
    omega : float
        Drive angular frequency in rad/s (> 0).
    rtol : float
        Relative tolerance of Gamma_c, in (0, 1): the bracket width of a search, the
        truncation tolerance of the periodic model, and for ``auto`` the bound a cheaper
        model must meet.
    criterion : {"geometric", "force"}
        Separation criterion (see ``shakenv.simulate``).
    model : str, Model subclass or instance
        A name of ``shakenv.models.MODELS`` ("continuum", "linear", "periodic",
        "timedomain" (alias "nonlinear"), "auto", the default), or a model.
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
        start, transient, max_bead_steps), also when ``auto`` falls back on it; unknown
        keys raise ValueError.
    model_options : dict, optional
        Options of the model itself (e.g. ``{"harmonics": 32}`` for "periodic").

    Returns
    -------
    CriticalResult
        ``model`` says which model answered.
    """
    if not isinstance(column, Column):
        raise ValueError(f"column must be a shakenv.Column, got {type(column).__name__}")
    omega = check_positive("omega", omega, unit="rad/s")
    rtol = check_positive("rtol", rtol)
    if rtol >= 1:
        raise ValueError(f"rtol must lie in (0, 1), got {rtol!r}")
    check_criterion(criterion)
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    max_gamma = check_positive("max_gamma", max_gamma)
    mdl = _model(model, model_options, sim_options)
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
                          progress=progress, max_gamma=max_gamma, bracket=bracket, t0=t0)
        else:
            res = _from_threshold(thr, t0)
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


def critical_curve(column: Column, omegas: Sequence[float], *, workers: int | None = None,
                   progress: bool = True, **kw) -> list[CriticalResult]:
    """``critical_froude`` over many frequencies, with a progress bar.

    Where the model (or ``auto``'s choice) solves its thresholds directly and can continue
    them (``Model.threshold_curve``: the periodic model), the frequencies are swept in
    order, each onset warm-started from its neighbour; points that do not converge there
    are redone by ``critical_froude``. Otherwise the searches are independent and run in a
    thread pool (the numba kernel releases the GIL), ``workers`` threads (default: the
    number of cores). Keyword arguments go to ``critical_froude``. Results are in the
    order of ``omegas``.
    """
    om = np.atleast_1d(check_omega(omegas, allow_zero=False)).astype(float)
    kw.pop("progress", None)
    out: list[CriticalResult | None] = [None] * om.size
    mdl = _model(kw.get("model", "auto"), kw.get("model_options"), kw.get("sim_options"))
    criterion = kw.get("criterion", "geometric")
    rtol = kw.get("rtol", 1e-3)
    check_criterion(criterion)
    bar = tqdm(total=om.size, desc="critical curve", unit="omega", disable=not progress)
    curve = mdl.threshold_curve(column, om, criterion, rtol, progress=bar)
    if curve is not None:
        t_share = 0.0
        for i, thr in enumerate(curve):
            if thr is not None and thr.converged:
                out[i] = _from_threshold(thr, time.perf_counter() - thr.wall_time)
                t_share += thr.wall_time
    todo = [i for i, r in enumerate(out) if r is None]
    if todo:
        if workers is None:
            import os

            workers = max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                          else (os.cpu_count() or 1))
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
