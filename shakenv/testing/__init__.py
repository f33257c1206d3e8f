"""Assertions that check a result against shakenv's oracles, in the spirit of ``numpy.testing``.

For your own test suite: an onset, a response, a margin or an agent's search, checked
against the continuum theory R^{-1}, the discrete linear model or the periodic-orbit model,
with a failure message in physical terms: which model, which column (its parameters) and
drive, the two values, their ratio and the tolerance, and where it helps what the
reference leaves out (the Hertz nonlinearity of the linear models)::

    from shakenv import Column
    from shakenv.testing import assert_onset_close

    assert_onset_close(my_gamma_c, Column.paper(), 120.0, model="periodic", rtol=1e-3)

=================================  =========================================================
``assert_onset_close``             Gamma_c against a model's own onset (``model.threshold``:
                                   "periodic", "linear", "continuum") or a given reference
``assert_response_matches_linear`` A_N / A0 against the discrete linear model (exact as
                                   A0 -> 0), with the drive's strain in the message
``assert_margin_close``            a signed separation margin against a model's
                                   (``model.evaluate``; default "periodic")
``assert_agent_near_minimum``      an agent's best separating Gamma against the column's
                                   minimum of Gamma_c(w0), passed in or from ``onset_minimum``
``onset_minimum``                  min over w0 of a model's Gamma_c on a frequency grid
=================================  =========================================================

The comparisons are those of ``numpy.testing.assert_allclose``: ``|actual - desired| <=
atol + rtol |desired|``. A failure is an ``AssertionError``; a bad argument a
``ValueError`` (or ``TypeError``) naming it; a reference that cannot answer (a periodic
orbit that did not converge) an ``OracleError``, because then the oracle, not the code
under test, has failed.

What lives where. ``shakenv`` never imports ``analysis`` or ``agents`` (the layering rule,
``tests/test_layers.py``), so these assertions compare with what the physics layer has:
the models of ``shakenv.models`` with a direct threshold (continuum, linear, periodic).
The time-domain onset is a search over simulations (``analysis.critical.critical_froude``)
and the simulated minimum a dense curve of them (``agents.score.simulated_minimum``):
compute those there and pass them in (``reference=`` of ``assert_onset_close``, ``minimum``
of ``assert_agent_near_minimum``); the message then names the model they carry.
"""

from __future__ import annotations

import cmath
import math
import time
from dataclasses import dataclass
from typing import Any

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
from shakenv.models import Model, get_model
from shakenv.models.base import check_criterion
from shakenv.models.bounds import hertz_deviation
from shakenv.models.linear import check_omega, linear_response

__all__ = ["OnsetMinimum", "OracleError", "assert_agent_near_minimum", "assert_margin_close",
           "assert_onset_close", "assert_response_matches_linear", "onset_minimum"]


class OracleError(RuntimeError):
    """The reference model could not answer (did not converge, refused the scene as it was
    asked): the comparison is void, which is not a failure of the code under test."""


# --------------------------------------------------------------------------- helpers
def _check_column(column) -> Column:
    return check_instance("column", column, Column)


def _tol(name: str, value) -> float:
    return check_positive(name, value, allow_zero=True)


def _number(name: str, value) -> float:
    """A real number (NaN and inf allowed: they fail the comparison, not the call)."""
    if isinstance(value, bool | np.bool_ | str | bytes | complex | np.complexfloating):
        raise ParameterTypeError(f"{name} must be a real number, got {show(value)}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"{name} must be a real number or a result with that "
                                 f"attribute, got {show(value)}") from None


def _gamma_of(name: str, value) -> float:
    """Gamma from a number or a result with ``gamma`` (CriticalResult, Threshold,
    OnsetOrbit, OnsetMinimum) or ``value`` (analysis.theory.ResponseMinimum)."""
    for attr in ("gamma", "value"):
        if hasattr(value, attr):
            return _number(f"{name}.{attr}", getattr(value, attr))
    return _number(name, value)


def _fmt(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else str(x)


def _ratio(a: float, b: float) -> float:
    with np.errstate(all="ignore"):
        return float(np.float64(a) / np.float64(b)) if b != 0 else (
            math.nan if a == 0 else math.copysign(math.inf, a))


def _drive_text(column: Column, drive: Drive) -> str:
    return (f"A0 = {drive.amplitude:.4g} m, w0 = {drive.omega:.6g} rad/s "
            f"(Gamma = A0 w0²/g = {drive.froude(column.gravity):.6g})")


def _fail(title: str, rows: list[tuple[str, str]], notes: list[str], err_msg: str) -> None:
    width = max(len(k) for k, _ in rows) + 1
    lines = [title] + [f"  {k + ':':<{width}} {v}" for k, v in rows]
    lines += [f"  note: {n}" for n in notes]
    if err_msg:
        lines.append(f"  {err_msg}")
    raise AssertionError("\n".join(lines))


def _tolerance_row(diff: float, atol: float, rtol: float, ref: float) -> str:
    allowed = atol + rtol * abs(ref)
    return (f"|difference| = {_fmt(diff)} > atol + rtol |reference| = {atol:g} + "
            f"{rtol:g} x {_fmt(abs(ref))} = {_fmt(allowed)}")


def _model(model) -> Model:
    try:
        return get_model(model)
    except ValueError as exc:
        raise ValueError(f"model: {exc}") from None


def _close(actual: float, desired: float, rtol: float, atol: float) -> bool:
    return bool(math.isfinite(actual) and abs(actual - desired) <= atol + rtol * abs(desired))


# --------------------------------------------------------------------------- onsets
def assert_onset_close(actual, column: Column, omega: float | None = None, *,
                       model: Any = "periodic", criterion: str = "force",
                       rtol: float = 1e-3, atol: float = 0.0, reference=None,
                       model_rtol: float | None = None, err_msg: str = "") -> None:
    """Assert that a critical Froude number agrees with a model's onset at w0.

    Parameters
    ----------
    actual : float or result
        Gamma_c = A0 w0² / g (dimensionless) under test, or a result with ``gamma``
        (``analysis.critical.CriticalResult``, ``shakenv.models.Threshold``,
        ``shakenv.OnsetOrbit``); its ``omega`` and ``criterion``, when it has them, are
        checked against the arguments.
    column : Column
    omega : float, optional
        Drive angular frequency w0 in rad/s (> 0); default ``actual.omega``.
    model : str, Model subclass or instance
        The reference: a model of ``shakenv.models`` that solves its onset directly,
        "periodic" (default: the steady periodic orbit, the force criterion's exact onset
        while the orbit is stable), "linear" (discrete linear model, 1 / |W_N|) or
        "continuum" (the paper's R^{-1}). Ignored when ``reference`` is given.
    criterion : {"force", "geometric"}
        Separation criterion of both onsets (the periodic model answers "force" only).
    rtol, atol : float
        Pass if |actual - reference| <= atol + rtol |reference| (dimensionless, >= 0).
        The linear models leave out the Hertz nonlinearity (tens of per cent near a
        resonance, docs/physics.md sections 4 and 7): against them choose rtol above their a-priori
        bound, which a failure message quotes.
    reference : float or result, optional
        A reference onset computed elsewhere (e.g. the time-domain search of
        ``analysis.critical.critical_froude(..., model="timedomain")``); a result's
        ``model``, ``converged`` and ``error_bound`` are used in the message.
    model_rtol : float, optional
        Tolerance the reference model solves to (default min(1e-6, rtol / 10)).
    err_msg : str
        Appended to the failure message.

    Raises
    ------
    AssertionError
        The onsets differ by more than the tolerance (or ``actual`` is not finite).
    OracleError
        The reference did not converge.
    ValueError
        A bad argument, a model without a direct threshold (the time-domain model: pass
        its search's result as ``reference``), or a scene the model does not support.
    """
    column = _check_column(column)
    check_criterion(criterion)
    rtol, atol = _tol("rtol", rtol), _tol("atol", atol)
    got = _gamma_of("actual", actual)
    omega = _resolve_omega(actual, omega)
    a_crit = getattr(actual, "criterion", None)
    if isinstance(a_crit, str) and a_crit != criterion:
        raise ValueError(f"actual is a {a_crit!r} onset but criterion={criterion!r}: the two "
                         "criteria differ (by ~1 % at beta = 127, by a factor ~4 at beta = "
                         "1000); compare like with like")
    if reference is not None:
        ref, label, ref_note = _given_reference(reference, criterion)
    else:
        mdl = _model(model)
        label = f"{mdl.name} model"
        if model_rtol is None:
            model_rtol = max(min(1e-6, rtol / 10.0), 1e-12)
        model_rtol = check_positive("model_rtol", model_rtol)
        mdl.require(column, omega, criterion)
        thr = mdl.threshold(column, omega, criterion, model_rtol)
        if thr is None:
            raise ValueError(f"the {mdl.name} model has no direct threshold (its onset is a "
                             "search over its evaluations: analysis.critical.critical_froude"
                             f"(column, {omega:g}, model={mdl.name!r}, criterion="
                             f"{criterion!r})); compute it there and pass it as reference=")
        if not (thr.converged and math.isfinite(thr.gamma)):
            raise OracleError(f"the {mdl.name} model's onset at w0 = {omega:g} rad/s on the "
                              f"column {column.describe()} did not converge ({thr.message}); "
                              "no comparison is possible")
        ref = float(thr.gamma)
        ref_note = _bound_note(mdl, column, omega, criterion, rtol, thr.error_bound)
    if _close(got, ref, rtol, atol):
        return
    rows = [("column", column.describe()), ("drive", f"w0 = {omega:.6g} rad/s"),
            ("actual Gamma_c", _fmt(got)), (f"{label} Gamma_c", f"{_fmt(ref)}{ref_note[0]}"),
            ("ratio", f"actual / {label} = {_fmt(_ratio(got, ref))}"),
            ("tolerance", _tolerance_row(abs(got - ref) if math.isfinite(got) else math.inf,
                                         atol, rtol, ref))]
    notes = list(ref_note[1])
    if not math.isfinite(got):
        notes.insert(0, "actual is not a finite number: the code under test found no onset")
    if getattr(actual, "converged", True) is False:
        notes.insert(0, f"actual says it did not converge: {getattr(actual, 'message', '')}")
    _fail(f"Onset not within tolerance of the {label} ({criterion} criterion)", rows, notes,
          err_msg)


def _resolve_omega(actual, omega) -> float:
    own = getattr(actual, "omega", None)
    if omega is None:
        if own is None:
            raise ValueError("omega is required (actual carries no omega)")
        omega = own
    omega = check_positive("omega", omega, unit="rad/s")
    if own is not None and not math.isclose(float(own), omega, rel_tol=1e-12):
        raise ValueError(f"actual.omega = {show(own)} rad/s differs from omega = "
                         f"{show(omega)} rad/s")
    return omega


def _given_reference(reference, criterion: str) -> tuple[float, str, tuple[str, list[str]]]:
    ref = _gamma_of("reference", reference)
    if not (math.isfinite(ref) and ref > 0):
        raise ValueError(f"reference must be a finite Gamma_c > 0, got {show(ref)}")
    r_crit = getattr(reference, "criterion", None)
    if isinstance(r_crit, str) and r_crit != criterion:
        raise ValueError(f"reference is a {r_crit!r} onset but criterion={criterion!r}")
    if getattr(reference, "converged", True) is False:
        raise OracleError(f"the reference onset did not converge "
                          f"({getattr(reference, 'message', '')}); no comparison is possible")
    name = getattr(reference, "model", None)
    label = f"{name} model" if isinstance(name, str) and name else "reference"
    bound = getattr(reference, "error_bound", None)
    extra = f" (its error bound {bound:.2g})" if isinstance(bound, float) else ""
    return ref, label, (extra, [])


def _bound_note(mdl: Model, column: Column, omega: float, criterion: str, rtol: float,
                own_bound: float) -> tuple[str, list[str]]:
    """(text after the reference value, notes) on how far the reference is from physics."""
    try:
        physics = float(mdl.error_bound(column, omega, criterion, rtol))
    except (ValueError, ArithmeticError):
        physics = math.inf
    # the closed forms state their distance to the nonlinear physics as their bound: it goes
    # into the note; a solved model (the periodic orbit) states its own truncation
    own = math.isfinite(own_bound) and not math.isclose(own_bound, physics, rel_tol=1e-9)
    extra = f" (its stated error bound {own_bound:.2g})" if own else ""
    notes = []
    if physics > rtol:
        what = ("leaves out the Hertz nonlinearity" if mdl.name in ("linear", "continuum")
                else "is an approximation")
        notes.append(f"the {mdl.name} model {what}: against the nonlinear onset it may be off "
                     f"by {physics:.2g} relative here (Model.error_bound), more than rtol = "
                     f"{rtol:g}; if actual comes from the nonlinear physics (a simulation), "
                     "that may be the whole difference")
    return extra, notes


# --------------------------------------------------------------------------- response
def _response_of(actual) -> tuple[complex, str]:
    if hasattr(actual, "response") and not isinstance(actual, complex | float | int):
        resp = actual.response
        if resp is None:
            raise AssertionError(f"{type(actual).__name__} has no response (response is None:"
                                 " a zero amplitude, or a run that ended before its judged "
                                 "window)")
        return complex(resp), type(actual).__name__
    if isinstance(actual, bool | np.bool_ | str | bytes):
        raise ParameterTypeError(f"actual must be a complex number or a result with "
                                 f"response, got {show(actual)}")
    try:
        return complex(actual), "value"
    except (TypeError, ValueError):
        raise ParameterTypeError(f"actual must be a complex number or a result with "
                                 f"response, got {show(actual)}") from None


def _phase(z: complex) -> float:
    """arg z in degrees (NaN if z is not finite)."""
    return math.degrees(cmath.phase(z)) if cmath.isfinite(z) else math.nan


def _polar(z: complex) -> str:
    if not cmath.isfinite(z):
        return str(z)
    return f"{z.real:.6g}{z.imag:+.6g}j (|.| = {abs(z):.6g}, phase {_phase(z):.4g}°)"


def assert_response_matches_linear(actual, column: Column | None = None,
                                   drive: Drive | float | None = None, *,
                                   rtol: float = 1e-3, atol: float = 0.0,
                                   modulus: bool = False, err_msg: str = "") -> None:
    """Assert that a measured response A_N / A0 equals the discrete linear model's W_N.

    The linear model (``shakenv.linear_response``) is exact as A0 -> 0: what a simulator or
    an orbit solver must reproduce at small amplitude, to its own discretisation error.

    Parameters
    ----------
    actual : complex or result
        A_N / A0 of the top bead's fundamental (dimensionless, complex: Re(A0 W e^{i w t})
        is the displacement), or a result with ``response`` (``shakenv.SimResult``,
        ``shakenv.PeriodicOrbit``, ``shakenv.models.Answer``).
    column : Column, optional
        Default ``actual.column`` (a ``PeriodicOrbit`` carries it).
    drive : Drive or float, optional
        The drive (its amplitude sets the strain quoted on failure), or just w0 in rad/s.
        Default ``actual.drive`` (a ``PeriodicOrbit`` carries it; a ``SimResult`` or an
        ``Answer`` does not: pass the drive with those).
    rtol, atol : float
        Pass if |actual - W_N| <= atol + rtol |W_N| (dimensionless, >= 0).
    modulus : bool
        Compare |actual| with |W_N| only (for a measurement without phase).
    err_msg : str
        Appended to the failure message.

    Raises
    ------
    AssertionError
        The responses differ by more than the tolerance (or ``actual`` has none).
    ValueError
        A bad argument, or an undamped resonance where W_N is unbounded.
    """
    if column is None:
        column = getattr(actual, "column", None)
        if column is None:
            raise ValueError("column is required (actual carries no column)")
    column = _check_column(column)
    if drive is None:
        drive = getattr(actual, "drive", None)
        if drive is None:
            raise ValueError(f"drive is required: actual ({type(actual).__name__}) carries "
                             "no drive; pass the Drive (or w0 in rad/s) it was run at")
    if isinstance(drive, Drive):
        omega, amp = drive.omega, drive.amplitude
    else:
        omega, amp = check_positive("drive (omega)", drive, unit="rad/s"), math.nan
    rtol, atol = _tol("rtol", rtol), _tol("atol", atol)
    got, source = _response_of(actual)
    with np.errstate(all="ignore"):
        full = linear_response(column, omega, full=True)
    want = complex(full[-1])
    if not cmath.isfinite(want):
        raise ValueError(f"w0 = {omega:g} rad/s is an undamped resonance of the column "
                         f"({column.describe()}): the linear response is unbounded")
    if modulus:
        diff, ref = abs(abs(got) - abs(want)), abs(want)
    else:
        diff, ref = abs(got - want), abs(want)
    if cmath.isfinite(got) and diff <= atol + rtol * ref:
        return
    drive_txt = (_drive_text(column, drive) if isinstance(drive, Drive)
                 else f"w0 = {omega:.6g} rad/s")
    ratio = got / want if want != 0 else complex(math.nan)
    rows = [("column", column.describe()), ("drive", drive_txt),
            (f"actual A_N/A0 ({source})", _polar(got)), ("linear model W_N", _polar(want)),
            ("ratio", f"actual / linear: |.| = {_fmt(abs(ratio))}, phase difference "
                      f"{_phase(ratio):.4g}°"),
            ("tolerance", ("moduli " if modulus else "")
             + _tolerance_row(diff if cmath.isfinite(got) else math.inf, atol, rtol, ref))]
    notes = []
    if math.isfinite(amp) and amp > 0:
        strain = amp * np.abs(full[:-1] - full[1:]) / column.static_compressions
        delta = float(np.max(hertz_deviation(strain)))
        cause = ("at least rtol: the nonlinearity can account for the difference; lower A0 "
                 "for a sharper test" if delta >= rtol else
                 "below rtol: the nonlinearity does not explain the difference")
        notes.append(f"at this drive the contacts swing by up to {float(np.max(strain)):.3g} "
                     f"of their static compression, where the Hertz force departs from its "
                     f"linearisation by up to {delta:.2g} relative, {cause}")
    if getattr(actual, "converged", True) is False:
        notes.append(f"the result says it did not converge: "
                     f"{getattr(actual, 'convergence', '') or getattr(actual, 'message', '')}")
    _fail("Response A_N/A0 does not match the discrete linear model", rows, notes, err_msg)


# --------------------------------------------------------------------------- margin
_MARGIN_UNIT = {"force": "g (the top contact force over its static value)",
                "geometric": "Xi_top (the top overlap over its static value)"}


def assert_margin_close(actual, column: Column, drive: Drive, *, model: Any = "periodic",
                        criterion: str = "force", atol: float = 1e-3, rtol: float = 0.0,
                        err_msg: str = "") -> None:
    """Assert that a signed separation margin agrees with a model's at one drive.

    The margin is 1 at rest, > 0 while the top contact holds, 0 at onset and < 0 beyond
    (``shakenv.SimResult.margin``): for the force criterion the minimum over a period of
    the unclamped top contact force in units of g, for the geometric one of the top
    overlap in units of its static value.

    Parameters
    ----------
    actual : float or result
        The margin under test, or a result with ``margin_<criterion>`` (``SimResult``,
        ``PeriodicOrbit``) or ``margin``.
    column : Column
    drive : Drive
    model : str, Model subclass or instance
        The reference (``Model.evaluate``): "periodic" (default; force criterion, exact
        while its orbit holds), "timedomain" (``shakenv.simulate``), "linear", "continuum"
        (1 - Gamma |W_N|, force margins in the linear limit) or any ``shakenv.models``
        model.
    criterion : {"force", "geometric"}
    atol, rtol : float
        Pass if |actual - reference| <= atol + rtol |reference| (margin units, >= 0). The
        default atol 1e-3 g is well above the periodic model's truncation (1e-6) and a
        converged simulation's margin error (1e-6, ``SimResult.margin_error``).
    err_msg : str
        Appended to the failure message.

    Raises
    ------
    AssertionError
        The margins differ by more than the tolerance.
    OracleError
        The reference did not converge (or left its stability region).
    ValueError
        A bad argument, or a scene the model does not support.
    """
    column = _check_column(column)
    check_instance("drive", drive, Drive)
    check_criterion(criterion)
    atol, rtol = _tol("atol", atol), _tol("rtol", rtol)
    attr = f"margin_{criterion}"
    if hasattr(actual, attr):
        got = _number(f"actual.{attr}", getattr(actual, attr))
    elif hasattr(actual, "margin"):
        a_crit = getattr(actual, "criterion", None)
        if isinstance(a_crit, str) and a_crit != criterion:
            raise ValueError(f"actual holds a {a_crit!r} margin but criterion={criterion!r}")
        got = _number("actual.margin", actual.margin)
    else:
        got = _number("actual", actual)
    mdl = _model(model)
    mdl.require(column, drive.omega, criterion)
    ans = mdl.evaluate(column, drive, criterion)
    if not ans.stable or not math.isfinite(ans.margin) or not ans.converged:
        raise OracleError(f"the {mdl.name} model's margin at {_drive_text(column, drive)} on "
                          f"the column {column.describe()} is not usable ({ans.message}); no "
                          "comparison is possible")
    ref = float(ans.margin)
    if _close(got, ref, rtol, atol):
        return

    def verdict(m: float) -> str:
        return "holds" if m > 0 else ("separated" if math.isfinite(m) else "no answer")

    kind = "" if ans.margin_kind == "exact" else f", {ans.margin_kind}"
    bound = mdl.margin_bound(column, drive, criterion)
    stated = ("" if not math.isfinite(ans.error_bound)
              or math.isclose(ans.error_bound, bound, rel_tol=1e-9)
              else f"; its stated error bound {ans.error_bound:.2g}")
    rows = [("column", column.describe()), ("drive", _drive_text(column, drive)),
            ("actual margin", f"{_fmt(got)} ({verdict(got)})"),
            (f"{mdl.name} model margin", f"{_fmt(ref)} ({verdict(ref)}{stated}{kind})"),
            ("ratio", f"actual / {mdl.name} = {_fmt(_ratio(got, ref))}"),
            ("tolerance", _tolerance_row(abs(got - ref) if math.isfinite(got) else math.inf,
                                         atol, rtol, ref))]
    if ans.margin_kind == "onset":
        notes = [f"the {mdl.name} model's margin is 1 - Gamma / Gamma_c(w0) (margin_kind "
                 f"'onset'), not a force in units of {_MARGIN_UNIT[criterion]}: compare it "
                 "with a margin of the same kind; the two agree only in sign and at 0"]
    else:
        notes = [f"margins are in units of {_MARGIN_UNIT[criterion]}"]
        if ans.margin_kind == "extrapolated":
            notes.append(f"the {mdl.name} model's margin is continued from the onset to "
                         "first order (no orbit exists at this drive), not an orbit's force")
    if (got > 0) != (ref > 0):
        notes.append("the two disagree on the verdict (one holds, one separates)")
    if math.isfinite(bound) and bound > atol:
        notes.append(f"the {mdl.name} model's margin may be off the nonlinear physics by "
                     f"{bound:.2g} at this drive (Model.margin_bound), more than atol; if "
                     "actual comes from the nonlinear physics, that may be the difference")
    _fail(f"Margin not within tolerance of the {mdl.name} model ({criterion} criterion)", rows,
          notes, err_msg)


# --------------------------------------------------------------------------- minimum
@dataclass(frozen=True)
class OnsetMinimum:
    """The minimum over a frequency grid of a model's Gamma_c(w0).

    Attributes
    ----------
    gamma : float
        min Gamma_c (dimensionless).
    omega : float
        Where it is, rad/s.
    model, criterion : str
    omegas, gammas : tuple of float
        The evaluated curve, sorted by omega (grid and refinement points); inf where the
        model did not converge or does not support the frequency.
    wall_time : float
        Seconds.
    """

    gamma: float
    omega: float
    model: str
    criterion: str
    omegas: tuple[float, ...]
    gammas: tuple[float, ...]
    wall_time: float


def onset_minimum(column: Column, omega_range: tuple[float, float] = (5.0, 500.0), *,
                  n: int = 64, omegas=None, model: Any = "linear", criterion: str = "force",
                  rtol: float = 1e-6, refine: bool = True) -> OnsetMinimum:
    """min over w0 of a model's onset Gamma_c(w0): what an agent searching the drive plane
    should find (the env's own model gives the env's minimum).

    Parameters
    ----------
    column : Column
    omega_range : (float, float)
        Lowest and highest w0 in rad/s (default 5-500 rad/s, wider than the env's
        default ``omega_range``, 20-500 rad/s: pass the env's range for its minimum).
    n : int
        Log-spaced grid points over ``omega_range`` (>= 1; default 64).
    omegas : array_like, optional
        An explicit frequency grid in rad/s (> 0) instead of ``omega_range`` and ``n``.
    model : str, Model subclass or instance
        A model with a direct threshold: "linear" (default; microseconds per point),
        "continuum" or "periodic" (milliseconds per point near the first resonance, but
        seconds below ~60 rad/s on the paper's column: give it a grid around the well).
        For the time-domain minimum use ``agents.score.simulated_minimum``.
    criterion : {"force", "geometric"}
    rtol : float
        Tolerance of each onset and of the refinement in log w0.
    refine : bool
        Refine the best grid point by a bounded scalar minimisation in log w0 between its
        grid neighbours (scipy's ``minimize_scalar``).

    Returns
    -------
    OnsetMinimum
        Raises ``OracleError`` when no grid point converged.
    """
    from scipy.optimize import minimize_scalar

    t0 = time.perf_counter()
    column = _check_column(column)
    check_criterion(criterion)
    rtol = check_positive("rtol", rtol)
    if omegas is None:
        if not (hasattr(omega_range, "__len__") and len(omega_range) == 2):
            raise ValueError(f"omega_range must be a (low, high) pair in rad/s, got "
                             f"{show(omega_range)}")
        lo = check_positive("omega_range[0]", omega_range[0], unit="rad/s")
        hi = check_positive("omega_range[1]", omega_range[1], unit="rad/s")
        if lo > hi:
            raise ValueError(f"omega_range must have low <= high, got ({show(lo)}, "
                             f"{show(hi)})")
        om = np.geomspace(lo, hi, check_int("n", n, minimum=1, what="grid points"))
    else:
        om = np.unique(np.atleast_1d(check_omega(omegas, allow_zero=False,
                                                 name="omegas")).astype(float))
        if om.size == 0:
            raise ValueError("omegas must hold at least one frequency")
    mdl = _model(model)
    if criterion not in mdl.criteria:  # no grid point could answer: say why, not "none"
        raise ValueError(mdl.supports(column, float(om[0]), criterion))
    if type(mdl).threshold is Model.threshold:  # the base class's: no direct threshold
        raise ValueError(f"the {mdl.name} model has no direct threshold; for the "
                         "time-domain minimum use agents.score.simulated_minimum")
    points: dict[float, float] = {}

    def onset(w: float) -> float:
        if mdl.supports(column, w, criterion) is not None:
            return math.inf
        thr = mdl.threshold(column, w, criterion, rtol)
        if thr is None:
            raise ValueError(f"the {mdl.name} model has no direct threshold; for the "
                             "time-domain minimum use agents.score.simulated_minimum")
        return float(thr.gamma) if thr.converged and math.isfinite(thr.gamma) else math.inf

    curve = mdl.threshold_curve(column, om, criterion, rtol)
    for i, w in enumerate(om):
        if curve is not None:
            thr = curve[i]
            points[float(w)] = (float(thr.gamma) if thr is not None and thr.converged
                                and math.isfinite(thr.gamma) else math.inf)
        else:
            points[float(w)] = onset(float(w))
    best = min(points, key=points.__getitem__)
    if not math.isfinite(points[best]):
        raise OracleError(f"the {mdl.name} model converged at none of the {om.size} "
                          f"frequencies on the column {column.describe()}")
    if refine and om.size >= 3:
        i = int(np.searchsorted(om, best))
        lo, hi = om[max(i - 1, 0)], om[min(i + 1, om.size - 1)]
        if hi > lo:
            # an unconverged onset is inf in the points but a finite penalty for the
            # minimiser: inf - inf in its parabolic steps made NaNs and numpy warnings
            cap = 2.0 * max(v for v in points.values() if math.isfinite(v))

            def f(x: float) -> float:
                w = math.exp(x)
                points[w] = onset(w)
                return min(points[w], cap)

            minimize_scalar(f, bounds=(math.log(lo), math.log(hi)), method="bounded",
                            options={"xatol": max(rtol, 1e-8)})
            best = min(points, key=points.__getitem__)
    ws = sorted(points)
    return OnsetMinimum(gamma=points[best], omega=best, model=mdl.name, criterion=criterion,
                        omegas=tuple(ws), gammas=tuple(points[w] for w in ws),
                        wall_time=time.perf_counter() - t0)


# --------------------------------------------------------------------------- agents
def assert_agent_near_minimum(best, minimum, *, rtol: float = 0.05,
                              below_rtol: float | None = None, gamma_floor: float = 0.0,
                              column: Column | None = None, err_msg: str = "") -> None:
    """Assert that an agent's best separating Gamma lies within rtol above the minimum.

    The minimum of Gamma_c(w0) over the drive plane is what a search for the minimal
    fluidizing drive should reach; nothing separates below it, so a best Gamma below it by
    more than ``below_rtol`` means the minimum and the agent's env disagree (different
    models or criteria, or a well the minimum's grid missed).

    Parameters
    ----------
    best : float or record
        The smallest separating Gamma the agent found (dimensionless; inf: none), or a
        record with ``best_gamma`` (``agents.baselines.EpisodeRecord``; its ``agent``,
        ``column`` and ``best_omega`` go into the message).
    minimum : float or result
        The column's minimum: a number, or a result with ``gamma`` (``OnsetMinimum`` of
        ``onset_minimum``, ``agents.score.SimulatedMinimum``) or ``value``
        (``analysis.theory.ResponseMinimum``, the theory's min R^{-1}); its ``omega`` and
        ``model`` go into the message.
    rtol : float
        Allowed excess: pass if best <= (1 + rtol) max(minimum, gamma_floor). Default 5 %
        (the leaderboard's "within 5 %").
    below_rtol : float, optional
        Allowed shortfall below the minimum (its own accuracy); default ``rtol``.
    gamma_floor : float
        The env's smallest drive Gmin (``gamma_range[0]``): a minimum below it counts as
        Gmin, which is the best any agent can do.
    column : Column, optional
        For the message (default ``best.column``).
    err_msg : str
        Appended to the failure message.

    Raises
    ------
    AssertionError
        No separation, too far above the minimum, or below it.
    """
    rtol = _tol("rtol", rtol)
    below = rtol if below_rtol is None else _tol("below_rtol", below_rtol)
    if not below < 1.0:  # a best Gamma is > 0: the band below the minimum ends above 0
        raise ValueError(f"below_rtol must lie in [0, 1), got {show(below)}")
    floor = _tol("gamma_floor", gamma_floor)
    name = "best.best_gamma" if hasattr(best, "best_gamma") else "best"
    got = _number(name, best.best_gamma if hasattr(best, "best_gamma") else best)
    if not got > 0:  # NaN too: inf (nothing separated) is the only non-Gamma allowed
        raise ValueError(f"{name} must be a Gamma > 0, or inf where no trial separated, got "
                         f"{show(got)}")
    m = _gamma_of("minimum", minimum)
    if not (math.isfinite(m) and m > 0):
        raise ValueError(f"minimum must be a finite Gamma > 0, got {show(m)}")
    ref = max(m, floor)
    ratio = _ratio(got, ref)
    if math.isfinite(got) and (1.0 - below) <= ratio <= 1.0 + rtol:
        return
    column = column if column is not None else getattr(best, "column", None)
    who = getattr(best, "agent", None)
    label = f"agent {who}" if isinstance(who, str) and who else "the agent"
    m_model = getattr(minimum, "model", None)
    m_label = (f"{m_model} model's minimum" if isinstance(m_model, str) and m_model
               else "minimum")
    m_omega = getattr(minimum, "omega", None)
    rows = []
    if isinstance(column, Column):
        rows.append(("column", column.describe()))
    b_omega = getattr(best, "best_omega", None)
    rows.append((f"{label}'s best Gamma", _fmt(got) + (
        f" at w0 = {b_omega:.6g} rad/s" if isinstance(b_omega, float)
        and math.isfinite(b_omega) else "")))
    rows.append((m_label, _fmt(m) + (f" at w0 = {float(m_omega):.6g} rad/s"
                                     if m_omega is not None else "")
                 + (f", floored at Gmin = {floor:g}" if floor > m else "")))
    rows.append(("ratio", f"best / minimum = {_fmt(ratio)}"))
    rows.append(("tolerance", f"allowed [{1.0 - below:g}, {1.0 + rtol:g}] (below_rtol = "
                              f"{below:g}, rtol = {rtol:g})"))
    if not math.isfinite(got):
        title, note = (f"{label.capitalize()} found no separating drive",
                       "no trial separated the top bead within the episode's budget")
    elif ratio > 1.0 + rtol:
        title, note = (f"{label.capitalize()}'s best Gamma is {100 * (ratio - 1):.3g} % above "
                       f"the {m_label}", "the search stopped short of the minimal "
                       "fluidizing drive (more trials, or a better policy)")
    else:
        title, note = (f"{label.capitalize()} separated the column {100 * (1 - ratio):.3g} % "
                       f"below the {m_label}", "nothing separates below the true minimum: "
                       "the minimum comes from another model or criterion than the agent's "
                       "env, or missed a well of Gamma_c(w0)")
    _fail(title, rows, [note], err_msg)
