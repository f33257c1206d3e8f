"""shakenv: onset of fluidization in a vertically shaken column of Hertzian beads.

The physics layer: the column and drive (``Column``, ``Drive``), the models of the shaken
column in one table (``shakenv.models``: continuum theory, discrete linear model, periodic
orbit, time-domain simulator, and ``auto``), and the Gymnasium environment
(``shakenv.env``, registered as ``shakenv/BeadColumn-v0``). Nothing here imports the layers
above it (``analysis``, ``agents``, ``tooling``, ``shakenv_cli``); docs/architecture.md
draws the layers.
"""

# the old module paths (shakenv.simulate, shakenv.kernels, ...) are aliases of their new
# homes; load them before the functions of the same names are bound below
from shakenv import continuum, kernels, linear, periodic, periodic_kernels  # noqa: F401, I001
from shakenv import simulate as _simulate_module  # noqa: F401
from shakenv.column import Column
from shakenv.drive import Drive
from shakenv.env import ENV_ID, register_envs
from shakenv.models.linear import linear_inverse_response, linear_response
from shakenv.models.periodic.orbit import OnsetOrbit, PeriodicOrbit, onset_orbit, periodic_orbit
from shakenv.models.timedomain.simulate import SimResult, simulate, simulate_batch, stability_limits

__version__ = "0.1.0"

register_envs()

__all__ = [
    "BeadColumnEnv", "Column", "ColumnDistribution", "Drive", "ENV_ID", "OnsetOrbit",
    "PeriodicOrbit", "SimResult", "linear_inverse_response", "linear_response", "onset_orbit",
    "periodic_orbit", "simulate", "simulate_batch", "stability_limits", "__version__",
]


def __getattr__(name: str):
    # the env classes load Gymnasium's spaces and the env module only when first used
    if name in ("BeadColumnEnv", "ColumnDistribution"):
        from shakenv import env

        return getattr(env, name)
    raise AttributeError(f"module 'shakenv' has no attribute {name!r}")
