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
from shakenv import Column, Drive, linear_response, simulate
from shakenv.env import ENV_ID, BeadColumnEnv, ColumnDistribution, register_envs
from shakenv.env.vector import BeadColumnVectorEnv, make_sb3_vec_env
from shakenv.models.continuum import inverse_response

matplotlib.use("Agg")

SMALL = Column.paper(20)
FAST = {"column": SMALL, "omega_range": (30.0, 500.0)}
# a distribution of small columns: the seeded draw is part of every rollout
FAST_DIST = {"column_distribution": {"n_beads": (10, 30)}, "omega_range": (30.0, 500.0)}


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
@pytest.mark.parametrize("kwargs", [FAST, FAST_DIST], ids=["fixed", "distribution"])
def test_gymnasium_check_env_without_warnings(kwargs):
    # Gymnasium's checker, every warning an error: spaces, seeding, determinism of a step
    # (infos compared exactly, hence timing=False: wall times never repeat), fresh
    # return objects, and the declared render modes through the spec (Agg backend).
    env = gym.make(ENV_ID, timing=False, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.utils.env_checker.check_env(env.unwrapped)


def test_sb3_check_env_without_warnings():
    # stable-baselines3's checker (spaces it supports, NaN/inf over 10 steps), warnings
    # as errors. Its render check is skipped as SB3 itself does by default.
    from stable_baselines3.common.env_checker import check_env

    env = BeadColumnEnv(**FAST_DIST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True, skip_render_check=True)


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
    assert envs.observation_space.shape == (2, 13)


# ------------------------------------------------------------------ determinism, pickling
def test_same_seed_same_rollout():
    # exact equality: all randomness (the column draw) comes from np_random, the
    # simulator is deterministic
    acts = _actions(0, 6)
    obs_a, rew_a = _rollout(BeadColumnEnv(**FAST_DIST), 123, acts)
    obs_b, rew_b = _rollout(BeadColumnEnv(**FAST_DIST), 123, acts)
    assert all(np.array_equal(a, b) for a, b in zip(obs_a, obs_b, strict=True))
    assert rew_a == rew_b
    # and the seed matters: another seed draws another column (descriptors differ)
    obs_c, _ = _rollout(BeadColumnEnv(**FAST_DIST), 124, acts[:1])
    assert not np.array_equal(obs_a[0][9:], obs_c[0][9:])


def test_pickle_round_trip_continues_identically():
    # an env pickled mid-episode (state, best so far, RNG) continues exactly as the original
    env = gym.make(ENV_ID, **FAST_DIST)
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

    fn = functools.partial(gym.make, "shakenv.env:" + ENV_ID, **FAST)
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
        ref, _ = _rollout(BeadColumnEnv(**FAST), 11 + i, acts[:, i])
        for t, o in enumerate(ref):
            assert np.array_equal(o, obs[t][i])


# ------------------------------------------------------------------ vector envs
def test_vector_env_reproduces_single_env_across_autoreset():
    # sub-env i of the batched vector env == a single env reset with seed + i, including
    # NEXT_STEP autoreset (the step after the end resets: reward 0, action ignored) and the
    # next episode's column draw from the sub-env's own RNG
    kw = {**FAST_DIST, "budget": 3}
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
    env = BeadColumnEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    venv = BeadColumnVectorEnv(num_envs=2, **FAST)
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
    env = BeadColumnEnv(**FAST, sim_options={"max_bead_steps": 10})
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
    assert term is True and trunc is False
    assert "refused" in info["failure"] and "max_bead_steps" in info["failure"]
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert r == pytest.approx(-0.01 * 32) and "margin" not in info
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    # in the vector env the refusal ends only that sub-env's episode
    venv = BeadColumnVectorEnv(num_envs=2, **FAST, sim_options={"max_bead_steps": 2e5})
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
def test_linear_and_continuum_models_answer_from_the_library():
    # the env's linear answer is linear_response's, the continuum one the theory's R^{-1}
    for model, resp_fn in (("linear", lambda w: abs(linear_response(SMALL, w))),
                           ("continuum", lambda w: 1.0 / inverse_response(SMALL, w))):
        env = BeadColumnEnv(**FAST, model=model)
        env.reset(seed=0)
        for a in _actions(6, 8):
            _, _, _, _, info = env.step(a)
            resp = resp_fn(info["omega"])
            assert info["model"] == model and info["response"] == pytest.approx(resp, 1e-12)
            assert info["margin"] == pytest.approx(1 - info["gamma"] * resp, 1e-12)
            assert info["separated"] is bool(info["gamma"] * resp >= 1)


def test_linear_margin_is_the_small_amplitude_limit_of_the_simulated_one():
    # with the default force criterion the margins mean the same under every model: at
    # Gamma = 0.05 (contacts swing by a few percent) the simulated margin equals
    # 1 - Gamma |W_N| to ~0.5 % (the remaining difference is the Hertz nonlinearity)
    u0 = 2 * math.log(0.05 / 0.05) / math.log(3.0 / 0.05) - 1  # Gamma = Gmin
    lin, sim = BeadColumnEnv(**FAST, model="linear"), BeadColumnEnv(**FAST)
    lin.reset(seed=0)
    sim.reset(seed=0)
    for u1 in (-0.8, 0.0, 0.6):
        a = np.array([u0, u1], dtype=np.float32)
        m_lin = lin.step(a)[4]["margin"]
        m_sim = sim.step(a)[4]["margin"]
        assert abs(m_sim - m_lin) < 5e-3


def test_auto_answers_far_from_threshold_linearly_and_near_it_by_simulation():
    env = BeadColumnEnv(**FAST, model="auto")
    env.reset(seed=0)
    seen = set()
    for a in _actions(7, 12):
        _, _, _, _, info = env.step(a)
        seen.add(info["model"])
        ratio = info["gamma"] * abs(linear_response(SMALL, info["omega"]))
        lo, hi = env.auto_band
        assert info["model"] == ("nonlinear" if lo <= ratio <= hi else "linear")
    assert len(seen) == 2  # the random drives exercised both branches
    # near threshold the answer is exactly simulate's
    omega = 120.0
    gamma = 1.0 / abs(linear_response(SMALL, omega))
    res = simulate(SMALL, Drive.from_froude(gamma, omega), criterion="force")
    env.reset(seed=0)
    lg, lw = np.log([0.05, 3.0]), np.log([30.0, 500.0])
    a = np.array([2 * (math.log(gamma) - lg[0]) / (lg[1] - lg[0]) - 1,
                  2 * (math.log(omega) - lw[0]) / (lw[1] - lw[0]) - 1])
    info = env.step(a)[4]
    assert info["model"] == "nonlinear"
    assert info["margin"] == pytest.approx(res.margin, rel=1e-6, abs=1e-9)


def test_auto_band_verdicts_agree_with_the_simulator_at_a_sharp_resonance():
    # the auto rule's claim: just outside the band the linear verdict is the simulator's.
    # Hardest case of the default distribution: beta = 10 (its lower end), where the
    # Hertz softening detunes the resonance and Gamma_c / Gamma_lin spans ~0.62..2.7
    col = Column(n_beads=20, length=0.3, kappa=1e5, beta=10.0)
    lo, hi = BeadColumnEnv().auto_band
    oms = np.geomspace(300.0, 350.0, 400)
    w_peak = oms[np.argmax(np.abs(linear_response(col, oms)))]
    for f in (0.98, 1.0, 1.005, 1.01, 1.03):
        omega = w_peak * f
        g_lin = 1.0 / abs(linear_response(col, omega))
        for gamma, expected in ((lo * g_lin * 0.99, False), (hi * g_lin * 1.01, True)):
            res = simulate(col, Drive.from_froude(gamma, omega), criterion="force")
            assert res.stable and res.separated is expected, (f, gamma / g_lin, res.margin)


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
    env = BeadColumnEnv(**FAST, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.6, -0.3], dtype=np.float32))
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert img.std() > 0  # something was drawn
    assert env._last.record is not None
    quiet = BeadColumnEnv(**FAST)
    quiet.reset(seed=0)
    quiet.step(np.array([0.6, -0.3], dtype=np.float32))
    assert quiet._last.record is None  # nothing recorded unless a render mode is set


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
