"""Moved to ``shakenv.models.timedomain.kernels``.

This path is kept so that old imports keep working.

The name is an alias of that module (one object, not a copy).
"""

import importlib
import sys

sys.modules[__name__] = importlib.import_module("shakenv.models.timedomain.kernels")
