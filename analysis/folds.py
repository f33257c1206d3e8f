"""Folds of the periodic-orbit branches and the hysteresis they imply, confirmed in time.

Near the softened resonance of a weakly damped column the periodic orbits at a fixed drive
frequency can fold in the drive amplitude (an S-shaped branch: a low-response and a
high-response orbit coexist between two folds). Sweeping Gamma up from rest the column
follows the low branch to its fold and jumps; sweeping down from above it follows the high
branch. So the onset of separation depends on the direction of the sweep.

* ``amplitude_folds(column, omega)``: the branch from a small drive up to the onset of its
  top force (``shakenv.models.periodic.orbit.orbit_branch``), with its folds.
* ``sweep_up_down(column, omega, gammas)``: the time-domain check. One ``simulate`` per
  Gamma, each started from the final state of the one before (``state=``), up through
  ``gammas`` and back down; which drives separated on the way up and on the way down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shakenv import Column, Drive, simulate
from shakenv.column import check_positive
from shakenv.models.bounds import linear_threshold
from shakenv.models.periodic.orbit import OrbitBranch, orbit_branch

__all__ = ["HysteresisSweep", "amplitude_folds", "sweep_up_down"]


def amplitude_folds(column: Column, omega: float, *, gamma_start: float | None = None,
                    gamma_stop: float = 3.0, harmonics: int = 32) -> OrbitBranch:
    """The orbit branch at ``omega`` (rad/s) from Gamma = ``gamma_start`` (default 0.3 x
    the linear model's threshold, where the orbit is still nearly linear) up to its onset
    (the top force margin turning negative) or ``gamma_stop``; ``.folds`` and
    ``.fold_values`` give its resolved folds in Gamma."""
    omega = check_positive("omega", omega, unit="rad/s")
    if gamma_start is None:
        with np.errstate(all="ignore"):
            g_lin = float(linear_threshold(column, omega))
        gamma_start = 0.3 * g_lin if math.isfinite(g_lin) and g_lin > 0 else 1e-3
    return orbit_branch(column, omega=omega, start=gamma_start, stop=gamma_stop,
                        harmonics=harmonics, step=0.01, max_points=2000)


@dataclass(frozen=True)
class HysteresisSweep:
    """A sweep of Gamma up and then down at one drive frequency, in the time domain.

    Attributes
    ----------
    column : Column
    omega : float
        rad/s.
    criterion : str
    gamma_up, gamma_down : ndarray
        The drives of the two legs, in the order they ran.
    margin_up, margin_down : ndarray
        ``SimResult.margin`` of each run.
    separated_up, separated_down : ndarray of bool
    response_up, response_down : ndarray
        |A_N / A0| of each run (NaN where not measured).
    converged_up, converged_down : ndarray of bool
        Each run's own convergence verdict (``SimResult.converged``).
    """

    column: Column
    omega: float
    criterion: str
    gamma_up: np.ndarray
    margin_up: np.ndarray
    separated_up: np.ndarray
    response_up: np.ndarray
    converged_up: np.ndarray
    gamma_down: np.ndarray
    margin_down: np.ndarray
    separated_down: np.ndarray
    response_down: np.ndarray
    converged_down: np.ndarray

    @property
    def onset_up(self) -> float:
        """The first Gamma that separated on the way up (NaN if none)."""
        hit = np.nonzero(self.separated_up)[0]
        return float(self.gamma_up[hit[0]]) if hit.size else math.nan

    @property
    def release_down(self) -> float:
        """The lowest Gamma still separated on the way down (NaN if none)."""
        hit = np.nonzero(self.separated_down)[0]
        return float(self.gamma_down[hit[-1]]) if hit.size else math.nan

    @property
    def hysteresis(self) -> bool:
        """Some drive separated on one leg and held on the other."""
        up = dict(zip(self.gamma_up.tolist(), self.separated_up.tolist(), strict=True))
        return any(up.get(g, s) != s
                   for g, s in zip(self.gamma_down.tolist(), self.separated_down.tolist(),
                                   strict=True))


def _leg(column, omega, gammas, criterion, state, opts):
    margins, seps, resps, convs = [], [], [], []
    for g in gammas:
        res = simulate(column, Drive.from_froude(float(g), omega, column.gravity),
                       criterion=criterion, state=state, **opts)
        state = res.final_state
        margins.append(res.margin)
        seps.append(res.separated)
        resps.append(abs(res.response) if res.response is not None else math.nan)
        convs.append(res.converged)
    return (np.array(margins), np.array(seps), np.array(resps), np.array(convs), state)


def sweep_up_down(column: Column, omega: float, gammas, *, criterion: str = "force",
                  sim_options: dict | None = None) -> HysteresisSweep:
    """Sweep ``gammas`` (increasing) up and back down at ``omega`` in the time domain.

    The first run starts from the discrete linear steady state of the first (small) drive,
    the low-response branch; every later run starts from the state its predecessor ended
    in, so the column keeps the branch it is on until that branch ends (a fold) or
    separates. ``sim_options`` go to ``simulate`` (``state`` and ``start`` are set here).
    """
    omega = check_positive("omega", omega, unit="rad/s")
    g = np.asarray(gammas, dtype=float)
    if g.ndim != 1 or g.size < 2 or not np.all(np.diff(g) > 0) or not np.all(g > 0):
        raise ValueError("gammas must be an increasing sequence of at least 2 positive "
                         "Froude numbers")
    opts = {k: v for k, v in (sim_options or {}).items() if k not in ("state", "start")}
    m_up, s_up, r_up, c_up, state = _leg(column, omega, g, criterion, None, opts)
    down = g[::-1][1:]
    m_dn, s_dn, r_dn, c_dn, _ = _leg(column, omega, down, criterion, state, opts)
    return HysteresisSweep(column=column, omega=omega, criterion=criterion, gamma_up=g,
                           margin_up=m_up, separated_up=s_up, response_up=r_up,
                           converged_up=c_up, gamma_down=down, margin_down=m_dn,
                           separated_down=s_dn, response_down=r_dn, converged_down=c_dn)
