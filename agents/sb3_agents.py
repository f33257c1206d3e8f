"""Moved to the package ``agents.sb3`` (hyperparams, callbacks, training, policy) and
``agents.env_kwargs``; this module re-exports the names so that existing code keeps
working."""

from agents.sb3 import *  # noqa: F403
from agents.sb3 import __all__  # noqa: F401
