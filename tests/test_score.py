"""Scoring of agents' episodes (``agents.score``).

Oracles: hand-made trial lists whose answers are known exactly (the ratios are single
divisions, so they are compared with ``==``; trials-to-5 % is an index), numpy's own
percentiles for the summaries, and ``analysis.critical.critical_froude`` itself for the
simulated minimum on a tiny grid (the minimum must be the smallest of its converged
answers at the grid's frequencies, with the criterion asked for). The cache is checked by
a round trip: the second call must read the file and return the same numbers.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.score import (
    EpisodeScore,
    MinimumGrid,
    aggregate_scores,
    cache_key,
    median_trials,
    minimum_grid_omegas,
    score_episode,
    simulated_minimum,
    summarize,
    trials_to_within,
)
from analysis.critical import critical_froude
from shakenv import Column, Drive, simulate
from shakenv.models.periodic.orbit import onset_orbit

# A synthetic episode: the known minimum is 0.30; 0.31 is the first separating trial
# within 5 % (0.315), the held 0.30 and the separating 0.40 do not count.
GAMMAS = [1.0, 0.5, 0.4, 0.31, 0.30, 0.305]
SEPARATED = [True, False, True, True, False, True]


def test_trials_to_within_is_the_first_qualifying_trial():
    assert trials_to_within(GAMMAS, SEPARATED, 0.30) == 4
    assert trials_to_within(GAMMAS, SEPARATED, 0.30, tol=0.02) == 6  # 0.305 <= 0.306
    assert trials_to_within(GAMMAS, SEPARATED, 0.20) is None
    assert trials_to_within([], [], 0.3) is None
    with pytest.raises(ValueError, match="length"):
        trials_to_within([0.3], [], 0.3)


def test_score_episode_ratios_are_exact():
    sc = score_episode(GAMMAS, SEPARATED, simulated_min=0.30, theory_min=0.25,
                       gamma_floor=0.05, gamma_none=3.0)
    assert sc.best_gamma == 0.305
    assert sc.ratio_simulated == 0.305 / 0.30
    assert sc.ratio_theory == 0.305 / 0.25
    assert sc.trials_to_within == 4 and sc.success and sc.n_trials == 6


def test_score_episode_floor_and_failure():
    # a minimum below the env's floor: reaching the floor is optimal (ratio exactly 1)
    sc = score_episode([0.2, 0.05], [True, True], simulated_min=0.02, theory_min=0.01,
                       gamma_floor=0.05)
    assert sc.ratio_simulated == 1.0 and sc.ratio_theory == 1.0 and sc.trials_to_within == 2
    # nothing separated: charged Gmax, as the env's reward potential does
    sc = score_episode([0.1, 0.2], [False, False], simulated_min=0.3, theory_min=0.25,
                       gamma_none=3.0)
    assert not sc.success and sc.best_gamma == 3.0 and sc.ratio_simulated == 3.0 / 0.3
    assert sc.trials_to_within is None
    with pytest.raises(ValueError, match="simulated_min"):
        score_episode([0.1], [True], simulated_min=math.nan, theory_min=0.2)


def test_summaries_and_median_trials():
    s = summarize([4.0, 1.0, 3.0, 2.0])
    assert (s.mean, s.median, s.q25, s.q75, s.n) == (2.5, 2.5, 1.75, 3.25, 4)
    assert s.iqr == 1.5
    x = np.random.default_rng(0).lognormal(size=17)
    s = summarize(x)
    assert s.median == np.median(x) and s.q25 == np.percentile(x, 25)
    assert summarize([]).n == 0 and math.isnan(summarize([]).mean)
    assert median_trials([3, None, 5]) == 5
    assert median_trials([2, 4]) == 3
    assert median_trials([2, None]) == math.inf  # half never got there: no finite median
    assert median_trials([None, None, 2]) == math.inf
    assert math.isnan(median_trials([]))


def test_aggregate_scores():
    scores = [EpisodeScore(0.3, True, 1.0, 1.2, 4, 32),
              EpisodeScore(0.6, True, 2.0, 2.4, None, 32),
              EpisodeScore(3.0, False, 10.0, 12.0, None, 16)]
    agg = aggregate_scores(scores)
    assert agg["episodes"] == 3
    assert agg["ratio_simulated"].median == 2.0 and agg["ratio_theory"].mean == 15.6 / 3
    assert agg["success_rate"] == 2 / 3 and agg["within_rate"] == 1 / 3
    assert agg["median_trials_to_within"] == math.inf and agg["mean_trials"] == 80 / 3


def test_minimum_grid_validation():
    with pytest.raises(ValueError, match="span"):
        MinimumGrid(span=1.0)
    with pytest.raises(ValueError, match="n_dense"):
        MinimumGrid(n_dense=-1)
    with pytest.raises(ValueError, match="at least one"):
        MinimumGrid(n_dense=0, n_coarse=0)
    om = minimum_grid_omegas(Column.paper(), (5.0, 500.0), MinimumGrid())
    assert np.all(np.diff(om) > 0) and om[0] == 5.0 and om[-1] == 500.0
    # the dense window brackets the theory's minimum (119.7 rad/s)
    assert np.sum((om > 80) & (om < 180)) >= 24


# a column and grid small enough for a few milliseconds per simulation
TINY = Column.paper(12)
TINY_GRID = MinimumGrid(n_dense=3, n_second=0, n_coarse=0, span=1.2, rtol=1e-2, refine=False)
RANGE = (30.0, 500.0)


def test_simulated_minimum_is_the_critical_curve_minimum_and_caches(tmp_path):
    # the time-domain model (the check): exactly critical_froude's numbers
    m = simulated_minimum(TINY, omega_range=RANGE, criterion="force", grid=TINY_GRID,
                          cache_dir=tmp_path, progress=False, model="timedomain")
    assert not m.cached and m.n_simulations > 0 and m.model == "timedomain"
    om = minimum_grid_omegas(TINY, RANGE, TINY_GRID)
    np.testing.assert_array_equal(m.omegas, om)
    # oracle: critical_froude itself, with the same criterion and tolerance
    direct = [critical_froude(TINY, float(w), criterion="force", rtol=1e-2, max_gamma=6.0,
                              model="nonlinear")
              for w in om]
    np.testing.assert_allclose(m.gammas, [r.gamma for r in direct], rtol=0, atol=0)
    assert m.gamma == min(r.gamma for r in direct if r.converged)
    assert m.criterion == "force"
    files = list(tmp_path.glob("simulated_minimum_*.json"))
    assert len(files) == 1 and json.loads(files[0].read_text())["gamma"] == m.gamma
    again = simulated_minimum(TINY, omega_range=RANGE, criterion="force", grid=TINY_GRID,
                              cache_dir=tmp_path, model="timedomain")
    assert again.cached and again.n_simulations == 0
    assert again == m  # every field but the cached flag and the count (compare=False)


def test_periodic_minimum_matches_direct_onsets_and_the_time_domain(tmp_path):
    # the default model: the periodic onsets by continuation in w0. Oracles: the onset at
    # each w0 solved on its own (onset_orbit, no continuation) and the time-domain minimum;
    # each is within rtol = 1e-2 of the true onset, so two of them agree to 2e-2
    m = simulated_minimum(TINY, omega_range=RANGE, criterion="force", grid=TINY_GRID,
                          cache_dir=tmp_path)
    assert m.model == "periodic" and m.n_simulations == 0 and all(m.converged)
    direct = [onset_orbit(TINY, w, rtol=1e-2).gamma for w in m.omegas]
    np.testing.assert_allclose(m.gammas, direct, rtol=2e-2)
    td = simulated_minimum(TINY, omega_range=RANGE, criterion="force", grid=TINY_GRID,
                           cache_dir=None, model="timedomain")
    assert m.gamma == pytest.approx(td.gamma, rel=2e-2)
    with pytest.raises(ValueError, match="force criterion only"):
        simulated_minimum(TINY, omega_range=RANGE, criterion="geometric", grid=TINY_GRID,
                          cache_dir=None)


def test_periodic_minimum_takes_the_time_domain_where_the_branch_folds(tmp_path):
    # N = 10, beta = 10 m²/s: at 114.0 rad/s the small-amplitude orbit branch folds before
    # its top force reaches zero (no closed-contact orbit up to the onset); beyond the fold
    # the column jumps and separates. There the time domain answers (0.0257, against the
    # periodic onset 0.0737 at 118.9 rad/s). Oracles: the time-domain search at the
    # minimum's frequency (its own definition), and a run at its bracket's upper end,
    # which separates. (Continued in w0 from a neighbour the periodic model can land on
    # the upper branch's onset instead, so the three frequencies are the range's ends and
    # midpoint, the first solved fresh.) At rtol 1e-2: at 1e-3 the time-domain search at
    # 114 rad/s does not converge (its step check re-runs both bracket ends, the upper
    # end's margin moves by 1.3e-3 when the step is halved, and near the fold the refined
    # runs hold only within margin errors of ~1e-4).
    col = Column.paper(10).replace(beta=10.0)
    grid = MinimumGrid(n_dense=0, n_second=0, n_coarse=3, rtol=1e-2, refine=False)
    rng = (114.0, 118.9)
    m = simulated_minimum(col, omega_range=rng, criterion="force", grid=grid,
                          cache_dir=tmp_path)
    i = m.omegas.index(m.omega)
    assert m.models[i] == "timedomain" and m.converged[i]
    periodic = [g for g, mdl, ok in zip(m.gammas, m.models, m.converged, strict=True)
                if mdl == "periodic" and ok]
    assert periodic and m.gamma < min(periodic)
    td = critical_froude(col, m.omega, criterion="force", model="timedomain", rtol=1e-2,
                         max_gamma=6.0)
    assert td.converged and m.gamma == td.gamma
    above = simulate(col, Drive.from_froude(td.gamma_bracket[1], m.omega), criterion="force")
    assert above.separated
    # the cache keeps which model answered each point
    again = simulated_minimum(col, omega_range=rng, criterion="force", grid=grid,
                              cache_dir=tmp_path)
    assert again.cached and again.models == m.models


def test_cache_key_depends_on_what_the_minimum_depends_on():
    k = cache_key(TINY, criterion="force", omega_range=RANGE, grid=TINY_GRID)
    assert k == cache_key(Column.paper(12), criterion="force", omega_range=RANGE,
                          grid=TINY_GRID)
    others = [cache_key(TINY, criterion="geometric", omega_range=RANGE, grid=TINY_GRID),
              cache_key(TINY.replace(beta=100.0), criterion="force", omega_range=RANGE,
                        grid=TINY_GRID),
              cache_key(TINY, criterion="force", omega_range=(5.0, 500.0), grid=TINY_GRID),
              cache_key(TINY, criterion="force", omega_range=RANGE,
                        grid=MinimumGrid(n_dense=4, n_second=0, n_coarse=0)),
              cache_key(TINY, criterion="force", omega_range=RANGE, grid=TINY_GRID,
                        sim_options={"periods": 8}),
              cache_key(TINY, criterion="force", omega_range=RANGE, grid=TINY_GRID,
                        model="timedomain")]
    assert len({k, *others}) == 7
