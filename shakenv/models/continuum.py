"""The continuum theory's inverse response R^{-1}(w) (the paper's eq. RofBeta).

This is the single implementation of the formula; ``analysis.theory`` builds the rest of
the paper's theory (Taylor forms, resonances, minima, w_max) on it. It lives in the
physics layer because the environment's ``model="continuum"`` answers from it.

    R^{-1}(w) = Gamma(3/5) | (y/2)^{2/5} J_{-2/5}(y) |,
    y = (6/5) w ell / sqrt(3 kappa / 2 - i w beta),   ell = (kappa L^5 / g)^{1/6}.

(y/2)^{2/5} J_{-2/5}(y) = sum_m (-1)^m (y/2)^{2m} / (m! Gamma(m + 3/5)) is an entire function
of y², so the modulus does not depend on the branch of the square root as long as both
factors use the same (principal) one.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import gamma as gamma_fn
from scipy.special import jve

from shakenv.column import Column
from shakenv.drive import Drive
from shakenv.models.closed_form import ClosedFormModel
from shakenv.models.linear import check_omega, linear_response

__all__ = ["bessel_argument", "inverse_response"]


def inverse_response(column: Column, omega):
    """Continuum R^{-1}(w) of the column with its beta (dimensionless).

    Parameters
    ----------
    column : Column
    omega : float or array_like
        Angular frequency in rad/s (finite, >= 0). omega = 0 gives exactly 1.

    Returns
    -------
    float or ndarray (shape of ``omega``)
    """
    om = check_omega(omega)
    with np.errstate(over="ignore"):  # beyond the float range R^{-1} is inf, never NaN
        val = gamma_fn(0.6) * abs_scaled_bessel(bessel_argument(column, om))
    return float(val) if np.ndim(val) == 0 else val


def bessel_argument(column: Column, omega) -> np.ndarray:
    """y(w) = (6/5) w ell / sqrt(3 kappa / 2 - i w beta), complex, first quadrant.

    Written as (6/5) ell sqrt(w) / sqrt(3 kappa / (2 w) - i beta), so that neither w beta
    nor w ell overflows for any finite w and beta (w = 0 gives y = 0).
    """
    om = np.asarray(omega, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        den = np.sqrt(1.5 * column.kappa / om - 1j * column.beta + 0j)
        y = 1.2 * column.length_scale * np.sqrt(om) / den
    return np.where(om == 0.0, 0j, y)


def abs_scaled_bessel(y: np.ndarray) -> np.ndarray:
    """|(y/2)^{2/5} J_{-2/5}(y)| without overflow, underflow or cancellation.

    Small |y|: the series to (y/2)^6 (its first neglected term is < 1e-19 at |y| < 1e-3), so
    R^{-1}(0) = 1 exactly and never rounds above 1. Otherwise scipy's exponentially scaled
    ``jve`` (J = jve exp(|Im y|)) in log form: a strongly damped column's R^{-1} grows
    like exp(|Im y|) and overflows to inf, never to NaN.
    """
    y = np.asarray(y, dtype=np.complex128)
    out = np.empty(y.shape)
    small = np.abs(y) < 1e-3
    q = (y[small] / 2.0) ** 2
    series = (1.0 - q / 0.6 + q * q / (2.0 * 0.6 * 1.6) - q**3 / (6.0 * 0.6 * 1.6 * 2.6))
    out[small] = np.abs(series) / gamma_fn(0.6)
    big = ~small
    yb = y[big]
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        log_j = np.log(np.abs(jve(-0.4, yb))) + np.abs(yb.imag)  # log |J_{-2/5}(y)|
        lost = ~np.isfinite(log_j) & (np.abs(yb) > 1e8)  # jve gives NaN beyond |y| ~ 1e16
        log_j[lost] = _log_abs_bessel_asymptotic(yb[lost])
        log_abs = 0.4 * np.log(np.abs(yb / 2.0)) + log_j
        out[big] = np.exp(log_abs)
    return out


def _log_abs_bessel_asymptotic(y: np.ndarray) -> np.ndarray:
    """log |J_{-2/5}(y)| for |y| > 1e8 from Hankel's expansion, |arg y| < pi.

    J_nu(y) = sqrt(2 / (pi y)) (cos(y - nu pi / 2 - pi / 4) + O(1 / y)); the neglected term
    is (4 nu² - 1) / (8 y) ~ 1e-9 relative at |y| = 1e8 and below rounding where scipy's
    ``jve`` stops (|y| ~ 1e16). |cos(a + i b)|² = cos² a + sinh² b, in logs for large |b|.
    For real y beyond ~1e15 the phase a is lost to rounding (y is not known to better than
    its ulp, > 2 pi there): the value is then some point between 0 and the envelope.
    """
    a = y.real + 0.4 * np.pi / 2.0 - np.pi / 4.0
    b = np.abs(y.imag)
    with np.errstate(divide="ignore", over="ignore"):
        log_cos = np.where(b > 20.0, b - np.log(2.0),
                           0.5 * np.log(np.cos(a) ** 2 + np.sinh(np.minimum(b, 20.0)) ** 2))
        return 0.5 * np.log(2.0 / (np.pi * np.abs(y))) + log_cos


# --------------------------------------------------------------------------- the model
class ContinuumModel(ClosedFormModel):
    """The paper's continuum theory: |W_N| = 1 / R^{-1}(w0) (``shakenv.continuum``).

    Margin 1 - Gamma / R^{-1}; response 1 / R^{-1} (real: the theory gives the modulus);
    threshold R^{-1}. Its bound adds its exact distance to the discrete linear model.
    """

    name = "continuum"
    typical_cost = 1e-5

    def _response(self, column: Column, omega: float) -> complex:
        with np.errstate(all="ignore"):
            rinv = float(inverse_response(column, omega))
        return complex(1.0 / rinv) if rinv > 0 else complex(math.inf)

    def _threshold(self, column: Column, omega: float) -> float:
        with np.errstate(all="ignore"):
            return float(inverse_response(column, omega))

    def _margin_bound(self, column: Column, drive: Drive, criterion: str) -> float:
        from shakenv.models.bounds import linear_margin_bound

        lin = linear_margin_bound(column, drive.amplitude, drive.omega, criterion)
        with np.errstate(all="ignore"):
            w_lin = abs(complex(linear_response(column, drive.omega)))
        gap = drive.froude(column.gravity) * abs(w_lin - abs(self._response(column,
                                                                           drive.omega)))
        return lin + gap

    def error_bound(self, column, omega, criterion="force", rtol=1e-3) -> float:
        from shakenv.models.bounds import model_error_bounds

        return model_error_bounds(column, omega, criterion)["continuum"]
