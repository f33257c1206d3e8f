"""Tests of analysis.theory against analytic identities and independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.special as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from analysis import theory as th
from shakenv.column import Column

PAPER = Column.paper()
ELASTIC = PAPER.replace(beta=0.0)


def bessel_argument(column: Column, omega: float) -> complex:
    """z(w) written out independently of the module: (6/5) w ell / sqrt(3 kappa/2 - i w beta)."""
    ell = (column.kappa * column.length**5 / column.gravity) ** (1 / 6)
    return 1.2 * omega * ell / np.sqrt(1.5 * column.kappa - 1j * omega * column.beta)


def series_f(z: complex, terms: int = 40) -> tuple[complex, float]:
    """Gamma(3/5) (z/2)^{2/5} J_{-2/5}(z) as its entire series in z², and sum of |terms|."""
    q = (z / 2) ** 2
    t = [(-q) ** m * math.gamma(0.6) / (math.factorial(m) * math.gamma(m + 0.6))
         for m in range(terms)]
    return sum(t), sum(abs(x) for x in t)


# ----------------------------------------------------------------------------- small w
def test_zero_frequency_is_exactly_one():
    assert th.inverse_response(PAPER, 0.0) == 1.0
    assert th.inverse_response(PAPER, np.array([0.0, 0.0]))[0] == 1.0
    assert th.inverse_response_elastic(PAPER, 0) == 1.0


@pytest.mark.parametrize("beta", [0.0, 127.0, 1000.0])
def test_continuity_as_omega_goes_to_zero(beta):
    col = PAPER.replace(beta=beta)
    # R^{-1} must follow the order-4 Taylor polynomial down to w -> 0 (no loss of accuracy
    # or NaN at tiny z, where (z/2)^{2/5} -> 0 and J_{-2/5}(z) -> infinity): the polynomial's
    # own error there is O((T w²)³) < 1e-20, AMOS's jv is good to ~2e-15 relative, so
    # 5e-15 absolute. (Only up to 0.1 rad/s: at beta = 1000 the O(w^6) terms carry
    # (w beta / (3 kappa/2))^4 and reach 1e-14 by 0.3 rad/s.)
    w = np.array([1e-300, 1e-12, 1e-6, 1e-3, 0.01, 0.05, 0.07, 0.08, 0.1])
    np.testing.assert_allclose(th.inverse_response(col, w),
                               th.taylor_inverse_response(col, w, order=4), rtol=0, atol=5e-15)
    # and leave 1 like 1 - (2/5) T w²: at 0.01 rad/s, 1 - R^{-1} ~ 9e-9; the next Taylor
    # term is < 6e-8 of it (beta = 1000) and rounding (~2e-15) ~2e-7 of it: 1e-6 relative.
    w0 = 0.01
    slope = (1.0 - th.inverse_response(col, w0)) / w0**2
    assert slope == pytest.approx(0.4 * col.time_scale, rel=1e-6)


@pytest.mark.parametrize("beta", [0.0, 10.0, 127.0, 1000.0])
@pytest.mark.parametrize("omega", [0.5, 5.0, 40.0, 120.0, 250.0, 600.0])
def test_modulus_matches_entire_series(beta, omega):
    """Both principal branches together give the branch-free entire function of z²."""
    col = PAPER.replace(beta=beta)
    z = bessel_argument(col, omega)
    assert abs(z) < 12.0  # 40 terms: truncation < (6^2)^40 / (40!)^2 ~ 1e-34
    value, size = series_f(z)
    # The series cancels: its rounding error is ~1e-16 x (sum of |terms|), up to ~1e3 at
    # |z| ~ 9. Allow 20x that, plus 1e-13 relative for the Bessel route (AMOS).
    tol = 20 * 1.1e-16 * size + 1e-13 * abs(value)
    assert abs(th.inverse_response(col, omega) - abs(value)) < tol


@pytest.mark.parametrize("beta", [0.0, 127.0, 1000.0])
def test_taylor_error_orders(beta):
    col = PAPER.replace(beta=beta)
    w = np.array([2.0, 4.0, 8.0, 16.0])  # T w² from 9e-4 to 0.06; errors well above rounding
    r = th.inverse_response(col, w)
    for order, expected in ((2, 4.0), (4, 6.0)):
        err = np.abs(r - th.taylor_inverse_response(col, w, order=order))
        slope = np.polyfit(np.log(w), np.log(err), 1)[0]
        # +-0.3: the next order of the remainder shifts the fitted slope by ~T w² ~ 0.06 at
        # most over this range; 0.3 still tells 4 from 6.
        assert abs(slope - expected) < 0.3, (order, slope)


def test_taylor_order_validation():
    for bad in (0, 1, 3, 6, True, 4.0):
        with pytest.raises(ValueError, match="order"):
            th.taylor_inverse_response(PAPER, 1.0, order=bad)


# ----------------------------------------------------------------------------- elastic
def test_resonances_are_bessel_zeros():
    j = th.bessel_zeros(8)
    # |J_{-2/5}| <= 1e-14 at the zeros: brentq to 1e-15 in x, |J'| < 1 there.
    assert np.all(np.abs(sp.jv(-0.4, j)) < 1e-14)
    # No zero missed: J_{-2/5} changes sign exactly 8 times on a fine grid up to j_8 + 0.1.
    x = np.linspace(0.05, j[-1] + 0.1, 200001)
    assert np.count_nonzero(np.diff(np.sign(sp.jv(-0.4, x)))) == 8
    # McMahon's expansion, an independent oracle: j_k = b - (mu - 1)/(8 b) + O(b^-3),
    # b = (k + nu/2 - 1/4) pi, mu = 4 nu². The O(b^-3) term is < 1e-4 for k >= 4.
    k = np.arange(4, 9)
    b = (k - 0.2 - 0.25) * np.pi
    np.testing.assert_allclose(j[3:], b - (0.64 - 1) / (8 * b), atol=1e-4)


def test_resonances_zero_the_elastic_response():
    w = th.resonances(PAPER, 5)
    # At the zeros R_el^{-1} = O(1) * |J_{-2/5}(x_k)| ~ 1e-15: 1e-10 leaves a wide margin.
    assert np.all(th.inverse_response_elastic(PAPER, w) < 1e-10)
    assert np.all(th.inverse_response(ELASTIC, w) < 1e-10)
    # The numbers in docs/physics.md (computed there): a cross-check, not the primary test.
    assert w[0] == pytest.approx(121.5, abs=0.1)
    assert w[1] == pytest.approx(338.6, abs=0.1)
    # Between zeros the elastic response is positive.
    mid = 0.5 * (w[:-1] + w[1:])
    assert np.all(th.inverse_response_elastic(PAPER, mid) > 0.5)


def test_resonances_count_validation():
    for bad in (0, -1, 1.5, True, "3"):
        with pytest.raises(ValueError, match="count"):
            th.resonances(PAPER, bad)
    assert th.resonances(PAPER, 1).shape == (1,)


def test_continuum_equals_elastic_formula_at_zero_beta():
    w = np.linspace(0.0, 2500.0, 50001)
    a = th.inverse_response(ELASTIC, w)
    b = th.inverse_response_elastic(ELASTIC, w)
    far = b > 0.01
    # Two routes to the same number (complex jve vs real jv, Bessel arguments rounded
    # differently): 1e-12 relative away from the zeros, ~5000 ulps.
    np.testing.assert_allclose(a[far], b[far], rtol=1e-12)
    # Near the zeros R^{-1} ~ |J| is small, and an ulp in the argument x ~ 40 moves it by
    # ~x * 1e-16 * |J'| ~ 4e-15 absolute: compare absolutely, 1e-13.
    np.testing.assert_allclose(a[~far], b[~far], rtol=0, atol=1e-13)


def test_continuity_as_beta_goes_to_zero():
    w = np.array([30.0, 60.0, 200.0, 450.0, 900.0])  # away from resonances
    # d R^{-1}/d beta = 0 at beta = 0 away from zeros (a purely imaginary dz changes |f|
    # only at second order), so beta = 1e-8 moves R^{-1} by ~1e-16: 1e-12 is generous.
    np.testing.assert_allclose(th.inverse_response(PAPER.replace(beta=1e-8), w),
                               th.inverse_response(ELASTIC, w), rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- omega_max
@pytest.mark.parametrize("beta", [1.0, 10.0, 22.0, 23.0, 60.0, 127.0, 1000.0])
def test_omega_max_is_the_first_crossing(beta):
    col = PAPER.replace(beta=beta)
    wm = th.omega_max(col)
    # A root of R^{-1} = 1: brentq to 1e-13 relative in w, slope ~1e-2 s -> ~1e-12 in R.
    assert abs(th.inverse_response(col, wm) - 1.0) < 1e-9
    # The first one: R^{-1} < 1 everywhere below (dense grid: >= 20 points per rad/s,
    # >= 50000 points), right up to the root. The grid starts at 0.01 rad/s: below ~1e-4
    # rad/s, 1 - R^{-1} ~ 0.4 T w² < 1e-12 drowns in rounding (R^{-1} may read 1 + 1e-15).
    below = np.linspace(0.01, wm * (1 - 1e-7), max(50000, int(20 * wm)))
    assert np.all(th.inverse_response(col, below) < 1.0)
    assert th.inverse_response(col, wm * (1 + 1e-6)) > 1.0


def test_omega_max_paper_values():
    # Values quoted in docs/physics.md (computed from these formulas) and read off the paper's
    # Figs. 3 and 4; 1% is the precision with which they are quoted.
    assert th.omega_max(PAPER) == pytest.approx(216.0, rel=0.01)
    assert th.omega_max(PAPER.replace(beta=1000.0)) == pytest.approx(193.0, rel=0.01)
    assert th.omega_max(PAPER.replace(beta=10.0)) == pytest.approx(815.0, rel=0.01)


def test_omega_max_elastic_is_infinite_and_grows_as_beta_falls():
    assert th.omega_max(ELASTIC) == math.inf
    # The elastic maxima decrease (Sonin-Polya) from the first, ~0.798 < 1.
    w = np.linspace(1.0, 3000.0, 300001)
    r = th.inverse_response_elastic(PAPER, w)
    peaks = r[1:-1][(r[1:-1] > r[:-2]) & (r[1:-1] >= r[2:])]
    assert peaks[0] == pytest.approx(0.7977, abs=1e-3)
    assert np.all(np.diff(peaks) < 0) and r[1:].max() < 1.0
    wm = [th.omega_max(PAPER.replace(beta=b)) for b in (100.0, 10.0, 1.0, 0.1)]
    assert np.all(np.diff(wm) > 0)


def test_omega_max_strong_damping_limit():
    # Leading-order asymptotics in 1/beta: the correction is O(beta^-2) ~ 4e-7 at 1e5.
    col = PAPER.replace(beta=1e5)
    assert th.omega_max(col) == pytest.approx(th.omega_max_strong_damping(col), rel=2e-6)
    assert th.omega_max_strong_damping(PAPER) == pytest.approx(192.34, abs=0.01)


def test_omega_max_refuses_unresolvable_beta():
    with pytest.raises(ValueError, match="beta"):
        th.omega_max(PAPER.replace(beta=1e12))


# ----------------------------------------------------------------------------- minimum
def test_response_minimum_paper_scene():
    m = th.response_minimum(PAPER)
    # docs/physics.md: "minimum R^{-1} ~ 0.267 near 120 rad/s" (quoted to 3 digits).
    assert m.value == pytest.approx(0.267, abs=0.001)
    assert m.omega == pytest.approx(120.0, abs=1.0)
    assert th.inverse_response(PAPER, m.omega) == pytest.approx(m.value, rel=1e-14)
    omega, value = m  # a plain (omega, value) tuple too
    assert (omega, value) == (m.omega, m.value)


def test_response_minimum_elastic():
    m = th.response_minimum(ELASTIC)
    assert m.value == 0.0
    assert m.omega == th.resonances(PAPER, 1)[0]


@pytest.mark.parametrize("beta", [0.3, 3.0, 10.0, 30.0, 127.0, 500.0, 1000.0, 2000.0])
def test_response_minimum_is_global_on_dense_grid(beta):
    col = PAPER.replace(beta=beta)
    m = th.response_minimum(col)
    w_hi = th.resonances(col, 5)[-1]  # up to the 5th resonance
    w = np.linspace(1e-6, w_hi, 200001)
    # minimize_scalar refines to xatol 1e-12 w: the refined value is below every grid
    # value up to rounding (1e-15 relative).
    assert np.all(th.inverse_response(col, w) >= m.value * (1 - 1e-13))


def local_minima(col: Column, w_hi: float, points: int = 400001) -> np.ndarray:
    w = np.linspace(1e-6, w_hi, points)
    r = th.inverse_response(col, w)
    return r[1:-1][(r[1:-1] < r[:-2]) & (r[1:-1] <= r[2:])]


@pytest.mark.parametrize("beta", [1.0, 5.0, 10.0, 20.0, 40.0])
def test_well_depths_rise_with_k(beta):
    """The property response_minimum's stopping rule relies on."""
    wells = local_minima(PAPER.replace(beta=beta), 3000.0)
    assert wells.size >= 2
    assert np.all(np.diff(wells) > 0)


def test_well_depths_match_first_order_damping():
    """m_k ~ Gamma(3/5) 2^{-7/5} j_k^{12/5} |J_{3/5}(j_k)| / sqrt(sigma_inf - j_k²)."""
    col = PAPER.replace(beta=1.0)
    ell = col.length_scale
    sigma_inf = 1.44 * ell**2 * 1.5 * col.kappa / col.beta**2
    j = th.bessel_zeros(3)
    pred = math.gamma(0.6) * 2**-1.4 * j**2.4 * np.abs(sp.jv(0.6, j)) / np.sqrt(sigma_inf - j**2)
    wells = local_minima(col, 620.0, 620001)[:3]
    # First order in damping: the relative error is O(tau_k) ~ 1e-5 to 3e-4 here; the grid
    # (1e-3 rad/s) adds ~1e-6 relative at these sharp minima.
    np.testing.assert_allclose(wells, pred, rtol=1e-3)


@pytest.mark.parametrize("beta", [1e-5, 1e-7, 1e-9, 1e-12])
def test_the_minimum_of_weak_damping_is_the_first_wells_depth(beta):
    """At weak damping the global minimum is the first well, of depth m_1 (the first-order
    formula above, whose relative error O(tau_1) ~ beta is below 1e-5 here). Before: the
    bounded refinement's tolerance sqrt(eps) |w| ~ 2e-6 rad/s was wider than the well's
    rounded bottom, and the minimum came out 45 % high at 1e-6, 7x at 1e-9 and in another
    well at 1e-12 (found by an audit against dense grids of the same R^{-1})."""
    col = PAPER.replace(beta=beta)
    sigma_inf = 1.44 * col.length_scale**2 * 1.5 * col.kappa / col.beta**2
    j1 = th.bessel_zeros(1)[0]
    m1 = math.gamma(0.6) * 2**-1.4 * j1**2.4 * abs(sp.jv(0.6, j1)) / math.sqrt(sigma_inf - j1**2)
    got = th.response_minimum(col)
    assert got.omega == pytest.approx(th.resonances(col, 1)[0], rel=1e-9)
    assert got.value == pytest.approx(m1, rel=1e-3)


@settings(max_examples=40, deadline=None)
@given(beta=st.floats(1e-3, 2000.0), length=st.floats(0.05, 5.0),
       kappa=st.floats(1e2, 1e8), gravity=st.floats(1.0, 30.0))
def test_minimum_below_one_for_any_column(beta, length, kappa, gravity):
    try:
        col = Column(n_beads=10, length=length, kappa=kappa, beta=beta, gravity=gravity)
    except ValueError as exc:  # soft, long columns: static overlaps beyond 10% of a bead
        assert "static overlap" in str(exc)
        assume(False)
    m = th.response_minimum(col)
    assert 0.0 < m.value < 1.0
    assert th.inverse_response(col, m.omega) == pytest.approx(m.value, rel=1e-12)
    # The scan's answer is not beaten on a coarse independent grid over 3 resonances.
    w = np.linspace(1e-9, th.resonances(col, 3)[-1], 3001)
    assert np.all(th.inverse_response(col, w) >= m.value * (1 - 1e-12))


# ----------------------------------------------------------------------------- API
VECTORISED = [
    th.inverse_response, th.inverse_response_elastic, th.taylor_inverse_response,
    th.critical_amplitude, th.critical_amplitude_small_omega, th.froude_threshold,
]


@pytest.mark.parametrize("func", VECTORISED)
def test_vectorisation_shapes(func):
    w = np.linspace(0.0, 300.0, 12).reshape(3, 4)
    out = func(PAPER, w)
    assert isinstance(out, np.ndarray) and out.shape == (3, 4)
    for scalar in (50.0, 50, np.float64(50.0), np.array(50.0)):
        v = func(PAPER, scalar)
        assert type(v) is float
        # 0-d and 1-d numpy complex arithmetic may round differently: a few ulps.
        assert v == pytest.approx(func(PAPER, np.array([50.0]))[0], rel=1e-15)
    assert func(PAPER, [10.0, 20.0]).shape == (2,)


@pytest.mark.parametrize("func", VECTORISED)
@pytest.mark.parametrize("bad", [-1.0, -1e-300, math.nan, math.inf, -math.inf,
                                 np.array([1.0, math.nan]), "fast"])
def test_bad_omega_raises(func, bad):
    with pytest.raises(ValueError, match=r"omega .*(>= 0|\[0, inf\))"):
        func(PAPER, bad)


def test_non_column_raises():
    with pytest.raises(ValueError, match="column"):
        th.inverse_response("paper", 1.0)


def test_critical_amplitude():
    w = np.array([1.0, 10.0, 100.0])
    g = PAPER.gravity
    np.testing.assert_allclose(th.critical_amplitude(PAPER, w),
                               g * th.inverse_response(PAPER, w) / w**2, rtol=1e-15)
    assert th.critical_amplitude(PAPER, 0.0) == math.inf
    # The corrected small-w formula: the constant is (2/5) g T in m, not (2/5) T (s²).
    small = th.critical_amplitude_small_omega(PAPER, w)
    np.testing.assert_allclose(g / w**2 - small, 0.4 * g * PAPER.time_scale, rtol=1e-12)
    # It approximates the exact elastic A0 to O(g T² w²) (3/100 coefficient, x2 margin).
    exact = th.critical_amplitude(ELASTIC, w[:2])
    assert np.all(np.abs(exact - small[:2]) < 2 * 0.03 * g * PAPER.time_scale**2 * w[:2] ** 2)


def test_critical_amplitude_at_extreme_frequencies_is_inf_without_warnings():
    """Before: NaN at w = 1e300 (g / w² underflowed to 0 where R^{-1} had overflowed to
    inf) and numpy's divide / overflow warnings at w = 1e-200 and 1e200 (an audit). The
    limits: A0 -> inf as w -> 0 (g / w²) and as w -> inf (R^{-1} grows without bound)."""
    import warnings

    w = np.array([1e-200, 1e-160, 1e160, 1e200, 1e300, 1.7e308])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = th.critical_amplitude(PAPER, w)
        th.critical_amplitude_small_omega(PAPER, w)
    assert np.all(np.isposinf(a))


def test_the_scans_largest_chunk_is_within_the_frequency_cap():
    """omega_max and response_minimum scan R^{-1} in chunks of up to 2^20 frequencies, each
    checked by check_omega: a cap below that (1e6, briefly) broke omega_max for beta <=
    1e-7 m²/s with "omega has 1048576 values; at most 1000000" (an audit)."""
    from shakenv.models.linear import MAX_FREQUENCIES, check_omega

    assert MAX_FREQUENCIES >= 2**20
    assert check_omega(np.linspace(1.0, 2.0, 2**20)).size == 2**20
