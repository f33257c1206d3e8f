"""Fig. 1 of the paper, with the discrete linear model added.

R^{-1}_el (theory, beta = 0, dash-dotted), R^{-1}_sa (simulated response at A0 = 0.01 mm,
circles), R^{-1}_theo (dissipative theory, beta = 127 m²/s, full line), Gamma_c(w0) (direct
simulation with the paper's bisection, geometric criterion, dashed), the discrete linear
model (N = 60), and Gamma_c(w0) of the periodic-orbit model (force criterion, continued in
w0 over a dense grid from 40 rad/s, full line).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from analysis.critical import critical_curve
from shakenv import Column, Drive, linear_inverse_response, simulate
from shakenv.models.continuum import inverse_response

__all__ = ["fig1_data", "make_fig1"]

OMEGA_RANGE = (2.0, 250.0)
PERIODIC_FROM = 40.0  # rad/s, lowest frequency of the periodic model's curve


def fig1_data(n_points: int = 25, n_gamma: int = 48, progress: bool = False) -> dict:
    """The curves of Fig. 1 on the paper's scene (rad/s and dimensionless values)."""
    col = Column.paper()
    elastic = col.replace(beta=0.0)
    w = np.linspace(0.0, OMEGA_RANGE[1], 600)
    w_sa = np.linspace(10.0, OMEGA_RANGE[1], n_points)
    r_sa = np.array([simulate(col, Drive(1e-5, om)).inverse_response for om in w_sa])
    w_gc = np.linspace(10.0, OMEGA_RANGE[1], n_gamma)
    crit = critical_curve(col, w_gc, search="bisect", model="timedomain", progress=progress)
    # the periodic curve starts at 40 rad/s: below it the onset orbit is weightless at the
    # top once a cycle and needs H = 140-200 harmonics (one onset 3-6 s at 30-40 rad/s,
    # 36-72 s at 15-20 rad/s on 2 cores); the time-domain curve covers that range
    w_po = np.linspace(PERIODIC_FROM, OMEGA_RANGE[1], 4 * n_gamma)
    po = critical_curve(col, w_po, criterion="force", model="periodic", rtol=1e-5,
                        progress=progress)
    ok = np.array([c.converged for c in po])
    return {"omega": w, "elastic": inverse_response(elastic, w),
            "theory": inverse_response(col, w), "linear": linear_inverse_response(col, w),
            "omega_sa": w_sa, "simulated": r_sa, "omega_gc": w_gc,
            "gamma_c": np.array([c.gamma for c in crit]),
            "omega_po": w_po[ok], "gamma_po": np.array([c.gamma for c in po])[ok]}


def make_fig1(column: Column | None = None, progress: bool = False, data: dict | None = None
              ) -> Figure:
    """Fig. 1 as a matplotlib Figure (paper's scene; ``column`` must be None or the paper's)."""
    if column is not None and column != Column.paper():
        raise ValueError("fig1 is drawn for the paper's column (Column.paper()) only")
    d = data or fig1_data(progress=progress)
    fig = Figure(figsize=(6.5, 4.5))
    ax = fig.subplots()
    ax.plot(d["omega"], d["elastic"], "-.", color="0.4", label=r"$R^{-1}_{el}$ theory, $\beta=0$")
    ax.plot(d["omega"], d["theory"], "-", color="C0",
            label=r"$R^{-1}_{theo}$ theory, $\beta=127\,$m$^2$/s")
    ax.plot(d["omega"], d["linear"], ":", color="C2", label=r"discrete linear model, $N=60$")
    ax.plot(d["omega_sa"], d["simulated"], "o", mfc="none", color="C1",
            label=r"$R^{-1}_{sa}$ simulation, $A_0=0.01\,$mm")
    ax.plot(d["omega_gc"], d["gamma_c"], "--", color="C3", marker=".",
            label=r"$\Gamma_c$ simulation (bisection, geometric)")
    if "omega_po" in d:
        ax.plot(d["omega_po"], d["gamma_po"], "-", color="C4", lw=1.2,
                label=r"$\Gamma_c$ periodic orbit (force)")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlim(0, OMEGA_RANGE[1])
    ax.set_ylim(0, 1.6)
    ax.set_xlabel(r"drive frequency $\omega_0$ (rad/s)")
    ax.set_ylabel(r"$R^{-1}$, $\Gamma_c$ (dimensionless)")
    ax.set_title("Fig. 1: response and critical Froude number, paper's scene")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig
