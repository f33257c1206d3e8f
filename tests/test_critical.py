"""Critical-drive search: oracles are the search's own definition (brackets), the linear
model, the continuum theory's small-frequency form, and convergence in dt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.critical import (
    critical_curve,
    critical_froude,
    linear_threshold,
    model_error_bounds,
)
from shakenv import Column, Drive, linear_response, simulate
from shakenv.models.continuum import inverse_response
from shakenv.models.periodic.orbit import onset_orbit
from shakenv.models.timedomain.simulate import plan_simulation

PAPER = Column.paper()


@pytest.mark.parametrize("criterion", ["geometric", "force"])
def test_bisect_and_brent_agree_within_rtol(criterion):
    rtol = 1e-3
    b = critical_froude(PAPER, 120.0, rtol=rtol, criterion=criterion, search="bisect",
                        model="timedomain")
    r = critical_froude(PAPER, 120.0, rtol=rtol, criterion=criterion, search="brent",
                        model="timedomain")
    assert b.converged and r.converged
    # both brackets contain the same threshold of the same model: they must overlap, and
    # each estimate lies within its own bracket of relative width < rtol
    assert (b.bracket[1] - b.bracket[0]) / b.bracket[1] < rtol
    assert (r.bracket[1] - r.bracket[0]) / r.bracket[1] < rtol
    assert max(b.bracket[0], r.bracket[0]) <= min(b.bracket[1], r.bracket[1])
    assert abs(b.gamma / r.gamma - 1) < rtol
    # brackets are honest: no separation at A-, separation at A+
    for amp, sep in ((r.bracket[0], False), (r.bracket[1], True)):
        assert simulate(PAPER, Drive(amp, 120.0), criterion=criterion).separated is sep


def test_gamma_c_tends_to_one_at_low_frequency():
    omegas = [20.0, 10.0, 5.0, 2.0]
    gam = [critical_froude(PAPER, w, rtol=1e-3).gamma for w in omegas]
    # Gamma_c(w) rises monotonically towards 1 as w falls (docs/physics.md §4)
    assert all(np.diff(gam) > 0), gam
    deficit = 1.0 - np.array(gam)
    assert np.all(deficit > 0)
    assert np.all(np.diff(deficit) < 0)
    # and the deficit at 2 rad/s is a small fraction of the one at 20 rad/s
    assert deficit[-1] < 0.5 * deficit[0]


def test_continuum_amplitude_follows_small_frequency_form():
    # A0 = g R^{-1} / w² = g / w² - (2/5) g T + O(w²): the difference shrinks like w²
    g, t = PAPER.gravity, PAPER.time_scale
    omegas = np.array([2.0, 4.0, 8.0])
    diffs = []
    for w in omegas:
        res = critical_froude(PAPER, w, model="continuum")
        assert res.model == "continuum" and res.n_simulations == 0
        diffs.append(abs(res.amplitude - (g / w**2 - 0.4 * g * t)))
    slope = np.polyfit(np.log(omegas), np.log(diffs), 1)[0]
    assert abs(slope - 2.0) < 0.2, slope  # next Taylor term is w^4 in R^{-1}, w^2 in A0


@pytest.mark.parametrize("omega", [30.0, 120.0, 300.0])
def test_linear_model_equals_inverse_linear_response(omega):
    res = critical_froude(PAPER, omega, model="linear")
    assert res.model == "linear" and res.n_simulations == 0
    assert res.gamma == pytest.approx(1.0 / abs(linear_response(PAPER, omega)), rel=1e-14)
    assert res.gamma == linear_threshold(PAPER, omega)


@pytest.mark.parametrize("criterion", ["geometric", "force"])
def test_drives_within_1e4_of_threshold_are_classified(criterion):
    fine = critical_froude(PAPER, 120.0, rtol=1e-6, criterion=criterion, model="timedomain")
    assert fine.converged
    a_c = math.sqrt(fine.bracket[0] * fine.bracket[1])
    # the threshold is known to 1e-6, so 1e-4 either side is unambiguous
    below = simulate(PAPER, Drive(a_c * (1 - 1e-4), 120.0), criterion=criterion)
    above = simulate(PAPER, Drive(a_c * (1 + 1e-4), 120.0), criterion=criterion)
    assert not below.separated and below.margin > 0
    assert above.separated and above.margin < 0
    # the margin is continuous: both are small compared with its static value 1
    assert abs(below.margin) < 0.01 and abs(above.margin) < 0.01


@pytest.mark.parametrize("omega", [50.0, 120.0])
def test_halving_dt_changes_gamma_c_by_less_than_rtol_over_3(omega):
    rtol = 1e-3
    auto_dt = plan_simulation(PAPER, Drive(1e-5, omega)).dt
    ref = critical_froude(PAPER, omega, rtol=1e-5, sim_options={"dt": auto_dt})
    half = critical_froude(PAPER, omega, rtol=1e-5, sim_options={"dt": auto_dt / 2})
    assert ref.converged and half.converged
    assert abs(half.gamma / ref.gamma - 1) < rtol / 3


def test_auto_picks_simulator_near_resonance_and_bounds_hold():
    res = critical_froude(PAPER, 120.0, model="auto", rtol=1e-3)
    assert res.model == "timedomain" and res.error_bound < 1e-3
    # the force criterion is the periodic model's: auto answers it without time stepping
    force = critical_froude(PAPER, 120.0, model="auto", rtol=1e-3, criterion="force")
    assert force.model == "periodic" and force.n_simulations == 0 and force.converged
    # a loose tolerance lets a cheap model answer, and the result says which and how well
    loose = critical_froude(PAPER, 20.0, model="auto", rtol=0.3, criterion="force")
    assert loose.model in ("linear", "continuum") and loose.error_bound <= 0.3
    # the derived bounds must cover the actual nonlinear deviation (checked, not assumed)
    for w in (20.0, 120.0, 180.0):
        sim = critical_froude(PAPER, w, criterion="force").gamma
        b = model_error_bounds(PAPER, w, "force")
        assert abs(linear_threshold(PAPER, w) / sim - 1) <= b["linear"]
        assert abs(inverse_response(PAPER, w) / sim - 1) <= b["continuum"]


def test_critical_curve_matches_single_calls():
    omegas = [60.0, 120.0]
    curve = critical_curve(PAPER, omegas, workers=2, progress=False)
    for w, res in zip(omegas, curve, strict=True):
        single = critical_froude(PAPER, w)
        assert res.omega == w
        assert res.gamma == single.gamma  # same deterministic search, same kernel


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="omega"):
        critical_froude(PAPER, -1.0)
    with pytest.raises(ValueError, match="rtol"):
        critical_froude(PAPER, 100.0, rtol=0.0)
    with pytest.raises(ValueError, match="model"):
        critical_froude(PAPER, 100.0, model="quantum")
    with pytest.raises(ValueError, match="search"):
        critical_froude(PAPER, 100.0, search="golden")
    with pytest.raises(ValueError, match="criterion"):
        critical_froude(PAPER, 100.0, criterion="visual")
    with pytest.raises(ValueError, match="unknown simulation option"):
        critical_froude(PAPER, 100.0, sim_options={"peroids": 3})


def test_explicit_and_implicit_integrators_agree_on_gamma_c():
    # Two different schemes (explicit Verlet at half its damping limit, imex at the auto
    # step) on the same equations must find the same threshold: each is converged in dt to
    # < rtol/3 (test above), so they may differ by at most ~rtol. This caught a stability
    # bound that was a factor 2 too loose for the explicit scheme (wrong Gamma_c by 2.6 %).
    from shakenv.models.timedomain.simulate import stability_limits

    lim = stability_limits(PAPER)
    ex = critical_froude(PAPER, 120.0, sim_options={
        "method": "verlet", "dt": 0.5 * min(lim["elastic"], lim["damping"])})
    im = critical_froude(PAPER, 120.0, sim_options={"method": "imex"})
    assert abs(ex.gamma / im.gamma - 1) < 1e-3


def _stepped_model(a_true: float, shift0: float):
    """A model with a time step: margin 1 - A0 / (a_true (1 + shift0 (dt / dt0)²)), exact
    in everything but the step, which ``refined`` halves (the time-domain model's contract).
    """
    from shakenv.models.base import Answer, Model

    class Stepped(Model):
        name = "stepped"
        options = {"dt": 1.0}

        def evaluate(self, column, drive, criterion="force"):
            a_c = a_true * (1.0 + shift0 * self.config["dt"] ** 2)
            m = 1.0 - drive.amplitude / a_c
            return Answer(model=self.name, criterion=criterion, separated=m < 0, margin=m,
                          response=None, error_bound=0.0, converged=True, stable=True,
                          message="", wall_time=0.0, cost=1.0, detail=self.config["dt"])

        def refined(self, answer):
            return type(self)(dt=0.5 * answer.detail)

    return Stepped()


def _biased_model(a_true: float, slope: float, tightens: bool):
    """A model whose margin slope ln(a_true / A0) falls slowly through zero (slope << 1)
    and is off by +0.9 of its own tolerance (an error it owns up to, ``error_bound``):
    a margin tolerance of 0.1 rtol then shifts the onset by 0.09 rtol / slope."""
    from shakenv.models.base import Answer, Model

    class Biased(Model):
        name = "biased"
        options = {"margin_tol": 1e-4}

        def evaluate(self, column, drive, criterion="force"):
            tol = self.config["margin_tol"]
            m = slope * math.log(a_true / drive.amplitude) + 0.9 * tol
            return Answer(model=self.name, criterion=criterion, separated=m < 0, margin=m,
                          response=None, error_bound=tol, converged=True, stable=True,
                          message="", wall_time=0.0, cost=1.0, detail=self.config)

        def tightened(self, answer, margin_tol):
            if not tightens or margin_tol >= answer.detail["margin_tol"]:
                return None
            return type(self)(margin_tol=margin_tol)

    return Biased()


def test_a_slowly_falling_margin_tightens_the_runs_tolerance():
    # Oracle: the analytic onset a_true. The margin falls by 0.05 per unit ln A0, so the
    # default tolerance (0.1 rtol = 1e-4, and an error of 0.9 of it) moves the onset by
    # 1.8 rtol: the bracket's ends stay uncertain. Tightened by the slope (to 5e-6), the
    # error moves it by 0.09 rtol and the search converges within rtol. A model that
    # cannot tighten must not claim convergence: its bound covers the distance.
    omega, rtol = 100.0, 1e-3
    a_true = 0.5 * PAPER.gravity / omega**2
    res = critical_froude(PAPER, omega, model=_biased_model(a_true, 0.05, True), rtol=rtol)
    assert res.converged, res.message
    assert abs(res.amplitude / a_true - 1) < rtol
    stuck = critical_froude(PAPER, omega, model=_biased_model(a_true, 0.05, False),
                            rtol=rtol)
    assert not stuck.converged
    assert abs(stuck.amplitude / a_true - 1) <= stuck.error_bound
    # a margin that falls fast enough needs no tightening, and a search that meets rtol
    # without it does the same runs whether the model can tighten or not
    steep = [critical_froude(PAPER, omega, model=_biased_model(a_true, 0.5, t), rtol=rtol)
             for t in (True, False)]
    assert all(r.converged for r in steep)
    assert steep[0].amplitude == steep[1].amplitude
    assert steep[0].n_simulations == steep[1].n_simulations
    assert steep[0].refined_model is None


def test_the_time_domain_search_tightens_its_margins_where_the_margin_falls_slowly():
    # A default-distribution column (seed 7's seventh draw) at 105.5 rad/s: the force
    # margin falls by only 0.067 per unit ln A0 at the onset. Before the runs' tolerance
    # followed that slope the search ended unconverged at rtol 1e-3 and 1e-4 with its
    # ends uncertain and, never reaching its step check, 1.2e-3 below the onset at the
    # default step (Gamma_c 0.88574). Oracle: the periodic model's onset (independent method,
    # converged at rtol 1e-5), within the two error bounds; fixed-step searches at
    # dt = 1e-4 ... 1.25e-5 s converge on it at second order (Richardson 0.886806
    # against 0.886809, docs/physics.md 4)
    col = Column(n_beads=28, length=0.37460926163756847, kappa=40976.94758933326,
                 beta=12.242891930028222)
    omega = 105.53572088035192
    ref = onset_orbit(col, omega, rtol=1e-5, stability=False)
    res = critical_froude(col, omega, criterion="force", model="timedomain", rtol=1e-4)
    assert ref.converged and res.converged, (ref.message, res.message)
    assert abs(res.gamma / ref.gamma - 1) <= res.error_bound + ref.error_bound
    assert res.discretisation_error > 0  # the step check ran and counted
    assert res.refined_model.sim_options()["margin_tol"] < 1e-5  # tightened


def test_the_discretisation_check_refines_the_step_until_the_onset_stops_moving():
    # Oracle: the analytic onset a_true of a model whose step shifts it by shift0 (dt/dt0)².
    # Unchecked, the search converges on the coarse model's onset (1e-3 off at rtol 1e-4);
    # checked, it halves the step until the margin's change (x2, DISCRETISATION_FACTOR)
    # fits rtol: three halvings leave 1e-3 / 64 = 1.6e-5.
    omega = 100.0
    a_true = 0.5 * PAPER.gravity / omega**2
    mdl = _stepped_model(a_true, 1e-3)
    plain = critical_froude(PAPER, omega, model=mdl, rtol=1e-4, check_discretisation=False)
    assert plain.converged and plain.discretisation_error == 0.0
    assert plain.amplitude / a_true - 1 == pytest.approx(1e-3, rel=0.1)
    res = critical_froude(PAPER, omega, model=mdl, rtol=1e-4)
    assert res.converged and "step halved" in res.message
    assert abs(res.amplitude / a_true - 1) < 1e-4
    assert res.error_bound < 1e-4 and res.n_simulations > plain.n_simulations
    # a step error that three halvings cannot bring under rtol is reported, not hidden
    far = critical_froude(PAPER, omega, model=_stepped_model(a_true, 0.1), rtol=1e-4)
    assert not far.converged and "discretisation error" in far.message
    with pytest.raises(ValueError, match="check_discretisation"):
        critical_froude(PAPER, omega, check_discretisation="yes")


def test_time_domain_onset_is_checked_against_its_step():
    # N = 10, beta = 30 m²/s, 120 rad/s: at the time domain's automatic step the margin near
    # onset is off by ~2.4e-5 (dt, dt/2, dt/4, dt/8 from the periodic orbit: -1.2e-5,
    # +6.2e-6, +1.1e-5, +1.23e-5, against the orbit's +1.28e-5), which the flat margin
    # (0.16 per unit ln Gamma) turns into 1.6e-4 of Gamma_c: more than rtol 1e-4, with the
    # transient converged. Oracle: the periodic model's onset (an independent method on the
    # same equations) at rtol 1e-7.
    col = Column(n_beads=10, beta=30.0)
    ref = onset_orbit(col, 120.0, rtol=1e-7).gamma
    res = critical_froude(col, 120.0, criterion="force", model="timedomain", rtol=1e-4)
    assert res.converged and "step halved" in res.message
    assert abs(res.gamma / ref - 1) < 1e-4
    # without the check the search claims the same rtol and misses it: the check is what
    # makes the claim true here (if the integrator's error shrinks, this line may go)
    plain = critical_froude(col, 120.0, criterion="force", model="timedomain", rtol=1e-4,
                            check_discretisation=False)
    assert plain.converged and abs(plain.gamma / ref - 1) > 1e-4


def test_an_uncertain_bracket_end_is_widened_by_the_margins_local_slope():
    # N = 10, beta = 10 m²/s, 114.24 rad/s (the orbit branch folds there): the search's run
    # at Gamma = 0.0257231 ended with margin -3.5e-6 +- 9.7e-5. Widened by the secant to a
    # run far above the onset (where the margin dives) the bound stayed below rtol and the
    # search said converged with that run as its separating end. Oracle: the same drive
    # judged to margin_tol 1e-6 holds (+1.7e-4). The local slope (0.14 per unit ln A0)
    # widens the bound past rtol instead.
    col = Column.paper(10).replace(beta=10.0)
    a_plus = 0.025723128474878617
    longer = simulate(col, Drive.from_froude(a_plus, 114.24), criterion="force",
                      margin_tol=1e-6)
    assert not longer.separated and longer.converged
    res = critical_froude(col, 114.24, criterion="force", model="timedomain", rtol=1e-3)
    assert not (res.converged and res.gamma_bracket[1] <= a_plus * (1 + 1e-9)), res


def test_both_bracket_ends_are_checked_against_the_step():
    # Overdamped column (beta = 317 m²/s, imex at dt lambda ~ 500): near Gamma = 1 the
    # upper contacts unload together and the top force margin at the default step is off
    # by up to 1e-2 at some drives and correct at others 1e-4 apart in Gamma (0.9966:
    # +4.15e-4, right; 0.9968: -2.09e-4 against +2.175e-4). The old check re-ran only the
    # end nearest the onset (the clean holding one) and claimed 0.99660 at rtol 1e-4,
    # 4.2e-4 below the onset. Oracle: the periodic onset at rtol 1e-8 (an independent
    # method; a verlet run at dt = 4.7e-8 s gives its margin at 0.9968 to 1e-11).
    col = Column(n_beads=24, length=0.056109, kappa=7091.02, beta=317.095)
    w = 131.5138
    ref = onset_orbit(col, w, rtol=1e-8).gamma
    res = critical_froude(col, w, criterion="force", model="timedomain", rtol=1e-4)
    assert res.converged, res.message
    err = abs(res.gamma / ref - 1)
    assert err < 1e-4 and err <= res.error_bound, (err, res.error_bound, res.message)


def test_a_margin_that_jumps_across_the_bracket_is_checked_against_a_slow_ramp():
    # Weakly damped column (N = 6, beta = 19 m²/s, 62.5 rad/s): from the linear steady
    # state the runs hold up to Gamma = 0.8719 (margin +0.019) and land on a bouncing,
    # separated state just above it (margin -3.8), while the orbit there is stable
    # (Floquet 0.67), all its contacts loaded, and its top force reaches zero only at
    # 0.8887. The search used to claim 0.8717 at rtol 1e-4 (bound 5e-5). Oracles: the
    # periodic onset, and runs above the search's bracket from the orbit and from rest
    # (the paper's ramp), which hold.
    col = Column(n_beads=6, length=0.355076, kappa=122466.8, beta=18.9975)
    w = 62.46998
    on = onset_orbit(col, w, rtol=1e-4)
    assert on.converged and on.orbit.stable and on.gamma == pytest.approx(0.8887, abs=2e-4)
    res = critical_froude(col, w, criterion="force", model="timedomain", rtol=1e-4)
    assert not res.converged and "depends on the start" in res.message, res.message
    g_hi = res.gamma_bracket[1]
    assert g_hi < on.gamma
    for start in ("periodic", "rest"):
        run = simulate(col, Drive.from_froude(g_hi * 1.001, w), criterion="force", start=start)
        assert run.start == start and run.converged and not run.separated, (start, run)


def _jumping_model(a_c: float, a_fold: float | None):
    """A model whose margin falls linearly, 1 - A0 / (2 a_c), and jumps to -5 at a_c (a
    separated state reached from its runs' start). ``restarted`` (a run started from a
    holding run's state) follows the holding branch up to ``a_fold`` (None: the branch
    ends at a_c itself, a genuine subcritical onset)."""
    from shakenv.models.base import Answer, Model

    class Jumping(Model):
        name = "jumping"
        options = {"ramped": False}

        def evaluate(self, column, drive, criterion="force"):
            a = drive.amplitude
            end = a_fold if (self.config["ramped"] and a_fold is not None) else a_c
            m = 1.0 - a / (2.0 * a_c) if a < end else -5.0
            return Answer(model=self.name, criterion=criterion, separated=m < 0, margin=m,
                          response=None, error_bound=0.0, converged=True, stable=True,
                          message="", wall_time=0.0, cost=1.0)

        def restarted(self, answer):
            return type(self)(ramped=True)

    return Jumping()


def test_a_jump_is_claimed_only_where_the_ramped_state_separates_too():
    # Oracles: the analytic models above. Where the holding branch ends at the jump (the
    # ramped run separates as well) the onset is the jump and the claim stands; where the
    # ramped run holds beyond it, the search says the onset depends on the start.
    omega = 100.0
    a_c = 0.5 * PAPER.gravity / omega**2
    real = critical_froude(PAPER, omega, model=_jumping_model(a_c, None), rtol=1e-4)
    assert real.converged, real.message
    assert abs(real.amplitude / a_c - 1) < 1e-4
    start = critical_froude(PAPER, omega, model=_jumping_model(a_c, 1.5 * a_c), rtol=1e-4)
    assert not start.converged and "depends on the start" in start.message, start.message
    assert abs(start.amplitude / a_c - 1) < 1e-4  # the jump it found, reported as such
