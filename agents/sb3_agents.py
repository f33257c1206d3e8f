"""stable-baselines3 agents (PPO, SAC) for ``shakenv/BeadColumn-v0``: train, save, resume, load.

Nothing here implements an RL algorithm: stable-baselines3 does, configured with typed
keyword arguments read from rl-baselines3-zoo-style YAML files (``agents/hyperparams``)
and driven by its callbacks (checkpoints, evaluation on held-out columns, progress bar).

Training (``shakenv train``, or :func:`train`)::

    shakenv train --algo ppo --timesteps 20000 --out out/models/ppo

writes into ``--out``:

* ``model.zip`` and ``vecnormalize.pkl`` (the VecNormalize statistics, beside the model),
  ``replay_buffer.pkl`` for SAC,
* ``checkpoints/rl_model_<steps>_steps.zip`` with ``rl_model_vecnormalize_<steps>_steps.pkl``
  (and the replay buffer for SAC) every ``checkpoint_freq`` timesteps,
* ``best/best_model.zip`` + ``best/vecnormalize.pkl``: the best model by the evaluation
  callback, ``eval/evaluations.npz`` its history,
* ``train_config.json``: algorithm, hyperparameters, env kwargs, seeds, timesteps, wall
  time (summed over resumed runs), env steps/s,
* ``tb/`` with ``--tensorboard``.

``--resume`` loads the latest checkpoint (or the final model, whichever has more
timesteps) with its VecNormalize statistics (and replay buffer) and continues counting
timesteps (``reset_num_timesteps=False``) up to ``--timesteps`` in total.

The env: ``BeadColumnSB3VecEnv`` (all sub-envs' simulations in one batched numba call),
wrapped in ``VecMonitor`` and ``VecNormalize``. By default the model is "auto" (the env
answers from the discrete linear model far from the threshold and simulates only near it,
several times cheaper than "nonlinear" for the same verdicts) and the column is drawn per
episode from the default ``ColumnDistribution``. Training sub-env i draws its columns
from the env's generator seeded with ``seed + i`` (on resume: ``seed + i + timesteps``).
The evaluation callback plays a fixed list of validation columns drawn with
``VALIDATION_COLUMN_SEED`` (10000), disjoint from the training streams and from the
leaderboard's test columns (``agents.evaluate.TEST_COLUMN_SEED``, 20000).

``SB3Agent(path)`` makes a saved model an agent like the baselines
(``agent.run(env, seed=...)``), normalising observations with the saved statistics.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import os
import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.baselines import Agent, DriveSpace, Policy
from shakenv.column import Column
from shakenv.env import ENV_ID, BeadColumnEnv, ColumnDistribution

__all__ = ["ALGOS", "DEFAULT_ENV_KWARGS", "HYPERPARAMS_DIR", "HeldOutColumns", "HyperParams",
           "SB3Agent", "TrainResult", "VALIDATION_COLUMN_SEED", "build_env_kwargs",
           "load_hyperparams", "parse_policy_kwargs", "train"]

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
ALGOS = ("ppo", "sac")
#: Training env defaults: the cheap "auto" model on columns drawn per episode.
DEFAULT_ENV_KWARGS: dict[str, Any] = {"model": "auto", "column_distribution": True}
VALIDATION_COLUMN_SEED = 10_000
CONFIG_NAME = "train_config.json"
MODEL_NAME = "model.zip"
VECNORM_NAME = "vecnormalize.pkl"
REPLAY_NAME = "replay_buffer.pkl"


def _algo_class(algo: str):
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    try:
        return classes[algo.lower()]
    except KeyError:
        raise ValueError(f"unknown algorithm {algo!r}; choose from {list(ALGOS)}") from None


# --------------------------------------------------------------------------- hyperparams
def _as_int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or v != int(v):
        raise ValueError(f"hyperparameter {name} must be an integer, got {v!r}")
    return int(v)


def _as_float(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"hyperparameter {name} must be a finite number, got {v!r}")
    return float(v)


def _as_bool(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"hyperparameter {name} must be true or false, got {v!r}")
    return v


def _as_optional_float(name: str, v: Any) -> float | None:
    return None if v is None else _as_float(name, v)


def _as_schedule(name: str, v: Any) -> float | Callable[[float], float]:
    """A float, or the zoo's "lin_<value>": linear decay to 0 over training."""
    if isinstance(v, str):
        m = re.fullmatch(r"lin_([0-9.eE+-]+)", v.strip())
        if not m:
            raise ValueError(f"hyperparameter {name} must be a number or 'lin_<number>', "
                             f"got {v!r}")
        start = float(m.group(1))

        def schedule(progress_remaining: float) -> float:
            return progress_remaining * start

        schedule.__name__ = f"lin_{start:g}"
        return schedule
    return _as_float(name, v)


def _as_float_or_auto(name: str, v: Any) -> float | str:
    """SAC's ent_coef / target_entropy: a number, "auto" or "auto_<initial>"."""
    if isinstance(v, str):
        if not re.fullmatch(r"auto(_[0-9.eE+-]+)?", v.strip()):
            raise ValueError(f"hyperparameter {name} must be a number, 'auto' or "
                             f"'auto_<number>', got {v!r}")
        return v.strip()
    return _as_float(name, v)


_COMMON: dict[str, Callable[[str, Any], Any]] = {
    "learning_rate": _as_schedule, "gamma": _as_float, "use_sde": _as_bool,
    "sde_sample_freq": _as_int,
}
_ALGO_KEYS: dict[str, dict[str, Callable[[str, Any], Any]]] = {
    "ppo": {**_COMMON, "n_steps": _as_int, "batch_size": _as_int, "n_epochs": _as_int,
            "gae_lambda": _as_float, "clip_range": _as_schedule,
            "clip_range_vf": _as_optional_float, "normalize_advantage": _as_bool,
            "ent_coef": _as_float, "vf_coef": _as_float, "max_grad_norm": _as_float,
            "target_kl": _as_optional_float},
    "sac": {**_COMMON, "buffer_size": _as_int, "learning_starts": _as_int,
            "batch_size": _as_int, "tau": _as_float, "train_freq": _as_int,
            "gradient_steps": _as_int, "ent_coef": _as_float_or_auto,
            "target_update_interval": _as_int, "target_entropy": _as_float_or_auto,
            "use_sde_at_warmup": _as_bool},
}
_META_KEYS = {"n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs"}
_NORMALIZE_KEYS = {"norm_obs": bool, "norm_reward": bool, "clip_obs": float,
                   "clip_reward": float, "gamma": float, "epsilon": float}


def _activations() -> dict[str, Any]:
    from torch import nn

    names = ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid")
    out = {}
    for n in names:
        for prefix in ("nn.", "th.nn.", "torch.nn."):
            out[prefix + n] = getattr(nn, n)
    return out


def _dotted(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{_dotted(node.value)}.{node.attr}"
    raise ValueError("not a name")


def _literal(node: ast.AST, acts: dict[str, Any]) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_literal(node.operand, acts)
    if isinstance(node, ast.List | ast.Tuple):
        return [_literal(e, acts) for e in node.elts]
    if isinstance(node, ast.Dict):
        return {_literal(k, acts): _literal(v, acts) for k, v in zip(node.keys, node.values,
                                                                      strict=True)}
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "dict" and not node.args):
        return {kw.arg: _literal(kw.value, acts) for kw in node.keywords}
    if isinstance(node, ast.Name | ast.Attribute):
        name = _dotted(node)
        if name in acts:
            return acts[name]
        raise ValueError(f"unknown name {name!r} (allowed: {sorted(set(acts))[:7]}...)")
    raise ValueError(f"unsupported expression {ast.dump(node)[:60]}")


def parse_policy_kwargs(text: str | dict | None) -> dict[str, Any]:
    """The zoo's ``policy_kwargs`` string (e.g. ``"dict(net_arch=[64, 64],
    activation_fn=nn.Tanh)"``) as a dict, without ``eval``: only literals, ``dict(...)``
    and torch activation classes (``nn.ReLU``, ``nn.Tanh``, ...) are accepted."""
    if text is None:
        return {}
    if isinstance(text, dict):
        return dict(text)
    if not isinstance(text, str):
        raise ValueError(f"policy_kwargs must be a string or a mapping, got {text!r}")
    try:
        node = ast.parse(text.strip(), mode="eval").body
        value = _literal(node, _activations())
    except (SyntaxError, ValueError) as e:
        raise ValueError(f"cannot read policy_kwargs {text!r}: {e}") from None
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must describe a dict, got {text!r}")
    return value


def _parse_normalize(v: Any) -> dict[str, Any] | None:
    """``normalize`` of the zoo: false, true (VecNormalize defaults) or a dict / dict string."""
    if v is None or v is False:
        return None
    if v is True:
        return {}
    if isinstance(v, str):
        try:
            v = ast.literal_eval(v)
        except (SyntaxError, ValueError):
            raise ValueError(f"normalize must be true, false or a dict, got {v!r}") from None
    if not isinstance(v, dict):
        raise ValueError(f"normalize must be true, false or a dict, got {v!r}")
    unknown = set(v) - set(_NORMALIZE_KEYS)
    if unknown:
        raise ValueError(f"unknown normalize key(s) {sorted(unknown)}; allowed: "
                         f"{sorted(_NORMALIZE_KEYS)}")
    return {k: _NORMALIZE_KEYS[k](x) for k, x in v.items()}


@dataclass(frozen=True)
class HyperParams:
    """One algorithm's configuration, typed.

    Attributes
    ----------
    algo : str
        "ppo" or "sac".
    policy : str
        SB3 policy name ("MlpPolicy").
    n_envs : int
        Sub-envs of the batched training env.
    n_timesteps : int
        Default training length (``--timesteps`` overrides).
    normalize : dict or None
        ``VecNormalize`` keyword arguments (None: no normalisation).
    algo_kwargs : dict
        Keyword arguments of the algorithm's constructor, typed.
    policy_kwargs : dict
        Parsed ``policy_kwargs``.
    source : str
        The YAML file they came from.
    """

    algo: str
    policy: str
    n_envs: int
    n_timesteps: int
    normalize: dict[str, Any] | None
    algo_kwargs: dict[str, Any]
    policy_kwargs: dict[str, Any]
    source: str = ""

    def describe(self) -> dict[str, Any]:
        """JSON-ready: schedules and classes by name."""
        def plain(v):
            if callable(v):
                return getattr(v, "__name__", repr(v))
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            if isinstance(v, list | tuple):
                return [plain(x) for x in v]
            return v

        return plain(asdict(self))


def load_hyperparams(algo: str, path: str | Path | None = None,
                     env_id: str = ENV_ID) -> HyperParams:
    """Read ``agents/hyperparams/<algo>.yml`` (or ``path``) with ``yaml.safe_load``.

    Every key is checked against the algorithm's keyword arguments and converted to its
    type; an unknown key or a wrong type raises ValueError naming it.
    """
    import yaml

    algo = algo.lower()
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose from {list(ALGOS)}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path) as fh:
        try:
            data = yaml.safe_load(fh) or {}
        except yaml.YAMLError as exc:
            raise ValueError(f"{path} is not valid YAML: {' '.join(str(exc).split())}"
                             ) from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of env ids to hyperparameters, got "
                         f"{type(data).__name__}")
    if env_id not in data:
        raise ValueError(f"{path} has no block for {env_id!r} (found {sorted(data)})")
    if not isinstance(data[env_id], dict):
        raise ValueError(f"{path}: the block {env_id!r} must be a mapping of hyperparameters")
    block = dict(data[env_id])
    schema = _ALGO_KEYS[algo]
    unknown = set(block) - set(schema) - _META_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown {algo} hyperparameter(s) {sorted(unknown)}; "
                         f"allowed: {sorted(set(schema) | _META_KEYS)}")
    kwargs = {k: schema[k](k, v) for k, v in block.items() if k in schema}
    policy = block.get("policy", "MlpPolicy")
    if not isinstance(policy, str):
        raise ValueError(f"hyperparameter policy must be a string, got {policy!r}")
    norm = _parse_normalize(block.get("normalize", False))
    if norm is not None and "gamma" in kwargs and "gamma" not in norm:
        norm["gamma"] = kwargs["gamma"]  # the zoo's rule: reward scaling uses the discount
    return HyperParams(algo=algo, policy=policy,
                       n_envs=_as_int("n_envs", block.get("n_envs", 1)),
                       n_timesteps=_as_int("n_timesteps", block.get("n_timesteps", 10_000)),
                       normalize=norm, algo_kwargs=kwargs,
                       policy_kwargs=parse_policy_kwargs(block.get("policy_kwargs")),
                       source=str(path))


# --------------------------------------------------------------------------- envs
def build_env_kwargs(raw: dict[str, Any] | None = None, *, defaults: bool = True
                     ) -> dict[str, Any]:
    """``BeadColumnEnv`` keyword arguments from JSON-style ones, over ``DEFAULT_ENV_KWARGS``.

    ``column`` may be a dict of ``Column`` fields, ``column_distribution`` true or a dict of
    ``ColumnDistribution`` fields; lists become tuples. A ``column`` replaces the default
    distribution. Returns new objects; ``raw`` is not changed.
    """
    if raw is not None and not isinstance(raw, dict):
        raise ValueError(f"env kwargs must be a JSON object (a dict), got {type(raw).__name__}")
    raw = dict(raw or {})
    _check_keys("env kwargs", raw, _env_arguments())
    kw: dict[str, Any] = dict(DEFAULT_ENV_KWARGS) if defaults else {}
    if "column" in raw:
        kw.pop("column_distribution", None)
    kw.update(raw)
    if isinstance(kw.get("column"), dict):
        _check_keys("env kwargs: column", kw["column"],
                    [f.name for f in dataclasses.fields(Column)])
        kw["column"] = Column(**kw["column"])
    if isinstance(kw.get("column_distribution"), dict):
        _check_keys("env kwargs: column_distribution", kw["column_distribution"],
                    [f.name for f in dataclasses.fields(ColumnDistribution)])
        kw["column_distribution"] = ColumnDistribution(
            **{k: tuple(v) if isinstance(v, list) else v
               for k, v in kw["column_distribution"].items()})
    for key in ("gamma_range", "omega_range", "auto_band"):
        if isinstance(kw.get(key), list):
            kw[key] = tuple(kw[key])
    kw.pop("render_mode", None)
    return kw


def _env_arguments() -> list[str]:
    """The keyword arguments of ``BeadColumnEnv`` (render_mode aside)."""
    import inspect

    params = inspect.signature(BeadColumnEnv.__init__).parameters
    return [n for n in params if n not in ("self", "render_mode")]


def _check_keys(where: str, given: dict, allowed) -> None:
    unknown = sorted(set(given) - set(allowed), key=str)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _distribution(env_kwargs: dict[str, Any]) -> ColumnDistribution | None:
    d = env_kwargs.get("column_distribution")
    if d is True:
        return ColumnDistribution()
    return d if isinstance(d, ColumnDistribution) else None


class HeldOutColumns(gym.Wrapper):
    """Cycles through a fixed list of columns, one per episode (``reset(options=...)``).

    The evaluation env of training, so that every evaluation plays the same columns.
    """

    def __init__(self, env: gym.Env, columns: list[Column]) -> None:
        super().__init__(env)
        if not columns:
            raise ValueError("HeldOutColumns needs at least one column")
        self.columns = list(columns)
        self._next = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        col = self.columns[self._next % len(self.columns)]
        self._next += 1
        return self.env.reset(seed=seed, options={**(options or {}), "column": col})


def validation_columns(env_kwargs: dict[str, Any], n: int,
                       seed: int = VALIDATION_COLUMN_SEED) -> list[Column]:
    """The evaluation callback's columns: ``n`` draws from the training distribution with
    ``numpy.random.default_rng(seed)`` (the fixed column if the env has no distribution)."""
    dist = _distribution(env_kwargs)
    if dist is None:
        return [env_kwargs.get("column") or Column.paper()]
    rng = np.random.default_rng(seed)
    return [dist.sample(rng) for _ in range(n)]


# --------------------------------------------------------------------------- training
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


def _checkpoints(out: Path) -> list[tuple[int, Path]]:
    found = []
    for p in (out / "checkpoints").glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def _latest(out: Path) -> tuple[int, Path, Path | None, Path | None] | None:
    """(timesteps, model, vecnormalize, replay buffer) of the most advanced saved model."""
    cands = []
    for steps, p in _checkpoints(out):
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


def _make_callbacks(out: Path, hp: HyperParams, n_envs: int, env_kwargs: dict[str, Any],
                    eval_freq: int, eval_columns: int, checkpoint_freq: int, norm_kwargs,
                    max_seconds: float | None = None):
    from stable_baselines3.common.callbacks import (
        BaseCallback,
        CallbackList,
        CheckpointCallback,
        EvalCallback,
    )
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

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

        def make_eval_env():
            return HeldOutColumns(BeadColumnEnv(**eval_kw), columns)

        # wrapped like the training env (VecNormalize over VecMonitor), as
        # sync_envs_normalization walks both wrapper stacks in step
        eval_env = VecMonitor(DummyVecEnv([make_eval_env]))
        if norm_kwargs is not None:
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                    **{k: v for k, v in norm_kwargs.items()
                                       if k not in ("norm_reward",)})
        callbacks.append(EvalCallback(
            eval_env, n_eval_episodes=len(columns), eval_freq=max(eval_freq // n_envs, 1),
            best_model_save_path=str(out / "best"), log_path=str(out / "eval"),
            deterministic=True, verbose=0,
            callback_on_new_best=SaveVecNormalize(out / "best" / VECNORM_NAME)))
    return CallbackList(callbacks), columns, stopper


def _jsonable_env_kwargs(raw: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in raw.items():
        if isinstance(v, Column | ColumnDistribution):
            v = asdict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[k] = v
    return out


def train(algo: str, *, out_dir: str | Path, timesteps: int | None = None,
          env_kwargs: dict[str, Any] | None = None, seed: int = 0, n_envs: int | None = None,
          resume: bool = False, tensorboard: bool = False,
          hyperparams: str | Path | HyperParams | None = None, eval_freq: int = 2000,
          eval_columns: int = 4, checkpoint_freq: int = 5000, progress: bool = True,
          torch_threads: int | None = 1, max_minutes: float | None = None,
          verbose: int = 0) -> TrainResult:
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
    """
    import torch
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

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
    latest = _latest(out) if resume else None
    if resume and latest is None:
        raise ValueError(f"--resume: nothing to resume in {out} (no checkpoint, no model)")
    if resume and (out / CONFIG_NAME).is_file():
        previous = json.loads((out / CONFIG_NAME).read_text())
        if previous.get("algo") != hp.algo:
            raise ValueError(f"--resume: {out} holds a {previous.get('algo')!r} model, "
                             f"not {hp.algo!r}")
    out.mkdir(parents=True, exist_ok=True)
    done_before = latest[0] if latest is not None else 0

    venv = VecMonitor(make_sb3_vec_env(n_envs, **env_kw))
    venv.seed(seed + done_before)  # a resumed run continues on fresh training columns
    norm = hp.normalize
    if latest is not None and latest[2] is not None:
        venv = VecNormalize.load(str(latest[2]), venv)
        venv.training = True
    elif norm is not None:
        venv = VecNormalize(venv, **norm)
    tb = str(out / "tb") if tensorboard else None
    if latest is not None:
        model = cls.load(str(latest[1]), env=venv, device="cpu", tensorboard_log=tb)
        if hp.algo == "sac" and latest[3] is not None:
            model.load_replay_buffer(str(latest[3]))
        model.set_random_seed(seed + done_before)
    else:
        model = cls(hp.policy, venv, seed=seed, device="cpu", tensorboard_log=tb,
                    # a copy: SB3 adds its own entries to the dict it is given
                    policy_kwargs=dict(hp.policy_kwargs) or None, verbose=verbose,
                    **hp.algo_kwargs)
    if max_minutes is not None and not max_minutes > 0:
        raise ValueError(f"max_minutes must be > 0, got {max_minutes!r}")
    callback, columns, stopper = _make_callbacks(
        out, hp, n_envs, env_kw, eval_freq, eval_columns, checkpoint_freq, norm,
        max_seconds=None if max_minutes is None else 60.0 * max_minutes)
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
                 "resumed_from": str(latest[1]) if latest is not None else None})
    import stable_baselines3

    config = {
        "algo": hp.algo, "env_id": ENV_ID, "num_timesteps": int(model.num_timesteps),
        "target_timesteps": total, "seed": seed, "n_envs": n_envs,
        "env_kwargs": _jsonable_env_kwargs(env_kw), "hyperparams": hp.describe(),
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


# --------------------------------------------------------------------------- agent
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
    column descriptors) and raises ValueError otherwise.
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
        self._vecnorm = None
        if vn_path is not None:
            kw = dict(self.train_env_kwargs)
            dummy = DummyVecEnv([lambda: BeadColumnEnv(**kw)])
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
        while True:
            action, _ = self.model.predict(self.normalize(obs), deterministic=self.deterministic)
            res = yield np.asarray(action, dtype=np.float64)
            obs = res.obs
