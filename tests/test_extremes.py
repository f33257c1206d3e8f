"""Issue 13, "trustworthy at the extremes": the reported examples as regression tests.

Each case was wrong before (a "converged" answer that long runs contradict, a traceback, a
NaN) and is checked here against an oracle the code under test does not compute itself:
long runs from another start, the quadratic eigenvalue problem solved densely, the rigid
column's exact limit, analytic identities. The numbers quoted as "before" were measured on
the code before the issue's fixes (commit 69ff59d).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from analysis.critical import critical_froude
from shakenv import Column, Drive, simulate, simulate_batch
from shakenv.models.linear import eigenfrequencies, modal_decay_rates, slowest_decay_rate
from shakenv.models.timedomain.simulate import DAMPING_RATIO_MAX, plan_simulation


# ------------------------------------------------------------- the slowest decay rate
def _qep_slowest_rate(col: Column) -> float:
    """min over the eigenvalues lambda of lambda² M + lambda D + K = 0 of -Re(lambda): the
    damped linear column's slowest transient, by a dense companion linearisation (numpy
    eig of the 2N x 2N matrix [[0, I], [-K, -D]]), independent of the modal argument."""
    s, d = col.linear_stiffnesses, col.linear_dampings
    n = col.n_beads

    def tri(a):
        hi = np.append(a[1:], 0.0)
        return np.diag(a + hi) - np.diag(a[1:], 1) - np.diag(a[1:], -1)

    k, dm = tri(s), tri(d)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -dm]])
    return float(np.min(-np.linalg.eigvals(a).real))


@pytest.mark.parametrize("n_beads", [1, 2, 10, 60])
@pytest.mark.parametrize("beta", [3.0, 127.0, 490.0, 1000.0, 3000.0])
def test_slowest_decay_rate_is_the_quadratic_eigenvalue_problems(n_beads, beta):
    col = Column.paper(n_beads).replace(beta=beta)
    qep = _qep_slowest_rate(col)
    # dense eig of a non-normal 2N x 2N matrix: ~1e-9 relative at N = 60 (measured 3e-11)
    assert slowest_decay_rate(col) == pytest.approx(qep, rel=1e-8)
    # and from two eigenvalues it equals the minimum over all N modes (the unimodality
    # argument of the docstring), to rounding
    assert slowest_decay_rate(col) == pytest.approx(float(np.min(modal_decay_rates(col))),
                                                    rel=1e-12)


def test_slowest_decay_rate_numbers_of_physics_md():
    """docs/physics.md §5: ~22 1/s for mode 1 at beta = 127; at beta = 1000 the overdamped top
    mode is the slowest, ~42 1/s (mode 1's weak-damping formula would say ~175 1/s), and
    strongly overdamped modes tend to 3 kappa / (2 beta)."""
    paper = Column.paper()
    assert slowest_decay_rate(paper) == pytest.approx(22.0, rel=0.01)
    strong = paper.replace(beta=1000.0)
    w1 = eigenfrequencies(strong, "extremes")[0]
    assert w1**2 * 1000.0 / (3 * strong.kappa) == pytest.approx(175, rel=0.01)  # the old rate
    assert slowest_decay_rate(strong) == pytest.approx(42.0, rel=0.01)
    huge = paper.replace(beta=1e5)
    assert slowest_decay_rate(huge) == pytest.approx(1.5 * huge.kappa / 1e5, rel=1e-3)
    assert slowest_decay_rate(paper.replace(beta=0.0)) == 0.0


# ------------------------------------------------------------- 1. strong damping
def test_beta_1000_geometric_threshold_matches_long_runs_from_rest():
    """Before: 4.56 with converged=True (the transient waited for mode 1's weak-damping rate,
    175 1/s instead of the overdamped top mode's 42 1/s, and the flying column's nonlinear
    transient is slower still); 3.76 with a 1.5 s transient, 3.74 with 3 s.

    Oracle: runs from rest (another start) with a fixed 6 s transient (150 periods, which
    converge to ~1e-10 here), 2 rtol either side of the answer."""
    col = Column(beta=1000.0)
    res = critical_froude(col, 160.0, criterion="geometric", rtol=1e-2)
    assert res.converged, res.message
    assert res.gamma == pytest.approx(3.74, rel=0.01)  # measured 3.7410
    for f, sep in ((1 - 2e-2, False), (1 + 2e-2, True)):
        long = simulate(col, Drive.from_froude(f * res.gamma, 160.0), start="rest",
                        transient=6.0, periods=8)
        assert long.converged and long.separated is sep, (f, long.margin, long.convergence)


def test_n20_beta3000_is_not_claimed_above_a_separating_drive():
    """Before: 4.97 with converged=True, while the column separates at Gamma = 2.8 already.

    This column is multistable and chaotic at 2.3 <= Gamma <= 2.8 (from rest it separates at
    2.45 but holds at 2.50; margins there wander by 0.05-0.5 over 25 s) and holds again near
    Gamma = 4.9 (rigid hopping with the top contact closed). Oracle: a 5 s run at Gamma = 2.9,
    from either start, separates; so no answer above 2.9 may claim convergence, and the
    search must say that its runs below the bracket did not converge."""
    col = Column(n_beads=20, beta=3000.0)
    for start in ("linear", "rest"):
        assert simulate(col, Drive.from_froude(2.9, 100.0), start=start,
                        transient=5.0).separated
    res = critical_froude(col, 100.0, rtol=1e-2)
    assert res.gamma <= 2.9, (res.gamma, res.message)  # measured 2.745, not converged
    assert not (res.converged and res.gamma > 2.9)
    if not res.converged:
        assert "monotone" in res.message or "uncertain" in res.message, res.message


# ------------------------------------------------------------- 2. weak damping, resonance
def test_weak_damping_at_resonance_waits_out_its_transient():
    """N = 60, beta = 3, w0 = 120.688 rad/s (the discrete column's first eigenfrequency).
    Before: 0.0076 by default (8 / gamma_1 exceeded the 200-period cap, so two transient
    periods ran from the linear steady state: the linear model's answer) against 0.0366 from
    rest or after 20 s.

    Oracle: 40 s runs from rest (~20 e-folds of the slowest rate 0.52 1/s), 2 rtol either side.
    (This column has two periodic attractors near onset, reached from rest and from the
    linear state; their margins differ by ~1e-4, i.e. ~1.5e-4 in Gamma, well inside rtol.)"""
    col = Column(beta=3.0)
    assert slowest_decay_rate(col) == pytest.approx(0.52, rel=0.01)
    res = critical_froude(col, 120.688, rtol=1e-2)
    assert res.converged, res.message
    assert res.gamma == pytest.approx(0.0368, rel=0.01)  # measured 0.036787
    for f, sep in ((1 - 2e-2, False), (1 + 2e-2, True)):
        long = simulate(col, Drive.from_froude(f * res.gamma, 120.688), start="rest",
                        transient=40.0, periods=8)
        assert long.separated is sep, (f, long.margin, long.convergence)
        # holding, the margin has settled; separated, the column bounces (margin -16) and
        # only the verdict is meaningful
        assert long.converged or sep, long.convergence


@pytest.mark.parametrize("exact", [False, True])
def test_undamped_single_bead_at_its_eigenfrequency(exact):
    """N = 1, beta = 0, at (83.288) or exactly at its eigenfrequency sqrt(s_0). Before:
    Gamma_c = 1.7e-16 with converged=True (a "linear steady state" of amplitude ~1e16 from a
    singular solve). An undamped column has no steady state: never converged, and the
    message names the resonance."""
    col = Column(n_beads=1, beta=0.0)
    w1 = float(eigenfrequencies(col)[0])
    omega = w1 if exact else 83.288
    res = critical_froude(col, omega)
    assert not res.converged
    assert "resonance" in res.message and "beta = 0" in res.message, res.message
    assert res.gamma > 1e-12, res.gamma  # not a rounding artefact of the singular solve
    # the start: never the singular linear state (|W| ~ 1e16) at the exact frequency
    if exact:
        assert plan_simulation(col, Drive.from_froude(1e-15, omega)).start == "rest"


def test_undamped_column_verdict_is_monotone_and_never_converged():
    """N = 10, beta = 0 at its first eigenfrequency. Before: 1e-15 separated, 1e-12 did not.
    Oracle: at these amplitudes the motion is linear (strain <= ~1e-6), where the margin is
    1 minus a multiple of the amplitude: monotone, and far from separation."""
    col = Column(n_beads=10, beta=0.0)
    w1 = float(eigenfrequencies(col)[0])
    runs = [simulate(col, Drive.from_froude(g, w1)) for g in (1e-15, 1e-12, 1e-9)]
    assert not any(r.separated for r in runs)
    assert not any(r.converged for r in runs) and all("beta = 0" in r.convergence
                                                      for r in runs)
    m = [r.margin for r in runs]
    assert m[0] >= m[1] >= m[2] and 1.0 - m[2] < 1e-3, m
    res = critical_froude(col, 100.0)
    assert not res.converged and "beta = 0" in res.message


# ------------------------------------------------------------- 3. huge beta
@pytest.mark.parametrize("beta", [3e10, 1e16, 1e17, 1e300])
def test_huge_beta_is_refused_by_the_simulator(beta):
    """Before: beta = 3e10 gave margin_force = -2.7e6 with stable=True (the column is rigid
    there: the exact margin is 1 - Gamma = 0.7), 1e16 separation, 1e17 a ZeroDivisionError,
    simulate_batch a SystemError. Now a ValueError naming beta and the bound."""
    col = Column(beta=beta)
    drive = Drive.from_froude(0.3, 120.0)
    with pytest.raises(ValueError, match=r"beta = .* validity range.*beta <= "):
        simulate(col, drive, criterion="force")
    with pytest.raises(ValueError, match=r"beta = "):
        simulate_batch(col, [drive])


def test_large_beta_inside_the_range_is_the_rigid_column():
    """beta = 1e5 (dt lambda_max ~ 2e4 < DAMPING_RATIO_MAX): the contacts hardly deform, so
    the column moves rigidly with the table: the top force is g (1 - Gamma cos w t), the
    force margin 1 - Gamma, the overlap margin 1. Measured deviations ~3e-6 (force margin),
    7e-4 (overlap: the viscous contacts still compress by ~7e-4 of Xi_top). The response is
    the linear model's (a viscous phase lag of 4.4e-3 rad) to 2.4e-5."""
    from shakenv import linear_response

    col = Column(beta=1e5)
    res = simulate(col, Drive.from_froude(0.3, 120.0), criterion="force")
    assert res.stable and res.converged and res.damping_ratio < DAMPING_RATIO_MAX
    assert res.margin_force == pytest.approx(0.7, abs=1e-4)
    assert res.margin_geometric == pytest.approx(1.0, abs=2e-3)
    lin = linear_response(col, 120.0)
    assert abs(res.response - lin) <= 1e-4 * abs(lin) and abs(lin - 1.0) < 1e-2


def test_huge_beta_ends_the_episode_as_a_failure():
    """Before: the env re-raised the kernel's ZeroDivisionError."""
    from shakenv import BeadColumnEnv
    from shakenv.env.vector import BeadColumnVectorEnv

    env = BeadColumnEnv(column=Column(beta=1e17), timing=False)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and not truncated and "validity range" in info["failure"]
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)
    venv = BeadColumnVectorEnv(2, column=Column(beta=1e17), timing=False)
    venv.reset(seed=0)
    _, rewards, terms, _, _ = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert terms.all() and np.all(np.isfinite(rewards))


# ------------------------------------------------------------- the convergence claim
CLAIM_SCENES = [  # (column, Gamma, w0, criterion): holding, separating, flying, weak, strong
    (Column.paper(), 0.315, 120.0, "force"),
    (Column.paper(), 0.8, 30.0, "geometric"),
    (Column(beta=1000.0), 3.7, 160.0, "geometric"),
    (Column(beta=10.0), 0.2, 100.0, "force"),
    (Column(n_beads=10, beta=50.0), 0.5, 200.0, "geometric"),
    (Column(n_beads=2), 0.9, 300.0, "force"),
]


@pytest.mark.parametrize("tol", [1e-3, 1e-5])
@pytest.mark.parametrize("scene", CLAIM_SCENES, ids=lambda s: f"N{s[0].n_beads}b{s[0].beta:g}"
                         f"G{s[1]:g}")
def test_converged_means_within_the_estimated_error_of_a_long_run(scene, tol):
    """converged=True claims that the margin is within margin_error (<= margin_tol) of the
    long-time value. Oracle: the same scene over 60 s (or 3x the adaptive transient), which
    converges to ~1e-10. Measured |margin - long| / margin_error: 0.3-0.9 at tol 1e-3
    (flying column at beta = 1000: 0.91) and <= 0.5 at 1e-5."""
    col, gamma, omega, crit = scene
    drive = Drive.from_froude(gamma, omega)
    res = simulate(col, drive, criterion=crit, margin_tol=tol)
    assert res.converged, res.convergence
    assert res.margin_error <= tol * max(1.0, abs(res.margin))
    long = simulate(col, drive, criterion=crit, transient=max(60.0, 3 * res.transient),
                    periods=res.periods)
    assert long.converged and long.margin_error < 1e-8
    assert abs(res.margin - long.margin) <= res.margin_error + 1e-9, (
        res.margin, long.margin, res.margin_error)


def test_short_fixed_transient_is_not_claimed_converged():
    col = Column.paper()
    drive = Drive.from_froude(0.3, 120.0)
    res = simulate(col, drive, transient=drive.period)
    assert not res.converged and "shorter than" in res.convergence
    res = simulate(col, drive, transient=2.0)  # 38 periods, 44 e-folds
    assert res.converged, res.convergence


def test_far_above_onset_stops_early_and_says_so():
    """Gamma = 5: the column flies; its margin need not settle (a bouncing column can be
    chaotic), the verdict does: the run stops once it is certain, instead of running the
    whole nonlinear cap, and does not claim a converged margin."""
    col = Column.paper()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and stays stable
        res = simulate(col, Drive.from_froude(5.0, 120.0))
    assert res.separated and res.margin < -1.0
    assert "far above onset" in res.convergence or res.converged
    assert res.transient < 5.0  # far below the 400-period (21 s) nonlinear cap
