"""An independent, slow reference for the bead-column simulator (tests only).

The equations of motion of docs/physics.md §1, written again from the document and not
from ``shakenv.kernels`` (nothing here imports it), in plain numpy and integrated by
``scipy.integrate.solve_ivp`` with a stiff solver and a banded Jacobian pattern:

* beads j = 0..N, bead 0 the table; r = L / (2N),
  c = kappa / (4 sqrt(2) r^{5/2}), d = beta / (4 sqrt(2) r^{5/2});
* static overlaps Xi_k = ((N - k) g / c)^{2/3};
* perturbation state w_j = u_j - U_j, v_j = dw_j/dt; overlap xi_k = Xi_k + w_k - w_{k+1};
* absolute contact force per mass f_k = c xi^{3/2} + d xi^{1/2} dxi/dt for xi > 0, clamped
  to f_k >= 0 (a contact never pulls), 0 for xi <= 0;
* d²w_j/dt² = f_{j-1} - f_j - g (j = 1..N, f_N = 0): the static state has
  f_{j-1} - f_j = g, so U_j itself does not move.

This is the "absolute-force" form the kernels avoid (they subtract the static load
analytically); at the small N used in the tests the cancellation in f_{j-1} - f_j - g
costs ~1e-16 of the static load, far below every tolerance built on it.

The table follows z_0(t) = a(t) cos(omega t), with the smooth start
a(t) = A0 (1 - cos(pi t / T_ramp)) / 2 for t < T_ramp (``simulate(start="rest")``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.sparse import diags

__all__ = ["RefColumn", "table_motion", "accelerations", "solve_column", "hamiltonian",
           "restitution_wall", "restitution_series"]


@dataclass(frozen=True)
class RefColumn:
    """The five parameters that enter, and the constants derived from them (SI)."""

    n_beads: int
    length: float
    kappa: float
    beta: float
    gravity: float

    @classmethod
    def of(cls, column) -> RefColumn:
        """Read the five fields of a ``shakenv.Column`` (and nothing it derives)."""
        return cls(int(column.n_beads), float(column.length), float(column.kappa),
                   float(column.beta), float(column.gravity))

    @property
    def r(self) -> float:
        return self.length / (2.0 * self.n_beads)

    @property
    def c(self) -> float:
        return self.kappa / (4.0 * math.sqrt(2.0) * self.r ** 2.5)

    @property
    def d(self) -> float:
        return self.beta / (4.0 * math.sqrt(2.0) * self.r ** 2.5)

    @property
    def xi_static(self) -> np.ndarray:
        """Xi_k, k = 0..N-1 (m): contact k carries N - k beads."""
        k = np.arange(self.n_beads)
        return ((self.n_beads - k) * self.gravity / self.c) ** (2.0 / 3.0)

    @property
    def omega_scale(self) -> float:
        """A generous bound on the chain's highest frequency (rad/s), for velocity atol."""
        return 2.0 * math.sqrt(1.5 * self.c * math.sqrt(self.xi_static[0]))


def table_motion(t: float, amp: float, omega: float, ramp_time: float = 0.0):
    """Table displacement (m) and velocity (m/s) at time t."""
    if ramp_time > 0.0 and t < ramp_time:
        a = 0.5 * amp * (1.0 - math.cos(math.pi * t / ramp_time))
        da = 0.5 * amp * math.pi / ramp_time * math.sin(math.pi * t / ramp_time)
    else:
        a, da = amp, 0.0
    return a * math.cos(omega * t), da * math.cos(omega * t) - a * omega * math.sin(omega * t)


def contact_forces(col: RefColumn, w_all: np.ndarray, v_all: np.ndarray) -> np.ndarray:
    """Absolute clamped contact forces f_k per mass (m/s²) for full states (beads 0..N)."""
    xi = col.xi_static + w_all[:-1] - w_all[1:]
    dxi = v_all[:-1] - v_all[1:]
    root = np.sqrt(np.where(xi > 0.0, xi, 0.0))  # never the root of a negative number
    f = col.c * root ** 3 + col.d * root * dxi
    return np.where(xi > 0.0, np.maximum(f, 0.0), 0.0)


def accelerations(col: RefColumn, w_all: np.ndarray, v_all: np.ndarray) -> np.ndarray:
    """d²w_j/dt² for j = 1..N: f_{j-1} - f_j - g with f_N = 0."""
    f = np.append(contact_forces(col, w_all, v_all), 0.0)
    return f[:-1] - f[1:] - col.gravity


def _pattern(n: int):
    """Jacobian sparsity of the interleaved state (w_1, v_1, w_2, v_2, ...): band (3, 2)."""
    m = 2 * n
    return diags([np.ones(m - abs(k)) for k in range(-3, 3)], list(range(-3, 3)),
                 shape=(m, m), format="csc")


def solve_column(column, amp: float, omega: float, t_eval: np.ndarray, *, w0=None, v0=None,
                 ramp_time: float = 0.0, method: str = "Radau", rtol: float = 1e-10,
                 atol_scale: float = 1e-10):
    """Integrate the column from (w0, v0) at t = 0 (default: the static state at rest).

    Parameters
    ----------
    column : shakenv.Column or RefColumn
    amp, omega, ramp_time : float
        Table drive A0 (m), omega (rad/s), ramp duration (s; 0 = none).
    t_eval : (M,) array
        Output times (s).
    w0, v0 : (N+1,) arrays, optional
        Initial perturbation state (entries 0, the table, are ignored).
    method : str
        A stiff solve_ivp method ("Radau", "BDF" or "LSODA").
    rtol : float
        Relative tolerance.
    atol_scale : float
        Absolute tolerance in units of the top static overlap Xi_{N-1} for positions,
        times ``omega_scale`` for velocities.

    Returns
    -------
    t, w, v : (M,), (M, N+1), (M, N+1)
        The table's entries (column 0) are filled from the drive.
    """
    col = column if isinstance(column, RefColumn) else RefColumn.of(column)
    n = col.n_beads
    w_init = np.zeros(n + 1) if w0 is None else np.asarray(w0, dtype=float)
    v_init = np.zeros(n + 1) if v0 is None else np.asarray(v0, dtype=float)
    y0 = np.empty(2 * n)
    y0[0::2] = w_init[1:]
    y0[1::2] = v_init[1:]
    atol = np.empty(2 * n)
    atol[0::2] = atol_scale * col.xi_static[-1]
    atol[1::2] = atol_scale * col.xi_static[-1] * col.omega_scale
    w_all = np.empty(n + 1)
    v_all = np.empty(n + 1)

    def rhs(t, y):
        w_all[0], v_all[0] = table_motion(t, amp, omega, ramp_time)
        w_all[1:] = y[0::2]
        v_all[1:] = y[1::2]
        out = np.empty_like(y)
        out[0::2] = y[1::2]
        out[1::2] = accelerations(col, w_all, v_all)
        return out

    t_eval = np.asarray(t_eval, dtype=float)
    opts = {"lband": 3, "uband": 2} if method == "LSODA" else {"jac_sparsity": _pattern(n)}
    sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), y0, method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol, **opts)
    if not sol.success:
        raise RuntimeError(f"reference solve_ivp failed: {sol.message}")
    m = t_eval.size
    w = np.empty((m, n + 1))
    v = np.empty((m, n + 1))
    w[:, 1:] = sol.y[0::2].T
    v[:, 1:] = sol.y[1::2].T
    for i, t in enumerate(t_eval):
        w[i, 0], v[i, 0] = table_motion(t, amp, omega, ramp_time)
    return t_eval, w, v


def hamiltonian(column, w_all: np.ndarray, v_all: np.ndarray) -> np.ndarray:
    """Total mechanical energy per bead mass, up to a constant (m²/s²), for a fixed table.

    H = sum_j v_j² / 2 + sum_k (2/5) c xi_k+^{5/2} + g sum_j w_j (j = 1..N, the table at
    w_0 = 0). Conserved at beta = 0. Accepts (N+1,) states or (M, N+1) stacks.
    """
    col = column if isinstance(column, RefColumn) else RefColumn.of(column)
    w_all = np.atleast_2d(w_all)
    v_all = np.atleast_2d(v_all)
    xi = col.xi_static + w_all[:, :-1] - w_all[:, 1:]
    pot = 0.4 * col.c * np.where(xi > 0.0, xi, 0.0) ** 2.5
    return (0.5 * np.sum(v_all[:, 1:] ** 2, axis=1) + np.sum(pot, axis=1)
            + col.gravity * np.sum(w_all[:, 1:], axis=1))


# ------------------------------------------------------------------ restitution (section 8)
C1 = math.gamma(0.6) * math.sqrt(math.pi) / (2.0 ** 0.2 * 5.0 ** 0.4 * math.gamma(2.1))
C2 = 0.6 * C1 * C1


def restitution_series(b_v: float) -> float:
    """The two-term series e = 1 - C1 x + C2 x², x = b v^{1/5} (Ramirez et al. 1999)."""
    return 1.0 - C1 * b_v + C2 * b_v * b_v


def restitution_wall(c: float, d: float, speed: float, rtol: float = 1e-11) -> float:
    """Restitution of a bead hitting an immovable wall, without gravity.

    Integrates xi'' = -f(xi, xi') with f = max(c xi^{3/2} + d xi^{1/2} xi', 0) from
    xi = 0, xi' = speed until the overlap closes again (a terminal event) and returns
    -xi'_out / speed. Dimensionless problem: e depends on b v^{1/5}, b = (d / c) c^{2/5}.
    """
    # scale time and length so that the integration runs at unit size
    x_scale = (speed * speed / c) ** 0.4  # ~ maximal overlap
    t_scale = x_scale / speed

    def rhs(t, y):
        xi, dxi = y[0] * x_scale, y[1] * speed
        root = math.sqrt(xi) if xi > 0.0 else 0.0
        f = max(c * root ** 3 + d * root * dxi, 0.0) if xi > 0.0 else 0.0
        return [dxi / x_scale * t_scale, -f / speed * t_scale]

    def closes(t, y):
        return y[0]

    closes.terminal = True
    closes.direction = -1
    sol = solve_ivp(rhs, (0.0, 100.0), [0.0, 1.0], method="DOP853", rtol=rtol,
                    atol=1e-14, events=closes, first_step=1e-6)
    if sol.status != 1:
        raise RuntimeError("reference collision did not end")
    return -float(sol.y_events[0][0][1])
