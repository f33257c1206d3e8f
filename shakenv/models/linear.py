"""The discrete linear model of the column in the frequency domain (docs/physics.md §3).

Linearised about the static state, contact k has per-mass stiffness s_k = (3/2) c Xi_k^{1/2}
and damping d_k = d Xi_k^{1/2}. For a table motion e^{i w t} (W_0 = 1):

    -w² W_j = K_{j-1} (W_{j-1} - W_j) - K_j (W_j - W_{j+1}),   K_k = s_k + i w d_k,  K_N = 0,

one complex tridiagonal solve per frequency (LAPACK gbsv with partial pivoting, O(N)).
This is what the time-domain simulator reproduces at small amplitude, and it gives the
steady state that a nonlinear run starts from.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh_tridiagonal
from scipy.linalg.lapack import zgtsv as _zgtsv

from shakenv.column import (
    Column,
    ParameterTypeError,
    check_bool,
    check_instance,
    real_array,
    show,
)
from shakenv.models.closed_form import ClosedFormModel

#: Most frequencies one call answers (``check_omega``, also the continuum theory's scans,
#: whose chunks reach 2^20 points): one tridiagonal solve each, ~8 us at N = 60, so ~80 s
#: at the cap on this project's 2-core machine (~10 min before the zgtsv rows, and only
#: W_N is kept unless ``full``).
MAX_FREQUENCIES = 10_000_000
#: Most complex values of a ``full=True`` response (count x (N + 1)): 0.8 GB.
MAX_RESPONSE_VALUES = 50_000_000
#: Frequencies whose rows are built at once (N x _CHUNK complex values per diagonal).
_CHUNK = 1024

__all__ = ["linear_response", "linear_inverse_response", "check_omega", "eigenfrequencies",
           "modal_decay_rates", "slowest_decay_rate"]


def check_omega(omega, *, allow_zero: bool = True, name: str = "omega") -> np.ndarray:
    """Validate angular frequencies (rad/s): finite and >= 0 (> 0 if not allow_zero).

    Real numbers or arrays of them (bool, str and complex are refused with
    ``ParameterTypeError``); at most ``MAX_FREQUENCIES`` values.
    """
    rng = ">= 0" if allow_zero else "> 0"
    try:
        arr = real_array(name, omega)
    except ParameterTypeError:
        raise ParameterTypeError(f"{name} must be a real number or an array of real numbers "
                                 f"{rng} rad/s, got {show(omega)}") from None
    if arr.size > MAX_FREQUENCIES:
        raise ValueError(f"{name} has {arr.size} values; at most {MAX_FREQUENCIES} at once")
    bad = ~np.isfinite(arr) | (arr < 0) | ((arr == 0) if not allow_zero else False)
    if np.any(bad):
        first = arr[bad].flat[0] if arr.ndim else arr
        raise ValueError(f"{name} must be finite and {rng} rad/s, got {show(first)}")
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
    full = check_bool("full", full)
    om = check_omega(omega)
    flat = np.atleast_1d(om).ravel()
    n = column.n_beads
    if full and flat.size * (n + 1) > MAX_RESPONSE_VALUES:
        raise ValueError(f"full=True for {flat.size} frequencies x {n + 1} beads is "
                         f"{flat.size * (n + 1):.3g} values, over MAX_RESPONSE_VALUES = "
                         f"{MAX_RESPONSE_VALUES:.3g}; ask for fewer frequencies at once")
    s = column.linear_stiffnesses
    d = column.linear_dampings
    # the whole response only where it is asked for: W_N alone otherwise
    out = np.empty((flat.size, n + 1 if full else 1), dtype=np.complex128)
    if full:
        out[:, 0] = 1.0
    log_s, log_d = math.log(float(np.max(s))), (math.log(float(np.max(d))) if d[0] > 0
                                                    else -math.inf)
    rhs = np.zeros(n, dtype=np.complex128)
    for lo in range(0, flat.size, _CHUNK):
        w = flat[lo:lo + _CHUNK]
        # the rows divided by sigma = max(s, w d, w²) (taken in logs), so that neither w d
        # (huge beta) nor w² (huge w) overflows: the solution is the same
        with np.errstate(divide="ignore"):
            lw = np.log(w)  # -inf at w = 0
        log_sig = np.maximum(np.maximum(log_s, lw + log_d), 2.0 * lw)
        k = (s[None, :] * np.exp(-log_sig)[:, None]
             + 1j * (d[None, :] * np.exp(lw - log_sig)[:, None]))  # K_0..K_{N-1} / sigma
        diag = k.copy()  # K_{j-1} + K_j - w² for row j = 1..N (K_N = 0)
        diag[:, :-1] += k[:, 1:]
        diag -= np.exp(2.0 * lw - log_sig)[:, None]
        off = -k[:, 1:]  # the sub- and superdiagonal: -K_j
        for c in range(w.size):
            rhs[0] = k[c, 0]
            # LAPACK's tridiagonal solve with partial pivoting (info > 0: an exactly zero
            # pivot, at an undamped eigenfrequency: the response is unbounded)
            if n > 1:
                _, _, _, sol, info = _zgtsv(off[c], diag[c], off[c], rhs)
            else:  # one bead: LAPACK's wrapper takes no empty off-diagonals
                info = 0 if diag[c, 0] != 0 else 1
                sol = rhs / diag[c] if info == 0 else rhs
            ok = info == 0 and bool(np.all(np.isfinite(sol)))
            if full:
                out[lo + c, 1:] = sol if ok else complex(np.inf, 0.0)
            else:
                out[lo + c, 0] = sol[-1] if ok else complex(np.inf, 0.0)
    if full:
        return out.reshape(om.shape + (n + 1,))
    res = out[:, -1].reshape(om.shape)
    return complex(res) if om.ndim == 0 else res


def linear_inverse_response(column: Column, omega):
    """R^{-1}_disc(w) = 1 / |W_N| of the discrete linear model (dimensionless).

    0 exactly at an undamped eigenfrequency; inf where |W_N| underflows (far above the
    chain's highest mode); never NaN.
    """
    r = np.abs(linear_response(column, omega))
    with np.errstate(divide="ignore", over="ignore"):
        inv = 1.0 / r
    return float(inv) if np.ndim(r) == 0 else inv


def eigenfrequencies(column: Column, which: str = "all") -> np.ndarray:
    """Undamped eigenfrequencies w_k of the linearised column (rad/s), increasing.

    The eigenvalues of the per-mass stiffness matrix K (tridiagonal, K_jj = s_{j-1} + s_j,
    K_{j,j+1} = -s_j, s_N = 0; the table is fixed): w_k² = eig(K).

    Parameters
    ----------
    column : Column
    which : {"all", "extremes"} or (int, int)
        All N of them (LAPACK stemr, O(N²)), only the lowest and the highest (bisection,
        O(N) each), shape (2,) (shape (1,) for N = 1), or those with indices i..j of the
        increasing order (bisection), shape (j - i + 1,) (clipped to N).
    """
    check_instance("column", column, Column)
    pair = isinstance(which, tuple) and len(which) == 2 and all(
        isinstance(i, int) and not isinstance(i, bool) for i in which) and \
        0 <= which[0] <= which[1]
    if not pair and which not in ("all", "extremes"):
        raise ValueError(f"which must be 'all', 'extremes' or a pair (i, j) of indices "
                         f"0 <= i <= j, got {which!r}")
    s = column.linear_stiffnesses
    diag = s + np.append(s[1:], 0.0)
    if column.n_beads == 1:
        return np.sqrt(diag)
    off = -s[1:]
    if pair:
        n = column.n_beads
        ev = eigh_tridiagonal(diag, off, eigvals_only=True, select="i",
                              select_range=(min(which[0], n - 1), min(which[1], n - 1)))
    elif which == "all":
        ev = eigh_tridiagonal(diag, off, eigvals_only=True)
    else:
        n = column.n_beads
        lo = eigh_tridiagonal(diag, off, eigvals_only=True, select="i", select_range=(0, 0))
        hi = eigh_tridiagonal(diag, off, eigvals_only=True, select="i",
                              select_range=(n - 1, n - 1))
        ev = np.concatenate([lo, hi])
    return np.sqrt(np.maximum(ev, 0.0))


def modal_decay_rates(column: Column, omegas=None) -> np.ndarray:
    """Decay rate (1/s) of the slowest root of each damped linear mode.

    Linearised, the damping is stiffness-proportional, d_k / s_k = a = 2 beta / (3 kappa)
    for every contact (docs/physics.md §5), so the damped modes decouple: the mode of undamped
    frequency w obeys x'' + a w² x' + w² x = 0, with roots -h +- sqrt(h² - w²), h = a w² / 2.
    Underdamped (h < w) it decays at h; overdamped at the slow root
    h - sqrt(h² - w²) = w² / (h + sqrt(h² - w²)) (written without cancellation), which
    falls towards 1 / a = 3 kappa / (2 beta) as w grows. beta = 0: all rates are 0.

    Parameters
    ----------
    column : Column
    omegas : array_like, optional
        Undamped frequencies in rad/s (default: all of ``eigenfrequencies(column)``).

    Returns
    -------
    ndarray of the rates, 1/s (shape of ``omegas``).
    """
    w = eigenfrequencies(column) if omegas is None else np.asarray(omegas, dtype=np.float64)
    a = 2.0 * column.beta / (3.0 * column.kappa)
    h = 0.5 * a * w * w
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        over = h > w
        root = np.sqrt(np.where(over, (h - w) * (h + w), 0.0))
        return np.where(over, w * w / (h + root), h)


def slowest_decay_rate(column: Column) -> float:
    """The slowest decay rate (1/s) of any transient of the damped linearised column.

    As a function of the undamped frequency w the rate of ``modal_decay_rates`` rises as
    a w² / 2 up to critical damping (w = 2 / a) and falls afterwards (the overdamped slow
    root decreases with w), so its minimum over the modes is at the lowest or the highest
    eigenfrequency: exact from two eigenvalues (tests compare it with all N). On the
    paper's material the highest (overdamped) mode is the slowest above beta ~ 490 m²/s:
    at beta = 1000 it is ~42 1/s, where mode 1's weak-damping formula gives ~175 1/s.
    0 for beta = 0 (transients never decay).
    """
    if column.beta == 0.0:
        return 0.0
    return float(np.min(modal_decay_rates(column, eigenfrequencies(column, "extremes"))))


# --------------------------------------------------------------------------- the model
class LinearModel(ClosedFormModel):
    """The discrete linear model (``shakenv.linear_response``): exact at small amplitude.

    Margin 1 - Gamma |W_N|; response W_N (complex); threshold 1 / |W_N|. ``error_bound``
    is the derived bound of ``shakenv.models.bounds.model_error_bounds``.
    """

    name = "linear"
    typical_cost = 3e-5

    def _response(self, column: Column, omega: float) -> complex:
        with np.errstate(all="ignore"):
            return complex(linear_response(column, omega))

    def _threshold(self, column: Column, omega: float) -> float:
        from shakenv.models.bounds import linear_threshold

        with np.errstate(all="ignore"):
            return float(linear_threshold(column, omega))

    def error_bound(self, column, omega, criterion="force", rtol=1e-3) -> float:
        from shakenv.models.bounds import model_error_bounds

        return model_error_bounds(column, omega, criterion)["linear"]
