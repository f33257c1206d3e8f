"""One line describing this machine, for the tables benchmarks print."""

from __future__ import annotations

import platform

import numpy as np

__all__ = ["machine_line"]


def machine_line() -> str:
    """One line describing this machine (for the README tables)."""
    import os

    import numba

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"{platform.processor() or platform.machine()}, {cores} cores, Python "
            f"{platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}")
