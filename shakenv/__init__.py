"""shakenv: onset of fluidization in a vertically shaken column of Hertzian beads.

Layers: ``shakenv`` (physics, simulator, Gymnasium env) <- ``analysis`` (theory,
critical-drive search, figures, benchmarks, sweeps) <- ``agents``. Nothing here imports
``analysis`` or ``agents``.
"""

from shakenv.column import Column

__version__ = "0.1.0"

__all__ = ["Column", "__version__"]
