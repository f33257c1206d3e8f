"""The discrete linear model of the column in the frequency domain (physics.md section 4).

Linearised about the static state, contact k has per-mass stiffness s_k = (3/2) c Xi_k^{1/2}
and damping d_k = d Xi_k^{1/2}. For a table motion e^{i w t} (W_0 = 1):

    -w² W_j = K_{j-1} (W_{j-1} - W_j) - K_j (W_j - W_{j+1}),   K_k = s_k + i w d_k,  K_N = 0,

one complex tridiagonal solve per frequency (LAPACK gbsv with partial pivoting, O(N)).
This is what the time-domain simulator reproduces at small amplitude, and it gives the
steady state that a nonlinear run starts from.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import LinAlgError, solve_banded

from shakenv.column import Column

__all__ = ["linear_response", "linear_inverse_response", "check_omega"]


def check_omega(omega, *, allow_zero: bool = True, name: str = "omega") -> np.ndarray:
    """Validate angular frequencies (rad/s): finite and >= 0 (> 0 if not allow_zero)."""
    arr = np.asarray(omega, dtype=np.float64) if not np.iscomplexobj(omega) else None
    if arr is None:
        raise ValueError(f"{name} must be real, got {omega!r}")
    bad = ~np.isfinite(arr) | (arr < 0) | ((arr == 0) if not allow_zero else False)
    if np.any(bad):
        first = arr[bad].flat[0] if arr.ndim else arr
        rng = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {rng} rad/s, got {first!r}")
    return arr


def linear_response(column: Column, omega, full: bool = False):
    """Complex linear response W_N = A_N / A0 of the discrete column (dimensionless).

    Parameters
    ----------
    column : Column
        The column.
    omega : float or array_like
        Drive angular frequency in rad/s (finite, >= 0).
    full : bool
        Return all W_k, k = 0..N (W_0 = 1) instead of W_N only.

    Returns
    -------
    complex or ndarray
        W_N (shape of ``omega``), or with ``full`` an array of shape ``omega.shape + (N+1,)``.
        The displacement of bead k is Re(A0 W_k e^{i w t}). Exactly at an undamped
        eigenfrequency the system is singular and W_k = inf (R^{-1} = 0).
    """
    om = check_omega(omega)
    flat = np.atleast_1d(om).ravel()
    n = column.n_beads
    s = column.linear_stiffnesses
    d = column.linear_dampings
    out = np.empty((flat.size, n + 1), dtype=np.complex128)
    ab = np.zeros((3, n), dtype=np.complex128)
    rhs = np.zeros(n, dtype=np.complex128)
    for i, w in enumerate(flat):
        k = s + 1j * w * d  # K_0..K_{N-1}
        k_hi = np.append(k[1:], 0.0)  # K_j for row j = 1..N
        ab[1] = k + k_hi - w * w  # diagonal: K_{j-1} + K_j - w²
        ab[0, 1:] = -k[1:]  # superdiagonal: -K_j
        ab[2, :-1] = -k[1:]  # subdiagonal: -K_{j}
        rhs[:] = 0.0
        rhs[0] = k[0]
        out[i, 0] = 1.0
        try:
            out[i, 1:] = solve_banded((1, 1), ab, rhs, check_finite=False)
        except LinAlgError:  # exactly at an undamped eigenfrequency: unbounded response
            out[i, 1:] = complex(np.inf, 0.0)
    if full:
        return out.reshape(om.shape + (n + 1,))
    res = out[:, -1].reshape(om.shape)
    return complex(res) if om.ndim == 0 else res


def linear_inverse_response(column: Column, omega):
    """R^{-1}_disc(w) = 1 / |W_N| of the discrete linear model (dimensionless)."""
    r = np.abs(linear_response(column, omega))
    return float(1.0 / r) if np.ndim(r) == 0 else 1.0 / r
