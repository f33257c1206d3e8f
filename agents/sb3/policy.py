"""A saved stable-baselines3 (or sb3-contrib RecurrentPPO) model as an agent."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from agents.baselines import Agent, DriveSpace, Policy
from agents.env_kwargs import build_env_kwargs
from agents.prior import check_prior, check_residual, prior_features, residual_action
from agents.sb3.callbacks import VECNORM_NAME
from agents.sb3.hyperparams import ALGOS, _algo_class
from agents.sb3.training import CONFIG_NAME, MODEL_NAME
from shakenv.column import Column
from shakenv.env import BeadColumnEnv, ColumnDistribution

__all__ = ["SB3Agent"]


def _resolve_model(path: str | Path) -> tuple[Path, Path | None, dict]:
    """(model zip, VecNormalize pickle or None, training config or {}) of a saved model."""
    p = Path(path)
    if p.is_dir():
        p = p / MODEL_NAME
    if not p.is_file():
        raise ValueError(f"no saved model at {path} (expected a .zip or a folder with "
                         f"{MODEL_NAME})")
    m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", p.name)
    if m:
        vn = p.with_name(f"rl_model_vecnormalize_{m.group(1)}_steps.pkl")
    else:
        vn = p.with_name(VECNORM_NAME)
    config: dict = {}
    for d in (p.parent, p.parent.parent):
        if (d / CONFIG_NAME).is_file():
            config = json.loads((d / CONFIG_NAME).read_text())
            break
    return p, (vn if vn.is_file() else None), config


class SB3Agent(Agent):
    """A saved stable-baselines3 model as an agent: ``SB3Agent(path).run(env, seed=...)``.

    Parameters
    ----------
    path : path
        A training folder (its ``model.zip``), or a model zip (a checkpoint, or
        ``best/best_model.zip``); the VecNormalize statistics beside it are applied to
        the observations.
    deterministic : bool
        Act with the policy's mean/mode (default True).
    name : str, optional
        Leaderboard name (default the algorithm, e.g. "ppo").

    ``run`` checks that the env matches the training env where it matters to the policy
    (gamma_range, omega_range, budget, and the ColumnDistribution ranges that scale the
    column descriptors) and raises ValueError otherwise. A policy trained with a prior
    (``train_config.json``'s "prior", ``agents.prior``) gets it appended to each
    observation, computed from the episode's column, as in training, and a residual
    policy's actions are mapped around it (``agents.prior.residual_action``).
    """

    def __init__(self, path: str | Path, *, deterministic: bool = True,
                 name: str | None = None) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        zip_path, vn_path, config = _resolve_model(path)
        algo = config.get("algo")
        if algo is None:  # no config: try each algorithm
            for a in ALGOS:
                try:
                    self.model = _algo_class(a).load(str(zip_path), device="cpu")
                    algo = a
                    break
                except Exception:  # noqa: BLE001 - the wrong class fails to load
                    continue
            else:
                raise ValueError(f"cannot load {zip_path} as any of {list(ALGOS)}")
        else:
            self.model = _algo_class(algo).load(str(zip_path), device="cpu")
        self.algo = algo
        self.path = zip_path
        self.config = config
        self.deterministic = deterministic
        self.name = name or algo
        self.train_env_kwargs = build_env_kwargs(config.get("env_kwargs", {}),
                                                 defaults=not config)
        self.prior = check_prior(config.get("prior"))
        self.residual = check_residual(self.prior, config.get("residual"))
        self._vecnorm = None
        if vn_path is not None:
            from agents.sb3.prior import with_prior

            kw = dict(self.train_env_kwargs)
            dummy = with_prior(DummyVecEnv([lambda: BeadColumnEnv(**kw)]), self.prior,
                               self.residual)
            self._vecnorm = VecNormalize.load(str(vn_path), dummy)
            self._vecnorm.training = False
            self._vecnorm.norm_reward = False

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training."""
        if self._vecnorm is None:
            return obs
        return self._vecnorm.normalize_obs(obs)

    def check_env(self, env) -> None:
        """Raise ValueError if ``env`` differs from the training env in what the policy sees."""
        if not self.config:
            return
        ref = BeadColumnEnv(**self.train_env_kwargs)
        u = env.unwrapped
        ref_dist = ref.column_distribution or ColumnDistribution()
        env_dist = u.column_distribution or ColumnDistribution()
        checks = {"gamma_range": (tuple(ref.gamma_range), tuple(u.gamma_range)),
                  "omega_range": (tuple(ref.omega_range), tuple(u.omega_range)),
                  "budget": (ref.budget, u.budget),
                  "descriptor ranges (column_distribution)": (
                      (ref_dist.n_beads, ref_dist.length, ref_dist.kappa, ref_dist.beta),
                      (env_dist.n_beads, env_dist.length, env_dist.kappa, env_dist.beta))}
        bad = [f"{k}: trained {a}, env {b}" for k, (a, b) in checks.items() if a != b]
        if bad:
            raise ValueError(f"{self.path} was trained on a different env ("
                             + "; ".join(bad) + ")")

    def run(self, env, *, seed: int | None = None, column: Column | None = None):
        self.check_env(env)
        return super().run(env, seed=seed, column=column)

    def _policy(self, column: Column, space: DriveSpace, rng: np.random.Generator,
                obs: np.ndarray) -> Policy:
        state, start = None, np.ones((1,), dtype=bool)  # the LSTM's memory (RecurrentPPO)
        extra = (prior_features(self.prior, column, space) if self.prior is not None
                 else np.zeros(0, dtype=np.float32))
        while True:
            obs = np.concatenate([np.asarray(obs, dtype=np.float32), extra])
            action, state = self.model.predict(self.normalize(obs), state=state,
                                               episode_start=start,
                                               deterministic=self.deterministic)
            start = np.zeros((1,), dtype=bool)
            action = np.asarray(action, dtype=np.float64)
            if self.residual is not None:
                action = residual_action(extra, action, self.residual)
            res = yield action
            obs = res.obs
