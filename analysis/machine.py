"""One line describing this machine, for the tables benchmarks print."""

from __future__ import annotations

import platform

import numpy as np

__all__ = ["available_cores", "machine_line"]


def available_cores() -> int:
    """The cores this process may run on (its affinity where the OS says, else all)."""
    import os

    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))


def machine_line() -> str:
    """One line describing this machine (for the README tables)."""
    import numba

    cores = available_cores()
    return (f"{platform.processor() or platform.machine()}, {cores} cores, Python "
            f"{platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}")
