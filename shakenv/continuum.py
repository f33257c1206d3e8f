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

import numpy as np
from scipy.special import gamma as gamma_fn
from scipy.special import jve

from shakenv.column import Column
from shakenv.linear import check_omega

__all__ = ["inverse_response"]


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
    y = (1.2 * om * column.length_scale
         / np.sqrt(1.5 * column.kappa - 1j * om * column.beta + 0j))
    val = gamma_fn(0.6) * _abs_scaled_bessel(y)
    return float(val) if np.ndim(val) == 0 else val


def _abs_scaled_bessel(y: np.ndarray) -> np.ndarray:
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
    with np.errstate(divide="ignore", over="ignore"):
        log_abs = (0.4 * np.log(np.abs(yb / 2.0)) + np.log(np.abs(jve(-0.4, yb)))
                   + np.abs(yb.imag))
        out[big] = np.exp(log_abs)
    return out
