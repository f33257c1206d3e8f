"""Progress bars of the command line: one bar per job, none where stderr is not a terminal.

Every bar of ``analysis`` and ``agents`` comes from :func:`progress_bar`. A bar shows only
if the caller asks for it, stderr is a terminal (a log file, ``make demo > log 2>&1``, gets
no carriage-return fragments) and no other bar of ours is open: a job's inner loops (the
figures' omega_max scans inside the figures loop, a critical curve inside a figure) stay
quiet under the job's own bar instead of printing a line per update.
``SHAKENV_PROGRESS=1`` forces bars on (e.g. to watch a job through ``tee``), ``=0`` off.
"""

from __future__ import annotations

import os
import sys
import threading

from tqdm.auto import tqdm

__all__ = ["close_all", "progress_bar", "progress_enabled"]

_lock = threading.Lock()
_open: list[tqdm] = []


def progress_enabled(requested: bool = True) -> bool:
    """Whether a new bar would show: requested, stderr a terminal, no bar of ours open."""
    if not requested:
        return False
    forced = os.environ.get("SHAKENV_PROGRESS", "").strip()
    if forced in ("0", "1"):
        tty = forced == "1"
    else:
        try:
            tty = sys.stderr.isatty()
        except (AttributeError, ValueError):  # replaced or closed stderr
            tty = False
    with _lock:
        return tty and not any(not b.disable for b in _open)


class _Bar(tqdm):
    def close(self) -> None:
        with _lock:
            if self in _open:
                _open.remove(self)
        super().close()


def progress_bar(iterable=None, *, enabled: bool = True, **kwargs) -> tqdm:
    """A tqdm bar on stderr, disabled unless :func:`progress_enabled` (``enabled``).

    Use it like ``tqdm`` (as an iterator or with ``update``); close it (or exhaust it, or
    use it as a context manager) so that the next job may show its bar.
    """
    show = progress_enabled(enabled)
    bar = _Bar(iterable, disable=not show, file=sys.stderr, **kwargs)
    if show:  # a disabled bar is never closed by tqdm's iterator: do not keep it
        with _lock:
            _open.append(bar)
    return bar


def close_all() -> None:
    """Close every open bar (before an error message, so that it starts on its own line)."""
    with _lock:
        bars = list(_open)
    for bar in bars:
        try:
            bar.close()
        except Exception:  # noqa: BLE001 - a broken bar must not hide the error itself
            pass
    for bar in list(getattr(tqdm, "_instances", ())):  # bars made elsewhere (SB3)
        try:
            bar.close()
        except Exception:  # noqa: BLE001
            pass
