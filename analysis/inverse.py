"""The inverse problem: material constants kappa and beta from measured onsets.

An experimenter shakes a column of known N, L and g at a handful of frequencies w_i and
records the onset drives Gamma_i (the force criterion: the top contact unloads).
``fit_material(column, omegas, gammas, sigma=...)`` finds the elastic constant kappa
(m²/s²) and the dissipative constant beta (m²/s) that explain them, how well they are
determined, and whether the model explains the data at all (chi², p-value).

Method
------
* **Objective.** Residuals r_i = (Gamma_model(w_i; kappa, beta) - Gamma_i) / sigma_i,
  minimised by ``scipy.optimize.least_squares`` (trust-region reflective, bounds) over the
  logarithms x = ln p of the fitted parameters (both are positive scale parameters; in
  logs the problem is better conditioned and an interval cannot cross zero). With
  ``sigma=None`` the data are taken to have equal, unknown *relative* errors: sigma_i =
  s Gamma_i with s estimated from the scatter, s² = sum(r_i²) / dof (then chi² = dof by
  construction, no goodness-of-fit test, and intervals use Student's t).
* **Models.** "periodic" (``shakenv.onset_orbit``: the exact force-criterion onset
  of the steady periodic orbit, the nonlinear physics), "continuum" (the paper's R^{-1})
  and "linear" (the discrete linear model's 1 / |W_N|). The closed forms are the theory's
  answer; on the same data their fit is biased (see the README).
* **Periodic onsets along the fit.** The harmonics H_i of each frequency are chosen once,
  by the adaptive error estimate (``harmonics="auto"``) at the starting point, then held
  fixed, so that the onsets are smooth functions of the parameters. Every onset is
  warm-started (``onset_orbit(guess=...)``) from the onset at the last point the optimiser
  accepted, moved to first order along its sensitivity (dA0/dp and dW/dp come with the
  implicit Jacobian): near the end a warm onset costs two block eliminations. At the
  estimate, each onset's error is the start's adaptive (calibrated) estimate scaled by
  the growth of its raw spectral tail since; if that exceeds a tenth of sigma the onsets
  are re-solved adaptively there, and the fit is repeated with the new H if they moved by
  more than a tenth of sigma (at most ``MAX_ROUNDS`` rounds). With ``stability`` the
  onsets at the estimate are re-solved (same H, warm) with the Floquet check.
* **Stopping.** The optimiser stops once a Gauss-Newton step is below ``GN_STOP`` of every
  parameter's stderr (its own tolerances are set tight); ``converged`` needs a
  Gauss-Newton step from the estimate below 1 % of every stderr.
* **Jacobian.** "implicit" (default for the periodic model): the implicit-function theorem
  on the bordered onset system (orbit residual R(w, A0; p) = 0, top-force minimum
  m(w, A0; p) = 0): d A0 / d p = -(m_p - m_w J^{-1} R_p) / (m_A - m_w J^{-1} R_A), one
  block elimination with three right-hand sides per frequency, exact for the discretised
  onset (checked against finite differences to ~1e-8 in ``tests/test_inverse.py``). The
  parameters enter only through the static overlaps Xi_k ~ kappa^{-2/3} and the damping
  rates D_k ~ beta kappa^{-1/3}, so at fixed strains dF/d ln kappa = (2/3) a delta -
  (1/3) b delta' and dF/d ln beta = b delta' (a, b the force's derivatives in delta and
  delta'). "fd": central differences with the step ``FD_STEP`` in ln p (onsets
  warm-started, H fixed; the onsets converge to ~1e-10, so the difference quotient is good
  to ~1e-6). The closed forms always use central differences (step ``FD_STEP``; their
  values are accurate to ~1e-15, so the quotient is good to ~1e-10). (The implicit
  Jacobian is the periodic model's ``onset_sensitivities``.)
* **Start.** The continuum theory's fit (microseconds per evaluation) from the column's
  kappa and beta; the nonlinear fit starts there.
* **Uncertainty.** The linearised covariance (J^T J)^{-1} (times s² when sigma is
  estimated) gives the standard errors (delta method: p_stderr = p sqrt(C_xx)). The
  intervals at ``level`` are, by ``intervals``: "profile" (default): the profile
  likelihood, {x_j : min over the other parameters of chi² <= chi²_min + Delta} with
  Delta the chi²(1) quantile (t² with estimated sigma), solved by Newton on the signed
  root of the profile's rise; "linear": x_j +- z se_j in ln p; "bootstrap": a parametric
  bootstrap (refits of the fitted curve plus Gaussian noise of the data's sigma),
  percentile intervals. A profile point with a lower chi² than the estimate's restarts
  the fit from there (at most ``MAX_RESTARTS`` times).
* **Identifiability.** From the sigma-weighted Jacobian in ln p: each parameter's stderr
  in ln p (its relative error), the correlation and the condition number of the
  column-normalised Jacobian; and the profile intervals. Verdict "not identifiable" when
  a parameter's relative stderr exceeds ``NOT_DETERMINED`` (not known within a factor e
  at one sigma) or its profile interval reaches the search bound on a side (the data do
  not bound it there), "poorly
  determined" above ``POORLY_DETERMINED`` or when |correlation| > ``MAX_CORRELATION`` (the
  data fix one combination kappa^a beta^b, named in the verdict); an ``IdentifiabilityWarning``
  is issued with the reason. Far below the first resonance (every w_i < w_1 / 2) the
  verdict says why: R^{-1} = 1 - (2/5) T w² + O(w⁴), T ~ kappa^{-2/3}, so such data fix
  kappa and leave beta (which enters at order w⁴) free.
"""

from __future__ import annotations

import math
import time
import warnings
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats
from scipy.optimize import least_squares

from shakenv import Column
from shakenv.column import check_bool, check_finite, check_instance, check_int, show
from shakenv.models.base import check_criterion
from shakenv.models.bounds import linear_threshold
from shakenv.models.continuum import inverse_response as continuum_inverse_response

__all__ = ["FIT_MODELS", "FIT_PARAMETERS", "INTERVAL_METHODS", "IdentifiabilityWarning",
           "MAX_GAMMA", "MaterialFit", "bench_fit", "check_data", "compare_models",
           "fit_material",
           "model_curve", "plot_fit", "synthetic_onsets"]

#: Models that fit (name -> kind).
FIT_MODELS = ("periodic", "continuum", "linear")
#: Column fields that can be fitted.
FIT_PARAMETERS = ("kappa", "beta")
INTERVAL_METHODS = ("profile", "linear", "bootstrap")
JACOBIANS = ("implicit", "fd")
#: Largest onset accepted in the data: ``critical_froude``'s default max_gamma (beyond it
#: the column flies long before, and no model here answers).
MAX_GAMMA = 20.0
#: Smallest sigma accepted, relative to its onset: below the models' own precision (the
#: periodic model's rtol floor is 1e-10), and the weighted residuals would overflow.
MIN_RELATIVE_SIGMA = 1e-12
#: Relative tolerance of the periodic onsets along the fit (their truncation error).
DEFAULT_RTOL = 1e-4
#: Central-difference step in ln p (closed forms, and the periodic model with jacobian="fd").
FD_STEP = 1e-5
#: Identifiability thresholds on the stderr of ln p (= relative stderr of p).
NOT_DETERMINED = 1.0
POORLY_DETERMINED = 0.25
MAX_CORRELATION = 0.99
#: "far below the first resonance": every frequency below this fraction of w_1.
FAR_BELOW = 0.5
#: The final adaptive re-solve may move an onset by this fraction of its sigma before the
#: fit is repeated with the new harmonics.
VERIFY_SIGMA_FRACTION = 0.1
MAX_ROUNDS = 3
#: The parameters are searched within these factors of the start (and kappa above the
#: smallest value a Column accepts).
SEARCH_FACTOR = 1e3


class IdentifiabilityWarning(UserWarning):
    """The data cannot separate (or determine) the fitted parameters."""


# --------------------------------------------------------------------------- data
def _row(i: int, omega: float | None = None, labels: Sequence[str] | None = None) -> str:
    where = labels[i] if labels is not None else f"row {i + 1}"
    if omega is not None and math.isfinite(omega):
        where += f" (omega = {omega:g} rad/s)"
    return where


def check_data(omegas, gammas, sigma=None, *, n_params: int = 2,
               max_gamma: float = MAX_GAMMA, estimate_sigma: bool | None = None,
               labels: Sequence[str] | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate onset data; returns float arrays (omegas, gammas, sigma or None).

    Parameters
    ----------
    omegas : array_like
        Drive frequencies in rad/s: finite, > 0, strictly increasing (sorted, no
        duplicates).
    gammas : array_like
        Measured onsets Gamma_c = A0 w0² / g (dimensionless): finite, > 0, <= max_gamma.
    sigma : float, array_like or None
        Standard errors of ``gammas`` (same units), finite and at least
        ``MIN_RELATIVE_SIGMA`` times their gamma; None: equal unknown relative errors
        (then at least n_params + 1 points are needed).
    n_params : int
        Number of fitted parameters (the data need at least that many points).
    max_gamma : float
        Largest onset accepted (the models' range; default ``MAX_GAMMA``).
    labels : sequence of str, optional
        Names of the rows in messages (default "row 1", "row 2", ...).

    Raises
    ------
    ValueError
        Naming the row (and its frequency) or the parameter at fault.
    """
    def arr(name, value):
        a = np.asarray(value)
        if a.dtype.kind not in "iuf" or a.ndim != 1:
            try:
                a = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a 1-d sequence of real numbers, got "
                                 f"{show(value)}") from None
            if a.ndim != 1:
                raise ValueError(f"{name} must be a 1-d sequence of real numbers, got shape "
                                 f"{a.shape}")
        return a.astype(float)

    om = arr("omegas", omegas)
    ga = arr("gammas", gammas)
    if om.size != ga.size:
        raise ValueError(f"omegas and gammas must have the same length, got {om.size} and "
                         f"{ga.size}")
    if labels is not None and len(labels) != om.size:
        raise ValueError("labels must name every row")
    if estimate_sigma is None:
        estimate_sigma = sigma is None
    for i in range(om.size):  # the rows first: a bad row is named, not only counted
        if not math.isfinite(om[i]):
            raise ValueError(f"{_row(i, None, labels)}: omega must be finite, got "
                             f"{show(om[i])}")
        if not om[i] > 0:
            raise ValueError(f"{_row(i, None, labels)}: omega must be > 0 rad/s, got "
                             f"{show(om[i])}")
        if not math.isfinite(ga[i]):
            raise ValueError(f"{_row(i, om[i], labels)}: gamma_c must be finite, got "
                             f"{show(ga[i])}")
        if not ga[i] > 0:
            raise ValueError(f"{_row(i, om[i], labels)}: gamma_c must be > 0, got "
                             f"{show(ga[i])}")
        if ga[i] > max_gamma:
            raise ValueError(f"{_row(i, om[i], labels)}: gamma_c = {show(ga[i])} is above "
                             f"the models' range (max_gamma = {max_gamma:g}: the column "
                             "flies long before; no onset model answers there)")
        if i > 0 and om[i] == om[i - 1]:
            raise ValueError(f"{_row(i, om[i], labels)}: duplicate frequency (same as "
                             f"{_row(i - 1, None, labels)}); merge repeated measurements "
                             "into one onset with its sigma")
        if i > 0 and om[i] < om[i - 1]:
            raise ValueError(f"{_row(i, om[i], labels)}: frequencies must be sorted "
                             f"increasingly (the row before has omega = {om[i - 1]:g} rad/s)")
    need = n_params + (1 if estimate_sigma else 0)
    if om.size < need:
        why = " (with sigma estimated from the scatter: one more than the parameters)" \
            if estimate_sigma else ""
        raise ValueError(f"{om.size} data point(s) cannot determine {n_params} parameter(s): "
                         f"need at least {need}{why}")
    sg = None
    if sigma is not None:
        if np.ndim(sigma) == 0:
            s = check_finite("sigma", sigma)
            sg = np.full(om.size, s)
        else:
            sg = arr("sigma", sigma)
            if sg.size != om.size:
                raise ValueError(f"sigma must be a number or have one value per row "
                                 f"({om.size}), got {sg.size}")
        for i in range(om.size):
            if not (math.isfinite(sg[i]) and sg[i] > 0):
                raise ValueError(f"{_row(i, om[i], labels)}: sigma must be finite and > 0, "
                                 f"got {show(sg[i])}")
            if sg[i] < MIN_RELATIVE_SIGMA * ga[i]:
                raise ValueError(f"{_row(i, om[i], labels)}: sigma = {show(sg[i])} is below "
                                 f"{MIN_RELATIVE_SIGMA:g} x gamma_c = "
                                 f"{MIN_RELATIVE_SIGMA * ga[i]:.3g}: no model's onset is "
                                 "known that well (the periodic model's rtol floor is 1e-10), "
                                 "and the weighted residuals would overflow")
    return om, ga, sg


# --------------------------------------------------------------------------- models
def _kappa_min(column: Column) -> float:
    """Smallest kappa a Column with this length and gravity accepts (static overlap of
    the bottom contact at most ``MAX_STATIC_OVERLAP`` bead diameters)."""
    from shakenv.column import MAX_STATIC_OVERLAP

    return 2.0 * math.sqrt(2.0) * column.gravity * column.length / (
        2.0 * MAX_STATIC_OVERLAP) ** 1.5


class _Evaluator:
    """Model onsets at the data frequencies as a function of x = ln p (internal)."""

    def __init__(self, base: Column, omegas: np.ndarray, names: tuple[str, ...],
                 criterion: str):
        self.base = base
        self.omegas = omegas
        self.names = names
        self.criterion = criterion
        self.n_evaluations = 0  # onset solves (periodic) or point evaluations (closed form)
        self.n_jacobian = 0  # Jacobian evaluations (one per parameter vector)
        self.labels: Sequence[str] | None = None  # the rows' names in messages
        self._cache: OrderedDict[tuple, Any] = OrderedDict()

    def row(self, i: int) -> str:
        """Data row i and its frequency, for messages."""
        return _row(i, float(self.omegas[i]), self.labels)

    def column(self, x: np.ndarray) -> Column:
        values = {n: float(math.exp(v)) for n, v in zip(self.names, x, strict=True)}
        return self.base.replace(**values)

    def _remember(self, key: tuple, value: Any) -> None:
        self._cache[key] = value
        self._cache.move_to_end(key)
        while len(self._cache) > 16:
            self._cache.popitem(last=False)

    def gammas(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def log_jacobian(self, x: np.ndarray) -> np.ndarray:
        """d ln Gamma_i / d x_j, shape (n, k)."""
        raise NotImplementedError

    def errors(self, x: np.ndarray) -> np.ndarray:
        """Relative error bounds of the onsets within the model (0 for closed forms)."""
        return np.zeros(self.omegas.size)

    def finish(self, x: np.ndarray, sigma: np.ndarray) -> tuple[bool, str]:
        """Verify the onsets at the estimate; (redo the fit?, message)."""
        return False, ""


class _ClosedForm(_Evaluator):
    def __init__(self, base, omegas, names, criterion, model: str):
        super().__init__(base, omegas, names, criterion)
        self.model = model
        self.fn = continuum_inverse_response if model == "continuum" else linear_threshold

    def _values(self, col: Column) -> np.ndarray:
        with np.errstate(all="ignore"):
            g = np.asarray(self.fn(col, self.omegas), dtype=float)
        self.n_evaluations += self.omegas.size
        return np.where(np.isfinite(g) & (g > 0), g, np.nan)

    def gammas(self, x):
        key = tuple(np.asarray(x, float))
        if key not in self._cache:
            try:
                col = self.column(x)
            except ValueError:
                return np.full(self.omegas.size, np.nan)
            self._remember(key, self._values(col))
        return self._cache[key]

    def log_jacobian(self, x):
        self.n_jacobian += 1
        x = np.asarray(x, float)
        out = np.empty((self.omegas.size, x.size))
        for j in range(x.size):
            hi, lo = x.copy(), x.copy()
            hi[j] += FD_STEP
            lo[j] -= FD_STEP
            out[:, j] = (np.log(self.gammas(hi)) - np.log(self.gammas(lo))) / (2 * FD_STEP)
        return out


def _onset_log_sensitivities(onset) -> tuple[np.ndarray, np.ndarray]:
    """d ln Gamma_c / d (ln kappa, ln beta) and dW / d ln p of an onset orbit
    (``shakenv.models.periodic.orbit.onset_sensitivities``: the implicit-function theorem on
    the bordered onset system)."""
    from shakenv.models.periodic.orbit import onset_sensitivities

    return onset_sensitivities(onset)


@dataclass
class _Anchor:
    """A solved onset at x, with its derivatives in x when known (warm starts)."""

    onset: Any
    x: np.ndarray
    d_amp: np.ndarray | None = None  # dA0/dx, (k,)
    d_w: np.ndarray | None = None  # dW/dx, (k, N, M)

    def guess(self, x: np.ndarray):
        """The onset predicted at x to first order (an ``OnsetOrbit`` to start from)."""
        from dataclasses import replace

        on = self.onset
        dx = np.asarray(x, float) - self.x
        if self.d_amp is None or not np.any(dx) or np.max(np.abs(dx)) > PREDICT_MAX_STEP:
            return on
        amp = on.amplitude + float(self.d_amp @ dx)
        if not 0.5 * on.amplitude < amp < 2.0 * on.amplitude:
            return on
        w = on.orbit.w.copy()  # (M, N + 1), the table first
        w[:, 0] *= amp / on.amplitude
        w[:, 1:] += np.tensordot(dx, self.d_w, axes=1).T
        om = on.orbit.drive.omega
        return replace(on, gamma=amp * om * om / on.orbit.column.gravity,
                       orbit=replace(on.orbit, w=w))


#: Onset orbits are predicted to first order from the last accepted point for steps up to
#: this size in ln p (beyond it the plain onset there is the start).
PREDICT_MAX_STEP = 0.5


def _raw_tail(onset) -> float:
    """The uncalibrated spectral-tail estimate of an onset's relative error (what
    ``onset_orbit`` reports as ``error_bound`` at fixed harmonics)."""
    ls = onset.log_slope
    return onset.orbit.truncation_error / ls if ls > 0 else math.inf


class _Periodic(_Evaluator):
    def __init__(self, base, omegas, names, criterion, rtol: float, jacobian: str,
                 stability: bool):
        super().__init__(base, omegas, names, criterion)
        self.rtol = rtol
        self.jacobian = jacobian
        self.stability = stability
        self.idx = [FIT_PARAMETERS.index(n) for n in names]
        self.harmonics: list[int | str] = ["auto"] * omegas.size
        self.anchor: list[_Anchor | None] = [None] * omegas.size
        self.calibration: list[tuple[float, float]] = []  # (adaptive error, raw tail) at H
        self.final: list[Any] | None = None
        self.verification = ""

    def onsets(self, x, harmonics=None, stability=False, cold=False):
        from shakenv.models.periodic.orbit import onset_orbit

        x = np.asarray(x, float)
        hs = list(harmonics) if harmonics else list(self.harmonics)
        key = (tuple(x), stability, tuple(hs))
        if key in self._cache:
            return self._cache[key]
        try:
            col = self.column(x)
        except ValueError:
            return None
        out = []
        prev = None
        for i, w in enumerate(self.omegas):
            anchor = None if cold else self.anchor[i]
            guess = anchor.guess(x) if anchor is not None else None
            if guess is None and prev is not None and abs(math.log(w / prev.orbit.drive.omega)
                                                          ) < 0.25:
                guess = prev  # continuation in the frequency on a cold start
            try:
                on = onset_orbit(col, float(w), rtol=self.rtol, harmonics=hs[i],
                                 stability=stability, guess=guess)
            except ValueError:  # a frequency below the model's range at these parameters
                on = None
            self.n_evaluations += 1
            if on is not None and not math.isfinite(on.gamma):
                on = None
            out.append(on)
            prev = on if on is not None else prev
        self._remember(key, out)
        return out

    def gammas(self, x):
        ons = self.onsets(x)
        if ons is None:
            return np.full(self.omegas.size, np.nan)
        return np.array([o.gamma if o is not None else np.nan for o in ons])

    def fix_harmonics(self, x, cold: bool = True) -> list:
        """Adaptive onsets at x; fixes each frequency's H (and warm start) from them, and
        keeps (adaptive error, raw tail) to calibrate the error estimates at fixed H."""
        x = np.asarray(x, float)
        ons = self.onsets(x, harmonics=["auto"] * self.omegas.size, cold=cold)
        if ons is None or any(o is None for o in ons):
            bad = [i for i, o in enumerate(ons or [None] * self.omegas.size) if o is None]
            raise ValueError(f"the periodic model finds no onset at "
                             f"{self.row(bad[0])} for "
                             f"{self.column(x).describe()}")
        self.harmonics = [o.orbit.harmonics for o in ons]
        self.anchor = [_Anchor(o, x) for o in ons]
        self.calibration = [(o.error_bound, _raw_tail(o)) for o in ons]
        # the same onsets under the fixed harmonics (a re-solve would reproduce them)
        self._remember((tuple(x), False, tuple(self.harmonics)), ons)
        return ons

    def log_jacobian(self, x):
        self.n_jacobian += 1
        x = np.asarray(x, float)
        ons = self.onsets(x)
        if ons is None or any(o is None for o in ons):
            raise ValueError("no onset at a point the optimiser accepted")
        k = len(self.names)
        out = np.empty((self.omegas.size, k))
        if self.jacobian == "implicit":
            for i, on in enumerate(ons):
                dlog, dw = _onset_log_sensitivities(on)
                out[i] = dlog[self.idx]
                # the optimiser accepted x: predict the onsets from here on
                self.anchor[i] = _Anchor(on, x, dlog[self.idx] * on.amplitude, dw[self.idx])
            return out
        self.anchor = [_Anchor(o, x) for o in ons]
        for j in range(k):
            hi, lo = x.copy(), x.copy()
            hi[j] += FD_STEP
            lo[j] -= FD_STEP
            out[:, j] = (np.log(self.gammas(hi)) - np.log(self.gammas(lo))) / (2 * FD_STEP)
        return out

    def errors(self, x):
        """Relative error estimates of the onsets at x: the adaptive (calibrated) error at
        the point where H was fixed, scaled by the growth of the raw spectral tail since
        (``finish`` replaces them by the adaptive re-solve's where it re-solved)."""
        ons = self.final or self.onsets(x)
        out = np.empty(self.omegas.size)
        for i, o in enumerate(ons):
            e0, t0 = self.calibration[i]
            out[i] = e0 * max(1.0, _raw_tail(o) / t0) if t0 > 0 else _raw_tail(o)
        return out

    def finish(self, x, sigma):
        """Check the onsets at the estimate x; (refit?, message).

        Their error estimate (``errors``) must stay below VERIFY_SIGMA_FRACTION sigma,
        else they are re-solved with adaptive harmonics at x: if that moves an onset by
        more than VERIFY_SIGMA_FRACTION sigma, H is updated and the fit repeated. With
        ``stability`` the onsets at x are re-solved (warm, same H) with the Floquet check.
        """
        x = np.asarray(x, float)
        fixed = self.gammas(x)
        errs = self.errors(x)
        msgs = []
        if np.all(errs * fixed <= VERIFY_SIGMA_FRACTION * sigma):
            self.verification = ("onset errors from the spectral tail at fixed H, "
                                 "calibrated by the adaptive solve at the start")
            ons = self.onsets(x)
            redo = False
        else:
            worst = int(np.argmax(errs * fixed / sigma))
            old_h = list(self.harmonics)
            ons = self.fix_harmonics(x, cold=False)
            shift = np.array([o.gamma for o in ons]) - fixed
            moved = float(np.max(np.abs(shift) / sigma))
            redo = moved > VERIFY_SIGMA_FRACTION and self.harmonics != old_h
            self.verification = (f"re-solved with adaptive harmonics at the estimate "
                                 f"({self.row(worst)} had an error "
                                 f"estimate of {errs[worst] * fixed[worst] / sigma[worst]:.2g}"
                                 f" sigma); onsets moved by up to {moved:.2g} sigma"
                                 + ("; refitted with the new harmonics" if redo else ""))
            if redo:
                return True, self.verification
        if self.stability:
            ons = self.onsets(x, stability=True)
        else:
            self.verification += "; Floquet stability not checked (stability=False)"
        self.final = ons
        for i, o in enumerate(ons):
            if o is None:
                msgs.append(f"{self.row(i)}: no onset at the estimate")
                continue
            if self.stability and o.orbit.stable is False:
                msgs.append(f"{self.row(i)}: the onset orbit is unstable "
                            f"(Floquet multiplier {o.orbit.floquet_max:.4g}): not the "
                            "physical state")
            if not o.orbit.contacts_hold:
                msgs.append(f"{self.row(i)}: a contact below the top "
                            "unloads first: not the physical onset")
        return False, "; ".join(msgs)


def _evaluator(model: str, base: Column, omegas, names, criterion, rtol, jacobian,
               stability, labels: Sequence[str] | None = None):
    if model == "periodic":
        if criterion != "force":
            raise ValueError(f"criterion {criterion!r}: the periodic model answers the force "
                             "criterion only (the geometric onset is not a property of the "
                             "unclamped orbit); fit with criterion='force'")
        from shakenv.models.periodic.orbit import (
            highest_supported_omega,
            lowest_supported_omega,
        )

        lowest = lowest_supported_omega(base)
        if omegas[0] < lowest:
            raise ValueError(f"{_row(0, float(omegas[0]), labels)}: below the periodic "
                             f"model's range (omega >= {lowest:.4g} rad/s for this column); "
                             "use model='continuum' or 'linear', or drop the row")
        highest = highest_supported_omega(base)
        if omegas[-1] > highest:
            last = _row(omegas.size - 1, float(omegas[-1]), labels)
            raise ValueError(f"{last}: above the periodic model's range (omega <= "
                             f"{highest:.4g} rad/s, where g / omega² stays a normal float); "
                             "drop the row")
        ev = _Periodic(base, omegas, names, criterion, rtol, jacobian, stability)
    else:
        ev = _ClosedForm(base, omegas, names, criterion, model)
    ev.labels = labels
    return ev


# --------------------------------------------------------------------------- problem
class _Problem:
    """Residuals and their Jacobian in x = ln p for one data set (internal)."""

    def __init__(self, ev: _Evaluator, gammas: np.ndarray, sigma: np.ndarray):
        self.ev = ev
        self.data = gammas
        self.sigma = sigma

    def residuals(self, x) -> np.ndarray:
        g = self.ev.gammas(np.asarray(x, float))
        r = (g - self.data) / self.sigma
        return np.where(np.isfinite(r), r, np.inf)

    def jac(self, x) -> np.ndarray:
        x = np.asarray(x, float)
        cached = self.last_jac(x)
        if cached is not None:
            return cached
        g = self.ev.gammas(x)
        jac = (g / self.sigma)[:, None] * self.ev.log_jacobian(x)
        self._last = (x.copy(), jac)
        return jac

    def last_jac(self, x) -> np.ndarray | None:
        """The Jacobian last computed, if it was at x."""
        last = getattr(self, "_last", None)
        return last[1] if last is not None and np.array_equal(last[0], x) else None

    def ssr(self, x) -> float:
        r = self.residuals(x)
        return float(r @ r)


#: least_squares' own tolerances, tight: the fit normally stops on ``GN_STOP`` (a
#: statistical criterion; a relative cost change says little when chi² is large), and
#: ``fit_material`` checks that a Gauss-Newton step from the estimate is below 1 % of every
#: stderr.
LS_FTOL = 1e-12
LS_XTOL = 1e-10


#: The optimiser also stops (status -2) once a Gauss-Newton step from the current point is
#: below this fraction of every parameter's linearised stderr: the estimate is then
#: settled far below its statistical uncertainty.
GN_STOP = 3e-3


def _least_squares(prob: _Problem, x0, lb, ub, estimated: bool = False):
    x0 = np.clip(np.asarray(x0, float), lb + 1e-9, ub - 1e-9)
    r0 = prob.residuals(x0)
    if not np.all(np.isfinite(r0)):
        bad = int(np.argmax(~np.isfinite(r0)))
        raise ValueError(f"the model has no onset at {prob.ev.row(bad)} "
                         f"for the start {prob.ev.column(x0).describe()}")
    dof = max(r0.size - x0.size, 1)

    def settled(intermediate_result) -> None:
        x = np.asarray(intermediate_result.x, float)
        jac = prob.last_jac(x)
        if jac is None:
            return
        r = np.asarray(intermediate_result.fun, float)
        scale2 = float(r @ r) / dof if estimated else 1.0
        try:
            cov = np.linalg.inv(jac.T @ jac) * scale2
        except np.linalg.LinAlgError:
            return
        se = np.sqrt(np.abs(np.diag(cov)))
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        if np.all(np.isfinite(se)) and np.all(np.abs(step) <= GN_STOP * se):
            raise StopIteration

    return least_squares(prob.residuals, x0, jac=prob.jac, bounds=(lb, ub), method="trf",
                         x_scale=1.0, ftol=LS_FTOL, xtol=LS_XTOL, gtol=1e-8, max_nfev=200,
                         callback=settled)


def _refine_minimum(prob: _Problem, x: np.ndarray, free: list[int], lb, ub, tol: float,
                    maxit: int = 20) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Minimise the SSR over the ``free`` coordinates from x (the others fixed).

    Gauss-Newton with step halving, until the step's predicted decrease of the SSR,
    ||J_f s||², falls below ``tol``; that last step is not evaluated but applied to the
    linear model (r + J_f s, SSR - ||J_f s||²; its error is of higher order in a step that
    lowers the SSR by less than tol). Returns (x, SSR, r, J)."""
    x = np.asarray(x, float).copy()
    r = prob.residuals(x)
    ssr = float(r @ r)
    if not math.isfinite(ssr):
        return x, math.inf, r, np.full((r.size, x.size), np.nan)
    jac = prob.jac(x)
    for _ in range(maxit):
        if not free:
            break
        jf = jac[:, free]
        step = np.linalg.lstsq(jf, -r, rcond=None)[0]
        xt = x.copy()
        xt[free] = np.clip(x[free] + step, lb[free], ub[free])
        step = xt[free] - x[free]
        lin = jf @ step
        pred = float(lin @ lin)
        if pred < tol:
            x, r = xt, r + lin
            ssr = float(r @ r)
            break
        lam = 1.0
        while lam > 1e-3:
            xt = x.copy()
            xt[free] = x[free] + lam * step
            rt = prob.residuals(xt)
            st = float(rt @ rt)
            if np.isfinite(st) and st <= ssr:
                break
            lam *= 0.5
        else:
            break
        x, r, ssr = xt, rt, st
        jac = prob.jac(x)
    return x, ssr, r, jac


# --------------------------------------------------------------------------- intervals
#: A profile-interval end is accepted when the signed root of the chi² rise is within this
#: of its target (the end then lies within ~PROFILE_TOL stderr of the exact one).
PROFILE_TOL = 0.01


def _profile_side(prob, j, side, x_hat, ssr_min, se, slope, scale2, delta, lb, ub
                  ) -> tuple[float, str, float, np.ndarray]:
    """One end of the profile-likelihood interval of x_j (ln p_j).

    Solves q(t) = sqrt((P(t) - SSR_min) / s²) = sqrt(Delta) on one side (+1/-1) of x_hat_j
    by Newton on q (linear in t for a quadratic likelihood), safeguarded by bisection once
    bracketed and by steps of at most ``PROFILE_MAX_STEP`` in ln p beyond the last point
    inside. P(t) is the SSR minimised over the other parameters by Gauss-Newton, started
    on the profile path: from the nearest point inside along the path's tangent there
    (-(J_f^T J_f)^{-1} J_f^T J_j; at x_hat ``slope`` = C_fj / C_jj, the same to first
    order); dP/dt = 2 r . J_j (envelope theorem). Returns (t, note, lowest SSR seen, x
    there): note "open" when the profile stays below the threshold up to the search bound,
    "lower" when it found a lower SSR than the estimate's (the search stops: the fit is not
    at its minimum), "not converged"."""
    k = x_hat.size
    free = [i for i in range(k) if i != j]
    z = math.sqrt(delta)
    edge = ub[j] if side > 0 else lb[j]
    step0 = z * se if math.isfinite(se) and se > 0 else PROFILE_MAX_STEP
    t = x_hat[j] + side * min(step0, PROFILE_MAX_STEP, abs(edge - x_hat[j]))
    inside = (x_hat[j], x_hat.copy(), np.asarray(slope, float))  # (t, x, tangent), q < z
    outside = math.nan
    lowest, x_low = ssr_min, x_hat.copy()
    for _ in range(PROFILE_MAXIT):
        t_in, x_in, tan_in = inside
        xs = np.clip(x_in + tan_in * (t - t_in), lb, ub)
        xs[j] = t
        x, ssr, r, jac = _refine_minimum(prob, xs, free, lb, ub, PROFILE_TOL ** 2 * scale2)
        if not math.isfinite(ssr):  # no model answer there: treat as far outside
            outside = t
            t = 0.5 * (t_in + outside)
            continue
        if ssr < lowest:
            lowest, x_low = ssr, x.copy()
        if ssr < ssr_min - LOWER_TOL * scale2:
            return t, "lower", lowest, x_low
        q = math.sqrt(max(ssr - ssr_min, 0.0) / scale2)
        if abs(q - z) <= PROFILE_TOL:
            return t, "", lowest, x_low
        jf = jac[:, free]
        tangent = np.zeros(k)
        tangent[j] = 1.0
        if free:
            tangent[free] = -np.linalg.lstsq(jf, jac[:, j], rcond=None)[0]
        if q < z:
            inside = (t, x, tangent)
            if abs(t - edge) < 1e-12:
                return edge, "open", lowest, x_low
        else:
            outside = t
        dq = side * float(r @ jac[:, j]) / scale2 / max(q, 1e-300)  # dq / d|t - x_hat_j|
        t_new = t + side * (z - q) / dq if dq > 0 else math.nan
        t_in = inside[0]
        if math.isfinite(outside):
            lo_t, hi_t = sorted((t_in, outside))
            if not (math.isfinite(t_new) and lo_t < t_new < hi_t):
                t_new = 0.5 * (t_in + outside)
        elif not math.isfinite(t_new) or side * (t_new - t_in) <= 0:
            t_new = t_in + side * PROFILE_MAX_STEP
        t_new = t_in + side * min(side * (t_new - t_in), PROFILE_MAX_STEP)
        t = min(t_new, edge) if side > 0 else max(t_new, edge)
    return t, "not converged", lowest, x_low


#: Largest step of the profile search beyond its last point inside the interval (ln p).
PROFILE_MAX_STEP = 1.0
#: Profile points per interval end at most.
PROFILE_MAXIT = 30
#: A profile point below the estimate's SSR by more than this (in chi² units) means the fit
#: did not find its minimum: the fit is restarted from there (at most MAX_RESTARTS times).
LOWER_TOL = 1e-3
MAX_RESTARTS = 2


def _profile_intervals(prob, x_hat, ssr_min, se, log_cov, scale2, delta, lb, ub):
    """Profile-likelihood ends of every parameter. Returns (ends [(lo, hi)] in ln p,
    flags [(lo_note, hi_note)], notes, lowest SSR seen, x there)."""
    out = []
    flags = []
    notes = []
    lowest, x_low = ssr_min, x_hat.copy()
    for j in range(x_hat.size):
        ends = []
        if np.all(np.isfinite(log_cov)) and log_cov[j, j] > 0:
            slope = log_cov[:, j] / log_cov[j, j]
        else:
            slope = np.zeros(x_hat.size)
        fl = []
        for side in (-1, 1):
            t, note, low, xl = _profile_side(prob, j, side, x_hat, ssr_min, se[j], slope,
                                             scale2, delta, lb, ub)
            if low < lowest:
                lowest, x_low = low, xl
            fl.append(note)
            if note == "lower":
                return out, flags, notes, lowest, x_low
            if note == "open":
                t = -math.inf if side < 0 else math.inf
                notes.append(f"{prob.ev.names[j]}: the profile stays below the threshold up "
                             f"to the search bound on the {'lower' if side < 0 else 'upper'} "
                             "side (interval open)")
            elif note:
                notes.append(f"{prob.ev.names[j]}: profile end not converged")
            ends.append(t)
        out.append(tuple(ends))
        flags.append(tuple(fl))
    return out, flags, notes, lowest, x_low


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class MaterialFit:
    """Material constants fitted to measured onsets (``fit_material``). SI units.

    Attributes
    ----------
    kappa : float
        Elastic constant in m²/s² (fitted, or the column's when not in ``fitted``).
    beta : float
        Dissipative constant in m²/s (idem).
    kappa_stderr, beta_stderr : float
        Linearised standard errors (m²/s², m²/s; delta method p sqrt(C_ln p)); NaN for a
        parameter that was not fitted.
    fitted : tuple of str
        The fitted parameters, in the order of the matrices.
    covariance : ndarray (k, k)
        Linearised covariance of the fitted parameters in SI units.
    log_covariance : ndarray (k, k)
        Covariance of ln p (what the fit works in; sqrt of its diagonal = relative stderr).
    correlation : ndarray (k, k)
    residuals : ndarray (n,)
        (model - data) / sigma at the estimate (sigma estimated: in units of s Gamma_i).
    chi2 : float
        Sum of squared residuals.
    dof : int
        n - k.
    p_value : float
        P(chi²_dof >= chi2): small values say the model does not explain the data within
        their errors. NaN when sigma was estimated.
    sigma : ndarray (n,)
        The standard errors used (given, or s Gamma_i estimated).
    sigma_estimated : bool
    omegas, gammas : ndarray (n,)
        The data (rad/s, dimensionless).
    model_gammas : ndarray (n,)
        The model's onset at the data frequencies for the fitted material.
    model_errors : ndarray (n,)
        The model's own relative error bound of each onset (periodic: truncation; 0 for
        the closed forms).
    model, criterion : str
    column : Column
        The column with the fitted constants.
    start : dict
        The starting point {"kappa", "beta"} (the continuum fit for the nonlinear model).
    n_model_evaluations : int
        Onset solves (periodic) or onset values (closed forms) of the fitted model, all
        phases (fit, verification, intervals).
    n_jacobian_evaluations : int
        Jacobian evaluations of the fitted model (each one elimination per frequency with
        jacobian="implicit").
    n_start_evaluations : int
        Onset values of the continuum theory's fit that gave the start (0 without it).
    wall_time : float
        Seconds, all phases (intervals included).
    fit_time : float
        Seconds to the estimate and its covariance (before the intervals).
    jacobian : str
        How the Jacobian was computed ("implicit", or "fd, step 1e-05 in ln p").
    identifiable : bool
        False when a parameter is not determined (see ``identifiability``).
    identifiability : str
        The verdict with its numbers: "identifiable", "poorly determined: ..." or "not
        identifiable: ...".
    warning : str or None
        The identifiability warning (also issued as an ``IdentifiabilityWarning``).
    condition_number : float
        Of the sigma-weighted Jacobian in ln p with unit columns (1: orthogonal
        sensitivities; large: the parameters act through one combination).
    interval_method : str
        "profile", "linear" or "bootstrap", with what it did.
    level : float
        Coverage probability of the intervals.
    intervals : dict
        name -> (low, high) in SI units at ``level`` by ``interval_method`` (an end is
        +-inf where the interval is open within the search range).
    linear_intervals : dict
        name -> (low, high): exp(ln p +- z se), for comparison.
    converged : bool
        The optimiser stopped on a tolerance, a Gauss-Newton step from the estimate is
        below 1 % of every stderr, no parameter sits on its search bound, the model's
        onsets at the estimate converged (periodic: adaptive harmonics, Floquet-stable,
        every contact holding) and their error is below a tenth of sigma.
    message : str
    """

    kappa: float
    beta: float
    kappa_stderr: float
    beta_stderr: float
    fitted: tuple[str, ...]
    covariance: np.ndarray = field(repr=False)
    log_covariance: np.ndarray = field(repr=False)
    correlation: np.ndarray = field(repr=False)
    residuals: np.ndarray = field(repr=False)
    chi2: float
    dof: int
    p_value: float
    sigma: np.ndarray = field(repr=False)
    sigma_estimated: bool
    omegas: np.ndarray = field(repr=False)
    gammas: np.ndarray = field(repr=False)
    model_gammas: np.ndarray = field(repr=False)
    model_errors: np.ndarray = field(repr=False)
    model: str
    criterion: str
    column: Column
    start: dict
    n_model_evaluations: int
    n_jacobian_evaluations: int
    n_start_evaluations: int
    wall_time: float
    fit_time: float
    jacobian: str
    identifiable: bool
    identifiability: str
    warning: str | None
    condition_number: float
    interval_method: str
    level: float
    intervals: dict
    linear_intervals: dict
    converged: bool
    message: str

    def stderr(self, name: str) -> float:
        return getattr(self, f"{name}_stderr")

    def summary(self) -> str:
        """A plain-text table of the estimates, intervals and diagnostics."""
        pct = f"{100 * self.level:g} %"
        units = {"kappa": "m^2/s^2", "beta": "m^2/s"}
        lines = [f"model {self.model} ({self.criterion} criterion), {self.omegas.size} "
                 f"onsets, N = {self.column.n_beads}, L = {self.column.length:g} m, "
                 f"g = {self.column.gravity:g} m/s^2",
                 f"| parameter | estimate | stderr | {pct} interval ({self.interval_method}) "
                 f"| {pct} linearised | unit |", "|---|---:|---:|---|---|---|"]
        for name in self.fitted:
            lo, hi = self.intervals[name]
            llo, lhi = self.linear_intervals[name]
            lines.append(f"| {name} | {getattr(self, name):.5g} | {self.stderr(name):.3g} | "
                         f"[{lo:.5g}, {hi:.5g}] | [{llo:.5g}, {lhi:.5g}] | {units[name]} |")
        for name in FIT_PARAMETERS:
            if name not in self.fitted:
                lines.append(f"| {name} | {getattr(self, name):.5g} (fixed) | | | | "
                             f"{units[name]} |")
        if len(self.fitted) == 2:
            lines.append(f"correlation(ln kappa, ln beta) = {self.correlation[0, 1]:+.3f}, "
                         f"condition number {self.condition_number:.3g}")
        gof = (f"chi2 = {self.chi2:.3g} for {self.dof} dof, p = {self.p_value:.3g}"
               if not self.sigma_estimated else
               f"sigma estimated from the scatter: {self.sigma[0] / self.gammas[0]:.3g} "
               f"relative (no goodness-of-fit test)")
        lines.append(gof)
        lines.append(f"identifiability: {self.identifiability}")
        lines.append(f"converged: {self.converged}" + (f" ({self.message})" if self.message
                                                       else ""))
        start = (f" (+ {self.n_start_evaluations} continuum values for the start)"
                 if self.n_start_evaluations else "")
        unit = "onset solves" if self.model == "periodic" else "onset values"
        lines.append(f"cost: {self.n_model_evaluations} {unit}{start}, "
                     f"{self.n_jacobian_evaluations} Jacobians ({self.jacobian}), "
                     f"{self.fit_time:.3g} s to the estimate, {self.wall_time:.3g} s in all")
        return "\n".join(lines)


# --------------------------------------------------------------------------- verdict
def _identifiability(names, jac_w, log_cov, omegas, column, flags=None, level_ci=0.95
                     ) -> tuple[bool, str, float]:
    """(identifiable, verdict, condition number); see the module docstring. ``flags``:
    the profile's (lower, upper) notes per parameter ("open": the profile interval
    reaches the search bound on that side)."""
    from analysis.theory import resonances

    k = len(names)
    norms = np.linalg.norm(jac_w, axis=0)
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(jac_w / norms)) if np.all(norms > 0) else math.inf
    se = np.sqrt(np.maximum(np.diag(log_cov), 0.0))
    w1 = float(resonances(column, 1)[0])
    far = bool(np.max(omegas) < FAR_BELOW * w1)
    why = []
    level = 0  # 0 identifiable, 1 poorly determined, 2 not identifiable
    for name, s in zip(names, se, strict=True):
        if not s <= NOT_DETERMINED:
            level = 2
            why.append(f"{name} is not determined (relative stderr {s:.3g} > "
                       f"{NOT_DETERMINED:g})")
        elif s > POORLY_DETERMINED:
            level = max(level, 1)
            why.append(f"{name} is poorly determined (relative stderr {s:.3g})")
    if k == 2 and np.all(np.isfinite(log_cov)):
        corr = log_cov[0, 1] / (se[0] * se[1]) if se[0] * se[1] > 0 else 1.0
        if abs(corr) > MAX_CORRELATION:
            level = max(level, 1)
            # the best-determined combination: the Fisher matrix's largest eigenvector
            vals, vecs = np.linalg.eigh(jac_w.T @ jac_w)
            v = vecs[:, -1] / vecs[np.argmax(np.abs(vecs[:, -1])), -1]
            why.append(f"ln kappa and ln beta are correlated {corr:+.4f}: the data fix "
                       f"mainly kappa^{v[0]:.3g} beta^{v[1]:.3g}")
    for name, fl in zip(names, flags or [("", "")] * k, strict=True):
        sides = [side for side, f in zip(("below", "above"), fl, strict=True) if f == "open"]
        if sides:
            level = 2
            why.append(f"the data do not bound {name} from {' or '.join(sides)} (its "
                       f"{100 * level_ci:g} % profile interval reaches the search bound, a "
                       f"factor {SEARCH_FACTOR:g} from the start"
                       + (" or the smallest kappa a Column accepts" if name == "kappa"
                          and "below" in sides else "") + ")")
    if not np.isfinite(cond):
        level = 2
        why.append("the Jacobian is singular")
    if far and level > 0:
        why.append(f"every frequency lies below {FAR_BELOW:g} w_1 = {FAR_BELOW * w1:.4g} rad/s "
                   "(w_1 the first resonance of the fitted material): there R^{-1} = 1 - "
                   "(2/5) T w^2 + O(w^4) with T ~ kappa^{-2/3}, so the onsets fix kappa and "
                   "beta enters only at order w^4; add frequencies near w_1")
    verdict = ["identifiable", "poorly determined", "not identifiable"][level]
    if why:
        verdict += ": " + "; ".join(why)
    return level < 2, verdict, cond


# --------------------------------------------------------------------------- the fit
def _check_fit(fit) -> tuple[str, ...]:
    if isinstance(fit, str):
        fit = (fit,)
    try:
        names = tuple(fit)
    except TypeError:
        raise ValueError(f"fit must be a sequence of parameter names, got {show(fit)}"
                         ) from None
    if not names or len(set(names)) != len(names) or any(
            n not in FIT_PARAMETERS for n in names):
        raise ValueError(f"fit must name distinct parameters among "
                         f"{', '.join(map(repr, FIT_PARAMETERS))}, got {show(fit)}")
    return tuple(n for n in FIT_PARAMETERS if n in names)  # canonical order


def _bounds(column: Column, names, x0) -> tuple[np.ndarray, np.ndarray]:
    lb = np.array(x0, float) - math.log(SEARCH_FACTOR)
    ub = np.array(x0, float) + math.log(SEARCH_FACTOR)
    for j, n in enumerate(names):
        if n == "kappa":
            lb[j] = max(lb[j], math.log(_kappa_min(column) * 1.01))
    return lb, ub


def _ls_ok(res) -> bool:
    """least_squares stopped on a tolerance (status > 0) or on ``GN_STOP`` (-2)."""
    return res.status > 0 or res.status == -2


def _fit_core(ev: _Evaluator, data, sigma, x0, lb, ub, estimated=False):
    """least_squares (and for the periodic model the verification rounds)."""
    prob = _Problem(ev, data, sigma)
    res = None
    note = ""
    for _ in range(MAX_ROUNDS):
        res = _least_squares(prob, x0, lb, ub, estimated)
        scale = 1.0
        if estimated:  # sigma_i = s Gamma_i with s from the scatter
            scale = math.sqrt(float(res.fun @ res.fun) / max(data.size - res.x.size, 1))
        redo, note = ev.finish(res.x, sigma * scale)
        if not redo:
            break
        x0 = res.x
    return prob, res, note


def _estimate(ev: _Evaluator, ga, weights, x0, lb, ub, estimated: bool, names, rtol
              ) -> dict:
    """The least-squares estimate from x0, its linearised covariance and checks."""
    prob, res, note = _fit_core(ev, ga, weights, x0, lb, ub, estimated)
    k = len(names)
    x_hat = np.asarray(res.x, float)
    r = res.fun
    ssr = float(r @ r)
    jac_raw = prob.jac(x_hat)
    dof = ga.size - k
    scale2 = ssr / dof if estimated else 1.0
    if estimated and not scale2 > 0:
        scale2 = 1e-300
    jac_w = jac_raw / math.sqrt(scale2)
    try:
        log_cov = np.linalg.inv(jac_w.T @ jac_w)
        if not np.all(np.isfinite(log_cov)) or np.any(np.diag(log_cov) < 0):
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:
        log_cov = np.full((k, k), np.inf)
    se = np.sqrt(np.abs(np.diag(log_cov)))
    # a Gauss-Newton step from the estimate: the estimate is a minimum to this accuracy
    gn = np.linalg.lstsq(jac_raw, -r, rcond=None)[0]
    msgs = []
    ok = _ls_ok(res)
    if not ok:
        msgs.append(f"least_squares: {res.message}")
    if not np.all(np.isfinite(se)):
        # no information on some parameter (the onsets do not move with it at these
        # frequencies, or sigma swamps every change): the step test below would pass
        # trivially and the estimate is only the start
        ok = False
        msgs.append("the linearised covariance is singular (an infinite stderr): the data "
                    "do not determine the fitted parameters, the estimate is the start")
    if np.any(np.abs(gn) > 0.01 * se):
        ok = False
        msgs.append("a Gauss-Newton step from the estimate exceeds 1 % of a stderr")
    on_bound = [n for j, n in enumerate(names) if min(x_hat[j] - lb[j], ub[j] - x_hat[j])
                < 1e-6]
    if on_bound:
        ok = False
        msgs.append(f"{', '.join(on_bound)} at the search bound (a factor {SEARCH_FACTOR:g} "
                    "from the start, or the smallest kappa a Column accepts)")
    if note:  # the periodic model's checks at the estimate (stability, contacts)
        ok = False
        msgs.append(note)
    sigma_used = weights * math.sqrt(scale2) if estimated else weights
    model_g = ev.gammas(x_hat)
    errs = ev.errors(x_hat)
    if isinstance(ev, _Periodic):
        msgs.insert(0, f"periodic onsets to rtol {rtol:.2g}, H = "
                       f"{', '.join(str(h) for h in ev.harmonics)}; {ev.verification}")
        if ev.final is not None and all(o is not None for o in ev.final):
            model_g = np.array([o.gamma for o in ev.final])
    if not np.all(errs * model_g <= VERIFY_SIGMA_FRACTION * sigma_used):
        ok = False
        msgs.append(f"the model's onset error reaches {np.max(errs * model_g / sigma_used):.2g}"
                    f" sigma (rtol = {rtol:g}): lower rtol")
    return {"prob": prob, "x": x_hat, "ssr": ssr, "scale2": scale2, "jac_w": jac_w,
            "log_cov": log_cov, "se": se, "msgs": msgs, "ok": ok, "sigma": sigma_used,
            "model_g": model_g, "errors": errs, "residuals": (model_g - ga) / sigma_used}


def _auto_rtol(gammas, sigma) -> float:
    """The periodic onsets' tolerance: a twentieth of the smallest relative sigma, within
    [1e-6, 1e-3] (1e-4 when sigma is estimated)."""
    if sigma is None:
        return 1e-4
    return float(min(max(RTOL_PER_SIGMA * np.min(sigma / gammas), 1e-6), 1e-3))


#: rtol="auto": the onsets are solved to this fraction of the smallest relative sigma.
RTOL_PER_SIGMA = 0.05


def fit_material(column: Column, omegas, gammas, *, sigma=None, criterion: str = "force",
                 model: str = "periodic", fit: Sequence[str] = ("kappa", "beta"),
                 intervals: str = "profile", level: float = 0.95, rtol="auto",
                 jacobian: str = "implicit", stability: bool = True,
                 start: str = "continuum", n_bootstrap: int = 200, seed: int | None = 0,
                 max_gamma: float = MAX_GAMMA, warn: bool = True,
                 labels: Sequence[str] | None = None) -> MaterialFit:
    """Fit kappa and/or beta of the column to measured onsets Gamma_c(w_i).

    Parameters
    ----------
    column : Column
        Supplies N, L and g (known) and the starting kappa (m²/s²), beta (m²/s).
    omegas : array_like
        Drive frequencies in rad/s, strictly increasing.
    gammas : array_like
        Measured onsets Gamma_c = A0 w0² / g (dimensionless), in (0, max_gamma].
    sigma : float, array_like or None
        Standard errors of gammas (dimensionless, absolute); None: equal unknown relative
        errors, estimated from the scatter.
    criterion : str
        "force" (the periodic model answers only it) or "geometric" (closed forms only,
        which have one threshold for both).
    model : str
        "periodic" (nonlinear, default), "continuum" or "linear".
    fit : sequence of str
        Parameters to fit, among "kappa" and "beta"; the others stay at the column's.
    intervals : str
        "profile" (default), "linear" or "bootstrap" (see the module docstring).
    level : float
        Coverage probability of the intervals, in (0, 1); default 0.95.
    rtol : float or "auto"
        Relative tolerance of the periodic onsets; "auto" (default): a twentieth of the
        smallest relative sigma within [1e-6, 1e-3] (1e-4 with sigma estimated).
        ``converged`` checks that the onsets' errors stay below a tenth of sigma.
    jacobian : str
        "implicit" (periodic: exact implicit differentiation) or "fd" (central differences
        in ln p, step ``FD_STEP``). The closed forms always use "fd".
    stability : bool
        Periodic model: check the Floquet stability of the onset orbits at the estimate
        (about 0.1 s per onset on the paper's column).
    start : str
        "continuum" (default): start from the continuum theory's fit; "column": from the
        column's kappa and beta.
    n_bootstrap : int
        Replicates for intervals="bootstrap".
    seed : int or None
        Seed of the bootstrap's noise.
    max_gamma : float
        Largest onset accepted in the data.
    warn : bool
        Issue an ``IdentifiabilityWarning`` when the verdict is not "identifiable".
    labels : sequence of str, optional
        Names of the data rows in messages (e.g. "onsets.csv row 2 (line 3)"; default
        "row 1", "row 2", ...).

    Returns
    -------
    MaterialFit

    Raises
    ------
    ValueError
        Bad data (naming the row), bad options (naming the parameter), a model that finds
        no onset at the start.
    """
    t0 = time.perf_counter()
    check_instance("column", column, Column)
    criterion = check_criterion(criterion)
    if not isinstance(model, str) or model not in FIT_MODELS:
        raise ValueError(f"model must be one of {', '.join(map(repr, FIT_MODELS))} for a fit "
                         f"(the time-domain search is too slow and too noisy to "
                         f"differentiate), got {show(model)}")
    names = _check_fit(fit)
    if not isinstance(intervals, str) or intervals not in INTERVAL_METHODS:
        raise ValueError(f"intervals must be one of {', '.join(map(repr, INTERVAL_METHODS))}, "
                         f"got {show(intervals)}")
    if not isinstance(jacobian, str) or jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(map(repr, JACOBIANS))}, got "
                         f"{show(jacobian)}")
    if start not in ("continuum", "column"):
        raise ValueError(f"start must be 'continuum' or 'column', got {show(start)}")
    check_bool("stability", stability)
    level = check_finite("level", level)
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {show(level)}")
    n_bootstrap = check_int("n_bootstrap", n_bootstrap, minimum=10, maximum=100_000)
    for n in names:
        if not getattr(column, n) > 0:
            raise ValueError(f"column.{n} = {getattr(column, n)!r}: a fitted parameter needs a "
                             f"positive start (the fit works in ln {n})")
    om, ga, sg = check_data(omegas, gammas, sigma, n_params=len(names), max_gamma=max_gamma,
                            labels=labels)
    if isinstance(rtol, str) and rtol == "auto":
        rtol = _auto_rtol(ga, sg)
    else:
        rtol = check_finite("rtol", rtol)
        if not 1e-10 <= rtol <= 1e-2:
            raise ValueError(f"rtol must be 'auto' or lie in [1e-10, 1e-2], got {show(rtol)}")
    estimated = sg is None
    weights = ga.copy() if estimated else sg  # sigma_i = s Gamma_i with s = 1 for now
    k = len(names)
    x_col = np.array([math.log(getattr(column, n)) for n in names])
    lb, ub = _bounds(column, names, x_col)
    ev = _evaluator(model, column, om, names, criterion, rtol, jacobian, stability, labels)

    # 1. the start: the continuum theory's fit (cheap)
    n_start = 0
    x0 = x_col
    start_info = {n: getattr(column, n) for n in FIT_PARAMETERS}
    if start == "continuum" and model != "continuum":
        ev0 = _ClosedForm(column, om, names, criterion, "continuum")
        try:
            _, r0, _ = _fit_core(ev0, ga, weights, x_col, lb, ub, estimated)
            if _ls_ok(r0) and np.all(np.isfinite(r0.x)):
                x0 = r0.x
                start_info = {**start_info, **{n: float(math.exp(v))
                                               for n, v in zip(names, x0, strict=True)}}
        except ValueError:
            pass  # no continuum onset somewhere at the column's values: start there
        n_start = ev0.n_evaluations
    start_info["from"] = start if model != "continuum" else "column"

    # 2. the fit, restarted from a lower minimum if the profile finds one
    if isinstance(ev, _Periodic):
        ev.fix_harmonics(x0)
    restarts = 0
    while True:
        est = _estimate(ev, ga, weights, x0, lb, ub, estimated, names, rtol)
        fit_time = time.perf_counter() - t0
        x_hat, se, log_cov, scale2 = est["x"], est["se"], est["log_cov"], est["scale2"]
        msgs = list(est["msgs"])
        ok = est["ok"]
        z = float(stats.t.ppf(0.5 * (1 + level), om.size - k)) if estimated else float(
            stats.norm.ppf(0.5 * (1 + level)))
        with np.errstate(over="ignore"):
            lin = {n: (float(np.exp(x_hat[j] - z * se[j])),
                       float(np.exp(x_hat[j] + z * se[j]))) for j, n in enumerate(names)}
        flags = [("", "")] * k
        if intervals == "linear":
            ints = dict(lin)
            method = "linear (exp(ln p +- z se) from the linearised covariance)"
            break
        if intervals == "bootstrap":
            ints, bnote = _bootstrap(ev, ga, est["sigma"], est["model_g"], x_hat, lb, ub,
                                     names, level, n_bootstrap, seed, estimated)
            method = f"parametric bootstrap ({bnote})"
            break
        ends, flags, notes, lowest, x_low = _profile_intervals(
            est["prob"], x_hat, est["ssr"], se, log_cov, scale2, z * z, lb, ub)
        if lowest < est["ssr"] - LOWER_TOL * scale2:
            if restarts < MAX_RESTARTS:
                restarts += 1
                x0 = x_low
                if isinstance(ev, _Periodic):
                    ev.fix_harmonics(x0, cold=False)
                continue
            ok = False
            msgs.append("the profile found a lower chi2 than the estimate's after "
                        f"{MAX_RESTARTS} restarts: the estimate is not the minimum")
            # the profile stopped at the lower point: the parameters it had not reached
            # have no interval
            ends = list(ends) + [(math.nan, math.nan)] * (k - len(ends))
            flags = list(flags) + [("lower", "lower")] * (k - len(flags))
        ints = {n: (float(np.exp(lo)), float(np.exp(hi)))
                for n, (lo, hi) in zip(names, ends, strict=True)}
        method = (f"profile likelihood (chi2 rise {z * z:.3g} = "
                  f"{'t' if estimated else 'z'}^2 at {level:g})")
        msgs.extend(notes)
        if any("not converged" in f for fl in flags for f in fl):
            ok = False
        break
    if restarts:
        msgs.append(f"restarted {restarts}x from a lower minimum found by the profile")
    if om.size == k and not estimated:
        msgs.append(f"dof = 0 ({om.size} points for {k} parameters): chi2 cannot test the "
                    "model, and the intervals rest on the given sigma alone")

    # 3. identifiability (with the profile's verdict on bounded intervals)
    fitted_col = ev.column(x_hat)
    ident, verdict, cond = _identifiability(names, est["jac_w"], log_cov, om, fitted_col,
                                            flags, level)
    warning = None if verdict == "identifiable" else verdict
    if warning and warn:
        warnings.warn(f"fit_material: {warning}", IdentifiabilityWarning, stacklevel=2)
    p_hat = np.exp(x_hat)
    cov = log_cov * np.outer(p_hat, p_hat)
    with np.errstate(all="ignore"):
        corr = log_cov / np.outer(se, se)
    values = {n: getattr(column, n) for n in FIT_PARAMETERS}
    values.update({n: float(p) for n, p in zip(names, p_hat, strict=True)})
    stderr = {n: math.nan for n in FIT_PARAMETERS}
    stderr.update({n: float(p * e) for n, p, e in zip(names, p_hat, se, strict=True)})
    residuals = est["residuals"]
    chi2 = float(residuals @ residuals)
    dof = om.size - k
    p_value = float(stats.chi2.sf(chi2, dof)) if not estimated and dof > 0 else math.nan
    return MaterialFit(
        kappa=values["kappa"], beta=values["beta"], kappa_stderr=stderr["kappa"],
        beta_stderr=stderr["beta"], fitted=names, covariance=cov, log_covariance=log_cov,
        correlation=corr, residuals=residuals, chi2=chi2, dof=dof, p_value=p_value,
        sigma=est["sigma"], sigma_estimated=estimated, omegas=om, gammas=ga,
        model_gammas=est["model_g"], model_errors=est["errors"], model=model,
        criterion=criterion,
        column=fitted_col, start=start_info,
        n_model_evaluations=ev.n_evaluations, n_jacobian_evaluations=ev.n_jacobian,
        n_start_evaluations=n_start,
        wall_time=time.perf_counter() - t0, fit_time=fit_time,
        jacobian=("implicit" if (model == "periodic" and jacobian == "implicit")
                  else f"fd, central, step {FD_STEP:g} in ln p"),
        identifiable=ident, identifiability=verdict, warning=warning,
        condition_number=cond, interval_method=method, level=level, intervals=ints,
        linear_intervals=lin, converged=ok, message="; ".join(msgs))


def _bootstrap(ev, ga, sigma, model_g, x_hat, lb, ub, names, level, n_boot, seed,
               estimated):
    """Percentile intervals from refits of model_g + N(0, sigma) (internal)."""
    rng = np.random.default_rng(seed)
    xs = []
    failed = 0
    for _ in range(n_boot):
        data = model_g + sigma * rng.standard_normal(ga.size)
        if np.any(data <= 0):
            failed += 1
            continue
        w = data * (sigma / model_g) if estimated else sigma
        prob = _Problem(ev, data, w)
        try:
            res = _least_squares(prob, x_hat, lb, ub, estimated)
        except ValueError:
            failed += 1
            continue
        if _ls_ok(res):
            xs.append(res.x)
        else:
            failed += 1
    xs = np.array(xs)
    a = 0.5 * (1 - level)
    out = {}
    for j, n in enumerate(names):
        lo, hi = np.quantile(xs[:, j], [a, 1 - a]) if len(xs) else (math.nan, math.nan)
        out[n] = (float(math.exp(lo)), float(math.exp(hi)))
    return out, f"{len(xs)} refits of {n_boot}, percentile; {failed} failed"


# --------------------------------------------------------------------------- helpers
def synthetic_onsets(column: Column, omegas, *, model: str = "periodic",
                     noise: float = 0.01, seed: int | None = 0, rtol: float = 1e-8
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Synthetic measurements: the model's onsets at the column's constants with noise.

    Parameters
    ----------
    column : Column
        The true material.
    omegas : array_like
        Frequencies in rad/s.
    model : str
        "periodic", "continuum" or "linear".
    noise : float
        Relative standard error: sigma_i = noise Gamma_true,i (>= 0).
    seed : int or None
    rtol : float
        Tolerance of the periodic onsets (default 1e-8: exact for the purpose). Where the
        harmonics cap keeps an onset from it (e.g. N = 30, L = 0.3 m, kappa = 5e4 m²/s²,
        beta = 60 m²/s at 60 rad/s: 1.6e-8) a ValueError says so: pass a looser rtol.

    Returns
    -------
    (gamma_true, gamma_noisy, sigma), each of shape (n,).
    """
    om = np.asarray(omegas, dtype=float)
    if model == "periodic":
        from shakenv.models.periodic.orbit import onset_orbit

        true = []
        prev = None
        for w in om:
            guess = prev if prev is not None and abs(math.log(w / prev.orbit.drive.omega)
                                                     ) < 0.25 else None
            on = onset_orbit(column, float(w), rtol=rtol, stability=False, guess=guess)
            if not on.converged:
                raise ValueError(f"omega = {w:g} rad/s: {on.message} (synthetic_onsets "
                                 f"solves to rtol = {rtol:g}; a looser rtol, e.g. 1e-6, may "
                                 "meet it where the harmonics reach their cap)")
            true.append(on.gamma)
            prev = on
        true = np.array(true)
    elif model in ("continuum", "linear"):
        true = _ClosedForm(column, om, (), "force", model)._values(column)
    else:
        raise ValueError(f"model must be one of {', '.join(map(repr, FIT_MODELS))}, got "
                         f"{show(model)}")
    noise = check_finite("noise", noise)
    if noise < 0:
        raise ValueError(f"noise must be >= 0, got {show(noise)}")
    sigma = noise * true
    rng = np.random.default_rng(seed)
    return true, true + sigma * rng.standard_normal(om.size), sigma


def model_curve(column: Column, omegas, model: str = "periodic", rtol: float = 1e-3
                ) -> np.ndarray:
    """The model's onset Gamma_c at many frequencies (rad/s; NaN where it has none).

    The periodic model by continuation in w0 from the highest frequency down (each onset
    warm-started from its neighbour's; the harmonics grow as w0 falls), to ``rtol``
    (default 1e-3: for figures)."""
    om = np.asarray(omegas, dtype=float)
    if model != "periodic":
        return _ClosedForm(column, om, (), "force", model)._values(column)
    from shakenv.models.periodic.orbit import (
        highest_supported_omega,
        lowest_supported_omega,
        onset_orbit,
    )

    out = np.full(om.size, np.nan)
    prev = None
    lowest = lowest_supported_omega(column)
    highest = highest_supported_omega(column)
    for i in np.argsort(om)[::-1]:
        w = float(om[i])
        if not lowest <= w <= highest:
            continue
        guess = prev if prev is not None and abs(math.log(w / prev.orbit.drive.omega)
                                                 ) < 0.25 else None
        on = onset_orbit(column, w, rtol=rtol, stability=False, guess=guess)
        if math.isfinite(on.gamma):
            out[i] = on.gamma
            prev = on
    return out


def plot_fit(fit: MaterialFit, path=None, *, points: int = 40, theory_fit: MaterialFit |
             None = None):
    """Figure of a fit: data with error bars, the fitted model's onset curve, the
    continuum R^{-1} of the same material, (optionally) the theory's own fit, and the
    residuals in sigma. Returns the Figure; saved to ``path`` (PNG/PDF by suffix) if given.
    """
    from matplotlib.figure import Figure

    om = fit.omegas
    lo, hi = 0.85 * om[0], 1.1 * om[-1]
    dense = np.linspace(lo, hi, points)
    curve = model_curve(fit.column, dense, fit.model)
    rinv = model_curve(fit.column, dense, "continuum")
    fig = Figure(figsize=(7.0, 6.0))
    ax, axr = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ax.errorbar(om, fit.gammas, yerr=fit.sigma, fmt="o", color="k", ms=4, capsize=3,
                label="data", zorder=5)
    ax.plot(dense, curve, "-", color="C0",
            label=f"{fit.model} onset, fitted: kappa = {fit.kappa:.4g}, beta = {fit.beta:.4g}")
    ax.plot(dense, rinv, "--", color="C1", label="continuum R^-1, same material")
    if theory_fit is not None:
        ax.plot(dense, model_curve(theory_fit.column, dense, theory_fit.model), ":",
                color="C2", label=f"{theory_fit.model} fit: kappa = {theory_fit.kappa:.4g}, "
                f"beta = {theory_fit.beta:.4g}")
    ax.set_ylabel("Gamma_c")
    ax.legend(fontsize=7)
    ax.set_title(f"N = {fit.column.n_beads}, L = {fit.column.length:g} m; chi2 = "
                 f"{fit.chi2:.3g} / {fit.dof} dof", fontsize=9)
    axr.axhline(0.0, color="0.5", lw=0.8)
    axr.plot(om, fit.residuals, "o", color="k", ms=4)
    axr.set_ylabel("(model - data) / sigma")
    axr.set_xlabel("omega (rad/s)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def compare_models(noise: float = 0.01, seed: int = 1) -> str:
    """The README's comparison: one synthetic data set (the periodic model's onsets at the
    paper's constants at ``OMEGAS_DEMO``, relative noise ``noise``), fitted by the periodic
    model, the continuum theory and the discrete linear model. Returns markdown: the
    onsets against R^{-1} at the true material, then each model's estimates."""
    truth = Column.paper()
    om = OMEGAS_DEMO
    true, data, sigma = synthetic_onsets(truth, om, noise=noise, seed=seed, rtol=1e-6)
    rinv = model_curve(truth, om, "continuum")
    lin = model_curve(truth, om, "linear")
    lines = [f"Synthetic data: the periodic model's force-criterion onsets at the paper's "
             f"constants (kappa = {truth.kappa:g} m^2/s^2, beta = {truth.beta:g} m^2/s, "
             f"N = 60, L = 0.6 m), {100 * noise:g} % relative noise (seed {seed}).", "",
             "| w0 (rad/s) | Gamma_c (periodic, true) | data | R^-1 continuum | linear "
             "1/abs(W_N) | onset vs R^-1 |", "|---:|---:|---:|---:|---:|---:|"]
    for w, g, d, r, li in zip(om, true, data, rinv, lin, strict=True):
        lines.append(f"| {w:g} | {g:.4f} | {d:.4f} | {r:.4f} | {li:.4f} | "
                     f"{100 * (g / r - 1):+.1f} % |")
    lines += ["", "| model fitted | kappa (m^2/s^2) | beta (m^2/s) | kappa vs truth | "
              "beta vs truth | chi2 / dof | p-value | wall (s) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    start = truth.replace(kappa=truth.kappa * 1.3, beta=truth.beta * 0.7)
    for model in FIT_MODELS:
        f = fit_material(start, om, data, sigma=sigma, model=model, warn=False)
        dk = (f.kappa - truth.kappa) / f.kappa_stderr
        db = (f.beta - truth.beta) / f.beta_stderr
        lines.append(
            f"| {model} | {f.kappa:.0f} +- {f.kappa_stderr:.0f} | {f.beta:.1f} +- "
            f"{f.beta_stderr:.1f} | {100 * (f.kappa / truth.kappa - 1):+.1f} % "
            f"({dk:+.1f} stderr) | {100 * (f.beta / truth.beta - 1):+.1f} % ({db:+.1f} "
            f"stderr) | {f.chi2:.3g} / {f.dof} | {f.p_value:.2g} | {f.wall_time:.2f} |")
    return "\n".join(lines)


#: The demonstration's frequencies (rad/s): through the first resonance of the paper's
#: column (121.5 rad/s), where the theory is most biased.
OMEGAS_DEMO = np.array([50.0, 70.0, 90.0, 100.0, 120.0, 140.0, 160.0, 180.0])


def bench_fit(repeat: int = 3, quick: bool = False) -> str:
    """Benchmark: a two-parameter (kappa, beta) fit to 8 periodic-model onsets on the
    paper's column (synthetic, 1 % noise, truth = the paper's material; the fit starts
    from kappa x 1.3, beta x 0.7 and then from the continuum theory's fit), JIT warm, best
    of ``repeat``; then where the time goes. Returns markdown tables. Command:
    ``shakenv fit --bench``.
    """
    from analysis.machine import machine_line
    from shakenv.models.periodic.orbit import onset_orbit

    truth = Column.paper()
    om = OMEGAS_DEMO
    _, data, sigma = synthetic_onsets(truth, om, noise=0.01, seed=1, rtol=1e-6)
    start = truth.replace(kappa=truth.kappa * 1.3, beta=truth.beta * 0.7)
    fit_material(start, om, data, sigma=sigma, intervals="linear")  # warm the JIT
    configs = [("implicit", "linear", False), ("implicit", "linear", True),
               ("implicit", "profile", True), ("fd", "linear", False)]
    if quick:
        configs = configs[:1]
        repeat = 1
    rows = []
    for jac, ints, stab in configs:
        best = None
        for _ in range(repeat):
            f = fit_material(start, om, data, sigma=sigma, jacobian=jac, intervals=ints,
                             stability=stab)
            if best is None or f.wall_time < best.wall_time:
                best = f
        rows.append((jac, ints, stab, best))
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    lines = [machine_line() + f"; load average {load:.1f} at the start", "",
             "Two-parameter fit (kappa, beta), periodic model, 8 onsets at "
             f"{', '.join(f'{w:g}' for w in om)} rad/s, paper's column, 1 % noise (seed 1); "
             "start kappa x 1.3, beta x 0.7, then the continuum theory's fit; JIT warm, "
             f"best of {repeat}.", "",
             "| Jacobian | intervals | Floquet check | kappa | beta | kappa err / stderr | "
             "beta err / stderr | onset solves | Jacobians | to the estimate (s) | total (s) "
             "| converged |", "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for jac, ints, stab, f in rows:
        lines.append(
            f"| {jac} | {ints} | {'yes' if stab else 'no'} | {f.kappa:.5g} | {f.beta:.5g} | "
            f"{(f.kappa - truth.kappa) / f.kappa_stderr:+.2f} | "
            f"{(f.beta - truth.beta) / f.beta_stderr:+.2f} | {f.n_model_evaluations} | "
            f"{f.n_jacobian_evaluations} | {f.fit_time:.3f} | {f.wall_time:.3f} | "
            f"{f.converged} |")
    if quick:
        return "\n".join(lines)
    # where the time goes: the pieces of one fit, timed alone (best of `repeat`)
    f = rows[0][3]
    names = ("kappa", "beta")
    x0 = np.log([f.start["kappa"], f.start["beta"]])

    def best_of(fn):
        t_best = math.inf
        for _ in range(repeat):
            t = time.perf_counter()
            fn()
            t_best = min(t_best, time.perf_counter() - t)
        return t_best

    t_start = best_of(lambda: fit_material(start, om, data, sigma=sigma, model="continuum",
                                           intervals="linear"))
    rtol = _auto_rtol(data, sigma)
    ev = _Periodic(start, om, names, "force", rtol, "implicit", False)
    t_auto = best_of(lambda: (ev._cache.clear(), ev.fix_harmonics(x0)))
    t_jac = best_of(lambda: [_onset_log_sensitivities(a.onset) for a in ev.anchor])
    ev.log_jacobian(x0)
    ons0 = [a.onset for a in ev.anchor]
    col = ev.column(x0 + 1e-3)
    t_warm = best_of(lambda: [onset_orbit(col, float(w), rtol=rtol, harmonics=h,
                                          stability=False, guess=a.guess(x0 + 1e-3))
                              for w, h, a in zip(om, ev.harmonics, ev.anchor, strict=True)])
    t_floq = best_of(lambda: [onset_orbit(o.orbit.column, o.orbit.drive.omega, rtol=rtol,
                                          harmonics=o.orbit.harmonics, stability=True,
                                          guess=o) for o in ons0]) - t_warm
    lines += ["", "Where the time goes (each piece alone, 8 frequencies, best of "
              f"{repeat}; H = {', '.join(str(h) for h in ev.harmonics)}):", "",
              "| piece | seconds | per fit |", "|---|---:|---|",
              f"| the continuum theory's fit (the start) | {t_start:.4f} | once |",
              f"| adaptive onsets at the start (fix H; cold) | {t_auto:.3f} | once |",
              f"| one evaluation: 8 warm, predicted onsets at fixed H (step 1e-3) | "
              f"{t_warm:.3f} | once per optimiser iteration |",
              f"| one implicit Jacobian (8 eliminations, 3 right-hand sides) | {t_jac:.3f} | "
              "once per accepted iteration |",
              f"| Floquet checks of the 8 onset orbits at the estimate | {t_floq:.3f} | once "
              "(stability=True) |"]
    return "\n".join(lines)
