"""The Gymnasium env ``shakenv/BeadColumn-v0``, its vector env and its SB3 adapter.

Oracles: the checkers of Gymnasium and stable-baselines3 (API contract), the single env
itself (the vector envs and a spawned subprocess must reproduce it exactly), the library
functions the env must call rather than copy (``linear_response``, the continuum
``inverse_response``, ``simulate``), and the reward's telescoping identity. Small columns
(N = 20) and drives above 30 rad/s keep each simulation at a few milliseconds.
"""

from __future__ import annotations

import functools
import math
import pickle
import warnings

import gymnasium as gym
import gymnasium.utils.env_checker
import matplotlib
import numpy as np
import pytest

import shakenv.env  # noqa: F401  (registers shakenv/BeadColumn-v0)
from agents.baselines import DriveSpace
from shakenv import Column, Drive, periodic_orbit
from shakenv.env import ENV_ID, BeadColumnEnv, ColumnDistribution, register_envs
from shakenv.env.vector import BeadColumnVectorEnv, make_sb3_vec_env
from shakenv.models import AutoModel, PeriodicModel
from shakenv.models.periodic.orbit import onset_orbit

matplotlib.use("Agg")

SMALL = Column.paper(20)
# the linear-model tests below do their arithmetic on this box
BOX = {"gamma_range": (0.05, 3.0), "omega_range": (30.0, 500.0)}
FAST = {"column": SMALL, **BOX}
# a distribution of small columns: the seeded draw is part of every rollout
FAST_DIST = {"column_distribution": {"n_beads": (10, 30)}, **BOX}
# the cheap models for tests of the API contract (the default "curve" is tested below)
LIN = {"model": "linear"}


def _actions(seed: int, n: int, shape=(2,)) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, *shape)).astype(np.float32)


def _rollout(env, seed: int, actions) -> tuple[list, list]:
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        observations.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return observations, rewards


# ------------------------------------------------------------------ API contract
@pytest.mark.parametrize("kwargs", [{**FAST, **LIN}, {**FAST_DIST, **LIN},
                                    {"column": SMALL, "omega_range": (100.0, 140.0)}],
                         ids=["fixed", "distribution", "curve"])
def test_gymnasium_check_env_without_warnings(kwargs):
    # Gymnasium's checker, every warning an error: spaces, seeding, determinism of a step
    # (infos compared exactly: wall times are opt-in, timing=True), fresh return objects,
    # and the declared render modes through the spec (Agg backend). "curve": the default
    # model on a narrow band of a small column (few nodes: fast)
    env = gym.make(ENV_ID, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.utils.env_checker.check_env(env.unwrapped)


@pytest.mark.slow
def test_checkers_pass_on_the_env_exactly_as_a_user_makes_it():
    # issue 12: both checkers with default arguments on gym.make's env (the paper's
    # column, the "curve" model: its nodes are built on the way, ~1 min)
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.utils.env_checker.check_env(gym.make(ENV_ID).unwrapped)
        check_env(gym.make(ENV_ID))


def test_sb3_check_env_without_warnings():
    # stable-baselines3's checker (spaces it supports, NaN/inf over 10 steps), warnings
    # as errors, with default arguments apart from the cheap model
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID, **FAST_DIST, **LIN)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)


def test_registration_is_idempotent_and_has_vector_entry_point():
    # importing twice (or calling register_envs again) must not re-register (Gymnasium
    # warns on overriding); make and make_vec find the env and the batched vector env
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_envs()
        register_envs()
    spec = gym.spec(ENV_ID)
    assert spec.vector_entry_point == "shakenv.env.vector:BeadColumnVectorEnv"
    assert spec.max_episode_steps is None  # the env is its own time limit (budget)
    envs = gym.make_vec(ENV_ID, num_envs=2, **FAST)
    assert isinstance(envs, BeadColumnVectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (2, 15)


# ------------------------------------------------------------------ determinism, pickling
def test_same_seed_same_rollout():
    # exact equality: all randomness (the column draw) comes from np_random, the
    # simulator is deterministic
    acts = _actions(0, 6)
    kw = {**FAST_DIST, "model": "timedomain"}
    obs_a, rew_a = _rollout(BeadColumnEnv(**kw), 123, acts)
    obs_b, rew_b = _rollout(BeadColumnEnv(**kw), 123, acts)
    assert all(np.array_equal(a, b) for a, b in zip(obs_a, obs_b, strict=True))
    assert rew_a == rew_b
    # and the seed matters: another seed draws another column (descriptors differ)
    obs_c, _ = _rollout(BeadColumnEnv(**kw), 124, acts[:1])
    assert not np.array_equal(obs_a[0][11:], obs_c[0][11:])


def test_pickle_round_trip_continues_identically():
    # an env pickled mid-episode (state, best so far, RNG) continues exactly as the original
    env = gym.make(ENV_ID, **FAST_DIST, model="timedomain")
    env.reset(seed=5)
    env.step(np.array([0.3, -0.2], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for a in _actions(1, 3):
        o1, r1, t1, u1, _ = env.step(a)
        o2, r2, t2, u2, _ = clone.step(a)
        assert np.array_equal(o1, o2) and r1 == r2 and (t1, u1) == (t2, u2)
    # the next episode's column draw continues the same RNG stream
    assert np.array_equal(env.reset()[0], clone.reset()[0])


def test_spawned_subprocvecenv_matches_in_process_env():
    # SB3's SubprocVecEnv with the "spawn" start method: the env must pickle by reference
    # and register itself in a fresh interpreter ("module:id" form of the id)
    from stable_baselines3.common.vec_env import SubprocVecEnv

    fn = functools.partial(gym.make, "shakenv.env:" + ENV_ID, **FAST, model="timedomain")
    venv = SubprocVecEnv([fn, fn], start_method="spawn")
    try:
        venv.seed(11)
        obs = [venv.reset()]
        acts = _actions(2, 3, (2, 2))
        for a in acts:
            o, _, done, _ = venv.step(a)
            assert not done.any()
            obs.append(o)
    finally:
        venv.close()
    for i in range(2):
        ref, _ = _rollout(BeadColumnEnv(**FAST, model="timedomain"), 11 + i, acts[:, i])
        for t, o in enumerate(ref):
            assert np.array_equal(o, obs[t][i])


# ------------------------------------------------------------------ vector envs
def test_vector_env_reproduces_single_env_across_autoreset():
    # sub-env i of the batched vector env == a single env reset with seed + i, including
    # NEXT_STEP autoreset (the step after the end resets: reward 0, action ignored) and the
    # next episode's column draw from the sub-env's own RNG
    kw = {**FAST_DIST, "budget": 3, "model": "timedomain"}
    venv = BeadColumnVectorEnv(num_envs=3, **kw)
    acts = _actions(3, 6, (3, 2))
    v_obs, v_rew, v_done = [venv.reset(seed=40)[0]], [], []
    for a in acts:
        o, r, term, trunc, _ = venv.step(a)
        v_obs.append(o)
        v_rew.append(r)
        v_done.append(term | trunc)
    assert v_done[2].all() and not v_done[3].any()  # budget 3, then the reset step
    for i in range(3):
        env = BeadColumnEnv(**kw)
        o, _ = env.reset(seed=40 + i)
        assert np.array_equal(o, v_obs[0][i])
        for t, a in enumerate(acts):
            if t == 3:  # NEXT_STEP: this step resets
                o, r = env.reset()[0], 0.0
            else:
                o, r, _, _, _ = env.step(a[i])
            assert np.array_equal(o, v_obs[t + 1][i]), (i, t)
            assert r == v_rew[t][i]


def test_vector_env_same_step_autoreset_and_sb3_adapter():
    # SAME_STEP: the ending step returns the reset observation and the final one in
    # info["final_obs"]; the SB3 adapter has the same semantics with SB3's keys
    kw = {**FAST, "model": "linear", "budget": 2}
    venv = BeadColumnVectorEnv(num_envs=2, autoreset_mode="SameStep", **kw)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs0, _ = venv.reset(seed=0)
    acts = _actions(4, 2, (2, 2))
    venv.step(acts[0])
    o, _, term, trunc, info = venv.step(acts[1])
    assert trunc.all() and not term.any()
    assert np.array_equal(o, obs0)  # fixed column: the reset observation
    assert info["_final_obs"].all() and info["final_obs"][0][8] == 0.0  # budget spent

    from stable_baselines3.common.vec_env import VecEnv

    sb = make_sb3_vec_env(2, **kw)
    assert isinstance(sb, VecEnv)
    sb.seed(0)
    assert np.array_equal(sb.reset(), obs0)
    sb.step(acts[0])
    o, r, done, infos = sb.step(acts[1])
    assert done.all() and np.array_equal(o, obs0) and r.dtype == np.float32
    assert all(i["TimeLimit.truncated"] and i["terminal_observation"][8] == 0.0
               for i in infos)
    assert sb.get_attr("budget") == [2, 2] and sb.env_is_wrapped(gym.Wrapper) == [False] * 2


def test_sb3_ppo_accepts_the_vec_env():
    # smoke: an SB3 algorithm runs on the adapter (a tiny budget; learning is not the point)
    from stable_baselines3 import PPO

    sb = make_sb3_vec_env(2, **FAST, model="linear", budget=4)
    model = PPO("MlpPolicy", sb, n_steps=8, batch_size=8, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=16)
    assert model.num_timesteps >= 16


# ------------------------------------------------------------------ actions, errors
def test_nan_action_raises_value_error():
    env = BeadColumnEnv(**FAST, **LIN)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    venv = BeadColumnVectorEnv(num_envs=2, **FAST, **LIN)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        venv.step(np.array([[0.0, 0.0], [0.0, np.nan]], dtype=np.float32))
    # the failed calls changed nothing: the budget is intact
    assert env.step(np.zeros(2, np.float32))[0][8] == pytest.approx(31 / 32)


def test_out_of_range_action_is_clipped_and_flagged():
    env = BeadColumnEnv(**FAST, model="linear")
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([5.0, -3.0], dtype=np.float32))
    assert info["action_clipped"] is True
    assert obs[0] == 1.0 and obs[1] == -1.0
    assert info["gamma"] == pytest.approx(3.0, rel=1e-12)  # Gmax
    assert info["omega"] == pytest.approx(30.0, rel=1e-12)  # wmin of FAST
    _, _, _, _, info = env.step(np.array([1.0, -1.0], dtype=np.float32))
    assert info["action_clipped"] is False


def test_failed_simulation_ends_episode_cleanly():
    # a budget refusal inside simulate (tiny max_bead_steps) must not raise: the episode
    # terminates (not truncates) with the reason, a finite observation, and the cost of
    # the unused trials charged so that failing never pays
    env = BeadColumnEnv(**FAST, model="timedomain", sim_options={"max_bead_steps": 10})
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
    assert term is True and trunc is False
    assert "refused" in info["failure"] and "max_bead_steps" in info["failure"]
    assert info["model"] == "timedomain"
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert r == pytest.approx(-0.01 * 32) and "margin" not in info
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    # in the vector env the refusal ends only that sub-env's episode
    venv = BeadColumnVectorEnv(num_envs=2, **FAST, model="timedomain",
                               sim_options={"max_bead_steps": 2e5})
    venv.reset(seed=0, options={"column": Column.paper(20)})
    big = {"column": Column.paper(200)}  # ~N² more bead-steps: over the budget
    venv.reset(options={"column": big["column"], "reset_mask": np.array([False, True])})
    obs, _, term, trunc, info = venv.step(np.zeros((2, 2), np.float32))
    assert term.tolist() == [False, True] and not trunc.any()
    assert info["_failure"].tolist() == [False, True] and np.all(np.isfinite(obs))


def test_truncation_at_the_budget():
    # default budget 32: truncated (never terminated) exactly at trial 32
    env = gym.make(ENV_ID, **FAST, model="linear")
    env.reset(seed=0)
    for t, a in enumerate(_actions(5, 32), start=1):
        obs, _, term, trunc, info = env.step(a)
        assert term is False
        assert trunc is (t == 32)
    assert obs[8] == 0.0 and info["trials_left"] == 0


# ------------------------------------------------------------------ models, reward
def test_linear_and_continuum_margins_against_independent_oracles():
    # linear: the periodic orbit at small amplitude (collocation Newton on the nonlinear
    # equations, no linear solve shared with the env) has margin 1 - Gamma |W_N| + O(eps²),
    # eps = the contacts' strain swing (<= 0.03 at Gamma = 0.01 here): 2e-3 covers the
    # Hertz curvature (3/16) eps² g ~ 2e-4 with room, and a wrong response (a factor,
    # a missed resonance) would be off by > 1e-2
    env = BeadColumnEnv(column=SMALL, model="linear", gamma_range=(0.01, 0.02),
                        omega_range=(30.0, 400.0))
    env.reset(seed=0)
    for u1 in (-0.9, -0.3, 0.0, 0.4, 0.9):
        info = env.step(np.array([-1.0, u1], dtype=np.float32))[4]
        orbit = periodic_orbit(SMALL, Drive.from_froude(info["gamma"], info["omega"]))
        assert orbit.found and info["model"] == "linear"
        assert info["margin"] == pytest.approx(orbit.margin_force, abs=2e-3)
    # continuum: its low-frequency Taylor form R^{-1} = 1 - (2/5) T w² + O(w^4)
    # (analysis.theory.taylor_inverse_response, a different formula) at w0 = 2 rad/s, where
    # the O(w^4) term is ~1e-6 of R^{-1}
    from analysis.theory import taylor_inverse_response

    env = BeadColumnEnv(column=SMALL, model="continuum", omega_range=(2.0, 2.0))
    env.reset(seed=0)
    info = env.step(np.array([0.3, 0.0], dtype=np.float32))[4]
    rinv = float(taylor_inverse_response(SMALL, 2.0))
    assert info["margin"] == pytest.approx(1 - info["gamma"] / rinv, abs=1e-5)
    assert info["separated"] is (info["gamma"] >= rinv)


def test_linear_margin_is_the_small_amplitude_limit_of_the_simulated_one():
    # with the default force criterion the margins mean the same under every model: at
    # Gamma = 0.05 (contacts swing by a few percent) the simulated margin equals
    # 1 - Gamma |W_N| to ~0.5 % (the remaining difference is the Hertz nonlinearity)
    u0 = 2 * math.log(0.05 / 0.05) / math.log(3.0 / 0.05) - 1  # Gamma = Gmin
    lin, sim = BeadColumnEnv(**FAST, model="linear"), BeadColumnEnv(**FAST, model="timedomain")
    lin.reset(seed=0)
    sim.reset(seed=0)
    for u1 in (-0.8, 0.0, 0.6):
        a = np.array([u0, u1], dtype=np.float32)
        m_lin = lin.step(a)[4]["margin"]
        m_sim = sim.step(a)[4]["margin"]
        assert abs(m_sim - m_lin) < 5e-3


def test_auto_is_the_model_tables_rule():
    # model="auto" is shakenv.models.AutoModel: the env's answer is the one AutoModel gives
    env = BeadColumnEnv(**FAST, model="auto")
    env.reset(seed=0)
    auto = AutoModel()
    for a in _actions(7, 4):
        info = env.step(a)[4]
        ans = auto.evaluate(SMALL, Drive.from_froude(info["gamma"], info["omega"]))
        assert info["model"] == ans.model and info["margin"] == ans.margin


# ------------------------------------------------------------------ the default model
CURVE_COL = Column(n_beads=20, length=0.3, kappa=1e5, beta=10.0)  # sharpest default resonance


@pytest.mark.parametrize("column, omegas", [
    (SMALL, (60.0, 95.0, 118.0, 121.0, 126.0, 150.0, 210.0)),
    pytest.param(CURVE_COL, (300.0, 318.0, 322.0, 325.0, 328.0, 340.0),
                 marks=pytest.mark.slow),  # its failed nodes send drives to the time domain
], ids=["paper20", "beta10"])
def test_curve_verdicts_are_the_periodic_models(column, omegas):
    # oracle: the periodic model's onset at each w0 solved directly (onset_orbit, no
    # cache) at the nodes' rtol 1e-3: at the beta = 10 resonance the orbits fold and the
    # onset found depends on the path (two converged onsets 4 % apart near 322 rad/s), so
    # only the same solve is the periodic model's answer. Drives at Gamma_c (1 +- s) for
    # s = 0.3 %, 1 %, 5 %: the
    # env's verdict must be the oracle's wherever its error band claims to decide, and its
    # Gamma_c (from margin = 1 - Gamma / Gamma_c) must lie within the stated error of the
    # oracle's (the band is an estimate: this is its check). Near the sharp resonance the
    # band is wide and the drives go to the onset at their own w0: also checked.
    env = BeadColumnEnv(column=column, omega_range=(50.0, 400.0), gamma_range=(1e-3, 3.0))
    env.reset(seed=0)
    space = DriveSpace.of(env)
    decided = 0
    for w in omegas:
        on = onset_orbit(column, w, rtol=1e-3)
        if not on.converged:
            continue
        for s in (-0.05, -0.01, -0.003, 0.003, 0.01, 0.05):
            g = on.gamma * (1 + s)
            env.reset(seed=0)
            info = env.step(space.action(g, w))[4]
            if info["model"] == "timedomain":
                continue
            decided += 1  # by the curve, the onset at this w0 or the orbit at the drive
            # the oracle at the env's own w0 (the float32 action moves it by ~1e-7: at the
            # fold that alone can select the other onset, 4 % away)
            ref = on if info["omega"] == w else onset_orbit(column, info["omega"], rtol=1e-3)
            assert info["separated"] is (info["gamma"] >= ref.gamma), (w, s, info["model"])
            if info["margin_kind"] != "onset":  # the orbit at the drive answered
                continue
            gc = info["gamma"] / (1 - info["margin"])
            err = info["margin_error"] * gc / info["gamma"]
            assert abs(math.log(gc / ref.gamma)) <= err + 2e-6, (w, s, gc, ref.gamma, err)
    assert decided >= 12


def test_curve_verdicts_at_uniform_random_drives_are_the_periodic_models():
    # oracle: PeriodicModel.evaluate at each drive on its own (the orbit at the drive, or
    # the onset at its w0 beyond the orbit's existence), where it converged; the verdict
    # is a sign, so no tolerance: a drive within either side's error would be excluded,
    # and none of these 40 is
    env = BeadColumnEnv(column=SMALL, omega_range=(80.0, 200.0))
    env.reset(seed=0)
    ref = PeriodicModel(rtol=1e-3)
    compared = 0
    for a in _actions(11, 40):
        info = env.step(a)[4]
        ans = ref.evaluate(SMALL, Drive.from_froude(info["gamma"], info["omega"]))
        if ans.converged:
            compared += 1
            assert info["separated"] is ans.separated, (info, ans.message)
        if info["trials_left"] == 0:
            env.reset(seed=0)
    assert compared >= 30


def test_curve_nodes_over_their_budget_fail_and_the_fallback_answers():
    # node_budget caps each node's onset search (flops of block elimination); a node
    # over it is a failed node, never an interpolated answer
    from shakenv.models import get_model

    model = get_model("curve", node_budget=1e6)  # less than one elimination at N = 20
    drive = Drive.from_froude(0.05, 120.0)  # far below onset: the orbit decides at once
    ans = model.evaluate(SMALL, drive)
    assert ans.model != "curve" and ans.converged and not ans.separated
    nodes = model.curve(SMALL).nodes
    assert nodes and not any(n.ok for n in nodes)
    assert all("budget_flops" in n.message for n in nodes)
    with pytest.raises(ValueError, match="node_budget"):
        get_model("curve", node_budget=0.0)


def test_episode_memory_is_the_tightest_bracket():
    env = BeadColumnEnv(**FAST, model="linear")
    obs, _ = env.reset(seed=0)
    assert obs[6] == 2.0 and obs[9] == -2.0  # nothing yet
    seps, holds = [], []
    for a in _actions(9, 12):
        obs, _, _, _, info = env.step(a)
        (seps if info["separated"] else holds).append((info["gamma"], a))
        if seps:
            g, a_best = min(seps, key=lambda t: t[0])
            assert obs[6] == pytest.approx(a_best[0]) and obs[7] == pytest.approx(a_best[1])
            assert info["best_gamma"] == g
        if holds:
            g, a_hold = max(holds, key=lambda t: t[0])
            assert obs[9] == pytest.approx(a_hold[0]) and obs[10] == pytest.approx(a_hold[1])
            assert info["hold_gamma"] == g
    assert seps and holds


def test_default_box_contains_the_default_columns_minima():
    # issue 12 item 3 on a sample: the continuum minimum min_w R^{-1} (closed form, the
    # cheapest exact one) of 300 default draws lies inside the default drive box (10^4
    # draws: tooling/bench_env.py's box_coverage, 0 outside); and a factor 1.6 below it
    # still (the lowest Gamma_c / Gamma_lin measured at the sharpest default resonance is
    # 0.62), so the onset's own minimum is inside too
    from analysis.theory import response_minimum

    env = BeadColumnEnv(**LIN)
    rng = np.random.default_rng(1)
    dist = ColumnDistribution()
    for _ in range(300):
        m = response_minimum(dist.sample(rng))
        assert env.gamma_range[0] * 1.6 < m.value < env.gamma_range[1]
        assert env.omega_range[0] < m.omega < env.omega_range[1]


def test_return_telescopes_to_log_of_best_gamma():
    # sum of rewards = ln(Gmax / best Gamma) - c budget, term by term as in info
    env = BeadColumnEnv(**FAST, model="linear", budget=20)
    env.reset(seed=0)
    total, best = 0.0, math.inf
    for a in _actions(8, 20):
        _, r, _, _, info = env.step(a)
        total += r
        assert r == pytest.approx(info["reward_improvement"] + info["reward_trial_cost"]
                                  + info["reward_failure"], abs=1e-15)
        if info["separated"]:
            best = min(best, info["gamma"])
        assert info["best_gamma"] == best
    assert best < math.inf  # the test's random actions do find separation
    assert total == pytest.approx(math.log(3.0 / best) - 0.01 * 20, abs=1e-12)


def test_reset_options_column_and_distribution_ranges():
    env = BeadColumnEnv(column_distribution=ColumnDistribution(n_beads=(15, 25)))
    for s in range(5):
        _, info = env.reset(seed=s)
        assert 15 <= info["n_beads"] <= 25 and 10 <= info["beta"] <= 1000
    col = Column.paper(12)
    obs, info = env.reset(seed=0, options={"column": col})
    assert info["n_beads"] == 12 and env.active_column == col
    with pytest.raises(ValueError):
        BeadColumnEnv(column=SMALL, column_distribution=True)


# ------------------------------------------------------------------ rendering
def test_render_rgb_array_returns_an_image_and_only_then_records():
    env = BeadColumnEnv(**FAST, **LIN, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.6, -0.3], dtype=np.float32))
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert img.std() > 0  # something was drawn
    assert env.last_trial.record is not None
    quiet = BeadColumnEnv(**FAST, **LIN)
    quiet.reset(seed=0)
    quiet.step(np.array([0.6, -0.3], dtype=np.float32))
    assert quiet.last_trial.record is None  # nothing recorded unless a render mode is set


def test_env_modules_import_without_stable_baselines3():
    # stable-baselines3 is an optional extra: the env and the vector env must not import
    # it (nor torch) until the SB3 adapter is asked for
    import subprocess
    import sys

    code = ("import sys, shakenv.env, shakenv.vector_env; "
            "print(any(m in sys.modules for m in ('stable_baselines3', 'torch')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_column_pool_is_a_fixed_finite_set_and_held_out_columns_avoid_it():
    from agents.env_kwargs import validation_columns

    dist = ColumnDistribution(pool=3, pool_seed=5)
    pool = dist.pool_columns()
    assert len(pool) == 3 and pool == ColumnDistribution(pool=3, pool_seed=5).pool_columns()
    rng = np.random.default_rng(0)
    draws = [dist.sample(rng) for _ in range(30)]
    assert set(draws) == set(pool)  # every draw is a pool column, each one drawn
    # the pool's columns are the continuous distribution's first draws with its seed
    rng = np.random.default_rng(5)
    assert pool == [dist.continuous().sample(rng) for _ in range(3)]
    held = validation_columns({"column_distribution": dist}, 4)
    assert not set(held) & set(pool)
    with pytest.raises(ValueError, match="pool"):
        ColumnDistribution(pool=0)
