"""``PriorObservation``: a VecEnv wrapper that appends a prior (``agents.prior``) to every
observation, computed once per episode from the sub-env's column."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.baselines import DriveSpace
from agents.prior import PRIORS, check_prior, check_residual, prior_features, residual_action

__all__ = ["PriorObservation", "with_prior"]


class PriorObservation(VecEnvWrapper):
    """Appends prior ``name``'s entries (bounds [-1, 1]) to each sub-env's observation.

    The prior of sub-env i is computed from its ``active_column`` at every reset (the
    automatic ones inside ``step`` included); ``infos[i]["terminal_observation"]`` gets
    the prior of the episode that ended, so the value bootstrap sees what the policy saw.
    With ``residual=s`` the policy's actions are offsets from the prior
    (``agents.prior.residual_action``), mapped here before the env sees them.
    """

    def __init__(self, venv: VecEnv, name: str, residual: float | None = None) -> None:
        self.name = check_prior(name)
        self.residual = check_residual(name, residual)
        n = len(PRIORS[name][1])
        base = venv.observation_space
        space = spaces.Box(np.concatenate([base.low, -np.ones(n, np.float32)]),
                           np.concatenate([base.high, np.ones(n, np.float32)]),
                           dtype=np.float32)
        super().__init__(venv, observation_space=space)
        g = venv.get_attr("gamma_range")
        w = venv.get_attr("omega_range")
        b = venv.get_attr("budget")
        self._spaces = [DriveSpace(tuple(g[i]), tuple(w[i]), int(b[i]))
                        for i in range(venv.num_envs)]
        self._features = np.zeros((venv.num_envs, n), dtype=np.float32)

    def _update(self, indices) -> None:
        cols = self.venv.get_attr("active_column", indices)
        for i, col in zip(indices, cols, strict=True):
            self._features[i] = prior_features(self.name, col, self._spaces[i])

    def _join(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self._features], axis=1).astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        if self.residual is not None:
            actions = residual_action(self._features, actions, self.residual).astype(
                np.float32)
        self.venv.step_async(actions)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._update(list(range(self.num_envs)))
        return self._join(obs)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = [int(i) for i in np.flatnonzero(dones)]
        for i in ended:
            if "terminal_observation" in infos[i]:
                infos[i]["terminal_observation"] = np.concatenate(
                    [infos[i]["terminal_observation"], self._features[i]]).astype(np.float32)
        if ended:
            self._update(ended)
        return self._join(obs), rewards, dones, infos


def with_prior(venv: VecEnv, name: str | None, residual: float | None = None) -> VecEnv:
    """``venv`` wrapped in ``PriorObservation(venv, name, residual)``, or as it is for
    no prior."""
    if check_prior(name) is None:
        check_residual(name, residual)  # a residual without a prior is refused
        return venv
    return PriorObservation(venv, name, residual)
