"""What the linear theories leave out: error bounds that ``auto`` chooses models by.

Derivation (first order in the nonlinearity). At a drive of amplitude A0, contact k of
the linearised column oscillates with strain amplitude eps_k = A0 |W_k - W_{k+1}| / Xi_k.
Over that range the Hertz force deviates from its linearisation by at most
delta = max_k ``hertz_deviation(eps_k)`` relative to the linear force swing, i.e. the
column acts as one whose stiffnesses are off by up to delta. A relative stiffness change
delta moves every frequency by delta / 2, so it changes the threshold by at most
delta (1 + |d ln Gamma_lin / d ln w| / 2): the first term for the forces, the second for
the shifted response curve (the slope is large near a resonance). The continuum answer
adds its exact distance to the discrete linear model, and for the geometric criterion
the distance between the linear force and geometric thresholds.

These are estimates of the size of the neglected physics, not rigorous inequalities;
``tests/test_critical.py`` checks them against simulated onsets.
"""

from __future__ import annotations

import math

import numpy as np

from shakenv.column import Column
from shakenv.models.continuum import inverse_response as continuum_inverse_response
from shakenv.models.linear import check_omega, linear_response

__all__ = ["hertz_deviation", "linear_margin_bound", "linear_threshold",
           "model_error_bounds"]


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


def hertz_deviation(strain: np.ndarray) -> np.ndarray:
    """max over |e| <= strain of |(1+e)^{3/2} - 1 - 3e/2| / (3 strain / 2): the relative
    deviation of the Hertz force from its linearisation over the visited strain range.
    The worst e is -strain (compression release is the most nonlinear; open contact: 0)."""
    strain = np.asarray(strain, dtype=float)
    e = np.minimum(strain, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        lo = np.abs(np.maximum(1.0 - e, 0.0) ** 1.5 - 1.0 + 1.5 * e)
        hi = np.abs((1.0 + strain) ** 1.5 - 1.0 - 1.5 * strain)
        out = np.maximum(lo, hi) / (1.5 * np.maximum(strain, 1e-300))
    return np.where(np.isfinite(out), out, np.inf)


#: relative step of the response slope's central difference
_SLOPE_STEP = 1e-4


def _response_and_slope(column: Column, omega: float) -> tuple[np.ndarray, float]:
    """(W_0..W_N at omega, |d ln Gamma_lin / d ln w| there by a central difference), from
    one ``linear_response`` call at the three frequencies (each is solved on its own: the
    values are those of three calls)."""
    h = _SLOPE_STEP
    with np.errstate(all="ignore"):
        full = linear_response(column, np.array([omega, omega * (1 + h), omega * (1 - h)]),
                               full=True)
        hi, lo = 1.0 / np.abs(full[1:, -1])
    if not (hi > 0 and lo > 0 and math.isfinite(hi) and math.isfinite(lo)):
        return full[0], math.inf
    return full[0], abs(math.log(hi / lo)) / (2 * h)


def model_error_bounds(column: Column, omega: float, criterion: str = "geometric"
                       ) -> dict[str, float]:
    """Relative error bounds of the linear and continuum Gamma_c against the nonlinear
    onset (see the module docstring), with the quantities they come from; inf (no bound)
    where the linear threshold is 0 (an undamped resonance) or not finite."""
    omega = float(check_omega(omega, allow_zero=False))
    full, slope = _response_and_slope(column, omega)
    with np.errstate(divide="ignore", over="ignore"):
        g_lin = float(1.0 / np.abs(full[-1]))  # linear_threshold
    unknown = {"linear": math.inf, "continuum": math.inf, "max_strain": math.inf,
               "hertz_deviation": math.inf, "log_slope": math.inf}
    if not (math.isfinite(g_lin) and g_lin > 0.0):
        return unknown
    with np.errstate(all="ignore"):
        amp = g_lin * (column.gravity / omega / omega)
        strain = amp * np.abs(full[:-1] - full[1:]) / column.static_compressions
        delta = float(np.max(hertz_deviation(strain)))
        lin = delta * (1.0 + 0.5 * slope)
        if criterion == "geometric":
            # the top overlap must open, not only unload: the contact's strain swing goes
            # from ~1/3 of Xi_top in the linearised picture to 1 (a full Hertz deviation)
            lin += float(hertz_deviation(np.array([1.0]))[0])
        cont = continuum_inverse_response(column, omega)
        cont_extra = abs(cont - g_lin) / g_lin
    out = {"linear": lin, "continuum": lin + cont_extra, "max_strain": float(np.max(strain)),
           "hertz_deviation": delta, "log_slope": slope}
    if not all(math.isfinite(v) for v in out.values()):
        return unknown
    return out


def linear_margin_bound(column: Column, amplitude: float, omega: float,
                        criterion: str = "force") -> float:
    """Bound on |margin_linear - margin_nonlinear| at one drive (same derivation).

    The linear margin 1 - Gamma |W_N| is off by the Hertz deviation delta at the strains
    this drive visits, times the linear force swing Gamma |W_N| and the response-slope
    factor (1 + |d ln Gamma_lin / d ln w| / 2). The linear margin is a force margin: for
    the geometric criterion it is not bounded (inf).
    """
    if criterion != "force":
        return math.inf
    full, slope = _response_and_slope(column, omega)
    if not np.all(np.isfinite(full)):
        return math.inf
    strain = amplitude * np.abs(full[:-1] - full[1:]) / column.static_compressions
    delta = float(np.max(hertz_deviation(strain)))
    swing = amplitude * omega**2 / column.gravity * abs(full[-1])
    return delta * swing * (1.0 + 0.5 * slope)
