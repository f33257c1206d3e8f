"""The paper's continuum theory of the shaken column (docs/physics.md §2).

A column of height L, elastic constant kappa, dissipative constant beta under gravity g,
driven at the bottom with e^{i w t}, has the inverse response (the ratio of the drive
amplitude to the top amplitude)

    R^{-1}(w) = Gamma(3/5) | (z/2)^{2/5} J_{-2/5}(z) |,
    z(w) = (6/5) w ell / sqrt(3 kappa / 2 - i w beta),   ell = (kappa L^5 / g)^{1/6}.

(-i w beta is the paper's sign, its Fourier convention e^{-i w t}; with e^{i w t} it is
+i w beta. The function is entire in z² with real coefficients, so both give conjugate
z² and the same modulus: docs/physics.md §2.)

The theory's onset criterion is Gamma = A0 w² / g >= R^{-1}(w): the top bead's
acceleration amplitude reaches g. Everything here is vectorised over ``omega`` (rad/s):
a scalar gives a Python float, an array an ndarray of the same shape.

Structure used by the searches
------------------------------
``f(z) = Gamma(3/5) (z/2)^{2/5} J_{-2/5}(z)`` is an even entire function with
``f(0) = 1`` (series ``sum_m (-1)^m (z/2)^{2m} Gamma(3/5) / (m! Gamma(m + 3/5))``). Its
zeros are the real numbers ``+-j_k``, the zeros of ``J_{-2/5}`` (order > -1), so by
Hadamard ``f(z) = prod_k (1 - z²/j_k²)``. Write ``s = z² = sigma + i tau``. Then

    R^{-1}(w)² = prod_k |1 - s/a_k|² = R_el(sigma)² prod_k (1 + tau² / (a_k - sigma)²),
    a_k = j_k²,

and along the physical path, with ``tan(theta) = w beta / (3 kappa / 2)``,
``sigma = sigma_inf sin²(theta)`` and ``tau = sigma tan(theta)``, where
``sigma_inf = (36/25) ell² (3 kappa/2) / beta²``. So ``sigma`` rises monotonically to
``sigma_inf`` while ``tau`` grows without bound: the path passes above the zeros
``a_k < sigma_inf`` (each gives a "well", a local minimum near the k-th elastic
resonance), at a height ``tau`` that grows quickly from well to well, and
``R^{-1} -> infinity`` as ``w -> infinity`` for every ``beta > 0``. Since every factor
``|1 - s/a_k|`` grows with ``tau`` at fixed ``sigma``, damping can only lift the
response above the elastic value at the same ``sigma``. :func:`response_minimum` and
:func:`omega_max` rely on these facts; their docstrings say how.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple, TypeVar, overload

import numpy as np
import scipy.optimize as so
import scipy.special as sp

from shakenv.column import Column, check_instance
from shakenv.models.continuum import abs_scaled_bessel
from shakenv.models.continuum import inverse_response as _continuum_inverse_response
from shakenv.models.linear import check_omega

__all__ = [
    "ResponseMinimum",
    "bessel_zeros",
    "critical_amplitude",
    "critical_amplitude_small_omega",
    "froude_threshold",
    "inverse_response",
    "inverse_response_elastic",
    "omega_max",
    "omega_max_strong_damping",
    "resonances",
    "response_minimum",
    "taylor_inverse_response",
]

_NU = -0.4  # order of the Bessel function: J_{-2/5}
_GAMMA_35 = math.gamma(0.6)
_ELASTIC_ARG = 0.4 * math.sqrt(6.0)  # (2/5) sqrt(6): Bessel argument per unit Omega
_POINTS_PER_FEATURE = 64  # scan resolution: grid points per well spacing / damping scale
_MAX_SCAN_POINTS = 2**25  # ~3e7 evaluations (~30 s): omega_max for beta down to ~1e-9 m²/s

ArrayLike = float | np.ndarray
T = TypeVar("T")


# --------------------------------------------------------------------------- helpers
@dataclass(frozen=True)
class _Scene:
    """The numbers the continuum theory depends on: z² = a w² / (b - i w beta)."""

    column: Column  # evaluates R^{-1} (n_beads plays no part)
    a: float  # (36/25) ell², m²
    b: float  # 3 kappa / 2, m²/s²
    beta: float  # m²/s

    @property
    def well_spacing(self) -> float:
        """Elastic resonance spacing pi sqrt(b/a) in rad/s (asymptotically exact)."""
        return math.pi * math.sqrt(self.b / self.a)

    @property
    def damping_scale(self) -> float:
        """w at which w beta = 3 kappa / 2 (damping as strong as elasticity), rad/s."""
        return math.inf if self.beta == 0 else self.b / self.beta

    def grid_head(self) -> np.ndarray:
        """Scan grid below the well spacing, w in rad/s (increasing, w > 0).

        Step = min(well_spacing, max(w, damping_scale)) / 64. Features of R^{-1} are never
        narrower than that: R^{-1} = |f(z)| varies on |dz| ~ pi, and since
        |z| <= z_el = w sqrt(a/b) the damped path moves through z no faster than the
        elastic one (a well is >= one well spacing wide in w); below |z| ~ 2 pi, where f
        varies on the scale of |z| itself, a feature is about as wide as w (or as the
        damping scale, below which z ~ z_el).
        """
        n = _POINTS_PER_FEATURE
        dw, wb = self.well_spacing, self.damping_scale
        if wb >= dw:
            return np.empty(0)
        uniform = wb / n * np.arange(1, n + 1)  # (0, wb], step wb / n
        k = math.ceil(math.log(dw / wb) / math.log1p(1.0 / n))
        geometric = wb * (1.0 + 1.0 / n) ** np.arange(1, k + 1)  # (wb, ~dw], step w / n
        return np.concatenate([uniform, geometric[geometric < dw]])

    def z(self, w: np.ndarray) -> np.ndarray:
        """Bessel argument z(w) (closed first quadrant) for w >= 0 in rad/s."""
        return w * math.sqrt(self.a) / np.sqrt(self.b - 1j * w * self.beta)


def _scene(column: Column) -> _Scene:
    check_instance("column", column, Column)
    ell = column.length_scale
    return _Scene(column=column, a=1.44 * ell * ell, b=1.5 * column.kappa, beta=column.beta)


def _key(column: Column) -> tuple[float, float, float, float]:
    """Cache key: the four numbers the continuum theory depends on (not n_beads)."""
    return (column.length, column.kappa, column.beta, column.gravity)


_CACHE_SIZE = 4096
_MINIMUM_CACHE: dict[tuple[float, ...], ResponseMinimum] = {}
_OMEGA_MAX_CACHE: dict[tuple[float, ...], float] = {}


def _cached(cache: dict, column: Column, compute: Callable[[_Scene], T]) -> T:
    """``compute(scene)``, remembered per continuum key (Fig. 3 needs ~700 of them)."""
    key = _key(column)
    if key not in cache:
        if len(cache) >= _CACHE_SIZE:
            cache.clear()
        cache[key] = compute(_scene(column))
    return cache[key]


def _omega_array(omega: ArrayLike, name: str = "omega") -> tuple[np.ndarray, bool]:
    """Validate omega (finite, >= 0, rad/s) and return (float array, was_scalar)."""
    scalar = np.ndim(omega) == 0
    w = check_omega(omega, name=name)
    return w, scalar


def _wrap(values: np.ndarray, scalar: bool) -> ArrayLike:
    return float(values) if scalar else values


def _rinv(sc: _Scene, w: np.ndarray) -> np.ndarray:
    """R^{-1} on a validated float array w >= 0, from the single implementation of the
    formula, ``shakenv.continuum.inverse_response`` (the physics layer needs it too)."""
    return np.asarray(_continuum_inverse_response(sc.column, w), dtype=np.float64)


def _rinv_scalar(sc: _Scene, w: float) -> float:
    return float(_rinv(sc, np.array([w]))[0])


# --------------------------------------------------------------------------- response
@overload
def inverse_response(column: Column, omega: float) -> float: ...
@overload
def inverse_response(column: Column, omega: np.ndarray) -> np.ndarray: ...
def inverse_response(column: Column, omega: ArrayLike) -> ArrayLike:
    """Inverse response R^{-1}(w) of the dissipative continuum column (the paper's eq. RofBeta).

    Parameters
    ----------
    column : Column
        The column; only ``length``, ``kappa``, ``beta`` and ``gravity`` enter.
    omega : float or ndarray
        Drive angular frequency w in rad/s, finite and >= 0.

    Returns
    -------
    float or ndarray
        R^{-1} = Gamma(3/5) |(z/2)^{2/5} J_{-2/5}(z)| (dimensionless), same shape as
        ``omega``; exactly 1 at w = 0 (the limit).

    Raises
    ------
    ValueError
        If ``omega`` is negative, NaN or infinite.

    Notes
    -----
    z = (6/5) w ell / sqrt(3 kappa / 2 - i w beta), ell = ``column.length_scale`` (m).
    The value comes from ``shakenv.continuum.inverse_response``, the project's single
    implementation of the formula (principal branches for both factors; the modulus does
    not depend on the branch, since a branch change multiplies (z/2)^{2/5} and
    J_{-2/5}(z) by reciprocal unimodular factors). This function adds the validation and
    the scalar/array contract. Near w = 0, where 1 - R^{-1} ~ (2/5) T w² falls below
    ~1e-15, the value may round to 1 + O(1e-15).
    """
    w, scalar = _omega_array(omega)
    return _wrap(_rinv(_scene(column), w), scalar)


def froude_threshold(column: Column, omega: ArrayLike) -> ArrayLike:
    """The theory's critical Froude number Gamma_c(w) = A0 w² / g = R^{-1}(w).

    Same parameters and return as :func:`inverse_response`.
    """
    return inverse_response(column, omega)


def inverse_response_elastic(column: Column, omega: ArrayLike) -> ArrayLike:
    """The paper's elastic inverse response (its eq. "response"), in its own variables.

    Parameters
    ----------
    column : Column
        The column; ``beta`` is ignored (this is the beta = 0 formula).
    omega : float or ndarray
        Drive angular frequency w in rad/s, finite and >= 0.

    Returns
    -------
    float or ndarray
        R_el^{-1} = (6/25)^{1/5} Gamma(3/5) Omega^{2/5} |J_{-2/5}((2/5) sqrt(6) Omega)| with
        Omega = (L^5 / (g kappa²))^{1/6} w (dimensionless); exactly 1 at w = 0.
    """
    w, scalar = _omega_array(omega)
    big_omega = (column.length**5 / (column.gravity * column.kappa**2)) ** (1.0 / 6.0) * w
    # (6/25)^{1/5} Omega^{2/5} = ((2/5) sqrt(6) Omega / 2)^{2/5}: the same scaled Bessel
    # function as the continuum formula, evaluated without overflow or NaN at any w
    out = _GAMMA_35 * abs_scaled_bessel(_ELASTIC_ARG * big_omega + 0j)
    out = np.where(w == 0, 1.0, out)
    return _wrap(out, scalar)


def taylor_inverse_response(column: Column, omega: ArrayLike, order: int = 4) -> ArrayLike:
    """Small-w Taylor polynomial of R^{-1} (the paper's eqs. Taylor.elas and Taylor.diss).

    Parameters
    ----------
    column : Column
        The column.
    omega : float or ndarray
        Drive angular frequency w in rad/s, finite and >= 0.
    order : {2, 4}
        2: 1 - (2/5) T w²; 4 adds T² w⁴ (3/100 + (8/45) beta² (g / (kappa⁴ L^5))^{1/3}),
        with T = ``column.time_scale`` = (L^5 / (g kappa²))^{1/3} in s².

    Returns
    -------
    float or ndarray
        The polynomial (dimensionless); its error is O(w⁴) (order 2) or O(w⁶) (order 4).
    """
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order not in (2, 4):
        raise ValueError(f"order must be 2 or 4, got {order!r}")
    w, scalar = _omega_array(omega)
    t = column.time_scale
    with np.errstate(over="ignore"):
        tw2 = t * w * w  # may overflow to inf at huge w: the polynomial is then +-inf
        if order == 2:
            out = 1.0 - 0.4 * tw2
        else:
            # in logs: beta² and kappa^4 L^5 overflow Python floats for extreme columns
            log_damp = (math.log(column.gravity) - 4.0 * math.log(column.kappa)
                        - 5.0 * math.log(column.length)) / 3.0
            log_b2 = 2.0 * math.log(column.beta) if column.beta > 0 else -math.inf
            c4 = 0.03 + (8.0 / 45.0) * math.exp(min(log_b2 + log_damp, 709.0))
            # 1 + T w² (c4 T w² - 2/5): no inf - inf at huge w
            out = 1.0 + tw2 * (c4 * tw2 - 0.4)
    return _wrap(out, scalar)


# --------------------------------------------------------------------------- resonances
@lru_cache(maxsize=64)
def _bessel_zeros_cached(count: int) -> tuple[float, ...]:
    # J_{-2/5} has its k-th zero near (k - 0.45) pi (McMahon) and consecutive zeros are
    # ~pi apart, so a bracket grid of step pi/16 holds at most one zero per cell.
    # J_{-2/5} > 0 on (0, j_1), j_1 ~ 1.75, so the grid may start at 0.1.
    x = 0.1 + (math.pi / 16.0) * np.arange(16 * (count + 2))
    fx = sp.jv(_NU, x)
    cells = np.flatnonzero(np.sign(fx[:-1]) * np.sign(fx[1:]) < 0)[:count]
    zeros = [so.brentq(lambda t: sp.jv(_NU, t), x[i], x[i + 1], xtol=1e-15, rtol=1e-15)
             for i in cells]
    if len(zeros) < count:  # pragma: no cover - the grid reaches (count + 2) pi
        raise AssertionError("bracket grid too short for the Bessel zeros")
    return tuple(zeros)


#: most zeros (resonances) computed at once: 1e5 take ~3 s (a continuum column's k-th
#: resonance describes a discrete one of N beads only for k << N)
MAX_COUNT = 100_000


def _check_count(count: int) -> int:
    if (isinstance(count, bool) or not isinstance(count, int | np.integer)
            or not 1 <= count <= MAX_COUNT):
        raise ValueError(f"count must be an integer in [1, {MAX_COUNT}], got {count!r}")
    return int(count)


def bessel_zeros(count: int) -> np.ndarray:
    """The first ``count`` positive zeros j_k of J_{-2/5}, shape (count,), increasing."""
    return np.array(_bessel_zeros_cached(_check_count(count)))


def resonances(column: Column, count: int) -> np.ndarray:
    """Elastic eigenfrequencies w_k in rad/s, where R_el^{-1}(w_k) = 0.

    Parameters
    ----------
    column : Column
        The column (``beta`` is ignored: these are the elastic column's resonances).
    count : int
        How many (>= 1).

    Returns
    -------
    ndarray, shape (count,)
        w_k = j_k / ((2/5) sqrt(6) (L^5 / (g kappa²))^{1/6}) in rad/s, j_k the k-th
        positive zero of J_{-2/5}. Paper's scene: 121.5, 338.6, 556.4 rad/s.
    """
    j = bessel_zeros(count)
    return j / (_ELASTIC_ARG * math.sqrt(column.time_scale))


# --------------------------------------------------------------------------- searches
def _chunks(sc: _Scene, first: int = 8 * _POINTS_PER_FEATURE):
    """Yield successive scan chunks (w, R^{-1}(w)) on the grid of ``_Scene.grid_head``.

    The head (up to one well spacing) comes first, then uniform chunks of step
    well_spacing / 64. Each chunk starts with the last two points of the previous one
    (the first with w = 0, R^{-1} = 1), so a discrete local extremum is seen whole in one
    chunk. Chunk sizes double up to 2^20 points.
    """
    head = sc.grid_head()
    h = sc.well_spacing / _POINTS_PER_FEATURE
    w0 = head[-1] if head.size else 0.0
    n, used = first, 0
    prev_w = np.array([0.0])
    prev_r = np.array([1.0])
    w_new = head
    while True:
        if w_new.size:
            used += w_new.size
            if used > _MAX_SCAN_POINTS:
                hint = ("too small: the resonance wells are too narrow to scan; use beta >= "
                        "~1e-9 m²/s" if sc.beta < 1.0 else "so large that what the scan "
                        "looks for lies beyond its reach")
                raise ValueError(
                    f"beta = {sc.beta!r} m²/s is {hint} (the search passed w = "
                    f"{w_new[0]:.6g} rad/s after {used} evaluations)")
            w = np.concatenate([prev_w, w_new])
            r = np.concatenate([prev_r, _rinv(sc, w_new)])
            yield w, r
            prev_w, prev_r = w[-2:], r[-2:]
        w_new = w0 + h * np.arange(1, n + 1, dtype=np.float64)
        w0 = w_new[-1]
        n = min(2 * n, 2**20)


def _refine(f, lo: float, hi: float) -> float:
    """argmin of f on [lo, hi] by scipy's bounded Brent, in the offset u = w - (lo + hi) / 2:
    its tolerance sqrt(eps) |x| + xatol / 3 would be ~2e-6 rad/s in w itself at 120 rad/s,
    which at beta <~ 1e-5 m²/s is wider than the well's rounded bottom (R^{-1} ~ 7e-3 per
    rad/s off it) and left the minimum 1000x too high at beta = 1e-9."""
    x = 0.5 * (lo + hi)
    for _ in range(2):  # the second pass centred on the first's answer, within its error
        res = so.minimize_scalar(lambda u, c=x: f(c + u), bounds=(lo - x, hi - x),
                                 method="bounded",
                                 options={"xatol": max(1e-13 * (hi - lo), 4e-16 * hi),
                                          "maxiter": 500})
        x_new = x + float(res.x)
        reach = 1e-7 * (hi - lo) + 1e-13 * hi  # > sqrt(eps) |u| + xatol / 3 of that pass
        lo, hi, x = max(lo, x_new - reach), min(hi, x_new + reach), x_new
    return x


def _refine_min(sc: _Scene, lo: float, hi: float) -> tuple[float, float]:
    x = _refine(lambda w: _rinv_scalar(sc, w), lo, hi)
    return x, float(_rinv_scalar(sc, x))


def _refine_max(sc: _Scene, lo: float, hi: float) -> tuple[float, float]:
    x = _refine(lambda w: -_rinv_scalar(sc, w), lo, hi)
    return x, float(_rinv_scalar(sc, x))


class ResponseMinimum(NamedTuple):
    """Global minimum of R^{-1}: ``omega`` in rad/s and the (dimensionless) ``value``."""

    omega: float
    value: float


def _response_minimum(sc: _Scene) -> ResponseMinimum:
    a, b, beta = sc.a, sc.b, sc.beta
    last_zero_sq = _last_zero_below(math.sqrt(a * b) / beta) ** 2  # a_K, 0 if none
    best = ResponseMinimum(0.0, 1.0)
    later: list[float] = []  # well minima found after the current best, in order
    for w, r in _chunks(sc):
        i = np.flatnonzero((r[1:-1] < r[:-2]) & (r[1:-1] <= r[2:])) + 1
        for k in i:
            wk, mk = _refine_min(sc, w[k - 1], w[k + 1])
            if mk < best.value:
                best, later = ResponseMinimum(wk, mk), []
            else:
                later.append(mk)
        # (a) two wells after the best, both above it (by construction) and rising.
        if len(later) >= 2 and later[-2] < later[-1]:
            return _check_resolved(beta, best)
        # (b) no zero left to approach (sigma has passed every a_k < sigma_inf) and the
        # response is rising and above the best at the end of the chunk: no well remains.
        sigma_end = (sc.z(w[-1:]) ** 2).real[0]
        tail_rising = r[-1] > r[-2] > r[-3]
        if sigma_end > last_zero_sq and tail_rising and r[-1] > max(best.value, 1.0) \
                and len(i) == 0:
            return _check_resolved(beta, best)
    raise AssertionError("unreachable")  # pragma: no cover


def _check_resolved(beta: float, best: ResponseMinimum) -> ResponseMinimum:
    if 1.0 - best.value < 1e-12:
        raise ValueError(
            f"beta = {beta!r} m²/s is too large: 1 - min R^{{-1}} = {1.0 - best.value:.3g} is "
            "at the rounding level, so the minimum cannot be resolved"
        )
    return best


def _last_zero_below(x: float) -> float:
    """The largest zero j_k of J_{-2/5} below x, 0.0 if none, inf if there are > 256."""
    # j_k ~ (k - 0.45) pi: at most x / pi + 1 zeros lie below x.
    n = int(x / math.pi) + 3
    if n > 256:  # tiny beta: very many wells, and rule (a) of the scan stops early
        return math.inf
    below = [v for v in _bessel_zeros_cached(n) if v < x]
    return below[-1] if below else 0.0


def response_minimum(column: Column) -> ResponseMinimum:
    """Global minimum of R^{-1}(w) over w > 0, over all wells.

    Parameters
    ----------
    column : Column
        The column.

    Returns
    -------
    ResponseMinimum
        ``(omega, value)``: the frequency in rad/s and R^{-1} there. For beta = 0 it is
        (w_1, 0.0), the first elastic resonance. Paper's scene: (~119.7, ~0.267).

    Notes
    -----
    Search. R^{-1} is scanned upwards from w = 0 on a grid with 64 points per feature
    width: per damping scale (3 kappa / 2) / beta at the lowest w, then per w, then per
    well spacing pi sqrt(b/a) (``_Scene.grid_head``: features are never narrower, so the
    grid cannot step over a well). Each discrete local minimum is refined with
    ``minimize_scalar`` (bounded, between its grid neighbours).

    Why no deeper later well is missed. In the notation of the module docstring,
    R^{-1}² = R_el(sigma)² prod_k (1 + tau² / (a_k - sigma)²) >= tau² |F(sigma)|² /
    (a_k - sigma)² for any single k (the other factors are >= 1), F(s) = f(sqrt(s)); near
    a_k = j_k² the bound is tau |F'(a_k)|, and to first order in damping it is the well's
    depth. The path passes a_k at the height tau_k = a_k^{3/2} / sqrt(sigma_inf - a_k), and
    with f'(z) = -Gamma(3/5) 2^{-2/5} z^{2/5} J_{3/5}(z) the k-th well's depth is

        m_k ~ Gamma(3/5) 2^{-7/5} j_k^{12/5} |J_{3/5}(j_k)| / sqrt(sigma_inf - j_k²),

    (the tests check it against the refined minima: ~1e-5 relative for the first wells at
    beta = 1 m²/s). Since sqrt(j) |J_{3/5}(j_k)| -> sqrt(2/pi), m_k grows like
    j_k^{1.9} / sqrt(sigma_inf - j_k²): strictly increasing in k; stronger damping lifts
    the later wells further (tau = sigma tan(theta) with tan(theta) = w beta / b). This is
    an asymptotic argument, not a proof for every column; the tests also verify that the
    minima found on dense grids rise with k. The scan stops
    (a) once two wells after the current best have risen above it and keep rising, or
    (b) once sigma has passed every zero below sigma_inf (no zero is left to make a
    well) and R^{-1} is above 1 and rising. It does not rely on R^{-1} < 1 ending the
    wells: a later well can dip below 1 again after R^{-1} rose above 1 (the steps of
    :func:`omega_max`), but never below the first well.
    """
    sc = _scene(column)
    if sc.beta == 0.0:
        return ResponseMinimum(float(resonances(column, 1)[0]), 0.0)
    return _cached(_MINIMUM_CACHE, column, _response_minimum)


def _omega_max(sc: _Scene) -> float:
    beta = sc.beta
    if beta == 0.0:
        return math.inf
    f = lambda x: _rinv_scalar(sc, x) - 1.0  # noqa: E731
    lowest = 1.0
    for w, r in _chunks(sc):
        above = np.flatnonzero(r[1:] >= 1.0) + 1  # r[0] is the previous chunk's (< 1)
        stop = int(above[0]) if above.size else len(r)
        lowest = min(lowest, float(r[:stop].min()))
        if above.size and 1.0 - lowest < 1e-12:
            raise ValueError(
                f"beta = {beta!r} m²/s is too large: 1 - min R^{{-1}} = {1.0 - lowest:.3g} is "
                "at the rounding level, so the amplifying range cannot be resolved"
            )
        # A hump poking above 1 between grid points shows as a discrete local maximum.
        mid = r[1:stop - 1]
        peaks = np.flatnonzero((mid > r[:stop - 2]) & (mid >= r[2:stop])) + 1 if stop >= 3 \
            else np.empty(0, dtype=np.int64)
        for k in peaks:
            if r[k] < 1.0 - 0.05:  # a grid maximum misses the true one by O(h²) << 0.05
                continue
            wk, rk = _refine_max(sc, w[k - 1], w[k + 1])
            if rk >= 1.0:
                return so.brentq(f, w[k - 1], wk, xtol=1e-13 * wk, rtol=1e-15, maxiter=200)
        if above.size:
            k = int(above[0])
            if r[k] == 1.0:
                return float(w[k])
            return so.brentq(f, w[k - 1], w[k], xtol=1e-13 * w[k], rtol=1e-15, maxiter=200)
    raise AssertionError("unreachable")  # pragma: no cover


def omega_max(column: Column) -> float:
    """Upper end w_max of the amplifying range, R^{-1}(w) < 1 for 0 < w < w_max.

    Parameters
    ----------
    column : Column
        The column.

    Returns
    -------
    float
        w_max in rad/s, the first w > 0 with R^{-1}(w) = 1 (a root, to ~1e-13 relative).
        ``math.inf`` for beta = 0. Paper's scene: ~216 rad/s; ~193 at beta = 1000 m²/s;
        ~815 at beta = 10 m²/s.

    Notes
    -----
    Search. R^{-1} < 1 just above w = 0 (Taylor: 1 - (2/5) T w²) and, for beta > 0,
    R^{-1} -> infinity as w -> infinity, so a first crossing exists. The range ends either
    at a local maximum between two wells that exceeds 1 (that is how w_max jumps to a
    higher well as beta falls: the steps of the paper's Figs. 3 and 4) or on the final
    rise. The grid of :func:`response_minimum` is scanned upwards; every discrete local
    maximum above 0.95 is refined (``minimize_scalar``); the first that reaches 1, or
    else the first grid point at or above 1, brackets the root with the previous grid
    point (below 1), and ``brentq`` finds it. A hump above 1 narrower than a grid cell
    cannot occur: features are at least 64 cells wide.

    beta = 0. R_el^{-1}(w) = |u(t)|, u(t) = Gamma(3/5) (t/2)^{2/5} J_{-2/5}(t), t = z. u
    decreases from 1 to 0 on [0, j_1] (u' ~ -t^{2/5} J_{3/5}(t) < 0 there, since
    j_{3/5,1} > j_{-2/5,1}). u solves (t^{1/5} u')' + t^{1/5} u = 0, and since
    (t^{1/5} t^{1/5})' > 0 the Sonin-Polya theorem makes the successive maxima of |u|
    decrease; the first is ~0.798 (w ~ 228 rad/s in the paper's scene). So R_el^{-1} < 1
    for every w > 0 and the amplifying range is unbounded: ``math.inf``. Consistently,
    w_max grows without bound as beta -> 0 (roughly like beta^{-1/2}).

    As beta -> infinity, w_max tends to a finite limit, sqrt(7.68 b / a) ~ 192.3 rad/s in
    the paper's scene (from |f(z)| ~ |1 - (5/12) z² + (25/768) z⁴| with z² ~ i a w / beta).

    Limits. Cost grows like beta^{-1/2} (9 s at beta = 1e-7 m²/s on this project's 2-core
    machine); below beta ~ 1e-9 m²/s the scan refuses (ValueError). At very large beta the
    dip 1 - min R^{-1} ~ (5/12) a b / beta² sinks towards the rounding level of R^{-1}
    (~1e-15): in the paper's scene w_max loses digits beyond beta ~ 1e7 m²/s, relative to
    the beta -> infinity limit (which the true w_max approaches from above, by 3.7e-7 at
    beta = 1e5 and falling like beta^{-2}) -5.6e-7 at 1e7, -4.8e-5 at 1e8, -5.9e-4 at 3e8
    and -8.0e-4 at 3.5e8 (measured by an audit; no warning is given), and the scan
    refuses (ValueError) once the dip is below 1e-12 (beta ~ 4e8 m²/s).
    """
    _scene(column)  # validates
    return _cached(_OMEGA_MAX_CACHE, column, _omega_max)


def omega_max_strong_damping(column: Column) -> float:
    """The limit of :func:`omega_max` as beta -> infinity, 2 sqrt(2 kappa) / ell, in rad/s.

    With z² ~ i a w / beta -> 0, R^{-1}² = 1 - (5/6) sigma + (125/1152) tau² + O(beta^{-3}),
    sigma -> a b / beta², tau -> a w / beta; R^{-1} = 1 then gives w² = 7.68 b / a = 8 kappa /
    ell². Paper's scene: ~192.34 rad/s (the paper's "saturates at ~200").
    """
    return 2.0 * math.sqrt(2.0 * column.kappa) / column.length_scale


# --------------------------------------------------------------------------- amplitudes
def _g_over_w2(column: Column, w: np.ndarray) -> np.ndarray:
    """g / w² in m: inf at w = 0 (its limit) and where w² underflows, 0 where it
    overflows; no floating-point warning (at w = 1e-200 or 1e200 numpy warned)."""
    with np.errstate(over="ignore", divide="ignore", under="ignore"):
        return column.gravity / (w * w)


def critical_amplitude(column: Column, omega: ArrayLike) -> ArrayLike:
    """Critical drive amplitude of the theory, A0 = g R^{-1}(w) / w², in m.

    Parameters
    ----------
    column : Column
        The column.
    omega : float or ndarray
        Drive angular frequency w in rad/s, finite and >= 0.

    Returns
    -------
    float or ndarray
        A0 in m; ``inf`` at w = 0 (the limit g / w²).
    """
    w, scalar = _omega_array(omega)
    r = _rinv(_scene(column), w)
    with np.errstate(invalid="ignore", over="ignore"):
        amp = _g_over_w2(column, w) * r
    # g / w² underflows to 0 where R^{-1} has overflowed (w >~ 1e154 rad/s): 0 x inf, and
    # the amplitude is unbounded there, not NaN
    return _wrap(np.where(np.isposinf(r), np.inf, amp), scalar)


def critical_amplitude_small_omega(column: Column, omega: ArrayLike) -> ArrayLike:
    """Small-w critical amplitude A0 = g / w² - (2/5) g T, in m (elastic, O(w²) error).

    Parameters
    ----------
    column : Column
        The column.
    omega : float or ndarray
        Drive angular frequency w in rad/s, finite and >= 0.

    Returns
    -------
    float or ndarray
        A0 in m; ``inf`` at w = 0. The expansion's value, also out of its range: it holds
        for w² T << 1 and is zero at w = (5 / (2 T))^{1/2} and negative beyond (the
        truncated series, not an amplitude; ``critical_amplitude`` is the full one).

    Notes
    -----
    From A0 = g R^{-1} / w² with R^{-1} = 1 - (2/5) T w², T = (L^5 / (g kappa²))^{1/3}
    in s². The paper prints g / w² - (2/5) T, a typo: T is in s², not m, so the constant
    must carry the factor g (docs/physics.md §2).
    """
    w, scalar = _omega_array(omega)
    return _wrap(_g_over_w2(column, w) - 0.4 * column.gravity * column.time_scale, scalar)
