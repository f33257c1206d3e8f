"""Agents: the baselines, the stable-baselines3 pipeline and the ``evaluate`` command.

Oracles: the discrete linear model, whose threshold 1 / |W_N| is known exactly
(``analysis.critical.linear_threshold``), for the baselines' answers (an env with
model="linear" answers every trial without a simulation); the env itself for the records
(every trial in a record is a step the env answered); the determinism of seeded runs.
The stable-baselines3 smoke test trains a few hundred timesteps (no learning is
expected of it), saves, resumes, loads and evaluates through ``agents.cli.main``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from agents.baselines import (
    DriveSpace,
    EpisodeRecord,
    RandomAgent,
    ScanAgent,
    ScriptedAgent,
    column_from_info,
    make_baseline,
    scan_allocation,
)
from analysis.critical import linear_threshold
from shakenv import Column, ColumnDistribution
from shakenv.env import BeadColumnEnv

PAPER = Column.paper()


def _linear_minimum(col: Column, omega_range=(5.0, 500.0), floor=0.05) -> float:
    """min over w0 of the linear threshold on the env's range, floored (the oracle)."""
    om = np.geomspace(*omega_range, 4001)
    lt = linear_threshold(col, om)
    i = int(np.argmin(lt))
    lo, hi = om[max(i - 1, 0)], om[min(i + 1, om.size - 1)]
    r = minimize_scalar(lambda x: linear_threshold(col, math.exp(x)),
                        bounds=(math.log(lo), math.log(hi)), method="bounded",
                        options={"xatol": 1e-9})
    return max(min(float(r.fun), float(lt[i])), floor)


@pytest.fixture(scope="module")
def linear_env():
    # the box these tests' arithmetic assumes (the pre-issue-12 default)
    return BeadColumnEnv(model="linear", gamma_range=(0.05, 3.0), omega_range=(5.0, 500.0))


@pytest.mark.parametrize("name", ["random", "scan", "scripted", "bayesopt"])
@pytest.mark.parametrize("col", [PAPER, ColumnDistribution().sample(np.random.default_rng(3))],
                         ids=["paper", "drawn"])
def test_baseline_episode_is_complete_and_consistent(linear_env, name, col):
    agent = make_baseline(name)
    rec = agent.run(linear_env, seed=1, column=col)
    assert isinstance(rec, EpisodeRecord) and rec.agent == name and rec.column == col
    assert rec.n_trials == len(rec.trials) <= rec.budget == 32
    assert math.isfinite(rec.best_gamma) and rec.success
    seps = [t for t in rec.trials if t.separated]
    assert rec.best_gamma == min(t.gamma for t in seps)
    assert rec.best_omega == next(t.omega for t in seps if t.gamma == rec.best_gamma)
    # every verdict is the linear model's: separated iff Gamma >= 1 / |W_N|
    for t in rec.trials:
        assert t.separated == (t.gamma * (1 / linear_threshold(col, t.omega)) >= 1.0)
    # the improvements are the trials that lowered the best
    best, impr = math.inf, []
    for i, t in enumerate(rec.trials, start=1):
        if t.separated and t.gamma < best:
            best, impr = t.gamma, [*impr, i]
    assert list(rec.improvements) == impr
    # the return telescopes: ln(Gmax / best) - c n_trials (trial_cost 0.01)
    assert rec.episode_return == pytest.approx(math.log(3.0 / rec.best_gamma)
                                               - 0.01 * rec.n_trials, abs=1e-9)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.best_gamma = 0.0  # type: ignore[misc]
    json.dumps(rec.to_dict())


def test_random_agent_uses_its_own_seeded_generator(linear_env):
    a = RandomAgent().run(linear_env, seed=7, column=PAPER)
    b = RandomAgent().run(linear_env, seed=7, column=PAPER)
    c = RandomAgent().run(linear_env, seed=8, column=PAPER)
    assert a.trials == b.trials and a.trials != c.trials
    space = DriveSpace.of(linear_env)
    expect = np.random.default_rng(7).uniform(-1, 1, (32, 2))
    got = np.array([space.action(t.gamma, t.omega) for t in a.trials])
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)  # log/exp round trip


def test_scan_is_a_bisection_per_frequency(linear_env):
    assert scan_allocation(32) == (4, 8)
    assert scan_allocation(8) == (2, 4)
    assert scan_allocation(33) == (4, 8)  # one trial left for the best frequency
    rec = ScanAgent().run(linear_env, seed=0, column=PAPER)
    omegas = sorted({t.omega for t in rec.trials})
    assert len(omegas) == 4 and rec.n_trials == 32
    # the centres of four equal log-bins of 5..500 rad/s
    np.testing.assert_allclose(omegas, 5.0 * 100.0 ** ((np.arange(4) + 0.5) / 4), rtol=1e-12)
    for w in omegas:
        ts = [t for t in rec.trials if t.omega == w]
        lo = max([0.05] + [t.gamma for t in ts if not t.separated])
        hi = min([3.0] + [t.gamma for t in ts if t.separated])
        # eight halvings of log(3 / 0.05) and the bracket holds the exact threshold
        assert math.log(hi / lo) == pytest.approx(math.log(60.0) / 2**8, rel=1e-9)
        assert lo <= linear_threshold(PAPER, w) <= hi


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scripted_finds_the_linear_minimum(linear_env, seed):
    """With exact linear margins the theory-guided search must land on the optimum: within
    1 % (its last bracket is 0.2 % wide, it aims 0.5 % above its estimate; the golden
    search leaves ~0.5 % in w0, a second-order error in Gamma)."""
    col = PAPER if seed == 0 else ColumnDistribution().sample(np.random.default_rng(seed))
    rec = ScriptedAgent().run(linear_env, seed=0, column=col)
    opt = _linear_minimum(col)
    assert opt * (1 - 1e-9) <= rec.best_gamma <= 1.01 * opt


def test_scripted_beats_random_and_scan_on_the_paper_column(linear_env):
    best = {n: make_baseline(n).run(linear_env, seed=0, column=PAPER).best_gamma
            for n in ("random", "scan", "scripted")}
    assert best["scripted"] < best["scan"] and best["scripted"] < best["random"]


def test_baseline_on_the_default_model_small_column():
    """One episode on the default "curve" model (N = 12: each onset takes milliseconds)."""
    env = BeadColumnEnv(column=Column.paper(12), budget=12, omega_range=(30.0, 500.0))
    rec = ScriptedAgent().run(env, seed=0)
    assert rec.n_trials <= 12 and math.isfinite(rec.best_gamma)
    assert {t.model for t in rec.trials} <= {"curve", "periodic", "timedomain"}
    assert any(t.model == "curve" for t in rec.trials)


def test_bayesopt_is_seeded_and_beats_random_on_the_paper_column(linear_env):
    # TPE after 8 random trials: reproducible for a seed, and (the point of a model-based
    # search) lower best Gamma than uniform random search in most of 6 episodes, against
    # the linear model's verdicts
    bo, rnd = make_baseline("bayesopt"), make_baseline("random")
    a = bo.run(linear_env, seed=3, column=PAPER)
    b = bo.run(linear_env, seed=3, column=PAPER)
    assert [t.gamma for t in a.trials] == [t.gamma for t in b.trials]
    wins = sum(bo.run(linear_env, seed=s, column=PAPER).best_gamma
               < rnd.run(linear_env, seed=s, column=PAPER).best_gamma for s in range(6))
    assert wins >= 4


def test_make_baseline_rejects_unknown():
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("oracle")


# --------------------------------------------------------------------------- SB3
# `make test` installs the rl extra, so these run in CI; the skip only serves a minimal
# install (`pip install -e .[dev]`) where stable-baselines3 is absent by choice.
needs_sb3 = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                               reason="stable-baselines3 (the rl extra) is not installed")


@needs_sb3
def test_hyperparams_are_typed_and_checked(tmp_path):
    import torch

    from agents.sb3_agents import load_hyperparams, parse_policy_kwargs

    hp = load_hyperparams("ppo")
    assert hp.policy == "MlpPolicy" and isinstance(hp.algo_kwargs["n_steps"], int)
    assert isinstance(hp.algo_kwargs["learning_rate"], float) and hp.normalize == {
        "gamma": hp.algo_kwargs["gamma"]}
    assert hp.policy_kwargs["activation_fn"] is torch.nn.Tanh
    sac = load_hyperparams("sac")
    assert sac.normalize["norm_reward"] is False and sac.algo_kwargs["ent_coef"] == "auto"
    assert isinstance(sac.n_timesteps, int)  # !!float 2e4 in the YAML
    bad = tmp_path / "bad.yml"
    bad.write_text("shakenv/BeadColumn-v0:\n  n_step: 64\n")
    with pytest.raises(ValueError, match="n_step"):
        load_hyperparams("ppo", bad)
    bad.write_text("shakenv/BeadColumn-v0:\n  n_steps: 6.5\n")
    with pytest.raises(ValueError, match="n_steps must be an integer"):
        load_hyperparams("ppo", bad)
    bad.write_text("shakenv/BeadColumn-v0:\n  learning_rate: lin_1e-3\n")
    lr = load_hyperparams("ppo", bad).algo_kwargs["learning_rate"]
    assert lr(1.0) == 1e-3 and lr(0.5) == 5e-4
    with pytest.raises(ValueError, match="cannot read"):
        parse_policy_kwargs("__import__('os').system('true')")
    assert parse_policy_kwargs("dict(net_arch=[8, 8], log_std_init=-1)") == {
        "net_arch": [8, 8], "log_std_init": -1}


TINY_PPO = """shakenv/BeadColumn-v0:
  n_timesteps: 256
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  n_steps: 64
  batch_size: 64
  n_epochs: 2
  policy_kwargs: "dict(net_arch=[16, 16])"
"""
# the linear model answers without simulating; a short omega range, a small budget
TINY_ENV = {"model": "linear", "budget": 8, "omega_range": [60.0, 300.0]}


@needs_sb3
def test_tiny_ppo_trains_saves_resumes_loads_and_evaluates(tmp_path, capsys):
    from agents.sb3_agents import SB3Agent
    from shakenv_cli.main import main

    hp = tmp_path / "ppo.yml"
    hp.write_text(TINY_PPO)
    out = tmp_path / "ppo"
    common = ["train", "--algo", "ppo", "--hyperparams", str(hp), "--env-kwargs",
              json.dumps(TINY_ENV), "--out", str(out), "--eval-freq", "128",
              "--eval-columns", "1", "--checkpoint-freq", "128", "--no-progress",
              "--seed", "3"]
    assert main([*common, "--timesteps", "256"]) == 0
    for f in ("model.zip", "vecnormalize.pkl", "train_config.json", "best/best_model.zip",
              "best/vecnormalize.pkl", "checkpoints/rl_model_256_steps.zip",
              "checkpoints/rl_model_vecnormalize_256_steps.pkl", "eval/evaluations.npz"):
        assert (out / f).is_file(), f
    cfg = json.loads((out / "train_config.json").read_text())
    assert cfg["num_timesteps"] == 256 and cfg["env_kwargs"]["model"] == "linear"
    assert cfg["validation_column_seed"] == 10_000
    first = np.load(out / "eval" / "evaluations.npz")["timesteps"].tolist()
    # a second run into the same folder without --resume is refused (before: it mixed its
    # model with the first run's checkpoints, which a later --resume then picked)
    capsys.readouterr()
    assert main([*common, "--timesteps", "128"]) == 2
    assert "already holds a training run" in capsys.readouterr().err
    # resume: continues counting from the latest save (PPO collects 2 x 64 per rollout)
    assert main([*common, "--timesteps", "384", "--resume"]) == 0
    cfg = json.loads((out / "train_config.json").read_text())
    assert cfg["num_timesteps"] == 384 and len(cfg["runs"]) == 2
    assert cfg["runs"][1]["timesteps_from"] == 256 and cfg["runs"][1]["resumed_from"]
    # ... and extends the evaluations (before: the file held the resumed run's only)
    ts = np.load(out / "eval" / "evaluations.npz")["timesteps"].tolist()
    assert ts[:len(first)] == first and len(ts) > len(first) and ts[-1] == 384
    # the saved model is an agent; its observations go through the saved statistics
    agent = SB3Agent(out)
    env = BeadColumnEnv(**{**TINY_ENV, "omega_range": (60.0, 300.0)})
    rec = agent.run(env, seed=0, column=PAPER)
    assert rec.n_trials == 8 and rec.agent == "ppo"
    obs, _ = env.reset(seed=0)
    assert not np.allclose(agent.normalize(obs), obs)
    with pytest.raises(ValueError, match="budget"):
        agent.run(BeadColumnEnv(model="linear", budget=9, omega_range=(60.0, 300.0)))
    # one command evaluates it (tiny simulated-minimum grid: two frequencies)
    capsys.readouterr()
    rc = main(["evaluate", "--agent", str(out), "random", "--episodes", "1",
               "--columns", "paper", "--env-kwargs", json.dumps(TINY_ENV),
               "--out", str(tmp_path / "eval"), "--cache-dir", str(tmp_path / "cache"),
               "--grid-dense", "2", "--grid-coarse", "0", "--grid-second", "0",
               "--no-refine", "--no-figure", "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "| ppo | paper | 1 |" in text and "| random | paper | 1 |" in text
    assert (tmp_path / "eval" / "leaderboard.md").is_file()


def _assert_within_reach(rec, env, column, residual):
    """Every trial of a residual policy's episode lies within ``residual`` (action units,
    + rounding) of the theory's point: the mapping ``SB3Agent`` applies."""
    from agents.prior import prior_features

    space = DriveSpace.of(env)
    prior = prior_features("theory", column, space)
    for t in rec.trials:
        assert np.all(np.abs(space.action(t.gamma, t.omega) - prior) <= residual + 1e-6)


@needs_sb3
def test_prior_observation_appends_each_episodes_theory_minimum():
    """``PriorObservation`` on the batched env: entries 15-16 are the theory's minimum
    (oracle: ``response_minimum`` mapped by the env's action map, computed here), of the
    column each sub-env plays, the ended episode's in ``terminal_observation``."""
    from agents.sb3.prior import PriorObservation
    from analysis.theory import response_minimum
    from shakenv.env.vector import make_sb3_vec_env

    kw = {"model": "linear", "budget": 3, "column_distribution": True}
    base = make_sb3_vec_env(2, **kw)
    venv = PriorObservation(base, "theory")
    assert venv.observation_space.shape == (base.observation_space.shape[0] + 2,)
    space = DriveSpace.of(base.envs[0])

    def expected(col):
        m = response_minimum(col)
        return space.action(m.value, m.omega).astype(np.float32)

    venv.seed(5)
    obs = venv.reset()
    cols = [e.active_column for e in base.envs]
    assert cols[0] != cols[1]
    for i in range(2):
        np.testing.assert_array_equal(obs[i, -2:], expected(cols[i]))
        assert venv.observation_space.contains(obs[i])
    for step in range(3):  # the budget: the third step ends both episodes
        obs, _, dones, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert dones.all() == (step == 2)
    new = [e.active_column for e in base.envs]
    assert new != cols
    for i in range(2):
        np.testing.assert_array_equal(infos[i]["terminal_observation"][-2:],
                                      expected(cols[i]))
        np.testing.assert_array_equal(obs[i, -2:], expected(new[i]))
    with pytest.raises(ValueError, match="prior must be None or one of"):
        PriorObservation(base, "oracle")


@needs_sb3
def test_residual_actions_are_offsets_from_the_prior():
    """``residual=s``: a zero action plays the theory's minimum drive itself (oracle:
    ``response_minimum``; float32 actions, so rtol 1e-5 in Gamma and w0), an action b
    plays clip(prior + s b); bad scales and a residual without a prior are refused."""
    from agents.prior import residual_action
    from agents.sb3.prior import PriorObservation, with_prior
    from analysis.theory import response_minimum
    from shakenv.env.vector import make_sb3_vec_env

    base = make_sb3_vec_env(2, model="linear", budget=4, column_distribution=True)
    venv = PriorObservation(base, "theory", residual=0.25)
    venv.seed(7)
    obs = venv.reset()
    cols = [e.active_column for e in base.envs]
    _, _, _, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
    for col, info in zip(cols, infos, strict=True):
        m = response_minimum(col)
        assert info["gamma"] == pytest.approx(m.value, rel=1e-5)
        assert info["omega"] == pytest.approx(m.omega, rel=1e-5)
    b = np.array([[1.0, -1.0], [-0.5, 0.5]], dtype=np.float32)
    _, _, _, infos = venv.step(b)
    space = DriveSpace.of(base.envs[0])
    for i, info in enumerate(infos):
        want = residual_action(obs[i, -2:], b[i], 0.25)
        np.testing.assert_allclose(space.action(info["gamma"], info["omega"]), want,
                                   atol=1e-6)
    assert residual_action(np.array([0.9, -0.9]), np.array([1.0, -1.0]), 0.25).tolist() \
        == [1.0, -1.0]  # clipped into the box
    with pytest.raises(ValueError, match="residual must be in"):
        PriorObservation(base, "theory", residual=0.0)
    with pytest.raises(ValueError, match="need a prior"):
        with_prior(base, None, residual=0.25)


@needs_sb3
def test_tiny_ppo_with_prior_trains_and_plays_with_it(tmp_path):
    """A policy trained with ``--prior theory`` records it, resumes with it, refuses
    another, and as an agent sees the same 17 entries it was trained on."""
    from agents.sb3.training import train
    from agents.sb3_agents import SB3Agent

    hp = tmp_path / "ppo.yml"
    hp.write_text(TINY_PPO)
    out = tmp_path / "ppo"
    common = {"out_dir": out, "env_kwargs": dict(TINY_ENV), "hyperparams": hp,
              "eval_freq": 128, "eval_columns": 1, "checkpoint_freq": 128,
              "progress": False, "seed": 2}
    train("ppo", timesteps=128, prior="theory", residual=0.25, **common)
    cfg = json.loads((out / "train_config.json").read_text())
    assert cfg["prior"] == "theory" and cfg["residual"] == 0.25
    with pytest.raises(ValueError, match="trained with prior 'theory', not 'other'"):
        train("ppo", timesteps=256, resume=True, prior="other", **common)
    res = train("ppo", timesteps=256, resume=True, **common)  # keeps its prior
    assert res.config["prior"] == "theory" and res.config["residual"] == 0.25
    assert res.num_timesteps == 256
    agent = SB3Agent(out)
    assert agent.prior == "theory" and agent.residual == 0.25
    assert agent.model.observation_space.shape == (17,)
    env = BeadColumnEnv(**{**TINY_ENV, "omega_range": (60.0, 300.0)})
    rec = agent.run(env, seed=0, column=PAPER)
    assert rec.n_trials == 8
    # every trial lies within the residual's reach of the prior (the policy acts around it)
    _assert_within_reach(rec, env, PAPER, 0.25)


@needs_sb3
def test_shipped_policy_loads_and_plays_within_its_residual_reach():
    """``--agent pretrained``: the policy in agents/pretrained loads from the checkout
    (< 5 MB, issue 12), with the prior and residual actions its train_config.json names,
    and every trial of an episode lies within the residual's reach of the theory's point
    (the mapping ``SB3Agent`` applies; the linear-model env answers without simulating)."""
    from agents.evaluate import PRETRAINED_DIR, load_agent

    size = sum(p.stat().st_size for p in PRETRAINED_DIR.iterdir() if p.is_file())
    assert size < 5 * 2**20
    agent = load_agent("pretrained")
    assert agent.prior == "theory" and agent.residual is not None
    assert agent.model.observation_space.shape == (17,)
    env = BeadColumnEnv(model="linear")
    rec = agent.run(env, seed=0, column=PAPER)
    assert rec.n_trials == env.budget
    _assert_within_reach(rec, env, PAPER, agent.residual)


def test_evaluate_command_tiny(tmp_path, capsys):
    """``shakenv evaluate``: scripted, the paper's column, one episode, budget 6, model
    auto (near the threshold the simulator answers)."""
    from shakenv_cli.main import main

    rc = main(["evaluate", "--agent", "scripted", "--episodes", "1", "--columns", "paper",
               "--budget", "6", "--env-kwargs", '{"model": "auto", "omega_range": [60, 300]}',
               "--out", str(tmp_path / "ev"), "--cache-dir", str(tmp_path / "cache"),
               "--grid-dense", "3", "--grid-coarse", "0", "--grid-second", "0",
               "--no-refine", "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "| scripted | paper | 1 |" in text
    for f in ("leaderboard.md", "episodes.json", "agents_trials.png"):
        assert (tmp_path / "ev" / f).is_file()
    data = json.loads((tmp_path / "ev" / "episodes.json").read_text())
    ep = data["episodes"][0]
    assert ep["n_trials"] <= 6 and ep["score"]["ratio_simulated"] > 0
    assert list((tmp_path / "cache").glob("simulated_minimum_*.json"))


def test_wins_count_columns_strictly_below_every_baseline(tmp_path):
    """``Evaluation.wins``: per column the mean ratio over episodes, a win only when
    strictly below each of random, scan and bayesopt (hand-built scores: the oracle is
    the count by eye); the markdown lists it for non-baselines only."""
    from agents.evaluate import Evaluation
    from agents.score import EpisodeScore

    def sc(r):
        return EpisodeScore(best_gamma=r, success=True, ratio_simulated=r, ratio_theory=r,
                            trials_to_within=None, n_trials=1)

    ratios = {"mine": [[1.0, 1.2], [2.0], [1.5]],  # column means 1.1, 2.0, 1.5
              "random": [[1.3], [1.9], [3.0]], "scan": [[1.2], [2.5], [1.5]],
              "bayesopt": [[1.4], [2.2], [1.6]]}
    records = {(a, "randomized"): [(j, None, sc(r)) for j, rs in enumerate(cols) for r in rs]
               for a, cols in ratios.items()}
    ev = Evaluation(rows=[], records=records, minima={}, columns={"randomized": []})
    assert ev.column_ratios("mine", "randomized") == pytest.approx({0: 1.1, 1: 2.0, 2: 1.5})
    # column 0 wins; 1 loses to random (1.9); 2 ties scan (1.5): no win
    assert ev.wins("mine", "randomized") == (1, 3)
    assert ev.wins("mine", "randomized", against=("random", "missing")) is None
    # the baselines from an earlier run's episodes.json (same settings), not rerun
    settings = {"budget": 32, "seed": 0, "column_seed": 20000}
    earlier = {"settings": settings, "episodes": [
        {"agent": a, "set": "randomized", "column_index": j,
         "score": {"ratio_simulated": r}}
        for a, cols in ratios.items() for j, rs in enumerate(cols) for r in rs]}
    path = tmp_path / "episodes.json"
    path.write_text(json.dumps(earlier))
    ev2 = Evaluation(rows=[], records={("mine", "randomized"): records[("mine", "randomized")]},
                     minima={}, columns={"randomized": []}, settings=dict(settings))
    assert ev2.wins("mine", "randomized") is None
    assert ev2.add_reference(path) == ["bayesopt", "random", "scan"]  # "mine" stays its own
    assert ev2.wins("mine", "randomized") == (1, 3)
    other = Evaluation(rows=[], records={}, minima={}, columns={},
                       settings={**settings, "seed": 1})
    with pytest.raises(ValueError, match="other settings \\(seed\\)"):
        other.add_reference(path)


def test_evaluate_rejects_unknown_agent(tmp_path, capsys):
    from shakenv_cli.main import main

    assert main(["evaluate", "--agent", str(tmp_path / "nope"), "--no-progress"]) == 2
    assert "neither a baseline" in capsys.readouterr().err


def test_held_out_columns_are_fixed_and_disjoint():
    from agents.evaluate import TEST_COLUMN_SEED, held_out_columns
    from agents.sb3_agents import VALIDATION_COLUMN_SEED, HeldOutColumns, validation_columns

    test = held_out_columns(5)
    assert test == held_out_columns(5, TEST_COLUMN_SEED)
    val = validation_columns({"column_distribution": True}, 4)
    assert VALIDATION_COLUMN_SEED != TEST_COLUMN_SEED and not set(test) & set(val)
    env = HeldOutColumns(BeadColumnEnv(model="linear"), val[:2])
    seen = [column_from_info(env.reset()[1]) for _ in range(3)]
    assert seen == [val[0], val[1], val[0]]


@pytest.mark.slow
def test_demo_leaderboard(tmp_path):
    from agents.leaderboard import demo_leaderboard

    text = demo_leaderboard(tmp_path)
    assert "| scripted | paper | 2 |" in text
    assert (tmp_path / "agents" / "agents_trials.png").is_file()


def test_the_eval_callbacks_episodes_cycle_the_columns_as_the_curve_assumes():
    """eval_callback_curve maps evaluation k, episode i to column ((n + 1) k + i) mod n:
    the oracle is SB3's own evaluate_policy on a HeldOutColumns env that logs its resets."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.env_kwargs import HeldOutColumns

    cols = [Column.paper(n) for n in (20, 24, 28, 32, 36)]
    played = []

    class Logged(HeldOutColumns):
        def step(self, action):
            if not played or played[-1][1]:
                played.append([self._next - 1, False])
            out = super().step(action)
            played[-1][1] = out[2] or out[3]
            return out

    venv = DummyVecEnv([lambda: Monitor(Logged(BeadColumnEnv(model="linear"), cols))])

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((obs.shape[0], 2), np.float32), None

    n = len(cols)
    for _ in range(3):
        evaluate_policy(Zero(), venv, n_eval_episodes=n)
    assert [c % n for c, _ in played] == [((n + 1) * k + i) % n
                                          for k in range(3) for i in range(n)]


@pytest.mark.parametrize("n_cols", [8, 4])
def test_learning_curve_command_inverts_the_eval_returns(tmp_path, capsys, n_cols):
    # A training folder made by hand: n validation columns, a linear-model env, and
    # EvalCallback returns built from a chosen best Gamma b = 1.5 x each column's linear
    # minimum (the env's return telescopes to ln(Gmax / b) - trial_cost x budget). The
    # command must read the ratio 1.5 back at both evaluations (before, any n other than 8
    # printed NaN: training's default is 4).
    from shakenv_cli.main import main

    cols = [Column.paper(n) for n in (20, 24, 28, 32, 36, 40, 44, 48)[:n_cols]]
    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    (run / "train_config.json").write_text(json.dumps({
        "env_kwargs": {"model": "linear"}, "num_timesteps": 200,
        "validation_columns": [dataclasses.asdict(c) for c in cols]}))
    env = BeadColumnEnv(model="linear")
    g_min, g_max = env.gamma_range
    om = np.geomspace(*env.omega_range, 4001)
    mins = [max(float(np.min(linear_threshold(c, om))), g_min) for c in cols]
    results = np.empty((2, n_cols))
    for k in range(2):
        for i in range(n_cols):
            b = 1.5 * mins[((n_cols + 1) * k + i) % n_cols]
            results[k, i] = math.log(g_max / b) - env.trial_cost * env.budget
    np.savez(run / "eval" / "evaluations.npz", timesteps=np.array([100, 200]),
             results=results, ep_lengths=np.full((2, n_cols), 32))
    png = tmp_path / "lc.png"
    assert main(["learning-curve", f"hand={run}", "--out", str(png)]) == 0
    out = capsys.readouterr().out
    assert "| hand | 100 | 1.500 | 1.500 |" in out and "| hand | 200 | 1.500 | 1.500 |" in out
    assert png.stat().st_size > 0
    assert main(["learning-curve", str(tmp_path / "nope"), "--out", str(png)]) == 2
