"""shakenv: onset of fluidization in a vertically shaken column of Hertzian beads.

Layers: ``shakenv`` (physics, simulator, Gymnasium env) <- ``analysis`` (theory,
critical-drive search, figures, benchmarks, sweeps) <- ``agents``. Nothing here imports
``analysis`` or ``agents``.
"""

from shakenv.column import Column
from shakenv.drive import Drive
from shakenv.linear import linear_inverse_response, linear_response
from shakenv.periodic import OnsetOrbit, PeriodicOrbit, onset_orbit, periodic_orbit
from shakenv.simulate import SimResult, simulate, simulate_batch, stability_limits

__version__ = "0.1.0"

import shakenv.env  # noqa: E402,F401  (registers shakenv/BeadColumn-v0 with Gymnasium)
from shakenv.env import BeadColumnEnv, ColumnDistribution  # noqa: E402

__all__ = [
    "BeadColumnEnv", "Column", "ColumnDistribution", "Drive", "OnsetOrbit", "PeriodicOrbit",
    "SimResult", "linear_inverse_response", "linear_response", "onset_orbit",
    "periodic_orbit", "simulate", "simulate_batch", "stability_limits", "__version__",
]
