"""The Gymnasium environment ``shakenv/BeadColumn-v0``: a search for the fluidization onset.

* ``shakenv.env.bead_column``: ``BeadColumnEnv``, one column and one search per episode;
* ``shakenv.env.vector``: the batched vector env and the stable-baselines3 ``VecEnv``;
* ``shakenv.env.distribution``: ``ColumnDistribution``, columns drawn per episode.

The id is registered (``register_envs``, run by ``import shakenv``) with string entry
points, as Gymnasium registers its own environments: the env modules are imported only
when ``gymnasium.make("shakenv/BeadColumn-v0")`` builds one.
"""

from __future__ import annotations

__all__ = ["BeadColumnEnv", "ColumnDistribution", "ENV_ID", "register_envs"]

ENV_ID = "shakenv/BeadColumn-v0"


def register_envs() -> None:
    """Register ``shakenv/BeadColumn-v0`` with Gymnasium (once; later calls do nothing)."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="shakenv.env.bead_column:BeadColumnEnv",
                     vector_entry_point="shakenv.env.vector:BeadColumnVectorEnv")


def __getattr__(name: str):
    # the env classes are imported on first use, not with the package
    if name == "BeadColumnEnv":
        from shakenv.env.bead_column import BeadColumnEnv

        return BeadColumnEnv
    if name == "ColumnDistribution":
        from shakenv.env.distribution import ColumnDistribution

        return ColumnDistribution
    raise AttributeError(f"module 'shakenv.env' has no attribute {name!r}")
