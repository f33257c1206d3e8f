"""Training callbacks (module level, so that they pickle and can be reused): VecNormalize
statistics beside the best model, a wall-clock stop, and the list ``make_callbacks``
builds for ``agents.sb3.training.train``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from agents.env_kwargs import HeldOutColumns, validation_columns
from agents.sb3.hyperparams import HyperParams
from agents.sb3.prior import with_prior
from shakenv.column import Column
from shakenv.env import BeadColumnEnv

__all__ = ["SaveVecNormalize", "StopAfter", "make_callbacks"]

VECNORM_NAME = "vecnormalize.pkl"


class SaveVecNormalize(BaseCallback):
    """Saves the VecNormalize statistics beside the best model (EvalCallback does not)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            vn.save(str(self.path))
        return True


class StopAfter(BaseCallback):
    """Stops training after a wall-clock limit (a budget on a shared machine)."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds
        self.t0 = time.perf_counter()
        self.stopped_at: int | None = None

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if time.perf_counter() - self.t0 > self.seconds:
            self.stopped_at = self.num_timesteps
            return False
        return True


def make_callbacks(out: Path, hp: HyperParams, n_envs: int, env_kwargs: dict[str, Any],
                   eval_freq: int, eval_columns: int, checkpoint_freq: int, norm_kwargs,
                   max_seconds: float | None = None, prior: str | None = None,
                   residual: float | None = None, resume: bool = False):
    """(CallbackList, validation columns, the StopAfter or None) of one training run.

    ``resume``: the evaluations so far (``eval/evaluations.npz``) are kept and extended,
    the best mean return so far is the bar a new best model must pass, and the
    evaluation env goes on cycling the validation columns where the last run left them
    (so that evaluation k, episode i plays column ((n + 1) k + i) mod n throughout, as
    ``agents.learning_curve.eval_callback_curve`` reads it).
    """
    callbacks = []
    stopper = None
    if max_seconds is not None:
        stopper = StopAfter(max_seconds)
        callbacks.append(stopper)
    if checkpoint_freq > 0:
        callbacks.append(CheckpointCallback(
            save_freq=max(checkpoint_freq // n_envs, 1), save_path=str(out / "checkpoints"),
            name_prefix="rl_model", save_replay_buffer=hp.algo == "sac",
            save_vecnormalize=True))
    columns: list[Column] = []
    if eval_freq > 0 and eval_columns > 0:
        columns = validation_columns(env_kwargs, eval_columns)
        eval_kw = dict(env_kwargs)
        history = out / "eval" / "evaluations.npz"
        past = dict(np.load(history)) if resume and history.is_file() else None
        done = len(past["timesteps"]) if past is not None else 0

        def make_eval_env():
            held = HeldOutColumns(BeadColumnEnv(**eval_kw), columns)
            held.skip((len(columns) + 1) * done)  # the resets of the evaluations so far
            return held

        # wrapped like the training env (VecNormalize over VecMonitor), as
        # sync_envs_normalization walks both wrapper stacks in step
        eval_env = VecMonitor(with_prior(DummyVecEnv([make_eval_env]), prior, residual))
        if norm_kwargs is not None:
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                    **{k: v for k, v in norm_kwargs.items()
                                       if k not in ("norm_reward",)})
        evaluator = EvalCallback(
            eval_env, n_eval_episodes=len(columns), eval_freq=max(eval_freq // n_envs, 1),
            best_model_save_path=str(out / "best"), log_path=str(out / "eval"),
            deterministic=True, verbose=0,
            callback_on_new_best=SaveVecNormalize(out / "best" / VECNORM_NAME))
        if past is not None and done:
            # EvalCallback rewrites the file from these lists at every evaluation
            evaluator.evaluations_timesteps = [int(t) for t in past["timesteps"]]
            evaluator.evaluations_results = [list(r) for r in past["results"]]
            evaluator.evaluations_length = [list(n) for n in past["ep_lengths"]]
            evaluator.best_mean_reward = float(np.max(np.mean(past["results"], axis=1)))
        callbacks.append(evaluator)
    return CallbackList(callbacks), columns, stopper
