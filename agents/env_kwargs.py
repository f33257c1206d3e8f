"""``BeadColumnEnv`` keyword arguments from JSON-style ones, the training and validation
columns: what training and evaluation share (no RL library is imported here)."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict
from typing import Any

import gymnasium as gym
import numpy as np

from shakenv.column import Column
from shakenv.env import BeadColumnEnv, ColumnDistribution

__all__ = ["DEFAULT_ENV_KWARGS", "HeldOutColumns", "VALIDATION_COLUMN_SEED",
           "build_env_kwargs", "jsonable_env_kwargs", "validation_columns"]

#: Training env defaults: the env's default model ("curve") on columns drawn per episode.
DEFAULT_ENV_KWARGS: dict[str, Any] = {"column_distribution": True}
VALIDATION_COLUMN_SEED = 10_000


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

    def skip(self, resets: int) -> None:
        """Go on as if ``resets`` resets had happened (a resumed training's evaluations)."""
        self._next += int(resets)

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
    dist = dist.continuous()  # held out: never the training pool's columns
    rng = np.random.default_rng(seed)
    return [dist.sample(rng) for _ in range(n)]


def _jsonable_env_kwargs(raw: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in raw.items():
        if isinstance(v, Column | ColumnDistribution):
            v = asdict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[k] = v
    return out


jsonable_env_kwargs = _jsonable_env_kwargs
