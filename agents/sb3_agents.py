"""Moved to the package ``agents.sb3`` (hyperparams, callbacks, training, policy) and
``agents.env_kwargs``; this module re-exports the names so that existing code keeps
working."""

from agents.env_kwargs import (  # noqa: F401
    DEFAULT_ENV_KWARGS,
    VALIDATION_COLUMN_SEED,
    HeldOutColumns,
    build_env_kwargs,
    validation_columns,
)
from agents.sb3 import __doc__ as _doc  # noqa: F401
from agents.sb3.hyperparams import (  # noqa: F401
    ALGOS,
    HYPERPARAMS_DIR,
    HyperParams,
    load_hyperparams,
    parse_policy_kwargs,
)
from agents.sb3.policy import SB3Agent  # noqa: F401
from agents.sb3.training import TrainResult, train  # noqa: F401

__all__ = ["ALGOS", "DEFAULT_ENV_KWARGS", "HYPERPARAMS_DIR", "HeldOutColumns", "HyperParams",
           "SB3Agent", "TrainResult", "VALIDATION_COLUMN_SEED", "build_env_kwargs",
           "load_hyperparams", "parse_policy_kwargs", "train"]
