"""Training, saving and resuming stable-baselines3 agents on ``shakenv/BeadColumn-v0``
(see ``agents.sb3`` for the files a run writes)."""

from __future__ import annotations

import json
import math
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from agents.env_kwargs import VALIDATION_COLUMN_SEED, build_env_kwargs, jsonable_env_kwargs
from agents.sb3.callbacks import VECNORM_NAME, make_callbacks
from agents.sb3.hyperparams import HyperParams, _algo_class, load_hyperparams
from shakenv.env import ENV_ID

__all__ = ["CONFIG_NAME", "MODEL_NAME", "REPLAY_NAME", "TrainResult", "checkpoints", "train"]

CONFIG_NAME = "train_config.json"
MODEL_NAME = "model.zip"
REPLAY_NAME = "replay_buffer.pkl"


@dataclass(frozen=True)
class TrainResult:
    """What ``train`` produced."""

    out_dir: Path
    model_path: Path
    vecnormalize_path: Path | None
    num_timesteps: int
    wall_time: float  # this run's seconds
    steps_per_second: float  # this run's env timesteps per wall second
    resumed_from: str | None = None
    config: dict = field(default_factory=dict, repr=False)


def checkpoints(out: Path) -> list[tuple[int, Path]]:
    """(timesteps, path) of the checkpoints in a training folder, sorted."""
    found = []
    for p in (out / "checkpoints").glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def _latest(out: Path) -> tuple[int, Path, Path | None, Path | None] | None:
    """(timesteps, model, vecnormalize, replay buffer) of the most advanced saved model."""
    cands = []
    for steps, p in checkpoints(out):
        vn = p.with_name(f"rl_model_vecnormalize_{steps}_steps.pkl")
        rb = p.with_name(f"rl_model_replay_buffer_{steps}_steps.pkl")
        cands.append((steps, p, vn if vn.is_file() else None, rb if rb.is_file() else None))
    cfg = out / CONFIG_NAME
    if (out / MODEL_NAME).is_file() and cfg.is_file():
        steps = int(json.loads(cfg.read_text()).get("num_timesteps", 0))
        vn, rb = out / VECNORM_NAME, out / REPLAY_NAME
        cands.append((steps, out / MODEL_NAME, vn if vn.is_file() else None,
                      rb if rb.is_file() else None))
    return max(cands, key=lambda c: c[0]) if cands else None


class _ConstantRate:
    """A picklable constant learning-rate schedule (SB3 calls it with the progress)."""

    def __init__(self, value: float):
        self.value = value

    def __call__(self, progress_remaining: float) -> float:
        return self.value


def train(algo: str, *, out_dir: str | Path, timesteps: int | None = None,
          env_kwargs: dict[str, Any] | None = None, seed: int = 0, n_envs: int | None = None,
          resume: bool = False, tensorboard: bool = False,
          hyperparams: str | Path | HyperParams | None = None, eval_freq: int = 2000,
          eval_columns: int = 4, checkpoint_freq: int = 5000, progress: bool = True,
          torch_threads: int | None = 1, max_minutes: float | None = None,
          learning_rate: float | None = None, prior: str | None = None,
          residual: float | None = None, verbose: int = 0) -> TrainResult:
    """Train (or resume) a stable-baselines3 agent on ``shakenv/BeadColumn-v0``.

    Parameters
    ----------
    algo : {"ppo", "sac"}
    out_dir : path
        Where the model, its VecNormalize statistics, checkpoints and logs go.
    timesteps : int, optional
        Total env timesteps (trials) to reach, counting earlier runs when resuming
        (default: the YAML's ``n_timesteps``).
    env_kwargs : dict, optional
        JSON-style ``BeadColumnEnv`` arguments over ``DEFAULT_ENV_KWARGS``
        (``build_env_kwargs``).
    seed : int
        Seeds the algorithm and the training env (sub-env i: ``seed + i``).
    n_envs : int, optional
        Sub-envs (default: the YAML's ``n_envs``).
    resume : bool
        Continue from the latest checkpoint or final model in ``out_dir``.
    tensorboard : bool
        Write TensorBoard logs to ``out_dir/tb``.
    hyperparams : path or HyperParams, optional
        Default ``agents/hyperparams/<algo>.yml``.
    eval_freq, eval_columns : int
        Evaluate on ``eval_columns`` validation columns every ``eval_freq`` timesteps (0:
        never).
    checkpoint_freq : int
        Checkpoint every this many timesteps (0: never).
    progress : bool
        stable-baselines3's progress bar (tqdm + rich).
    torch_threads : int, optional
        ``torch.set_num_threads`` (default 1: the simulator's numba threads need the
        cores; the networks are small).
    max_minutes : float, optional
        Stop this run after so many wall-clock minutes of learning (the model is saved
        as usual; ``train_config.json`` records where it stopped). A resumed run can
        continue it.
    learning_rate : float, optional
        A constant learning rate over the hyperparameters' (on a resumed model over its
        saved schedule: e.g. a smaller one to fine-tune on another env); recorded in the
        run's entry of ``train_config.json``.
    prior : str, optional
        A name of ``agents.prior.PRIORS`` (e.g. "theory"): its entries are appended to
        every observation (``PriorObservation``), in training and in the evaluation
        callback; recorded in ``train_config.json`` so that ``SB3Agent`` appends the same.
        A resumed run keeps the prior it was trained with.
    residual : float, optional
        With a prior: the policy's actions are offsets from it, scaled by this
        (``agents.prior.residual_action``); recorded and kept on resume like the prior.
    """
    import torch
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.prior import check_prior, check_residual
    from agents.sb3.prior import with_prior
    from shakenv.env.vector import make_sb3_vec_env

    t_start = time.perf_counter()
    hp = hyperparams if isinstance(hyperparams, HyperParams) else load_hyperparams(
        algo, hyperparams)
    if hp.algo != algo.lower():
        raise ValueError(f"hyperparameters are for {hp.algo!r}, not {algo!r}")
    cls = _algo_class(hp.algo)
    out = Path(out_dir)
    raw_env_kwargs = dict(env_kwargs or {})
    env_kw = build_env_kwargs(raw_env_kwargs)
    total = int(timesteps if timesteps is not None else hp.n_timesteps)
    if total < 1:
        raise ValueError(f"timesteps must be >= 1, got {total!r}")
    n_envs = int(n_envs if n_envs is not None else hp.n_envs)
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
    if torch_threads:
        torch.set_num_threads(int(torch_threads))
    previous: dict[str, Any] = {}
    saved = _latest(out)
    if not resume and saved is not None:
        # a second run into the same folder would leave the first one's checkpoints and
        # evaluations beside its own model, and a later --resume would pick the first's
        raise ValueError(f"--out {out} already holds a training run (a model or "
                         "checkpoints); continue it with --resume, or train into a new "
                         "folder")
    latest = saved if resume else None
    if resume and latest is None:
        raise ValueError(f"--resume: nothing to resume in {out} (no checkpoint, no model)")
    if resume and (out / CONFIG_NAME).is_file():
        previous = json.loads((out / CONFIG_NAME).read_text())
        if previous.get("algo") != hp.algo:
            raise ValueError(f"--resume: {out} holds a {previous.get('algo')!r} model, "
                             f"not {hp.algo!r}")
        for name, given in (("prior", prior), ("residual", residual)):
            if given is not None and given != previous.get(name):
                raise ValueError(f"--resume: {out} was trained with {name} "
                                 f"{previous.get(name)!r}, not {given!r}")
        prior, residual = previous.get("prior"), previous.get("residual")
    prior = check_prior(prior)
    residual = check_residual(prior, residual)
    out.mkdir(parents=True, exist_ok=True)
    done_before = latest[0] if latest is not None else 0

    venv = VecMonitor(with_prior(make_sb3_vec_env(n_envs, **env_kw), prior, residual))
    venv.seed(seed + done_before)  # a resumed run continues on fresh training columns
    norm = hp.normalize
    if latest is not None and latest[2] is not None:
        venv = VecNormalize.load(str(latest[2]), venv)
        venv.training = True
    elif norm is not None:
        venv = VecNormalize(venv, **norm)
    tb = str(out / "tb") if tensorboard else None
    lr_over = {} if learning_rate is None else {
        "learning_rate": float(learning_rate),
        "lr_schedule": _ConstantRate(float(learning_rate))}
    if latest is not None:
        model = cls.load(str(latest[1]), env=venv, device="cpu", tensorboard_log=tb,
                         custom_objects=lr_over or None)
        if hp.algo == "sac" and latest[3] is not None:
            model.load_replay_buffer(str(latest[3]))
        model.set_random_seed(seed + done_before)
        # the model's own count: a model copied in beside another run's train_config.json
        # (e.g. a best model, to fine-tune it) has fewer timesteps than that config says
        done_before = int(model.num_timesteps)
    else:
        model = cls(hp.policy, venv, seed=seed, device="cpu", tensorboard_log=tb,
                    # a copy: SB3 adds its own entries to the dict it is given
                    policy_kwargs=dict(hp.policy_kwargs) or None, verbose=verbose,
                    **{**hp.algo_kwargs, **({"learning_rate": float(learning_rate)}
                                            if learning_rate is not None else {})})
    if learning_rate is not None and not (math.isfinite(learning_rate)
                                          and 0 < learning_rate < 1):
        raise ValueError(f"learning_rate must be in (0, 1), got {learning_rate!r}")
    if max_minutes is not None and not max_minutes > 0:
        raise ValueError(f"max_minutes must be > 0, got {max_minutes!r}")
    callback, columns, stopper = make_callbacks(
        out, hp, n_envs, env_kw, eval_freq, eval_columns, checkpoint_freq, norm,
        max_seconds=None if max_minutes is None else 60.0 * max_minutes, prior=prior,
        residual=residual, resume=latest is not None)
    remaining = total - model.num_timesteps
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, progress_bar=progress,
                    reset_num_timesteps=latest is None, tb_log_name=hp.algo)
    learn_time = time.perf_counter() - t0
    steps_run = max(model.num_timesteps - done_before, 0)
    model.save(str(out / MODEL_NAME))
    vn = model.get_vec_normalize_env()
    vn_path = None
    if vn is not None:
        vn_path = out / VECNORM_NAME
        vn.save(str(vn_path))
    if hp.algo == "sac":
        model.save_replay_buffer(str(out / REPLAY_NAME))
    wall = time.perf_counter() - t_start
    runs = list(previous.get("runs", []))
    runs.append({"timesteps_from": done_before, "timesteps_to": int(model.num_timesteps),
                 "seed": seed, "n_envs": n_envs, "wall_time_s": round(wall, 2),
                 "learn_time_s": round(learn_time, 2),
                 "stopped_by_wall_clock": bool(stopper is not None
                                               and stopper.stopped_at is not None),
                 "steps_per_second": round(steps_run / learn_time, 3) if learn_time > 0
                 else None,
                 "resumed_from": str(latest[1]) if latest is not None else None,
                 "learning_rate": learning_rate})
    import stable_baselines3

    config = {
        "algo": hp.algo, "env_id": ENV_ID, "num_timesteps": int(model.num_timesteps),
        "target_timesteps": total, "seed": seed, "n_envs": n_envs,
        "env_kwargs": jsonable_env_kwargs(env_kw), "prior": prior, "residual": residual,
        "hyperparams": hp.describe(),
        "validation_columns": [asdict(c) for c in columns],
        "validation_column_seed": VALIDATION_COLUMN_SEED if columns else None,
        "eval_freq": eval_freq, "checkpoint_freq": checkpoint_freq,
        "wall_time_s": round(sum(r["wall_time_s"] for r in runs), 2), "runs": runs,
        "torch_threads": torch_threads, "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__, "cpu_count": os.cpu_count(),
    }
    (out / CONFIG_NAME).write_text(json.dumps(config, indent=1))
    venv.close()
    return TrainResult(out_dir=out, model_path=out / MODEL_NAME, vecnormalize_path=vn_path,
                       num_timesteps=int(model.num_timesteps), wall_time=wall,
                       steps_per_second=steps_run / learn_time if learn_time > 0 else math.nan,
                       resumed_from=str(latest[1]) if latest is not None else None,
                       config=config)
