"""Typed hyperparameters of the stable-baselines3 agents, read from rl-baselines3-zoo-style
YAML files (``agents/hyperparams/<algo>.yml``): every key checked against the algorithm's
keyword arguments and converted to its type."""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from shakenv.env import ENV_ID

__all__ = ["ALGOS", "HYPERPARAMS_DIR", "HyperParams", "algo_class", "load_hyperparams",
           "parse_policy_kwargs"]

HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
ALGOS = ("ppo", "sac", "rppo")


def _algo_class(algo: str):
    """The algorithm class: PPO, SAC (stable-baselines3) or RecurrentPPO ("rppo",
    sb3-contrib: an LSTM policy that keeps its own memory of the episode)."""
    key = algo.lower()
    if key == "rppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    try:
        return classes[key]
    except KeyError:
        raise ValueError(f"unknown algorithm {algo!r}; choose from {list(ALGOS)}") from None


algo_class = _algo_class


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
    "rppo": {**_COMMON, "n_steps": _as_int, "batch_size": _as_int, "n_epochs": _as_int,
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
#: the ranges SB3 and the algorithms' definitions allow: (lowest, highest, lowest allowed
#: itself); checked here, so that a bad file fails in one line before any training
_RANGES: dict[str, tuple[float, float, bool]] = {
    "gamma": (0.0, 1.0, False), "gae_lambda": (0.0, 1.0, True), "tau": (0.0, 1.0, False),
    "learning_rate": (0.0, math.inf, False), "clip_range": (0.0, math.inf, False),
    "ent_coef": (0.0, math.inf, True), "vf_coef": (0.0, math.inf, True),
    "max_grad_norm": (0.0, math.inf, False), "batch_size": (2, math.inf, True),
    "n_steps": (1, math.inf, True), "n_epochs": (1, math.inf, True),
    "buffer_size": (1, math.inf, True), "learning_starts": (0, math.inf, True),
    "train_freq": (1, math.inf, True), "gradient_steps": (-1, math.inf, True),
    "target_update_interval": (1, math.inf, True), "sde_sample_freq": (-1, math.inf, True),
    "n_envs": (1, math.inf, True), "n_timesteps": (1, math.inf, True),
}


def _check_range(name: str, v: Any) -> Any:
    """v itself, or ValueError naming the hyperparameter and its range (schedules and
    strings such as "auto" are checked by their own parsers)."""
    if name not in _RANGES or not isinstance(v, int | float) or isinstance(v, bool):
        return v
    lo, hi, closed = _RANGES[name]
    if not ((v >= lo if closed else v > lo) and v <= hi):
        left = "[" if closed else "("
        right = "]" if math.isfinite(hi) else ")"
        raise ValueError(f"hyperparameter {name} must lie in {left}{lo:g}, {hi:g}{right}, "
                         f"got {v!r}")
    return v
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
    kwargs = {k: _check_range(k, schema[k](k, v)) for k, v in block.items() if k in schema}
    policy = block.get("policy", "MlpPolicy")
    if not isinstance(policy, str):
        raise ValueError(f"hyperparameter policy must be a string, got {policy!r}")
    norm = _parse_normalize(block.get("normalize", False))
    if norm is not None and "gamma" in kwargs and "gamma" not in norm:
        norm["gamma"] = kwargs["gamma"]  # the zoo's rule: reward scaling uses the discount
    return HyperParams(algo=algo, policy=policy,
                       n_envs=_check_range("n_envs", _as_int("n_envs", block.get("n_envs", 1))),
                       n_timesteps=_check_range("n_timesteps", _as_int(
                           "n_timesteps", block.get("n_timesteps", 10_000))),
                       normalize=norm, algo_kwargs=kwargs,
                       policy_kwargs=parse_policy_kwargs(block.get("policy_kwargs")),
                       source=str(path))
