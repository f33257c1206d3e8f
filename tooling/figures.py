"""The paper's figures, one function per figure, and ``write_figures`` to save them.

Each ``make_<name>(column=None, progress=False)`` returns a ``matplotlib.figure.Figure``
built without pyplot (no global state, no GUI backend: the figure renders through the
non-interactive Agg canvas when saved). ``FIGURES`` maps a name to its function;
``write_figures`` writes ``<name>.png`` and ``<name>.pdf`` for each. To add a figure,
write ``make_<name>`` and register it in ``FIGURES``.

Model figures: ``fig1`` (``tooling.fig1``), the paper's Fig. 1 (theory, discrete linear
model, small-amplitude simulation, the simulated Gamma_c and the periodic model's onset;
~20 s); ``response`` (``tooling.response_figure``), the periodic orbits' response against
w0 at fractions of the onset, folds marked (~1 min).

Theory figures (from :mod:`analysis.theory`; paper's scene unless a column is given):

* ``fig2``: R^{-1}(w) for beta = 0, 100, ..., 1000 m²/s (the paper's Fig. 2).
* ``fig3``: w_max against beta, with a close-up of the steps at small beta (Fig. 3).
* ``fig4``: R^{-1}(w) for beta = 10, 20, ..., 100 m²/s and the elastic curve (Fig. 4).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from analysis import theory
from analysis.progress import progress_bar
from shakenv.column import Column
from tooling.fig1 import make_fig1
from tooling.response_figure import make_response

__all__ = ["FIGURES", "make_fig1", "make_fig2", "make_fig3", "make_fig4", "make_response",
           "write_figures"]

_FIGSIZE = (6.4, 4.8)
_WIDE = (8.0, 4.8)  # room for a legend outside the axes
_DPI = 150


def _paper(column: Column | None) -> Column:
    return Column.paper() if column is None else column


def _unit_line(ax) -> None:
    ax.axhline(1.0, color="0.4", lw=0.8, ls=":", label=r"$R^{-1} = 1$")


def _response_panel(ax, column: Column, betas: Iterable[float], omegas: np.ndarray,
                    cmap: str) -> None:
    """R^{-1} curves for several beta (colour = beta) plus the elastic curve dash-dotted."""
    cm = matplotlib.colormaps[cmap]
    ax.plot(omegas, theory.inverse_response(column.replace(beta=0.0), omegas), "k-.", lw=1.0,
            label=r"elastic, $\beta = 0$")
    positive = [float(b) for b in betas if b > 0]
    for i, b in enumerate(positive):
        colour = cm(0.1 + 0.8 * i / max(len(positive) - 1, 1))
        ax.plot(omegas, theory.inverse_response(column.replace(beta=b), omegas), color=colour,
                lw=1.2, label=rf"$\beta = {b:g}$ m$^2$/s")
    _unit_line(ax)
    ax.set_xlabel(r"drive frequency $\omega_0$ (rad/s)")
    ax.set_ylabel(r"inverse response $R^{-1}$ (dimensionless)")
    ax.set_xlim(0.0, omegas[-1])


def make_fig2(column: Column | None = None, progress: bool = False) -> Figure:
    """The paper's Fig. 2: R^{-1}(w) over 0-400 rad/s for beta = 0, 100, ..., 1000 m²/s.

    The other parameters are the column's (default: the paper's scene). Bottom to top:
    increasing beta; the elastic curve (beta = 0) is dash-dotted.
    """
    col = _paper(column)
    omegas = np.linspace(0.0, 400.0, 2001)
    fig = Figure(figsize=_WIDE, layout="constrained")
    ax = fig.add_subplot()
    _response_panel(ax, col, np.arange(0.0, 1001.0, 100.0), omegas, "viridis")
    ax.set_ylim(0.0, 1.6)
    ax.set_title(r"Fig. 2: inverse response, $\beta$ = 0, 100, ..., 1000 m$^2$/s")
    fig.legend(fontsize=7, loc="outside right upper")
    return fig


def _omega_max_curve(column: Column, betas: np.ndarray, progress: bool, desc: str) -> np.ndarray:
    """w_max (rad/s) for each beta; ``theory.omega_max`` caches each value."""
    it = progress_bar(betas, desc=desc, leave=False, enabled=progress)
    return np.array([theory.omega_max(column.replace(beta=float(b))) for b in it])


def _with_breaks(x: np.ndarray, y: np.ndarray, jump: float) -> tuple[np.ndarray, np.ndarray]:
    """Insert NaN where |dy| > jump, so a line plot shows steps instead of risers."""
    cut = np.flatnonzero(np.abs(np.diff(y)) > jump) + 1
    return np.insert(x, cut, np.nan), np.insert(y, cut, np.nan)


def make_fig3(column: Column | None = None, progress: bool = False) -> Figure:
    """The paper's Fig. 3: w_max (end of the amplifying range R^{-1} < 1) against beta.

    Main panel: beta from 1 to 1000 m²/s on a log axis, with the strong-damping limit
    2 sqrt(2 kappa) / ell dotted. Inset: close-up of the steps, beta = 5-60 m²/s on a
    linear axis, where w_max jumps from one well to the next.
    """
    col = _paper(column)
    betas = np.geomspace(1.0, 1000.0, 300)
    close = np.linspace(5.0, 60.0, 441)
    w_main = _omega_max_curve(col, betas, progress, "fig3 omega_max")
    w_close = _omega_max_curve(col, close, progress, "fig3 close-up")
    jump = 0.25 * float(np.ptp(theory.resonances(col, 2)))  # a quarter well spacing

    fig = Figure(figsize=_FIGSIZE, layout="constrained")
    ax = fig.add_subplot()
    ax.plot(*_with_breaks(betas, w_main, jump), "C0-", lw=1.4, label=r"$\omega_{\max}(\beta)$")
    ax.axhline(theory.omega_max_strong_damping(col), color="0.4", lw=0.8, ls=":",
               label=r"$\beta\to\infty$: $2\sqrt{2\kappa}/\ell$")
    ax.set_xscale("log")
    ax.set_xlabel(r"dissipative constant $\beta$ (m$^2$/s)")
    ax.set_ylabel(r"$\omega_{\max}$ (rad/s)")
    ax.set_title(r"Fig. 3: upper end of the amplifying range $R^{-1} < 1$")
    ax.legend(loc="lower left", fontsize=8)

    inset = ax.inset_axes((0.52, 0.45, 0.45, 0.5))
    inset.plot(*_with_breaks(close, w_close, jump), "C3-", lw=1.2)
    inset.set_xlabel(r"$\beta$ (m$^2$/s)", fontsize=7)
    inset.set_ylabel(r"$\omega_{\max}$ (rad/s)", fontsize=7)
    inset.set_title("close-up of the steps", fontsize=7)
    inset.tick_params(labelsize=6)
    return fig


def make_fig4(column: Column | None = None, progress: bool = False) -> Figure:
    """The paper's Fig. 4: R^{-1}(w) over 0-900 rad/s for beta = 10, 20, ..., 100 m²/s.

    With the elastic curve dash-dotted; the higher wells that make the steps of Fig. 3
    are visible.
    """
    col = _paper(column)
    omegas = np.linspace(0.0, 900.0, 3001)
    fig = Figure(figsize=_WIDE, layout="constrained")
    ax = fig.add_subplot()
    _response_panel(ax, col, np.arange(10.0, 101.0, 10.0), omegas, "plasma")
    ax.set_ylim(0.0, 1.6)
    ax.set_title(r"Fig. 4: inverse response, $\beta$ = 10, 20, ..., 100 m$^2$/s")
    fig.legend(fontsize=7, loc="outside right upper")
    return fig


FIGURES: dict[str, Callable[..., Figure]] = {
    "fig1": make_fig1,
    "response": make_response,
    "fig2": make_fig2,
    "fig3": make_fig3,
    "fig4": make_fig4,
}


def write_figures(out_dir: str | Path, names: Iterable[str] | None = None,
                  progress: bool = True) -> list[Path]:
    """Write figures as PNG and PDF into ``out_dir`` (created if missing).

    Parameters
    ----------
    out_dir : str or Path
        Output folder.
    names : iterable of str, optional
        Keys of ``FIGURES`` (default: all, in registry order).
    progress : bool
        Show a tqdm progress bar (on stderr).

    Returns
    -------
    list of Path
        The files written, ``<name>.png`` then ``<name>.pdf`` per figure.
    """
    chosen = list(FIGURES) if names is None else list(names)
    unknown = [n for n in chosen if n not in FIGURES]
    if unknown:
        raise ValueError(f"unknown figure name(s) {unknown}; choose from {sorted(FIGURES)}")
    if not chosen:
        raise ValueError(f"no figure names given; choose from {sorted(FIGURES)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name in progress_bar(chosen, desc="figures", enabled=progress):
        fig = FIGURES[name](progress=progress)
        for ext in ("png", "pdf"):
            path = out / f"{name}.{ext}"
            fig.savefig(path, dpi=_DPI)
            written.append(path)
    return written
