"""The nonlinear response |A_N / A0| against w0 at fractions of the onset (periodic orbits).

At a fixed Froude number Gamma, the periodic orbits are continued in w0 by pseudo-arclength
(``shakenv.models.periodic.orbit.orbit_branch``); as Gamma approaches the column's minimum
onset the contacts soften over a larger part of the cycle and the resonance bends towards
lower frequencies. Folds (turning points of w0 on a branch where the orbits are resolved and
hold: coexisting orbits, hysteresis) are marked. Panel (a): the paper's column
(beta = 127 m²/s); panel (b): the same column weakly damped (beta = 10 m²/s).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from analysis.critical import critical_curve
from analysis.progress import progress_bar
from analysis.theory import response_minimum
from shakenv import Column, linear_response
from shakenv.models.periodic.orbit import orbit_branch

__all__ = ["FRACTIONS", "make_response", "response_data"]

#: Gamma as fractions of the minimum of Gamma_c(w0) (force criterion) over the window
FRACTIONS = (0.05, 0.5, 0.8, 0.95)
PANELS = ((127.0, (70.0, 190.0)), (10.0, (95.0, 140.0)))


def response_data(progress: bool = False, harmonics: int = 24) -> list[dict]:
    """Per panel: beta, the window, min Gamma_c over 7 frequencies around the theory's
    response minimum (the converged ones: a grid minimum, above the column's own where
    the resonance is sharper than the grid, as at beta = 10), and one branch per
    fraction of it."""
    out = []
    jobs = [(beta, win) for beta, win in PANELS]
    for beta, (lo, hi) in progress_bar(jobs, desc="response branches", enabled=progress):
        col = Column.paper().replace(beta=beta)
        # the minimum of Gamma_c lies near the theory's response minimum
        w_th = response_minimum(col).omega
        om = np.linspace(0.92 * w_th, 1.04 * w_th, 7)
        cc = critical_curve(col, om, criterion="force", model="periodic", rtol=1e-4,
                            progress=False)
        g_min = min(c.gamma for c in cc if c.converged)
        branches = []
        for f in FRACTIONS:
            br = orbit_branch(col, gamma=f * g_min, start=lo, stop=hi, harmonics=harmonics,
                              step=0.01, max_points=800)
            branches.append((f, br))
        w = np.linspace(lo, hi, 400)
        out.append({"beta": beta, "window": (lo, hi), "gamma_min": g_min,
                    "branches": branches, "omega_lin": w,
                    "linear": np.abs(linear_response(col, w))})
    return out


def make_response(column: Column | None = None, progress: bool = False,
                  data: list[dict] | None = None) -> Figure:
    """The figure (the paper's column and its weakly damped variant; ``column`` unused)."""
    if column is not None and column != Column.paper():
        raise ValueError("the response figure is drawn for the paper's column only")
    panels = data or response_data(progress=progress)
    fig = Figure(figsize=(10.0, 4.2))
    axes = fig.subplots(1, len(panels))
    for ax, d, tag in zip(axes, panels, "ab", strict=False):
        ax.plot(d["omega_lin"], d["linear"], ":", color="0.4", label="discrete linear model")
        for k, (f, br) in enumerate(d["branches"]):
            ax.plot(br.omega, np.abs(br.response), "-", color=f"C{k}",
                    label=rf"$\Gamma = {f:g}\,\min\Gamma_c$ = {f * d['gamma_min']:.3g}")
            for i in br.folds:
                ax.plot(br.omega[i], abs(br.response[i]), "kx", ms=7)
        if any(br.folds for _, br in d["branches"]):
            ax.plot([], [], "kx", label="fold")
        ax.set_xlim(*d["window"])
        ax.set_xlabel(r"drive frequency $\omega_0$ (rad/s)")
        ax.set_ylabel(r"$|A_N / A_0|$ (fundamental)")
        # the minimum over the 7 converged onsets of response_data's grid, not the
        # column's minimum: at beta = 10 the resonance is sharper than the grid, and near
        # 117.6-118.5 rad/s fresh onsets fail where the orbit family folds (continued ones
        # converge there at ~0.0263-0.0266, 10 % below this grid's 0.0292)
        ax.set_title(rf"({tag}) $\beta = {d['beta']:g}$ m$^2$/s, N = 60: "
                     rf"$\min\Gamma_c$ on a 7-point grid = {d['gamma_min']:.4f}", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle("Nonlinear response of the periodic orbit at fractions of the onset",
                 fontsize=10)
    fig.tight_layout()
    return fig
