"""The periodic-orbit model against its oracles.

Oracles: the discrete linear model at small amplitude (exact there), the time-domain
simulator's force-criterion onset (an independent method on the same equations), refined
solutions of the collocation itself (more harmonics), the tangent dynamics integrated in
the time domain (Floquet), and analytic identities of the kernels.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.critical import critical_froude
from shakenv import Column, Drive, linear_response, simulate
from shakenv.models.periodic import kernels as PK
from shakenv.models.periodic import orbit as O
from shakenv.models.periodic.orbit import (
    MAX_HARMONICS,
    lowest_supported_omega,
    onset_orbit,
    periodic_orbit,
)

PAPER = Column.paper()


# ------------------------------------------------------------------ kernel identities
def test_spectral_derivative_is_exact_for_trigonometric_polynomials():
    m = 11
    d = PK.spectral_derivative(m)
    tau = 2 * np.pi * np.arange(m) / m
    f = np.sin(3 * tau) + 0.5 * np.cos(5 * tau) + 2.0
    df = 3 * np.cos(3 * tau) - 2.5 * np.sin(5 * tau)
    assert np.max(np.abs(d @ f - df)) < 1e-12  # degree 5 = H: exact up to rounding


def test_interpolant_minimum_finds_the_minimum_between_samples():
    m = 15
    tau = 2 * np.pi * np.arange(m) / m
    t0 = math.pi + 0.123  # the true minimum lies between samples
    # f = -cos u - 0.2 cos 2u (u = tau - t0): minimum -1.2 at u = 0, maximum 0.8 at u = pi
    f = -np.cos(tau - t0) - 0.2 * np.cos(2 * (tau - t0))
    fmin, tmin = PK.interpolant_min(f)
    # the value is exact to rounding; the location, from f' = 0 (rounding in f' ~ 1e-15
    # over a curvature f'' = 1.8, and the stopping test), to better than 1e-8
    assert abs(tmin - t0) < 1e-8
    assert abs(fmin + 1.2) < 1e-12
    assert fmin < f.min()


def _reference_min(fun, lo, hi):
    """scipy's bounded scalar minimiser on [lo, hi] to 1e-12 in tau: (tau, value)."""
    from scipy.optimize import minimize_scalar

    ref = minimize_scalar(fun, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return ref.x, ref.fun


TAU_31 = 2 * np.pi * np.arange(31) / 31  # M = 31 samples: H = 15


def test_interpolant_minimum_near_a_point_follows_that_local_minimum():
    def fun(t):  # two local minima (near 1.6 and 4.6 rad) and maxima at 0 and ~pi
        return np.cos(2 * t) + 0.3 * np.cos(t) + 0.1 * np.sin(t)

    f = fun(TAU_31)  # degree 2 <= H = 15: the interpolant is fun itself
    for t0, (a, b) in ((1.5, (1.0, 2.5)), (4.7, (4.0, 5.5))):
        x_ref, f_ref = _reference_min(fun, a, b)
        fmin, tmin = PK.interpolant_min_near(f, t0, 3)
        # the value to rounding (f is flat at its minimum); the location to 1e-7 (the
        # bounded scalar search's own tolerance, 1e-12 in tau, and f' ~ 1e-15 rounding
        # over f'' ~ 4)
        assert abs(fmin - f_ref) < 1e-12 and abs(tmin - x_ref) < 1e-7, (t0, tmin, x_ref)
    # the global minimum is one of the two
    assert PK.interpolant_min(f)[0] == pytest.approx(
        min(PK.interpolant_min_near(f, t, 3)[0] for t in (1.5, 4.7)), abs=1e-14)
    # from the maximum at ~pi both are more than 3 samples downhill: none within reach
    assert all(math.isnan(x) for x in PK.interpolant_min_near(f, 3.05, 3))


def test_interpolant_minimum_near_keeps_its_minimum_beside_a_deeper_one_and_wraps():
    def fun(t):  # minima every 2 pi / 11 (2.8 samples apart), deeper towards tau = pi
        return np.cos(11 * t) + 0.3 * np.cos(t) + 0.02 * np.sin(t)

    f = fun(TAU_31)  # degree 11 <= H = 15: the interpolant is fun itself
    # the minimum near 3 pi / 11, followed: its deeper neighbour near 5 pi / 11 lies 2.8
    # samples away, inside the reach, and is not taken
    t_shallow = 3 * np.pi / 11
    x_ref, f_ref = _reference_min(fun, t_shallow - 0.2, t_shallow + 0.2)
    fmin, tmin = PK.interpolant_min_near(f, x_ref, 3)
    assert abs(tmin - x_ref) < 1e-7 and abs(fmin - f_ref) < 1e-12, (tmin, x_ref)
    assert fun(5 * np.pi / 11) < fmin - 0.1  # the neighbour is deeper
    # across the seam: the nearest sample to 0.01 is sample 0, a local maximum of the
    # samples with the lower neighbour at tau = -h (the sin term): the walk goes there, to
    # the minimum near -pi / 11, returned as 2 pi - pi / 11
    t_seam = 2 * np.pi - np.pi / 11
    x_ref, f_ref = _reference_min(fun, t_seam - 0.2, t_seam + 0.2)
    fmin, tmin = PK.interpolant_min_near(f, 0.01, 3)
    assert 0 <= tmin < 2 * np.pi
    assert abs(tmin - x_ref) < 1e-7 and abs(fmin - f_ref) < 1e-12, (tmin, x_ref)


def test_jacobian_matches_finite_differences_and_block_solve_inverts_it():
    from shakenv.models.periodic.orbit import _linear_guess, _Solver

    col = Column.paper(8)
    s = _Solver(col, 100.0, 13)
    amp = 0.2 * col.gravity / 100.0**2
    w = _linear_guess(col, 100.0, amp, 13)
    w = w + 1e-3 * np.abs(w).max() * np.random.default_rng(1).standard_normal(w.shape)
    assert s.state(w, amp) > 0
    r0 = s.res.copy()
    p = np.random.default_rng(2).standard_normal(w.shape) * 1e-3 * col.static_compressions[-1]
    jp = np.empty_like(p)
    PK.jvp(np.ascontiguousarray(p), s.a, s.b, s.dt_mat, s.l_mat, jp)
    h = 1e-4
    s.state(w + h * p, amp)
    rp = s.res.copy()
    s.state(w - h * p, amp)
    rm = s.res.copy()
    fd = (rp - rm) / (2 * h)
    # central differences: error O(h²) relative to the residual's curvature
    assert np.max(np.abs(fd - jp)) < 1e-6 * np.max(np.abs(jp))
    s.state(w, amp)
    s.solve2()
    jx = np.empty_like(p)
    PK.jvp(np.ascontiguousarray(s.sol[0]), s.a, s.b, s.dt_mat, s.l_mat, jx)
    assert np.max(np.abs(jx - r0)) < 1e-9 * np.max(np.abs(r0))
    # a chord solve (the kept factors, a new right-hand side) inverts the same Jacobian;
    # the bound is the elimination's rounding, as above
    rhs = np.random.default_rng(3).standard_normal((2, *w.shape))
    out = np.empty_like(rhs)
    s.solve_rhs(rhs, np.empty_like(rhs), out, fresh=False)
    assert s.factorizations == 1 and s.chord_solves == 1
    for r in range(2):
        PK.jvp(np.ascontiguousarray(out[r]), s.a, s.b, s.dt_mat, s.l_mat, jx)
        assert np.max(np.abs(jx - rhs[r])) < 1e-9 * np.max(np.abs(rhs[r]))
    # after the state moves, a chord solve still uses the factorised Jacobian (that of w)
    s.state(w + 1e-2 * p, amp)
    s.solve_rhs(rhs, np.empty_like(rhs), out, fresh=False)
    s.state(w, amp)
    PK.jvp(np.ascontiguousarray(out[0]), s.a, s.b, s.dt_mat, s.l_mat, jx)
    assert np.max(np.abs(jx - rhs[0])) < 1e-9 * np.max(np.abs(rhs[0]))


@pytest.mark.parametrize("single", [False, True])
def test_kept_x_blocks_back_substitute_like_the_lu_factors(monkeypatch, single):
    # oracle: the same solves with X_STORE_MAX = 0 (the X_j applied as B_j^{-1} G_j from
    # the LU factors, the path of large N M²) and the exact Jacobian (PK.jvp). The two
    # paths round differently (one product against a product with D and two triangular
    # solves), so they agree to the elimination's rounding, cond(J) ~ 1e5 x 1e-16
    from shakenv.models.periodic import orbit as O

    col = Column.paper(12)
    m = 21
    amp = 0.2 * col.gravity / 100.0**2
    w = O._linear_guess(col, 100.0, amp, m)
    w = w + 1e-3 * np.abs(w).max() * np.random.default_rng(4).standard_normal(w.shape)
    rhs = np.random.default_rng(5).standard_normal((2, col.n_beads, m))
    monkeypatch.setattr(O, "SINGLE_FROM", m if single else 10**9)
    results = []
    for limit in (O.X_STORE_MAX, 0):
        monkeypatch.setattr(O, "X_STORE_MAX", limit)
        s = O._Solver(col, 100.0, m)
        assert s.x_store.shape[0] == (col.n_beads if limit else 0)
        assert s.state(w, amp) > 0
        s.solve2(fresh=True)
        fresh = s.sol.copy()
        for nr in (1, 2):  # chord solves with one and with two right-hand sides
            out = np.empty_like(rhs[:nr])
            s.solve_rhs(rhs[:nr], np.empty_like(out), out, fresh=False)
            results.append(out)
        results.append(fresh)
        jx = np.empty((s.n, m))
        for x, b in ((fresh[0], s.res), (results[-2][0], rhs[0]), (results[-3][0], rhs[0])):
            PK.jvp(np.ascontiguousarray(x), s.a0, s.b0, s.dt_mat, s.l_mat, jx)
            # single-precision chord factors leave ~1e-7 (their rounding, not refined)
            assert np.max(np.abs(jx - b)) < (1e-5 if single else 1e-9) * np.max(np.abs(b))
    kept, lu = results[:3], results[3:]
    for a, b in zip(kept, lu, strict=True):
        assert np.max(np.abs(a - b)) <= (1e-6 if single else 1e-11) * np.max(np.abs(b))


# ------------------------------------------------------------------ the orbit
@pytest.mark.parametrize("omega", [30.0, 120.0, 300.0])
@pytest.mark.parametrize("beta", [10.0, 127.0, 1000.0])
def test_small_amplitude_response_equals_discrete_linear_model(omega, beta):
    col = Column(beta=beta)
    orbit = periodic_orbit(col, Drive(1e-12, omega), stability=False)
    lin = linear_response(col, omega)
    # the first nonlinear correction to the fundamental is O(strain²) ~ 1e-11 here
    assert abs(orbit.response / lin - 1) < 1e-8
    assert orbit.converged and orbit.contacts_hold
    assert abs(orbit.margin_force - 1.0) < 1e-4  # nearly the static column


def test_margin_and_response_agree_with_the_time_domain_run():
    drive = Drive.from_froude(0.3, 120.0)
    orbit = periodic_orbit(PAPER, drive)
    sim = simulate(PAPER, drive, criterion="force")
    # the simulator's second-order time step (dt ~ 1e-4 s) limits this to ~1e-5
    assert abs(orbit.margin_force - sim.margin_force) < 2e-5
    assert abs(orbit.response / sim.response - 1) < 1e-4
    assert orbit.stable and orbit.floquet_max < 1.0


def test_samples_are_consistent_with_the_margins():
    orbit = periodic_orbit(PAPER, Drive.from_froude(0.25, 110.0), samples=True)
    m = 2 * orbit.harmonics + 1
    assert orbit.t.shape == (m,) and orbit.w.shape == (m, PAPER.n_beads + 1)
    assert orbit.forces.shape == (m, PAPER.n_beads)
    top = orbit.forces[:, -1] / PAPER.gravity
    # the interpolant's minimum lies at or below the smallest sample, within a tolerance
    # of the sampling resolution
    assert orbit.margin_force <= top.min() + 1e-12
    assert orbit.margin_force > top.min() - 0.01
    assert np.allclose(orbit.w[:, 0], orbit.drive.amplitude * np.cos(
        orbit.drive.omega * orbit.t))


def test_truncation_error_falls_spectrally_and_the_estimate_covers_it():
    ref = onset_orbit(PAPER, 120.0, harmonics=64, stability=False)
    errs, ests, hs = [], [], [6, 8, 12, 16, 24]
    for h in hs:
        r = onset_orbit(PAPER, 120.0, harmonics=h, stability=False)
        errs.append(abs(r.gamma / ref.gamma - 1))
        ests.append(r.error_bound)
    slope = np.polyfit(hs, np.log(errs), 1)[0]
    assert slope < -0.25  # geometric decay: at least a factor e per 4 harmonics
    # the tail estimate of a single level (fixed H: no calibration on coarser levels)
    # stays within a factor 3 of the actual error on this well-damped scene (at weak
    # damping it can fall several times below it: SINGLE_LEVEL_SAFETY and the levels)
    assert all(e <= 3 * est for e, est in zip(errs, ests, strict=True))


def test_auto_harmonics_meet_rtol_against_a_refined_reference():
    for omega in (50.0, 120.0, 200.0):
        ref = onset_orbit(PAPER, omega, harmonics=96, stability=False)
        for rtol in (1e-3, 1e-5):
            r = onset_orbit(PAPER, omega, rtol=rtol, stability=False)
            assert r.converged
            assert abs(r.gamma / ref.gamma - 1) <= rtol
            assert r.error_bound <= rtol


def test_an_unresolved_first_level_does_not_lose_the_orbit():
    # N = 6, beta = 19 m²/s, 62.5 rad/s, Gamma = 0.87285 (all contacts loaded, top force
    # 1.8 % of its static value): Newton at H = 20 fails at the drive from every start a
    # continuation in amplitude reaches (it crept to 98.4 % of A0), and the model said "no
    # closed-contact orbit" while at H = 60 the orbit exists and is stable (its neighbours
    # at Gamma = 0.872 and 0.875 were found). Oracle: a time-domain run from rest at a
    # quarter of its step (the default step's margin is 5e-4 off here).
    col = Column(n_beads=6, length=0.355076, kappa=122466.8, beta=18.9975)
    d = Drive.from_froude(0.87285, 62.46998)
    o = periodic_orbit(col, d, rtol=1e-4)
    assert o.found and o.converged and o.stable, o.message
    r0 = simulate(col, d, criterion="force", start="rest")
    r = simulate(col, d, criterion="force", start="rest", dt=r0.dt / 4, method=r0.method)
    assert r.converged and not r.separated
    # the quarter step's own error is ~1/16 of the default step's 5e-4
    assert o.margin_force == pytest.approx(r.margin, abs=1e-4)


def test_a_bumpy_spectrum_does_not_shrink_the_onset_error_estimate():
    # N = 13, beta = 45 m²/s, 189.6 rad/s: the onset's errors at H = 24, 27, 30 are
    # -3.5e-6, -6.3e-5, +1.7e-5 (harmonics near the column's modes). The levels H = 8
    # (unresolved, rho = 1), 16, 27 used to carry the last difference (8.5e-5) forward by
    # its ratio to the first (1.8e-2) and accept H = 27 with a bound of 1.3e-5. Oracle:
    # the onset at rtol 1e-7 (its bound, 3e-8, is 1/300 of the smallest rtol below).
    col = Column(n_beads=13, length=0.519739, kappa=159375.1, beta=44.5955)
    ref = onset_orbit(col, 189.6113, rtol=1e-7, stability=False)
    assert ref.converged and ref.error_bound < 1e-7
    for rtol in (1e-4, 1e-5):
        r = onset_orbit(col, 189.6113, rtol=rtol, stability=False)
        err = abs(r.gamma / ref.gamma - 1)
        assert r.converged and err <= rtol and err <= r.error_bound, (rtol, err, r)


# A weakly damped default-distribution draw (``python -m tooling.estimate_audit --seed 21``,
# its second column) on the audit's frequency grid, where the estimate erred low.
WEAK = Column(n_beads=55, length=1.1684984418028856, kappa=26509.72193449642,
              beta=16.780549053926798)
WEAK_OMEGAS = np.geomspace(40.0, 400.0, 60)


def _reference_error(col: Column, omega: float, gamma: float) -> float:
    """|Gamma_c / reference - 1| against the onset at rtol 1e-8 (its own estimate stays
    below 1e-8 on these scenes: asserted; 1/1000 of the errors judged)."""
    ref = onset_orbit(col, float(omega), rtol=1e-8, stability=False)
    assert ref.converged and ref.error_bound < 1e-8, ref.message
    return abs(gamma / ref.gamma - 1)


def test_the_level_difference_is_not_shrunk_by_a_convergence_rate():
    # At 240.8 rad/s the levels used to carry the last difference forward by the ratio of
    # the last two (as if the error fell geometrically) and claimed 5.6e-6 where the
    # error is 2.7e-5: the errors of successive levels do not fall at a steady rate here
    r = onset_orbit(WEAK, float(WEAK_OMEGAS[46]), rtol=1e-4, stability=False)
    err = _reference_error(WEAK, WEAK_OMEGAS[46], r.gamma)
    assert r.converged and err <= r.error_bound <= 1e-4, (err, r.error_bound)


def test_a_continued_onset_is_checked_on_a_coarser_level():
    # Along a run of the curve over 260-304 rad/s each onset used to be accepted on one
    # level with its neighbour's calibration, and the fifth claimed convergence at an
    # error of 1.03e-4 (rtol 1e-4, estimate 8.1e-5). Every converged claim must hold.
    from shakenv.models.periodic import PeriodicModel

    om = WEAK_OMEGAS[48:53]
    curve = PeriodicModel().threshold_curve(WEAK, om, "force", 1e-4)
    assert all(t.converged for t in curve)
    for w, t in zip(om, curve, strict=True):
        err = _reference_error(WEAK, w, t.gamma)
        assert err <= t.error_bound <= 1e-4, (w, err, t.error_bound)


def test_a_coarser_level_added_below_is_judged_as_if_solved_first():
    # add_below(coarse) after add(fine) gives the estimate of add(coarse), add(fine)
    tail = lambda est, h: O._Tail(est, 0.5, 0.0, h)  # noqa: E731
    below = O._Levels(1e-4, prior=(1.0, 0))
    below.add(0.0, tail(2e-5, 24))
    ok_b, err_b = below.add_below(3e-5, tail(1e-5, 16))
    ahead = O._Levels(1e-4, prior=(1.0, 0))
    ahead.add(3e-5, tail(1e-5, 16))
    ok_a, err_a = ahead.add(0.0, tail(2e-5, 24))
    assert (ok_b, err_b) == (ok_a, err_a)
    # the plain difference (3e-5) against the calibrated tail (2e-5 x 3e-5 / 1e-5)
    assert err_a == pytest.approx(6e-5)
    assert ahead.calibration == pytest.approx(3.0)


# ------------------------------------------------------------------ onset
# The time-domain reference runs with a transient of 12 e-folds of the slowest decay of
# the damped linear column (weakly damped columns need seconds: the default transient of
# the simulator was too short there, issue 13), at its default step; its search runs to
# rtol 1e-4. Their difference must stay below 5e-4: the bracket (1e-4), the simulator's
# O(dt²) error (~1e-5 here) and the transient residual (e^-12) with room to spare.
GRID = [(2, 127.0, 100.0), (2, 1000.0, 50.0), (10, 127.0, 50.0), (10, 127.0, 120.0),
        (10, 1000.0, 180.0), (10, 10.0, 120.0), (60, 127.0, 100.0), (60, 127.0, 180.0),
        (60, 1000.0, 120.0)]


def _slowest_decay(col: Column) -> float:
    from scipy.linalg import eigh_tridiagonal

    s = col.linear_stiffnesses
    diag = s + np.append(s[1:], 0.0)
    lam = eigh_tridiagonal(diag, -s[1:], eigvals_only=True) if col.n_beads > 1 else diag
    c = 2 * col.beta / (3 * col.kappa)  # damping / stiffness ratio of every contact
    rates = []
    for l2 in lam:
        disc = (c * l2) ** 2 - 4 * l2
        rates.append(c * l2 / 2 if disc < 0 else (c * l2 - math.sqrt(disc)) / 2)
    return min(rates)


@pytest.mark.parametrize("n,beta,omega", GRID)
def test_periodic_onset_matches_time_domain_force_onset(n, beta, omega):
    col = Column(n_beads=n, beta=beta)
    p = critical_froude(col, omega, criterion="force", model="periodic", rtol=1e-6)
    assert p.converged, p.message
    transient = 12.0 / _slowest_decay(col)
    t = critical_froude(col, omega, criterion="force", model="timedomain", rtol=1e-4,
                        sim_options={"transient": transient})
    assert abs(p.gamma / t.gamma - 1) < 5e-4, (p.gamma, t.gamma)


FULL_GRID = [(n, b, w) for n in (2, 10, 60, 300) for b in (10.0, 127.0, 1000.0)
             for w in (10.0, 50.0, 100.0, 120.0, 180.0, 300.0)]


def _agrees_with_time_domain(col, omega, gamma_p, t):
    """A periodic onset gamma_p against the time domain's search result t.

    Within 5e-4 (the time domain's rtol 1e-4 and its margin error near onset) they agree.
    A wider gap has been, on this grid, one of two things, and both are checked rather than
    tolerated: (a) the time domain's own step error in the margin (~1e-5..5e-5 of g at
    its default step), which a flat margin near onset (|d margin / d ln Gamma| ~ 0.02 at
    beta = 10) turns into a 0.1-0.2 % error of its Gamma_c; (b) a second attractor of the
    weakly damped column that the time domain's start (the linear steady state) falls
    into, which fires the criterion below the stable orbit's onset (N = 60 and 300,
    beta = 10, 50 rad/s: 1.6 %). At the geometric mean of the two onsets, the time domain
    started on the periodic orbit (or the linear state where none exists) with its step
    refined four times must give the verdict the periodic model gives there.
    """
    if abs(gamma_p / t.gamma - 1) < 5e-4:
        return
    if "depends on the start" in t.message:
        # case (b), established by the search itself: its margin jumped across its
        # bracket and, started from the holding end's settled state, the column held at
        # the separating end. That end must lie below the orbit's onset (the orbit holds
        # there). (Near the onset the orbit's own continuation in amplitude can fail, e.g.
        # N = 2, beta = 10, 10 rad/s within 3e-4 of it, so a run started "on the orbit"
        # would start from the linear state instead.)
        assert t.gamma_bracket[1] < gamma_p, (gamma_p, t.gamma_bracket, t.message)
        return
    g_mid = math.sqrt(gamma_p * t.gamma)
    drive = Drive.from_froude(g_mid, omega)
    holds = g_mid < gamma_p
    start = "periodic" if holds else "linear"
    coarse = simulate(col, drive, criterion="force", start=start)
    fine = simulate(col, drive, criterion="force", start=start, dt=coarse.dt / 4)
    assert fine.converged, (gamma_p, t.gamma, fine.convergence)
    assert (fine.margin_force > 0) == holds, (gamma_p, t.gamma, g_mid, fine.margin_force)


@pytest.mark.slow
@pytest.mark.parametrize("n,beta,omega", FULL_GRID)
def test_periodic_onset_matches_time_domain_on_the_full_grid(n, beta, omega):
    """The issue's grid, against the time domain with its own transient (the slowest decay
    rate of the damped linear column plus a measured tail, which is what lets it call an
    onset converged; a fixed 12 e-folds is too short for that check at these drives).

    Where the periodic model does not claim an onset at rtol 1e-6 (a lower contact
    unloads first, harmonics not converged at weak damping, an unstable orbit) it must
    say why, and auto at rtol 1e-4 must not be wrong: the time domain's answer, or a
    periodic answer that converged at the looser tolerance and agrees, or a search that
    says it did not converge. Where the time domain cannot certify its own onset (weak
    damping on long columns: the margin's measured tail is as large as the margin), it
    must say so (its margin error, or its step: the search's discretisation check), and
    where its start falls into a second attractor (case (b) of
    ``_agrees_with_time_domain``) it may say that its onset depends on the start (its
    jump check). Agreement: ``_agrees_with_time_domain``."""
    col = Column(n_beads=n, beta=beta)
    sim = {"max_bead_steps": 2e10}
    t = critical_froude(col, omega, criterion="force", model="timedomain", rtol=1e-4,
                        sim_options=sim)
    assert t.converged or "margin error" in t.message \
        or "discretisation error" in t.message or "depends on the start" in t.message, \
        t.message
    p = critical_froude(col, omega, criterion="force", model="periodic", rtol=1e-6)
    if not p.converged:
        assert p.message, p
        a = critical_froude(col, omega, criterion="force", rtol=1e-4, sim_options=sim)
        if a.model == "timedomain":
            assert a.gamma == pytest.approx(t.gamma, rel=1e-12)
        elif a.converged:
            _agrees_with_time_domain(col, omega, a.gamma, t)
        else:
            assert "not converged" in a.message, a.message
        return
    _agrees_with_time_domain(col, omega, p.gamma, t)


def test_onset_orbit_has_zero_margin_and_bordered_newton_is_quadratic():
    on = onset_orbit(PAPER, 120.0, rtol=1e-8, stability=False)
    assert on.converged and abs(on.orbit.margin_force) < 1e-9
    # just below and just above the onset the orbit holds and pulls
    below = periodic_orbit(PAPER, Drive(on.amplitude * (1 - 1e-5), 120.0), stability=False)
    above = periodic_orbit(PAPER, Drive(on.amplitude * (1 + 1e-5), 120.0), stability=False)
    assert below.margin_force > 0 > above.margin_force
    assert on.factorizations < 30


@pytest.mark.parametrize("rtol", [1e-3, 1e-6])
def test_the_brentq_phase_stops_at_its_fraction_of_rtol(rtol):
    """brentq (the onset search's last phase) stops at BRENT_FRACTION x rtol in A0. Oracle:
    the bordered Newton's root of the same truncated problem (H = 12, quadratic, to
    ~1e-12). brentq's stopping test bounds its error by ~2 x its tolerance; the bound here
    is 4 x, and the root must still be found well inside the bracket's initial width."""
    s = O._Solver(PAPER, 120.0, 25)
    ref = O._OnsetSearch(s, rtol)
    amp0 = 0.25 * PAPER.gravity / 120.0**2
    w0, _, _, _, sens = O._continue(s, amp0, None)
    ref.add(amp0, w0, sens)
    w_ref, a_ref = ref.bordered_phase()
    search = O._OnsetSearch(s, rtol)
    search.add(amp0, w0, sens)
    assert search.solve_at(1.5 * a_ref) is not None or search.hi <= 1.5 * a_ref
    assert search.lo == amp0 and search.hi <= 1.5 * a_ref
    w, amp = search.brent_phase()
    assert abs(amp / a_ref - 1) <= 4 * O.BRENT_FRACTION * rtol + 1e-12


def test_an_onset_whose_bordered_newton_converges_slowly_is_found():
    # A default-distribution column (seed 7's first draw) at the frequency a scripted
    # agent probed: the bordered Newton needs ~10 slow steps here, and the later phases
    # fail (the orbit family ends at a fold next to the onset: brentq's bracket closes on
    # an amplitude with no orbit). A rule that gave up after 4 steps without halving the
    # step (tried 2026-12-18) lost this onset; since the bordered Newton follows one local
    # minimum and the bracket reopens (2026-12-22) the same rule keeps it (104
    # eliminations at rtol 1e-3, 123 before). (The orbit family continued from rest
    # folds ~1.5 % below it, so orbits just below it are not found from rest either.)
    # Oracle: the same onset at rtol 1e-5, within rtol 1e-3 plus both bounds; its orbit
    # has zero margin to the solver's precision
    col = Column(n_beads=55, length=1.040633464988563, kappa=59660.33535665283,
                 beta=28.21073361044683)
    omega = 98.8236269926577
    on = onset_orbit(col, omega, rtol=1e-3, stability=False)
    ref = onset_orbit(col, omega, rtol=1e-5, stability=False)
    assert on.converged and ref.converged, (on.message, ref.message)
    assert abs(on.orbit.margin_force) < 1e-9
    assert abs(on.gamma / ref.gamma - 1) <= 1e-3 + on.error_bound + ref.error_bound


def test_an_onset_above_a_failed_orbit_solve_is_found_and_the_time_domain_agrees():
    # A default-distribution column (seed 7's seventh draw) at 105.5 rad/s: an orbit
    # solve from a poor start failed just below the onset and closed the bracket there;
    # the next orbit held above it and the search ended with "A0 bracket [x, x]". The
    # bracket's top now reopens when an orbit holds at or above a failed solve.
    # Oracle: the time-domain kernel, started on the onset's orbit (stable, Floquet
    # multiplier 0.78, so 40 periods leave 5e-5 of any start), at a step fine enough
    # (5e-6 s: its margin error at the onset measured 2e-7 g, against 4e-4 g at the
    # default step) holds at 0.999 x the onset amplitude and separates at 1.001 x: the
    # claim at rtol 1e-3 puts the true onset within 1e-3 of the answer, and the margins
    # there (+6.4e-5 g, -4.7e-5 g) are far beyond the fine step's error
    col = Column(n_beads=28, length=0.37460926163756847, kappa=40976.94758933326,
                 beta=12.242891930028222)
    omega = 105.53572088035192
    on = onset_orbit(col, omega, rtol=1e-3)
    assert on.converged and abs(on.orbit.margin_force) < 1e-9, on.message
    state = (on.orbit.w[0].copy(), on.orbit.v[0].copy())
    for factor, separates in ((0.999, False), (1.001, True)):
        run = simulate(col, Drive(factor * on.amplitude, omega), periods=40,
                       criterion="force", dt=5e-6, state=state)
        assert run.separated == separates, (factor, run.margin_force)


def test_a_finer_level_whose_resampled_onset_opens_a_contact_starts_just_below_it():
    # A default-distribution column (seed 11's first draw) at 27.16 rad/s: the onset
    # resampled onto the next level's finer grid dips below zero between the coarse
    # samples (its top contact opens), the bordered Newton refused that start, and the
    # slower phases spent the 3e10-flop budget (130 eliminations) that the env's onset
    # lookups allow. Scaled down by 0.3 % it is a closed-contact start and the onset
    # converges inside the budget. Oracle: the same onset at rtol 1e-5 (no budget),
    # within rtol 1e-3 plus both bounds
    col = Column(n_beads=25, length=0.5993996434208595, kappa=39948.305057559344,
                 beta=11.412427109656642)
    on = onset_orbit(col, 27.16, rtol=1e-3, stability=False, budget_flops=3e10)
    ref = onset_orbit(col, 27.16, rtol=1e-5, stability=False)
    assert on.converged and ref.converged, (on.message, ref.message)
    assert abs(on.gamma / ref.gamma - 1) <= 1e-3 + on.error_bound + ref.error_bound


@pytest.mark.parametrize("col, omega", [
    (Column(n_beads=7, length=0.05169561351436641, kappa=135536.14863865383,
            beta=6.430193345419806), 34.81407102052357),
    (Column(n_beads=6, length=0.24361793518816938, kappa=129925.90819247127,
            beta=6.76079960548873), 367.97634288054627),
], ids=["lost-orbit", "fold"])
def test_brentq_closing_on_a_lost_orbit_is_not_an_onset(col, omega):
    # tooling.crosscheck --seed 2, scenes 17 and 29: brentq closed its bracket on an
    # amplitude where the orbit solve starts to fail while the top force there is still
    # positive (+0.0247 g; +0.0325 g), and the search said converged: scene 17 at
    # Gamma_c 0.9728 (bound 8e-7) against the time domain's 0.9962, with orbits 1 %
    # above it holding; scene 29 at a fold (no orbit 0.1 % above, bound 6e-5, the slope
    # there being near infinite). Oracle: the definition of the onset (its orbit's
    # top-force minimum is zero) and periodic orbits solved directly just above
    on = onset_orbit(col, omega, rtol=1e-4)
    assert not on.converged or abs(on.orbit.margin_force) < 1e-6, on
    if on.converged:
        above = periodic_orbit(col, Drive(1.01 * on.amplitude, omega), rtol=1e-4)
        assert not (above.converged and above.margin_force > 0)
    # the margin left at a brentq root counts in the error: whatever the search says, its
    # bound covers the distance to the lost orbit's amplitude it first closed on
    assert on.converged or on.error_bound > 1e-4


def test_a_level_that_closes_on_a_fold_does_not_judge_the_levels_after_it():
    # tooling.crosscheck --seed 1, scene 91: a weakly damped short column whose levels of
    # harmonics include one where brentq closed on a fold (no onset there). Its
    # amplitude used to count as a level's onset in the level difference and the tail's
    # calibration, and the search ended not converged (bound 1.2e-3); now it converges
    # at rtol 1e-4 (bound 1.2e-5). Oracle: the time-domain kernel at dt = 5e-6 s started on
    # the onset orbit (stable, Floquet multiplier 0.91; 60 periods) holds at 0.9999 x the
    # onset amplitude and separates at 1.0001 x (margins +3.3e-6 g and -1.4e-4 g, beyond
    # the runs' margin errors; the step's error at 5e-6 s measured ~2e-7 g at the
    # 105.5 rad/s onset above, a stiffer scene). The time-domain search
    # from the linear state cannot say: its runs fall onto a separated state from
    # Gamma = 0.9606 on (it says the onset depends on the start)
    col = Column(n_beads=9, length=0.32876717367908187, kappa=213328.84870713574,
                 beta=3.042928752917417)
    omega = 45.675631829757414
    on = onset_orbit(col, omega, rtol=1e-4)
    assert on.converged and on.error_bound <= 1e-4, on.message
    state = (on.orbit.w[0].copy(), on.orbit.v[0].copy())
    for factor, separates in ((0.9999, False), (1.0001, True)):
        run = simulate(col, Drive(factor * on.amplitude, omega), periods=60,
                       criterion="force", dt=5e-6, state=state)
        assert run.separated == separates, (factor, run.margin_force)
        assert abs(run.margin_force) > run.margin_error, (factor, run.margin_error)


@pytest.mark.parametrize("omega", [30.0, 60.0])
def test_a_bordered_root_handed_over_is_found_by_the_later_phases(monkeypatch, omega):
    # The bordered Newton hands its root over (returns None) where another local minimum
    # of the top force is already below zero there (``BRANCH_TOL``): the later phases,
    # on the global minimum, must find the onset. No onset of the surveys reaches that
    # guard, so it is forced here at every root. Before, a finer level started on the
    # coarser onset (whose orbit pulls at this level) had no holding orbit, the Newton
    # phase approached the root from the pulling side only, brentq had no bracket and the
    # search failed ("A0 bracket [0, ...]"); now orbits just below are probed
    # (``_OnsetSearch._probe``). Oracle: the same onset without the hand-over, within both bounds
    ref = onset_orbit(PAPER, omega, rtol=1e-4, stability=False)
    found = O._OnsetSearch.bordered_phase

    def handed_over(self, *args, **kwargs):
        found(self, *args, **kwargs)
        return None

    monkeypatch.setattr(O._OnsetSearch, "bordered_phase", handed_over)
    alt = onset_orbit(PAPER, omega, rtol=1e-4, stability=False)
    assert ref.converged and alt.converged, alt.message
    assert "brentq" in alt.message
    assert abs(alt.gamma / ref.gamma - 1) <= ref.error_bound + alt.error_bound


def test_the_periodic_model_pays_each_certifying_onset_once():
    # Oracle: a fresh model's answer. Two drives above the onset at one frequency (the
    # paper's bisection probes a frequency at several amplitudes): the second takes the
    # kept onset (cost 0 eliminations) and answers exactly what a fresh model answers;
    # a pickled model (the vector env, SB3's subprocesses) leaves the kept orbits behind.
    import pickle

    from shakenv.models import PeriodicModel

    on = onset_orbit(PAPER, 120.0, rtol=1e-3, stability=False)
    drives = [Drive(f * on.amplitude, 120.0) for f in (1.5, 2.0)]
    model = PeriodicModel(rtol=1e-3)
    first, second = (model.evaluate(PAPER, d) for d in drives)
    fresh = PeriodicModel(rtol=1e-3).evaluate(PAPER, drives[1])
    assert first.cost > 0 and second.cost == 0.0
    assert (second.separated, second.margin, second.converged, second.message) == (
        fresh.separated, fresh.margin, fresh.converged, fresh.message)
    assert "_onsets" not in pickle.loads(pickle.dumps(model)).__dict__


def _solves_at_high_harmonics(monkeypatch, single_from):
    """solve2 (fresh) at a converged orbit with M = 161 samples (the paper's column at
    20 rad/s, Gamma = 0.5), pivot blocks in single precision from ``single_from``."""
    omega, m = 20.0, 161
    monkeypatch.setattr(O, "SINGLE_FROM", 10**9)
    amp = 0.5 * PAPER.gravity / omega**2
    w, _, _, _, _ = O._continue(O._Solver(PAPER, omega, m), amp, None)
    assert w is not None
    monkeypatch.setattr(O, "SINGLE_FROM", single_from)
    s = O._Solver(PAPER, omega, m)
    s.state(w + 1e-6 * np.sin(np.arange(m))[None, :], amp)  # a nonzero residual
    s.solve2(fresh=True)
    return s, s.sol.copy()


def test_single_precision_blocks_refined_solve_like_double(monkeypatch):
    # oracle: the same fresh solve with double-precision pivot blocks. The refinement
    # stops at REFINE_TOL = 1e-10 relative per correction; cond(J) here (~1e5) leaves
    # the double solve itself ~1e-11 off, so the two agree to ~1e-9 of the solution
    s64, x64 = _solves_at_high_harmonics(monkeypatch, 10**9)
    s32, x32 = _solves_at_high_harmonics(monkeypatch, 129)
    assert s64.lu_store.dtype == np.float64 and s32.lu_store.dtype == np.float32
    for r in range(2):
        assert np.max(np.abs(x32[r] - x64[r])) <= 1e-9 * np.max(np.abs(x64[r]))
    # and the residual of the refined solution against the exact Jacobian is as small
    jx = np.empty((s32.n, s32.m))
    PK.jvp(np.ascontiguousarray(x32[0]), s32.a, s32.b, s32.dt_mat, s32.l_mat, jx)
    assert np.max(np.abs(jx - s32.res)) <= 1e-8 * np.max(np.abs(s32.res))


def test_single_precision_blocks_that_do_not_refine_fall_back_to_double(monkeypatch):
    # no refinement allowed: the single factors are not trusted and the Jacobian is
    # factored again in double precision (two eliminations), the solution the double one
    monkeypatch.setattr(O, "REFINE_STEPS", 0)
    _, x64 = _solves_at_high_harmonics(monkeypatch, 10**9)
    s, x = _solves_at_high_harmonics(monkeypatch, 129)
    assert not s.single and s.lu_store.dtype == np.float64 and s.factorizations == 2
    assert np.array_equal(x, x64)


def test_a_lower_contact_that_unloads_first_is_not_an_onset():
    # two beads at 300 rad/s: the bottom contact unloads before the top one
    col = Column(n_beads=2, beta=127.0)
    on = onset_orbit(col, 300.0, stability=False)
    assert not on.converged and not on.orbit.contacts_hold
    assert "unloads before the top" in on.message
    # auto then answers with the time-domain model
    res = critical_froude(col, 300.0, criterion="force", rtol=1e-3)
    assert res.model == "timedomain" and res.converged


def test_an_onset_root_a_hair_below_zero_is_still_an_onset():
    # found in issue 12's env profile: on the paper's column at w0 = e^(135 x 0.03) =
    # 57.4 rad/s the bordered Newton stops at a top margin of -1.1e-9 (its step tolerance),
    # which the orbit's own contacts_hold (tolerance 1e-9) read as "the force criterion
    # fired", so the onset was refused and the curve model's cell left to the fallback.
    # At an onset only the contacts below the top can unload first. Oracle:
    # a refined onset and the orbit just below it.
    omega = math.exp(135 * 0.03)
    on = onset_orbit(PAPER, omega, rtol=1e-3, stability=False)
    assert on.converged and on.orbit.contacts_hold, on.message
    assert on.orbit.min_lower_contact_force > 0 and abs(on.orbit.margin_force) < 1e-8
    # oracle: a refined onset (rtol 1e-7, four times the harmonics) within the coarse one's
    # error bound, and the orbit just below the refined root holds everywhere
    ref = onset_orbit(PAPER, omega, rtol=1e-7, stability=False)
    assert ref.converged and abs(on.gamma / ref.gamma - 1) <= on.error_bound
    below = periodic_orbit(PAPER, Drive(ref.amplitude * (1 - 1e-4), omega), rtol=1e-6,
                           stability=False)
    assert below.contacts_hold and below.margin_force > 0


def test_floquet_survives_an_onset_whose_top_overlap_nearly_vanishes():
    # found on a default ColumnDistribution draw (beta = 15 m²/s, weakly damped): at
    # 46.5 rad/s the onset orbit's top overlap falls to 1 + e ~ 2e-8 on the samples and
    # below 0 on the interpolant between them; the tangent coefficients overflowed and the
    # Floquet propagation raised ZeroDivisionError out of onset_orbit. Now the overlap is
    # floored there; the verdict must be a number (a weakly damped column's multipliers
    # lie inside the unit circle but well away from 0) or an explicit "not determined".
    col = Column(n_beads=30, length=0.4537648279012741, kappa=65196.71900247444,
                 beta=15.269748506714224)
    omega = math.exp(128 * 0.03)
    on = onset_orbit(col, omega, rtol=1e-3, stability=True)
    orb = on.orbit
    if orb.stable is None:
        assert "stability not determined" in on.message and not on.converged
    else:
        assert 0.0 < orb.floquet_max < 1.0


def test_an_onset_search_over_its_flop_budget_says_so_and_costs_no_more():
    # the cap counts 4.7 N M³ flops per elimination (deterministic, not wall time)
    free = onset_orbit(PAPER, 120.0, rtol=1e-5, stability=False)
    flops = sum(4.7 * PAPER.n_beads * (2 * h + 1) ** 3 for h in (8,))  # one M = 17 step
    capped = onset_orbit(PAPER, 120.0, rtol=1e-5, stability=False, budget_flops=flops)
    assert not capped.converged and math.isnan(capped.gamma)
    assert "budget_flops" in capped.message and capped.factorizations <= 2
    roomy = onset_orbit(PAPER, 120.0, rtol=1e-5, stability=False, budget_flops=1e12)
    assert roomy.gamma == free.gamma and roomy.factorizations == free.factorizations
    with pytest.raises(ValueError, match="budget_flops"):
        onset_orbit(PAPER, 120.0, budget_flops=-1.0)


def test_an_orbit_with_a_pulling_lower_contact_decides_nothing():
    # found in review: two beads at 300 rad/s just above the periodic "onset" (where the
    # bottom contact already pulls). The top margin is negative there, but the physical
    # column clamps the bottom contact; the time-domain model says it holds.
    from shakenv.models import get_model

    col = Column(n_beads=2, beta=127.0)
    drive = Drive.from_froude(1.01 * 5.6568, 300.0)
    per = get_model("periodic", stability=False).evaluate(col, drive)
    assert per.detail.min_lower_contact_force < 0 and not per.converged
    ans = get_model("auto").evaluate(col, drive)
    assert ans.model == "timedomain"


def test_continuation_in_omega_reproduces_independent_onsets():
    from analysis.critical import critical_curve

    om = [100.0, 110.0, 120.0, 130.0]
    curve = critical_curve(PAPER, om, criterion="force", model="periodic", rtol=1e-7,
                           progress=False)
    for w, r in zip(om, curve, strict=True):
        single = onset_orbit(PAPER, w, rtol=1e-7, stability=False)
        assert r.converged and abs(r.gamma / single.gamma - 1) < 1e-7


def test_a_curve_on_forked_workers_is_the_serial_curve():
    # the runs of CURVE_RUN frequencies each start fresh, so the curve must not depend on
    # the workers: bit for bit, in the order of the frequencies given (shuffled here),
    # and a run's first onset is the independent one
    from analysis.critical import critical_curve
    from shakenv.models.periodic import CURVE_RUN

    om = np.geomspace(60.0, 300.0, 2 * CURVE_RUN + 5)[::-1].copy()
    np.random.default_rng(0).shuffle(om)
    kw = dict(criterion="force", model="periodic", rtol=1e-4, progress=False)
    serial = critical_curve(PAPER, om, workers=1, **kw)
    forked = critical_curve(PAPER, om, workers=2, **kw)
    assert [r.omega for r in forked] == list(om)
    assert [r.gamma for r in forked] == [r.gamma for r in serial]
    assert all(r.converged for r in forked)
    first = float(np.sort(om)[CURVE_RUN])
    alone = onset_orbit(PAPER, first, rtol=1e-4)
    assert next(r for r in forked if r.omega == first).gamma == alone.gamma
    with pytest.raises(ValueError, match="workers"):
        critical_curve(PAPER, om, workers=0, **kw)


# ------------------------------------------------------------------ Floquet
@pytest.mark.parametrize("gamma, omega", [(0.3, 40.0), (0.15, 60.0)])
def test_floquet_multiplier_no_longer_moves_when_the_tangent_steps_are_refined(
        gamma, omega, monkeypatch):
    """Weakly damped orbits at moderate amplitude (beta = 3 m²/s, N = 60), where the
    default tangent steps erred by 5.7e-3 and 2.5e-3 in |mu| (0.9278 against 0.9221,
    0.9735 against 0.9760). floquet_max promises, above 1 - FLOQUET_REFINE, an error
    below FLOQUET_STEP_TOL or a tenth of the value's distance from the stability margin.
    Reference: the same monodromy at 16 and 32 times the steps, Richardson-extrapolated
    (SDIRK2 is second order; the sequence of doublings converges to ~1e-6 here)."""
    sols = []
    kept = O.floquet_max

    def capture(sol):
        sols.append(sol)
        return kept(sol)

    monkeypatch.setattr(O, "floquet_max", capture)
    orbit = periodic_orbit(Column(n_beads=60, beta=3.0), Drive.from_froude(gamma, omega),
                           rtol=1e-4)
    (sol,) = sols
    steps = O._tangent_steps(sol)
    fine, finer = (O._floquet_at(sol, k * steps) for k in (16, 32))
    ref = finer + (finer - fine) / 3.0
    allowed = max(O.FLOQUET_STEP_TOL, 0.1 * abs(ref - (1.0 - O.FLOQUET_MARGIN)))
    assert abs(orbit.floquet_max - ref) <= allowed, (orbit.floquet_max, ref, allowed)
    assert orbit.stable == (ref < 1.0 - O.FLOQUET_MARGIN)


def test_floquet_multiplier_matches_the_decay_of_a_perturbed_orbit_in_time():
    """Start the time-domain kernel on the orbit plus a small perturbation: the distance to
    the orbit after k periods falls like floquet_max^k (the slowest mode dominates)."""
    from shakenv.models.timedomain import kernels as K

    col = Column.paper(10)
    drive = Drive.from_froude(0.2, 120.0)
    orbit = periodic_orbit(col, drive, samples=True, rtol=1e-10)
    assert orbit.stable
    w0 = orbit.w[0].copy()
    v0 = orbit.v[0].copy()
    rng = np.random.default_rng(3)
    pert = 1e-3 * col.static_compressions[-1] * rng.standard_normal(col.n_beads + 1)
    pert[0] = 0.0
    steps = 4000  # per period: the time step's error on the orbit (~1e-8) stays small
    dt = drive.period / steps
    xi = np.ascontiguousarray(col.static_compressions)
    load = np.ascontiguousarray(col.static_loads)
    damp = np.ascontiguousarray(col.linear_dampings)
    diag = np.zeros(K.N_DIAG)
    empty1, empty2 = np.empty(0), np.empty((0, 1))

    def run(w, v, periods):
        w, v = w.copy(), v.copy()
        K.run_column(1, xi, load, damp, 2 * col.radius, drive.amplitude, drive.omega, 0.0,
                     dt, periods * steps, 1, 1, w, v, 0, empty1, empty2, empty2, empty1, diag)
        return w, v

    dist = []
    w, v = w0 + pert, v0.copy()
    bw, bv = w0.copy(), v0.copy()  # the orbit in the simulator's own discretisation
    for _ in range(7):
        w, v = run(w, v, 1)
        bw, bv = run(bw, bv, 1)
        dist.append(np.linalg.norm(np.concatenate([w - bw, (v - bv) / drive.omega])))
    rate = (dist[-1] / dist[0]) ** (1 / 6)
    # the observed contraction per period against the largest multiplier: single-period
    # ratios beat by ~+-7 % (the slowest mode is a complex pair, the next ones are not
    # gone after one period), their geometric mean over 6 periods lies within 10 %
    assert abs(rate / orbit.floquet_max - 1) < 0.10, (rate, orbit.floquet_max)


@pytest.mark.parametrize("n, beta, omega", [(8, 127.0, 120.0), (30, 127.0, 120.0),
                                             (30, 10.0, 120.0), (60, 127.0, 50.0),
                                             (30, 0.1, 300.0), (60, 0.3, 300.0)])
def test_floquet_multiplier_of_a_small_orbit_is_the_linear_columns(n, beta, omega):
    """At Gamma = 1e-6 the tangent dynamics is the damped linear column's (stiffness and
    damping chains at the static overlaps), whose multipliers are exp(lambda T) with
    lambda the eigenvalues of its companion matrix. N = 8 takes the dense monodromy,
    N >= 30 ARPACK on the matrix-free one. At beta = 0.1-0.3 m²/s the weakly damped
    modes' multipliers crowd the unit circle (the lowest five modes' 0.93-0.9996), where a
    two-value Arnoldi settled on the wrong ones (0.9848 against 0.99964 at N = 30,
    beta = 0.1: a "stable" verdict for an orbit inside the margin) and the stability
    verdict must follow the exact multiplier."""
    from shakenv.models.periodic.orbit import FLOQUET_MARGIN

    col = Column(n_beads=n, beta=beta)
    k, c = col.linear_stiffnesses, np.asarray(col.linear_dampings)

    def chain(x):
        m = np.diag(x + np.append(x[1:], 0.0))
        return m - np.diag(x[1:], 1) - np.diag(x[1:], -1)

    companion = np.block([[np.zeros((n, n)), np.eye(n)], [-chain(k), -chain(c)]])
    exact = float(np.max(np.abs(np.exp(np.linalg.eigvals(companion) * 2 * np.pi / omega))))
    orbit = periodic_orbit(col, Drive.from_froude(1e-6, omega))
    # SDIRK2 at >= 64 steps per mode-1 period errs by up to ~4e-4 in |mu| here (second
    # order); the stability verdict needs it well inside FLOQUET_MARGIN = 1e-3, and near
    # |mu| = 1 (weak damping, where the verdict is close) within 1e-4
    tol = 1e-4 if exact > 0.9 else 0.5 * FLOQUET_MARGIN
    assert abs(orbit.floquet_max - exact) < tol, (orbit.floquet_max, exact)
    if abs(exact - (1.0 - FLOQUET_MARGIN)) > tol:
        assert orbit.stable == (exact < 1.0 - FLOQUET_MARGIN), (orbit.stable, exact)


# ------------------------------------------------------------------ refusals
def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="amplitude"):
        periodic_orbit(PAPER, Drive(0.0, 100.0))
    with pytest.raises(ValueError, match="omega"):
        periodic_orbit(PAPER, Drive(1e-6, 0.5 * lowest_supported_omega(PAPER)))
    with pytest.raises(ValueError, match="time-domain"):
        onset_orbit(PAPER, 0.5 * lowest_supported_omega(PAPER))
    with pytest.raises(ValueError, match="harmonics"):
        periodic_orbit(PAPER, Drive(1e-6, 100.0), harmonics=MAX_HARMONICS + 1)
    with pytest.raises(ValueError, match="harmonics"):
        periodic_orbit(PAPER, Drive(1e-6, 100.0), harmonics="many")
    with pytest.raises(ValueError, match="rtol"):
        periodic_orbit(PAPER, Drive(1e-6, 100.0), rtol=0.0)
    with pytest.raises(ValueError, match="omega"):
        onset_orbit(PAPER, float("nan"))
    with pytest.raises(ValueError, match="omega"):
        onset_orbit(PAPER, -5.0)
    with pytest.raises(ValueError, match="geometric"):
        critical_froude(PAPER, 100.0, model="periodic", criterion="geometric")


# ------------------------------------------------------------------ folds
def test_a_fold_of_the_orbits_sets_the_up_sweep_onset_and_the_time_domain_shows_hysteresis():
    """Weak damping (beta = 10 m²/s, the paper's column otherwise) at 116 rad/s, just below
    the softened resonance: the branch of orbits from small drives folds at Gamma_F before
    its top force reaches zero. Two independent methods must agree: the time domain, swept
    up from the low-response orbit (each run from the state the last one ended in), holds
    up to the fold and separates beyond it; swept back down it stays on the separating,
    high-response state well below Gamma_F (hysteresis)."""
    from analysis.folds import amplitude_folds, sweep_up_down

    col = Column.paper().replace(beta=10.0)
    br = amplitude_folds(col, 116.0)
    assert len(br.folds) == 1, (br.fold_values, br.message)
    g_fold = br.fold_values[0]
    assert 0.040 < g_fold < 0.050
    i = br.folds[0]
    assert br.margin_force[i] > 0.1  # the low branch still holds firmly at its fold
    grid = np.round(np.arange(0.036, 0.0505, 0.001), 4)
    hs = sweep_up_down(col, 116.0, grid)
    # up: the first separating drive is the first grid point beyond the fold (step 0.001)
    assert hs.onset_up == pytest.approx(grid[grid > g_fold][0])
    assert all(hs.converged_up[hs.gamma_up < g_fold])
    # down: separated far below the fold, held again at the bottom of the window
    assert hs.hysteresis and hs.release_down < g_fold - 0.005
    assert not hs.separated_down[-1]
