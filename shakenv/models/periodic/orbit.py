"""The periodic-orbit model: the steady state of the driven column below onset.

Below onset every contact of the driven column stays closed and the column settles on a
periodic orbit of the drive's period 2 pi / w0. Its unclamped top contact force first
touches zero exactly at the force criterion's onset, so the onset follows from the orbit
alone, with no transient to wait out and no time step bound by the stiffest mode.

``periodic_orbit(column, drive)`` solves the orbit by trigonometric collocation in the
perturbation coordinates (``shakenv.periodic_kernels`` has the equations), Newton's method
with the exact, block-tridiagonal Jacobian (O(N M³) per step, M = 2 H + 1 samples per
period), started from the discrete linear steady state and continued in the amplitude
where Newton alone does not converge. The number of harmonics H is chosen to meet ``rtol``
from an estimate of the spectral tail (see ``_tail``). Stability comes from the Floquet
multipliers of the orbit (the monodromy of the linearised dynamics, one period of an
L-stable integrator, its largest eigenvalues by Arnoldi).

``onset_orbit(column, omega)`` solves for the drive at which the orbit's top force minimum
is zero, by Newton on the bordered system (orbit and amplitude together).
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from shakenv.column import (
    Column,
    check_bool,
    check_instance,
    check_positive,
    check_rtol,
)
from shakenv.drive import Drive
from shakenv.models.linear import eigenfrequencies, linear_response, modal_decay_rates
from shakenv.models.periodic import kernels as PK

__all__ = ["PeriodicOrbit", "periodic_orbit", "onset_orbit", "OnsetOrbit", "lowest_supported_omega",
           "highest_supported_omega",
           "onset_sensitivities", "elimination_flops",
           "MAX_HARMONICS", "MIN_HARMONICS"]

MIN_HARMONICS = 4
#: Largest number of harmonics the model uses; beyond it (very low drive frequencies,
#: w0 below ~ w_1 / 100) it refuses and names the time-domain model.
MAX_HARMONICS = 200
#: Workspace budget (float64 numbers, ~8 bytes each) of the block elimination, N M².
MAX_WORKSPACE = 2.5e8
#: Newton stops after a full step that moved every strain by less than this: Newton with
#: the exact Jacobian converges quadratically, so the error left is of order STEP_TOL².
#: (A tighter test would stall at the rounding floor, ~1e-11 in strain at low drive
#: frequencies, where the column's stiffness spans many decades.)
STEP_TOL = 1e-9
NEWTON_MAXIT = 30
MAX_CONTINUATION_STEPS = 12
HARMONIC_GROWTH = 1.5  # factor on H when the tail estimate misses rtol
#: A chord step (the last factorisation reused) is kept only if it is at most this
#: fraction of the step before it: the error it leaves is then below 0.1 of that step, so
#: the stopping tests written for Newton's quadratic convergence keep their meaning.
CHORD_RATE = 0.1
#: from this many samples per period (M = 2 H + 1) the block elimination runs in single
#: precision (sgesv and sgemm: 1.35x faster than double at M = 145, 2.1x at 353 on this
#: machine, one thread), each fresh solve then refined against the exact Jacobian
SINGLE_FROM = 129
#: the refinement stops once every correction is below REFINE_TOL of its solution (the
#: Newton step's own relative error then; its next step is ~1e-10 x this one, which
#: leaves the stopping tests, made for quadratic steps, as they were), after at most
#: REFINE_STEPS
REFINE_TOL = 1e-10
REFINE_STEPS = 6
#: the elimination keeps each X_j = B_j^{-1} G_j (N M² more numbers, in the pivot blocks'
#: precision) while N M² is at most this, so that each back substitution is one product
#: per bead (``PK.back_substitute_x``); above it (large N and H) the X_j are applied as
#: B_j^{-1} G_j from the LU factors, in half the memory
X_STORE_MAX = 5e7


# --------------------------------------------------------------------------- threads
#: BLAS/LAPACK threads inside the periodic model's solves (set through threadpoolctl for
#: the duration of each public call; None leaves the libraries' own setting). The blocks
#: are small (M = 2 H + 1 ~ 17..401 samples): a multi-threaded OpenBLAS gains little on
#: them and, wherever the cores are shared (training, sweeps, the vector env, a test run
#: in parallel), oversubscribes them: measured on 2 cores at load ~4, one onset (N = 48,
#: beta = 56, 23.3 rad/s, rtol 1e-3) took 23 s with OpenBLAS's 2 threads, 1.1 s with 1;
#: the paper's column at 120 rad/s, rtol 1e-5, 62 ms against 32 ms.
BLAS_THREADS: int | None = 1


@lru_cache(maxsize=1)
def _blas_controller():
    import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS, which numba's LAPACK uses)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _blas_threads(func):
    """Run ``func`` with BLAS_THREADS BLAS threads (a decorator for the public solvers)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        ctx = contextlib.nullcontext() if BLAS_THREADS is None else \
            _blas_controller().limit(limits=BLAS_THREADS, user_api="blas")
        with ctx:
            return func(*args, **kwargs)

    return wrapper


# --------------------------------------------------------------------------- helpers
@lru_cache(maxsize=512)
def lowest_frequency(column: Column) -> float:
    """Lowest eigenfrequency w_1 (rad/s) of the linearised discrete column (cached)."""
    return float(eigenfrequencies(column, "extremes")[0])


@lru_cache(maxsize=64)
def _grid(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(D, D², cos tau) for M samples (read-only)."""
    d = PK.spectral_derivative(m)
    tau = 2.0 * math.pi * np.arange(m) / m
    d2 = d @ d
    c = np.cos(tau)
    for arr in (d, d2, c):
        arr.setflags(write=False)
    return d, d2, c


def default_harmonics(column: Column, omega: float) -> int:
    """First guess of H: the harmonics up to about twice the first resonance, at least 8."""
    w1 = lowest_frequency(column)
    return int(min(max(8, math.ceil(2.0 * w1 / omega)), MAX_HARMONICS))


@dataclass(frozen=True)
class _Tail:
    """Spectral tail of a signal: estimate of the truncation error, decay ratio, |c_H|."""

    estimate: float
    rho: float
    top: float
    harmonics: int

    def harmonics_at(self, target: float) -> int:
        """H at which the fitted geometric tail would be ``target`` (smaller than H where
        the estimate is below it; at least 0.6 H, and H itself if the fit is not
        geometric)."""
        h = self.harmonics
        if not (self.rho < 0.9 and self.rho > 0 and self.estimate > 0 and target > 0):
            return h
        shift = math.log(target / self.estimate) / math.log(self.rho)
        return int(max(math.ceil(0.6 * h), min(h, h + math.ceil(shift))))

    def harmonics_for(self, rtol: float) -> int:
        """H at which the geometric tail would fall to rtol / 2 (at least H + 2)."""
        h = self.harmonics
        if self.estimate <= rtol:
            return h
        if not self.rho < 0.9 or self.top <= 0:
            return 2 * h
        need = math.log(0.5 * rtol * (1.0 - self.rho) / (4.0 * self.top * self.rho))
        grow = math.ceil(need / math.log(self.rho))
        return int(min(max(h + 2, h + grow), 3 * h))


def _tail(f: np.ndarray) -> _Tail:
    """Truncation error estimate from the spectrum of samples f of a resolved signal.

    The collocation solution's error is of the order of the first neglected harmonics (the
    neglected tail plus its alias onto the kept ones). Fitting a geometric decay
    |c_h| ~ C rho^h to the envelope of the top third of the spectrum, the tail beyond H
    sums to |c_H| rho / (1 - rho); doubled for the alias, and over the two signs of h:
    4 |c_H| rho / (1 - rho). When the spectrum does not decay geometrically there
    (rho >= 0.9: not yet resolved), the estimate is 4 |c_H| H, deliberately pessimistic.
    (``PK.spectral_tail``; ``_Levels`` calibrates it on coarser levels, and
    ``tests/test_periodic.py`` checks it against refined solutions.)
    """
    est, rho, top = PK.spectral_tail(np.ascontiguousarray(f))
    return _Tail(float(est), float(rho), float(top), (f.shape[0] - 1) // 2)


# --------------------------------------------------------------------------- solver
def elimination_flops(n: int, m: int) -> float:
    """Flops of one block elimination (``PK.factor_solve``) for N beads and M samples:
    per bead a GEMM (2 M³), an LU (2/3 M³) and its solve with M + 2 right-hand sides
    (2 M³), ~4.7 N M³ in all."""
    return 4.7 * n * float(m) ** 3


def chord_flops(n: int, m: int) -> float:
    """Flops of one solve with a kept factorisation (``PK.forward_solve`` +
    ``back_substitute``) for two right-hand sides: per bead and side two triangular
    solves (2 M²) and two products with D (4 M²), ~12 N M² in all. The budget's unit,
    whichever back substitution runs (with the kept X_j it is one product, 2 M², per
    bead and side: the budgets keep the meaning they were set with)."""
    return 12.0 * n * float(m) ** 2


class _OverBudget(Exception):
    """Raised by ``_Solver.solve2`` when a search has spent its ``_Budget``."""


class _Budget:
    """Flops of block elimination a search may spend (4.7 N M³ per elimination): a
    deterministic cost cap, unlike a wall-clock one, so that a capped answer is still a
    pure function of its inputs."""

    def __init__(self, flops: float):
        self.flops = flops
        self.spent = 0.0
        self.count = 0

    def spend(self, flops: float, count: bool = True) -> None:
        self.spent += flops
        self.count += int(count)
        if self.spent > self.flops:
            raise _OverBudget


class _Solver:
    """Workspaces and the Newton iteration for one (column, omega, M)."""

    def __init__(self, column: Column, omega: float, m: int, budget: _Budget | None = None):
        _check_workspace(column.n_beads, m)
        self.budget = budget
        self.column = column
        self.omega = omega
        self.m = m
        n = column.n_beads
        self.n = n
        d, d2, self.cos_tau = _grid(m)
        self.dt_mat = omega * d
        self.l_mat = omega * omega * d2
        self.dcos = self.dt_mat @ self.cos_tau  # d/dt of the table's cos(tau)
        self.xi = np.ascontiguousarray(column.static_compressions)
        self.load = np.ascontiguousarray(column.static_loads)
        self.damp = np.ascontiguousarray(column.linear_dampings)
        shape = (n, m)
        self.delta = np.empty(shape)
        self.ddelta = np.empty(shape)
        self.force = np.empty(shape)
        self.a = np.empty(shape)
        self.b = np.empty(shape)
        self.res = np.empty(shape)
        self.rhs = np.empty((2, n, m))
        # single-precision pivot blocks at many harmonics (LAPACK's sgesv and sgemm run
        # ~2x faster there), their solutions refined against the exact Jacobian
        self.single = m >= SINGLE_FROM
        self.lu_store = np.empty((n, m, m), np.float32 if self.single else np.float64)
        self.x_store = self._x_store()
        self.piv_store = np.empty((n, m), dtype=PK.LAPACK_INT)
        self.a0 = np.empty(shape)  # the coefficients of the kept factorisation
        self.b0 = np.empty(shape)
        self.factored = False
        self.y_store = np.empty((2, n, m))
        self.sol = np.empty((2, n, m))
        self.weights = np.empty(m)
        self.factorizations = 0
        self.reached: tuple | None = None  # set by a failed _continue
        self.chord_solves = 0

    def _x_store(self) -> np.ndarray:
        """Room for the X_j^T of ``PK.factor_solve`` (empty above X_STORE_MAX)."""
        kept = self.n * self.m * self.m <= X_STORE_MAX
        return np.empty((self.n if kept else 0, self.m, self.m), self.lu_store.dtype)

    def state(self, w: np.ndarray, amp: float) -> float:
        """Forces and residual at (w, amp); returns min(1 + e), the orbit exists if > 0."""
        lo = PK.contact_state(w, amp, self.cos_tau, self.xi, self.load, self.damp,
                              self.dt_mat, self.delta, self.ddelta, self.force, self.a, self.b)
        if lo > 0.0:
            PK.residual(w, self.force, self.l_mat, self.res)
        return lo

    def rnorm(self) -> float:
        """RMS residual in units of g."""
        return float(np.sqrt(np.mean(self.res * self.res))) / self.column.gravity

    def solve2(self, fresh: bool = True) -> None:
        """J^{-1} [R, dR/dA0] at the current state into self.sol[0], self.sol[1].

        ``fresh``: factor the Jacobian at this state (one block elimination); else solve
        with the factorisation kept from the last fresh call (a chord step, O(N M²);
        the caller judges its contraction). NaN where the Jacobian is singular.
        """
        self.rhs[0] = self.res
        self.rhs[1] = 0.0
        self.rhs[1, 0] = -(self.a[0] * self.cos_tau + self.b[0] * self.dcos)  # -G_0 cos
        self.solve_rhs(self.rhs, self.y_store, self.sol, fresh)

    def solve_rhs(self, rhs: np.ndarray, y_store: np.ndarray, out: np.ndarray,
                  fresh: bool = True) -> None:
        """out = J^{-1} rhs for rhs (R, N, M) (y_store: workspace of the same shape)."""
        if fresh or not self.factored:
            if self.budget is not None:
                self.budget.spend(elimination_flops(self.n, self.m))
            self.a0[:] = self.a
            self.b0[:] = self.b
            info = PK.factor_solve(self.a0, self.b0, self.dt_mat, self.l_mat, rhs,
                                   self.lu_store, self.piv_store, y_store, self.x_store)
            self.factorizations += 1
            self.factored = info == 0
            if info != 0:
                out[:] = math.nan
                return
            refine = self.single  # a fresh solve from single factors: to double precision
        else:
            if self.budget is not None:
                self.budget.spend(chord_flops(self.n, self.m), count=False)
            PK.forward_solve(self.a0, self.b0, self.dt_mat, self.lu_store, self.piv_store,
                             rhs, y_store)
            self.chord_solves += 1
            refine = False  # a chord step: its contraction test judges the frozen factors
        self._back_substitute(y_store, out)
        if refine and not self._refine(rhs, out):
            # the single-precision factors do not contract here: double from now on
            self.single = False
            self.lu_store = np.empty(self.lu_store.shape)
            self.x_store = self._x_store()
            self.solve_rhs(rhs, y_store, out, fresh=True)

    def _back_substitute(self, y_store: np.ndarray, out: np.ndarray) -> None:
        """out = the p_j from the y_j of the kept factorisation."""
        if self.x_store.shape[0]:
            PK.back_substitute_x(self.x_store, y_store, out)
        else:
            PK.back_substitute(self.a0, self.b0, self.dt_mat, self.lu_store,
                               self.piv_store, y_store, out)

    def _refine(self, rhs: np.ndarray, out: np.ndarray) -> bool:
        """Iterative refinement of out ~ J^{-1} rhs (single-precision factors of this J)
        against the exact Jacobian (``PK.jvp``), until every correction is below
        REFINE_TOL of its solution (at most REFINE_STEPS); False where the corrections do
        not shrink by half a step (the factors are too far from J: refactor in double)."""
        jx = np.empty((self.n, self.m))
        res = np.empty_like(rhs)
        y = np.empty_like(rhs)
        dx = np.empty_like(rhs)
        prev = math.inf
        for _ in range(REFINE_STEPS):
            for r in range(rhs.shape[0]):
                PK.jvp(np.ascontiguousarray(out[r]), self.a0, self.b0, self.dt_mat,
                       self.l_mat, jx)
                res[r] = rhs[r] - jx
            PK.forward_solve(self.a0, self.b0, self.dt_mat, self.lu_store, self.piv_store,
                             res, y)
            self._back_substitute(y, dx)
            out += dx
            rel = max(float(np.max(np.abs(dx[r]))) / max(float(np.max(np.abs(out[r]))),
                                                         1e-300)
                      for r in range(rhs.shape[0]))
            if not math.isfinite(rel) or rel > 0.5 * prev:
                return False
            if rel <= REFINE_TOL:
                return True
            prev = rel
        return False

    def sensitivity(self, refine: int = 1) -> np.ndarray:
        """J^{-1} dR/dA0 at the current state (-dw/dA0 along the orbit family), from the
        kept factorisation with ``refine`` steps of iterative refinement against the
        exact Jacobian here (``PK.jvp``): a factorisation from a few chord steps back
        errs by the chord's contraction q (<= CHORD_RATE, typically 0.04-0.1), each
        refinement multiplies that by q again. O(N M²) when a factorisation is kept, one
        elimination otherwise."""
        rhs = _amp_column(self)[None]
        y = np.empty_like(rhs)
        x = np.empty_like(rhs)
        fresh = not self.factored
        self.solve_rhs(rhs, y, x, fresh=fresh)
        if not fresh:
            jx = np.empty((self.n, self.m))
            dx = np.empty_like(rhs)
            for _ in range(refine):
                PK.jvp(np.ascontiguousarray(x[0]), self.a, self.b, self.dt_mat, self.l_mat,
                       jx)
                r = rhs - jx[None]
                self.solve_rhs(r, y, dx, fresh=False)
                x += dx
        return x[0]

    def strain_step(self, dw: np.ndarray, d_amp: float = 0.0) -> float:
        """max |d delta_k| / Xi_k of a step dw (and a table amplitude step d_amp)."""
        dd = np.empty_like(dw)
        dd[0] = d_amp * self.cos_tau - dw[0]
        dd[1:] = dw[:-1] - dw[1:]
        return float(np.max(np.abs(dd) / self.xi[:, None]))

    def _top_force(self) -> np.ndarray:
        """The unclamped top contact force at the samples (m/s²)."""
        return np.ascontiguousarray(self.load[-1] + self.force[-1])

    def top_min(self) -> tuple[float, float]:
        """(min over tau of the unclamped top force (m/s²), tau of the minimum)."""
        return PK.interpolant_min(self._top_force())

    def top_min_near(self, tau: float, reach: int) -> tuple[float, float]:
        """(the local minimum of the unclamped top force nearest tau (m/s²), its tau),
        at most ``reach`` samples downhill; (nan, nan) where none is there."""
        return PK.interpolant_min_near(self._top_force(), tau, reach)

    def margin_slope(self, tau: float, dw_da: np.ndarray) -> float:
        """d(min_t f_top)/dA0 along the orbit family (envelope theorem), m/s² per m."""
        u = self._top_gradient(tau)
        return self.table_term(u) + self.top_projection(u, dw_da)

    def top_projection(self, u: np.ndarray, x: np.ndarray) -> float:
        """u . d delta_top for a bead perturbation x (N, M): the top contact's strain
        change (bead N-1 less bead N; with one bead, the table's side is fixed)."""
        if self.n >= 2:
            return float(u @ (x[-2] - x[-1]))
        return float(-u @ x[0])

    def table_term(self, u: np.ndarray) -> float:
        """u . d delta_top per unit table amplitude: cos(tau) where the table is the top
        contact's lower side (one bead), else 0."""
        return float(u @ self.cos_tau) if self.n == 1 else 0.0

    def _top_gradient(self, tau: float) -> np.ndarray:
        """u with d f_top(tau) = u . d delta_top (u = G_top^T l(tau))."""
        PK.cardinal_weights(tau, self.m, self.weights)
        return self.a[-1] * self.weights + self.dt_mat.T @ (self.b[-1] * self.weights)

    def newton(self, w: np.ndarray, amp: float, maxit: int = NEWTON_MAXIT
               ) -> tuple[np.ndarray | None, int, str, np.ndarray | None]:
        """Newton with backtracking from w at fixed amp, with chord steps.

        After a full step the next one reuses the factorisation (a chord step, O(N M²)):
        kept only if it contracts by CHORD_RATE against the step before it, else the
        Jacobian is refactored at that state and the Newton step taken instead. Returns
        (w or None, iterations, why, dw/dA0 at the solution or None); the sensitivity is
        ``sensitivity(refine=0)`` at the solution (the kept factorisation's: it serves as
        a predictor; the onset's slope is refined, ``_OnsetSearch._slope_at``).
        """
        lo = self.state(w, amp)
        if not lo > 0.0:
            return None, 0, "a contact is open at the initial guess", None
        r0 = self.rnorm()
        size_prev = math.inf
        chord = False
        for it in range(1, maxit + 1):
            self.solve2(fresh=not chord)
            size = self.strain_step(self.sol[0])
            if chord and not size <= CHORD_RATE * size_prev:
                self.solve2(fresh=True)  # the frozen Jacobian no longer contracts enough
                size = self.strain_step(self.sol[0])
            step = self.sol[0].copy()
            if not math.isfinite(size):
                self.state(w, amp)
                return None, it, "singular Jacobian", None
            if size < STEP_TOL:  # at or below the rounding floor: take the step, done
                w = np.ascontiguousarray(w - step)
                if self.state(w, amp) > 0.0:
                    # a predictor for the next amplitude: the kept factorisation as it is
                    return w, it, "converged", -self.sensitivity(refine=0)
            lam = 1.0
            while True:
                w_try = w - lam * step
                lo = self.state(w_try, amp)
                if lo > 0.0:
                    r1 = self.rnorm()
                    if r1 <= (1.0 - 1e-4 * lam) * r0:
                        break
                lam *= 0.5
                if lam < 1.0 / 256:
                    self.state(w, amp)
                    return None, it, "no descent (line search failed)", None
            w = w_try
            r0 = r1
            chord = lam == 1.0
            size_prev = size
        return None, maxit, f"no convergence in {maxit} Newton iterations", None


def _linear_guess(column: Column, omega: float, amp: float, m: int) -> np.ndarray:
    """The discrete linear steady state sampled on the collocation grid, (N, M) m."""
    tau = 2.0 * math.pi * np.arange(m) / m
    with np.errstate(all="ignore"):
        wk = linear_response(column, omega, full=True)[1:]
    if not np.all(np.isfinite(wk)):  # exactly at an undamped resonance
        return np.zeros((column.n_beads, m))
    return np.ascontiguousarray(np.real(amp * wk[:, None] * np.exp(1j * tau)[None, :]))


def _continue(solver: _Solver, amp: float, w_guess: np.ndarray | None,
              start: tuple[float, np.ndarray, np.ndarray] | None = None):
    """Orbit at amp: Newton from the guess, else continuation in amplitude from rest (or
    from ``start`` = (A0, orbit, dw/dA0) below amp, on this solver's grid).

    Returns (w or None, Newton iterations, continuation steps, message, dw/dA0). On
    failure ``solver.reached`` holds the last (A0, orbit, dw/dA0) the continuation
    solved (A0 = 0: none).
    """
    col, omega, m = solver.column, solver.omega, solver.m
    if start is not None:
        a_ok, w_ok, sens_ok = start
        guess = np.ascontiguousarray(w_ok + (amp - a_ok) * sens_ok)
    else:
        guess = w_guess if w_guess is not None else _linear_guess(col, omega, amp, m)
    w, its, why, sens = solver.newton(guess, amp)
    if w is not None:
        return w, its, 0, why, sens
    total = its
    if start is None:
        a_ok = 0.0
        w_ok = np.zeros_like(guess)
        sens_ok = _linear_guess(col, omega, 1.0, m)  # dw/dA0 at rest
    step = 0.5 * (amp - a_ok)
    steps = 0
    while steps < MAX_CONTINUATION_STEPS:
        a_try = min(a_ok + step, amp)
        pred = np.ascontiguousarray(w_ok + (a_try - a_ok) * sens_ok)
        w_new, its, why, sens = solver.newton(pred, a_try)
        total += its
        steps += 1
        if w_new is None:
            step *= 0.5
            if step < 1e-6 * amp:
                break
            continue
        a_ok, w_ok, sens_ok = a_try, w_new, sens
        if a_ok >= amp:
            return w_ok, total, steps, "converged (continuation in amplitude)", sens_ok
        step = min(2.0 * step, amp - a_ok)
    solver.reached = (a_ok, w_ok, sens_ok)
    return None, total, steps, (f"no closed-contact orbit found (continuation in amplitude "
                                f"reached A0 = {a_ok:.4g} m of {amp:.4g} m)"), None


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit of the driven column with every contact closed. SI units.

    Attributes
    ----------
    column, drive : Column, Drive
    margin_force : float
        min over the period of the unclamped top contact force per unit mass over its
        static value g (1 at rest, 0 at the force criterion's onset, < 0 beyond), located
        on the trigonometric interpolant. NaN when no orbit was found.
    margin_geometric : float
        min over the period of the top overlap over its static value Xi_top (interpolant).
    response : complex
        A_N / A0 of the fundamental (the discrete linear model's W_N at small amplitude).
    harmonics : int
        H; the orbit is sampled at M = 2 H + 1 points per period.
    truncation_error : float
        Estimated error of the margins (units of g, Xi_top) from the spectral tail
        (``_tail``): the largest of the top force's tail and 1.5 x every strain's tail.
    residual : float
        RMS residual of the collocation equations at the solution, in units of g.
    newton_iterations, continuation_steps : int
    stable : bool or None
        Every Floquet multiplier inside the unit circle (None: not computed).
    floquet_max : float
        Largest Floquet multiplier modulus (NaN: not computed).
    contacts_hold : bool
        Every contact stays closed with a non-negative unclamped force over the period: the
        orbit is then the physical steady state (if stable). False: the unclamped orbit
        pulls somewhere, i.e. the force criterion has fired (``separated``). On the onset
        orbit of ``onset_orbit`` the contacts below the top (the top force's minimum is
        the root there, zero to the solver's precision).
    min_contact_force : float
        min over contacts and period of the unclamped contact force over its static value.
    time_of_min_force : float
        Time (s, in [0, 2 pi / w0)) of the top force minimum.
    converged : bool
        Newton converged and the truncation error estimate meets rtol.
    message : str
    wall_time : float
        Seconds.
    min_lower_contact_force : float
        The same over the contacts below the top one (inf for one bead): a negative value
        means a lower contact pulls, and the orbit is not the physical state.
    t, w, v, forces : ndarray or None
        With ``samples=True``: times (M,) s; displacements and velocities (M, N+1) of the
        table and beads (m, m/s); unclamped contact forces per unit mass (M, N), m/s².

    Properties: ``found`` (an orbit with every contact closed was found; False: margins
    NaN), ``separated`` (the force criterion fired: no orbit, or a negative top force
    minimum), ``gamma`` (the drive's Froude number A0 w0² / g) and ``inverse_response``
    (1 / |A_N / A0|).
    """

    column: Column
    drive: Drive
    margin_force: float
    margin_geometric: float
    response: complex
    harmonics: int
    truncation_error: float
    residual: float
    newton_iterations: int
    continuation_steps: int
    stable: bool | None
    floquet_max: float
    contacts_hold: bool
    min_contact_force: float
    time_of_min_force: float
    converged: bool
    message: str
    wall_time: float
    min_lower_contact_force: float = math.inf
    t: np.ndarray | None = field(default=None, repr=False)
    w: np.ndarray | None = field(default=None, repr=False)
    v: np.ndarray | None = field(default=None, repr=False)
    forces: np.ndarray | None = field(default=None, repr=False)

    @property
    def found(self) -> bool:
        """An orbit with every contact geometrically closed was found."""
        return math.isfinite(self.margin_force)

    @property
    def separated(self) -> bool:
        """The force criterion fired: the top force minimum is below zero (or no orbit)."""
        return (not self.found) or self.margin_force < 0.0

    @property
    def gamma(self) -> float:
        """Froude number of the drive."""
        return self.drive.froude(self.column.gravity)

    @property
    def inverse_response(self) -> float:
        """1 / |A_N / A0|."""
        return 1.0 / abs(self.response) if self.response else math.inf


@dataclass
class _Solution:
    """A converged collocation solution (internal)."""

    solver: _Solver
    w: np.ndarray
    amp: float
    iterations: int
    steps: int
    message: str
    sens: np.ndarray | None = None


#: contacts_hold tolerates this much negative force (units of the static load): the
#: onset orbit itself has a top force minimum of 0 to the solver's precision.
HOLD_TOLERANCE = 1e-9


#: the strains' weight in the truncation estimate: F ~ (1 + e)^{3/2}
STRAIN_WEIGHT = 1.5


def _tail_signals(s: _Solver) -> tuple[np.ndarray, np.ndarray]:
    """The signals whose spectra judge the truncation, at the solver's current state: the
    top force over its static value (M,) and every contact's strain (N, M)."""
    top_force = (s.load[-1] + s.force[-1]) / s.load[-1]
    return (np.ascontiguousarray(top_force),
            np.ascontiguousarray(s.delta / s.xi[:, None]))


def _margin_tail(top_force: np.ndarray, strain: np.ndarray) -> _Tail:
    """The margins' truncation tail: the top force's, or 1.5 x a strain's
    ((1 + e)^{3/2}; ``PK.worst_tail``)."""
    est, rho, top = PK.worst_tail(top_force, strain, STRAIN_WEIGHT)
    return _Tail(float(est), float(rho), float(top), (top_force.shape[0] - 1) // 2)


def _measure(sol: _Solution) -> dict:
    """Margins, response, validity and truncation error of a converged solution."""
    s = sol.solver
    s.state(sol.w, sol.amp)
    top_force, strain = _tail_signals(s)
    f_min, tau_min = PK.interpolant_min(top_force)
    overlap_top = 1.0 + s.delta[-1] / s.xi[-1]
    g_min, _ = PK.interpolant_min(np.ascontiguousarray(overlap_top))
    rel = (s.load[:, None] + s.force) / s.load[:, None]
    mins = rel.min(axis=1)
    for k in np.nonzero(mins < 0.1)[0]:  # refine on the interpolant where it gets small
        mins[k] = PK.interpolant_min(np.ascontiguousarray(rel[k]))[0]
    mins[-1] = min(mins[-1], f_min)
    lower = float(np.min(mins[:-1])) if mins.size > 1 else math.inf
    worst = _margin_tail(top_force, strain)
    c1 = PK.trig_coefficients(np.ascontiguousarray(sol.w[-1]))[1]
    return {"margin_force": float(f_min), "margin_geometric": float(g_min),
            "tau_min": float(tau_min), "min_contact_force": float(np.min(mins)),
            "min_lower_contact_force": lower,
            "tail": worst, "truncation_error": float(worst.estimate),
            "response": complex(2.0 * c1 / sol.amp), "residual": s.rnorm()}


def _needed_harmonics(sol: _Solution, target: float) -> int:
    """H at which the solution's own spectrum (``_tail_signals``, as in ``_measure``)
    leaves a tail below target (``PK.needed_harmonics``)."""
    sol.solver.state(sol.w, sol.amp)
    return int(PK.needed_harmonics(*_tail_signals(sol.solver), STRAIN_WEIGHT, target))


def _resample(w: np.ndarray, m_new: int) -> np.ndarray:
    out = np.empty((w.shape[0], m_new))
    PK.resample(np.ascontiguousarray(w), m_new, out)
    return out


#: A first level of harmonics is trusted alone when its tail estimate is below rtol / this.
#: (Against onsets at 160 harmonics, N = 10 and 60, beta = 10..1000, w0 = 20..300 rad/s,
#: the tail estimate at 8..64 harmonics was within ~2x of the error for beta >= 127 but
#: several times below it at beta = 10, where the column's weakly damped resonances make
#: the spectrum bumpy; and at w0 = 50 rad/s on the paper's column a resonance just above H
#: hid from it entirely (docs/physics.md, the periodic-orbit model). Hence two levels.)
SINGLE_LEVEL_SAFETY = 100.0


def _next_harmonics(h: int, predicted: int) -> int:
    """Next level: the tail fit's prediction, at least HARMONIC_GROWTH x and at most 2 x H."""
    return int(min(MAX_HARMONICS, 2 * h, max(math.ceil(HARMONIC_GROWTH * h), predicted)))


class _Levels:
    """Error estimates along a sequence of harmonic levels, calibrated on the scene.

    Each level has a value (a margin, or ln A0 at onset), a tail estimate, the fitted
    decay rho of its spectrum and its H. Once a second level exists, two estimates of the
    newest level's error are formed and the larger is kept:

    * calibrated tail: |value - value_i| measures the error of each other level i, and
      its ratio to tail_i how far the tail estimate under- or overestimates on this scene;
      the newest tail times the largest such ratio (at least 1);
    * the difference to the previous level, |value - value_prev|, as it is: the finer
      level is taken to be no worse than the coarser one, whose error the difference
      measures. Not carried forward by a convergence rate: on weakly damped columns the
      error does not fall geometrically from level to level (harmonics meet the column's
      modes: N = 13, L = 0.52 m, kappa = 1.6e5 m²/s², beta = 45 m²/s, 189.6 rad/s has
      errors -3.5e-6, -6.3e-5, +1.7e-5 at H = 24, 27, 30), and the carried difference
      d min(1, d / d_prev) of earlier versions fell up to 4.8 x below the error
      (``python -m tooling.estimate_audit --seed 21``: N = 55, beta = 16.8, 240.8 rad/s,
      2.7e-5 against 5.6e-6; docs/physics.md 6.5).

    A first level is accepted alone only if its tail is below rtol / SINGLE_LEVEL_SAFETY,
    or, continuing from a neighbouring scene (``prior``: the calibration validated there,
    on more than one level), if it has at least that H and its tail times that ratio meets
    rtol; ``_onset_search`` then checks such an onset on a coarser level (``add_below``).
    ``calibration`` is the ratio of the last accepted estimate to its level's raw tail
    (at least the calibrated tail's ratio): what a neighbour continues with.
    """

    def __init__(self, rtol: float, prior: tuple[float, int] | None = None):
        self.rtol = rtol
        self.history: list[tuple[float, _Tail]] = []  # (value, its tail), coarse first
        self.prior = prior
        self.calibration = math.nan  # the ratio behind the last accepted estimate

    def add(self, value: float, tail: _Tail) -> tuple[bool, float]:
        """Record a level (finer than the last); returns (accept, error estimate)."""
        est = tail.estimate
        if not self.history:
            self.history.append((value, tail))
            if self.prior is not None and tail.harmonics >= self.prior[1]:
                ratio = max(1.0, self.prior[0])
                self.calibration = ratio
                return est * ratio <= self.rtol, est * ratio
            return est <= self.rtol / SINGLE_LEVEL_SAFETY, est
        ratio = 1.0
        for v, t in self.history:
            if t.estimate > 0 and math.isfinite(t.estimate):
                ratio = max(ratio, abs(value - v) / t.estimate)
        if self.prior is not None:
            ratio = max(ratio, self.prior[0])
        d = abs(value - self.history[-1][0])
        self.history.append((value, tail))
        err = max(est * ratio, d)
        self.calibration = max(ratio, err / est) if est > 0 else ratio
        return err <= self.rtol, err

    def add_below(self, value: float, tail: _Tail) -> tuple[bool, float]:
        """Record a coarser level under a single one and judge the single one again, as
        if the two had been solved in order (the same rules as ``add``)."""
        (single,) = self.history
        self.history = []
        self.add(value, tail)
        return self.add(*single)


def _solve_adaptive(column: Column, omega: float, amp: float, rtol: float, harmonics,
                    w_guess: np.ndarray | None = None):
    """Solve at amp; with harmonics="auto" raise H until the error estimate meets rtol.

    The error estimate of a level is its spectral tail estimate calibrated on the coarser
    levels (``_Levels``). Returns (solution or None, measures or None, message).
    """
    auto = harmonics == "auto"
    h = default_harmonics(column, omega) if auto else int(harmonics)
    if w_guess is not None and auto:
        h = max(h, (w_guess.shape[1] - 1) // 2)
    its = steps = 0
    guess = w_guess
    start = None
    levels = _Levels(rtol)
    while True:
        m = 2 * h + 1
        solver = _Solver(column, omega, m)
        if guess is not None and guess.shape[1] != m:
            guess = _resample(guess, m)
        w, i, st, why, sens = _continue(solver, amp, guess, start)
        its += i
        steps += st
        start = None
        if w is None:
            start = (_unresolved_reach(solver, amp, rtol) if auto and h < MAX_HARMONICS
                     else None)
            if start is None:
                return None, None, why
            # the last orbit the continuation reached is not resolved at this H: the
            # truncated problem may lose its orbit where the column keeps it; go on from
            # there one level up
            a_ok, w_ok, sens_ok, wanted = start
            h = _next_harmonics(h, wanted)
            start = (a_ok, _resample(w_ok, 2 * h + 1), _resample(sens_ok, 2 * h + 1))
            guess = None
            continue
        sol = _Solution(solver, w, amp, its, steps, why, sens)
        meas = _measure(sol)
        if not auto:
            return sol, meas, why
        ok, err = levels.add(meas["margin_force"], meas["tail"])
        meas["truncation_error"] = err
        if ok:
            return sol, meas, why
        if h >= MAX_HARMONICS:
            return sol, meas, (f"truncation error estimate {err:.2g} > rtol {rtol:g} at the "
                               f"largest H = {MAX_HARMONICS}")
        h = _next_harmonics(h, meas["tail"].harmonics_for(rtol))
        guess = w


def _unresolved_reach(solver: _Solver, amp: float, rtol: float):
    """(A0, orbit, dw/dA0, H wanted) of the last orbit a failed continuation to ``amp``
    reached, if the failure may be the truncation's rather than the onset's: its spectral
    tail misses rtol, and its top force, continued linearly in A0 to ``amp``, stays
    positive (where it would reach zero first the orbit most likely ends at the onset,
    and a finer level would only fail more expensively: the env's separating drives).
    Else None."""
    reached = solver.reached
    if reached is None or not reached[0] > 0:
        return None
    a_ok, w_ok, sens_ok = reached
    solver.state(w_ok, a_ok)
    tail = _margin_tail(*_tail_signals(solver))
    if not tail.estimate > rtol:
        return None
    f_ok, tau = solver.top_min()
    if not f_ok + solver.margin_slope(tau, sens_ok) * (amp - a_ok) > 0.0:
        return None
    return a_ok, w_ok, sens_ok, tail.harmonics_for(rtol)


def _check_workspace(n: int, m: int) -> None:
    need = float(n) * m * m
    if need > MAX_WORKSPACE:
        raise ValueError(
            f"the periodic model needs N M² = {n} x {m}² = {need:.3g} float64 of workspace "
            f"(> MAX_WORKSPACE = {MAX_WORKSPACE:.3g}); use the time-domain model "
            "(shakenv.simulate) for this scene")


def check_harmonics(harmonics) -> int | str:
    """harmonics as "auto" or an int in [MIN_HARMONICS, MAX_HARMONICS], else ValueError."""
    ok = harmonics == "auto" if isinstance(harmonics, str) else (
        not isinstance(harmonics, bool) and isinstance(harmonics, int | np.integer)
        and MIN_HARMONICS <= harmonics <= MAX_HARMONICS)
    if not ok:
        raise ValueError(f"harmonics must be 'auto' or an integer in "
                         f"[{MIN_HARMONICS}, {MAX_HARMONICS}], got {harmonics!r}")
    return harmonics if isinstance(harmonics, str) else int(harmonics)


def lowest_supported_omega(column: Column) -> float:
    """Lowest drive frequency (rad/s) for which harmonics="auto" starts within
    ``MAX_HARMONICS``: 2 w_1 / MAX_HARMONICS."""
    return 2.0 * lowest_frequency(column) / MAX_HARMONICS


#: smallest amplitude per unit Gamma, g / w0² (m), the periodic model takes: 18 decades
#: above the smallest normal float, so that the amplitudes, strains and w0² H² of the
#: collocation stay normal, finite floats
MIN_AMPLITUDE_SCALE = 1e-290


def highest_supported_omega(column: Column) -> float:
    """Highest drive frequency (rad/s) the periodic model takes: sqrt(g /
    MIN_AMPLITUDE_SCALE), ~3.1e145 rad/s at g = 9.81 (the column has long stopped
    responding there, but the onset search's numbers must exist)."""
    return math.sqrt(column.gravity / MIN_AMPLITUDE_SCALE)


def _check_frequency(column: Column, omega: float, harmonics) -> None:
    highest = highest_supported_omega(column)
    if not omega <= highest:
        raise ValueError(
            f"omega = {omega:.6g} rad/s is above the periodic model's range: omega must be "
            f"<= sqrt(g / {MIN_AMPLITUDE_SCALE:g} m) = {highest:.4g} rad/s, where the "
            "amplitude per unit Gamma, g / omega², and omega² H² stay normal floats")
    if harmonics == "auto":
        lowest = lowest_supported_omega(column)
        if omega < lowest:
            raise ValueError(
                f"omega = {omega:.6g} rad/s is below the periodic model's range: omega must "
                f"be >= 2 w_1 / MAX_HARMONICS = {lowest:.4g} rad/s for this column "
                f"(w_1 = {lowest_frequency(column):.4g} rad/s; slower drives excite more "
                f"than {MAX_HARMONICS} harmonics); use the time-domain model "
                "(shakenv.simulate)")


def _samples(sol: _Solution) -> dict:
    s = sol.solver
    s.state(sol.w, sol.amp)
    t = 2.0 * math.pi * np.arange(s.m) / s.m / s.omega
    full = np.vstack([sol.amp * s.cos_tau[None, :], sol.w])  # (N+1, M)
    vel = full @ s.dt_mat.T
    forces = s.load[:, None] + s.force
    return {"t": t, "w": full.T.copy(), "v": vel.T.copy(), "forces": forces.T.copy()}


def _make_orbit(column: Column, drive: Drive, sol: _Solution | None, meas: dict | None,
                msg: str, rtol: float, stability: bool, wall0: float,
                samples: bool, at_onset: bool = False) -> PeriodicOrbit:
    """The frozen PeriodicOrbit of a solution. ``at_onset``: the orbit is an onset root,
    whose top force minimum is zero to the solver's precision (|margin| ~ 1e-9 either
    side), so that contacts_hold judges the contacts below the top only."""
    if sol is None:
        nan = math.nan
        return PeriodicOrbit(
            column=column, drive=drive, margin_force=nan, margin_geometric=nan,
            response=complex(nan, nan), harmonics=0, truncation_error=math.inf,
            residual=nan, newton_iterations=0, continuation_steps=0, stable=None,
            floquet_max=nan, contacts_hold=False, min_contact_force=nan,
            time_of_min_force=nan, converged=False, message=msg,
            wall_time=time.perf_counter() - wall0)
    fl = math.nan
    stable = None
    if stability:
        fl = floquet_max(sol)
        # asymptotically stable beyond the tangent integrator's accuracy (<~1e-4 at 64 steps
        # per mode-1 period against the exact multipliers of the linear column, beta = 0
        # to 127); an undamped column is conservative: at best neutrally stable
        stable = bool(fl < 1.0 - FLOQUET_MARGIN and column.beta > 0) \
            if math.isfinite(fl) else None
    trunc = meas["truncation_error"]
    newton_ok = msg.startswith("converged")
    # stability asked for and not determined: not a converged answer either
    converged = trunc <= rtol and newton_ok and not (stability and stable is None)
    hold = bool((meas["min_lower_contact_force"] if at_onset else meas["min_contact_force"])
                >= -HOLD_TOLERANCE)
    message = msg
    if newton_ok and trunc > rtol:
        message = f"truncation error estimate {trunc:.2g} > rtol {rtol:g}"
    if stability and stable is None:
        message += ("; stability not determined (the tangent propagation over one period "
                    "broke down or ARPACK did not converge)")
    if stable is False:
        message += (f"; not asymptotically stable (largest Floquet multiplier {fl:.5g}"
                    + (", no damping: beta = 0" if column.beta == 0 else "") + ")")
    if not hold:
        message += "; an unclamped contact force goes negative (force criterion fired)"
    extra = _samples(sol) if samples else {}
    return PeriodicOrbit(
        column=column, drive=drive, margin_force=meas["margin_force"],
        margin_geometric=meas["margin_geometric"], response=meas["response"],
        harmonics=(sol.solver.m - 1) // 2, truncation_error=trunc,
        residual=meas["residual"], newton_iterations=sol.iterations,
        continuation_steps=sol.steps, stable=stable, floquet_max=fl, contacts_hold=hold,
        min_contact_force=meas["min_contact_force"],
        time_of_min_force=meas["tau_min"] / drive.omega, converged=converged,
        message=message, wall_time=time.perf_counter() - wall0,
        min_lower_contact_force=meas["min_lower_contact_force"], **extra)


@_blas_threads
def periodic_orbit(column: Column, drive: Drive, *, rtol: float = 1e-6,
                   harmonics: int | str = "auto", stability: bool = True,
                   samples: bool = False) -> PeriodicOrbit:
    """The periodic orbit of the column under the drive, with every contact closed.

    Parameters
    ----------
    column : Column
    drive : Drive
        A0 > 0 (m) and w0 >= ``lowest_supported_omega(column)`` (rad/s).
    rtol : float
        Target for the truncation error of the margins (units of g and Xi_top); in
        [1e-12, 1).
    harmonics : int or "auto"
        H (M = 2 H + 1 samples per period), or "auto": from ~2 w_1 / w0, raised as the
        geometric fit of the spectral tail predicts, until its estimate meets rtol.
    stability : bool
        Compute the largest Floquet multiplier (``floquet_max``, ``stable``).
    samples : bool
        Return the orbit's samples over one period (t, w, v, forces).

    Returns
    -------
    PeriodicOrbit
        ``found`` False (margins NaN) when no orbit with every contact closed exists or
        Newton with continuation in amplitude did not find one; ``contacts_hold`` False
        when the orbit exists but an unclamped contact force goes negative on it (the
        force criterion has fired; the physical column is not on this orbit).
    """
    wall0 = time.perf_counter()
    check_instance("column", column, Column)
    check_instance("drive", drive, Drive)
    if not drive.amplitude > 0:
        raise ValueError(f"drive.amplitude must be > 0 m for a periodic orbit, got "
                         f"{drive.amplitude!r} (at A0 = 0 the orbit is the static column)")
    rtol = check_rtol(rtol)
    harmonics = check_harmonics(harmonics)
    stability = check_bool("stability", stability)
    samples = check_bool("samples", samples)
    _check_frequency(column, drive.omega, harmonics)
    sol, meas, msg = _solve_adaptive(column, drive.omega, drive.amplitude, rtol, harmonics)
    return _make_orbit(column, drive, sol, meas, msg, rtol, stability, wall0, samples)


# --------------------------------------------------------------------------- Floquet
def _tangent_coefficients(sol: _Solution, steps: int, shifts: tuple[float, ...]):
    """[(a_k, b_k)] of the tangent dynamics at tau = 2 pi (i + shift) / steps, each
    (steps, N), for each shift (the overlaps' interpolants computed once)."""
    s = sol.solver
    s.state(sol.w, sol.amp)
    # Between the samples the trigonometric interpolant of the overlap can dip below its
    # smallest sampled value, even below zero where the top overlap nearly vanishes (weak
    # damping at onset: 1 + e ~ 1e-8 on the samples of a 30-bead column at beta = 15).
    # There the Hertz coefficients are floored at half the smallest sampled overlap, not
    # at 0 (where sqrt(1 + e) -> 0 made a overflow and the tangent solve divide by zero).
    floor = max(0.5 * float(np.min(1.0 + s.delta / s.xi[:, None])), 1e-300)
    coeffs = PK.overlap_coefficients(s.delta)
    return [PK.tangent_coefficients(*coeffs, s.xi, s.load, s.damp, s.omega, steps, shift,
                                    floor) for shift in shifts]


#: an orbit is called stable when its largest Floquet multiplier is below 1 - this
FLOQUET_MARGIN = 1e-3
#: ARPACK's tolerance on the leading multipliers (relative residual of each Ritz pair):
#: 1e-3 errs by <= 6.2e-5 in |mu| (<= 4.3e-4 relative) on 168 orbits of random columns
#: against the dense monodromy's eigenvalues, below SDIRK2's own ~4e-4, at ~18 maps
#: per orbit (tol 1e-4 with ncv = 10: ~67, mostly on strongly damped orbits whose tiny
#: multipliers cluster); within FLOQUET_REFINE of 1, where the verdict is close, the
#: multipliers are solved again to FLOQUET_TOL_CLOSE
FLOQUET_TOL = 1e-3
FLOQUET_REFINE = 0.1
#: where more than one linear multiplier exceeds FLOQUET_CROWDED (weak damping, or the
#: overdamped modes' crowd near exp(-T / r) at strong damping and high w0), or the first
#: pass finds one above 1 - FLOQUET_REFINE, FLOQUET_WIDE_K of them to FLOQUET_TOL_CLOSE:
#: two Ritz values settled on the wrong multipliers there, up to 8e-2 off at
#: beta = 0.1-0.3 m²/s (the old tol 1e-4, ncv = 10 up to 3.6e-2 off, a wrong verdict
#: once); the wide pass was exact to 5e-12 on 60 such orbits, ~42 maps each
FLOQUET_CROWDED = 0.5
FLOQUET_WIDE_K = 8
FLOQUET_TOL_CLOSE = 1e-6
#: above 1 - FLOQUET_REFINE the tangent steps are doubled (Richardson) until the
#: correction is below FLOQUET_STEP_TOL (a tenth of FLOQUET_MARGIN) or a tenth of the
#: value's distance from 1 - FLOQUET_MARGIN, at most FLOQUET_DOUBLINGS times
FLOQUET_STEP_TOL = 1e-4
FLOQUET_DOUBLINGS = 3


def _tangent_steps(sol: _Solution) -> int:
    """Steps per period of the tangent integration: >= 8 per highest harmonic, >= 64 per
    period of the lowest mode (where multipliers can approach 1: error < 1e-4 there against
    the exact multipliers of the linear column, at small amplitude; ``floquet_max``
    refines the steps where |mu| > 1 - FLOQUET_REFINE), >= 64."""
    s = sol.solver
    w1 = lowest_frequency(s.column)
    return int(max(8 * ((s.m - 1) // 2), math.ceil(64 * w1 / s.omega), 64))


def floquet_max(sol: _Solution) -> float:
    """Largest Floquet multiplier modulus of a converged orbit (NaN: not determined).

    One check (``_floquet_at``) at ``_tangent_steps`` and, where that finds
    |mu| > 1 - FLOQUET_REFINE, again at twice as many steps, Richardson-extrapolated
    (SDIRK2 is second order: mu_fine + (mu_fine - mu_coarse) / 3), doubling up to
    FLOQUET_DOUBLINGS times until the extrapolation's correction is below
    FLOQUET_STEP_TOL or a tenth of the value's distance from the stability margin.
    The default steps' error reached 5.7e-3 on weakly damped orbits at moderate
    amplitude (beta = 3 m²/s, N = 60, 40 rad/s, Gamma = 0.3: 0.9278 against 0.9221
    converged; at 60 rad/s, Gamma = 0.15, 0.9735 against 0.9760), either side.
    Not settled: NaN (stability not determined).
    """
    steps = _tangent_steps(sol)
    mu = _floquet_at(sol, steps)
    if not (math.isfinite(mu) and mu > 1.0 - FLOQUET_REFINE):
        return mu
    for _ in range(FLOQUET_DOUBLINGS):
        steps *= 2
        finer = _floquet_at(sol, steps)
        if not math.isfinite(finer):
            return math.nan
        extrapolated = finer + (finer - mu) / 3.0
        correction = abs(extrapolated - finer)
        if correction <= max(FLOQUET_STEP_TOL,
                             0.1 * abs(extrapolated - (1.0 - FLOQUET_MARGIN))):
            return float(extrapolated)
        mu = finer
    return math.nan


def _floquet_at(sol: _Solution, steps: int) -> float:
    """Largest Floquet multiplier modulus with the tangent dynamics on ``steps`` steps.

    The monodromy is one period of the tangent dynamics (``propagate_tangent``: L-stable
    SDIRK2 on ``steps`` equal steps, so that the stiff, heavily damped modes get
    multipliers near 0); its largest eigenvalues come from the dense monodromy when
    2N <= 24, else from ARPACK (scipy.sparse.linalg.eigs) on the matrix-free map: the two
    largest to FLOQUET_TOL, or, where the linear column's multipliers crowd
    (``_crowded_multipliers``) or the two found lie within FLOQUET_REFINE of 1, the
    FLOQUET_WIDE_K largest to FLOQUET_TOL_CLOSE (docs/physics.md 6.7).
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    s = sol.solver
    n = s.n
    gam = 1.0 - 1.0 / math.sqrt(2.0)
    (a1, b1), (a2, b2) = _tangent_coefficients(sol, steps, (gam, 1.0))
    h = 2.0 * math.pi / s.omega / steps
    # the stages' chain matrices factored once for every vector ARPACK propagates
    try:
        f1 = PK.tangent_factors(a1, b1, gam * h)
        f2 = PK.tangent_factors(a2, b2, gam * h)
    except ZeroDivisionError:  # a singular stage matrix: the propagation breaks down
        return math.nan

    def mono(z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=np.float64).ravel()
        p = z[:n].copy()
        v = z[n:].copy()
        PK.propagate_tangent(a1, f1, a2, f2, h, p, v)
        return np.concatenate([p, v])

    def dense() -> float:
        mat = np.column_stack([mono(col) for col in np.eye(dim)])
        if not np.all(np.isfinite(mat)):
            return math.nan
        return float(np.max(np.abs(np.linalg.eigvals(mat))))

    dim = 2 * n
    if dim <= 24:
        return dense()
    op = LinearOperator((dim, dim), matvec=mono, dtype=np.float64)

    def wide(v0: np.ndarray) -> float:
        vals = eigs(op, k=FLOQUET_WIDE_K, which="LM", return_eigenvectors=False,
                    tol=FLOQUET_TOL_CLOSE, ncv=min(dim - 1, 5 * FLOQUET_WIDE_K), v0=v0)
        return float(np.max(np.abs(vals)))

    try:
        if _crowded_multipliers(s.column, s.omega):
            return wide(np.ones(dim))
        # the two largest (a complex pair, or a real one) to FLOQUET_TOL; where the
        # verdict is close, again from the first pass's leading vector
        vals, vecs = eigs(op, k=2, which="LM", tol=FLOQUET_TOL, ncv=min(dim - 1, 12),
                          v0=np.ones(dim))
        mods = np.abs(vals)
        if np.max(mods) <= 1.0 - FLOQUET_REFINE:
            return float(np.max(mods))
        lead = vecs[:, int(np.argmax(mods))]
        return wide(lead.real + lead.imag)
    except ArpackNoConvergence:
        return math.nan  # _make_orbit reports the stability as not determined


def _crowded_multipliers(column: Column, omega: float) -> bool:
    """Whether more than one of the linear column's Floquet multipliers (a complex pair
    counted once) exceeds FLOQUET_CROWDED in modulus at this drive frequency: then a
    two-value Arnoldi can settle on the wrong ones and ``floquet_max`` takes the wide one.

    The damped linear modes decouple (``modal_decay_rates``): mode k's multiplier over a
    period T is exp(-rate_k T). Checked: modes 1 and 2 and the highest mode: overdamped,
    its slow root is the slowest of the overdamped modes' slow roots, which all crowd
    towards 1 / a (a the contacts' damping-to-stiffness ratio); underdamped, it decays
    faster than mode 2 and adds to the count only where modes 1 and 2 already crowd."""
    if column.beta <= 0.0:
        return True  # undamped: every multiplier on the unit circle
    low, w_max = _mode_frequencies(column)
    mods = np.exp(-modal_decay_rates(column, [*low, w_max]) * (2.0 * math.pi / omega))
    return int(np.sum(mods > FLOQUET_CROWDED)) > 1


@lru_cache(maxsize=64)
def _mode_frequencies(column: Column) -> tuple[tuple[float, ...], float]:
    """((w_1, w_2), w_max) in rad/s of the linearised column (bisection, O(N));
    ((w_1,), w_1) for N = 1."""
    low = tuple(float(x) for x in eigenfrequencies(column, (0, 1)))
    return low, float(eigenfrequencies(column, "extremes")[-1])


# --------------------------------------------------------------------------- onset
@dataclass(frozen=True)
class OnsetOrbit:
    """The force criterion's onset on the periodic orbit at one drive frequency.

    Attributes
    ----------
    gamma : float
        Gamma_c = A0 w0² / g at which the orbit's top force minimum is zero (NaN: failed).
    amplitude : float
        A0 in m.
    orbit : PeriodicOrbit
        The orbit at onset (margin_force = 0 to the solver's precision), with its samples.
    iterations : int
        Newton iterations, all phases.
    factorizations : int
        Block eliminations of the Jacobian (the unit of cost).
    converged : bool
        The search converged, ``error_bound`` meets rtol and the orbit is not unstable.
    message : str
    wall_time : float
        Seconds.
    error_bound : float
        Estimated relative error of Gamma_c from the harmonics' truncation, from two or
        more levels of harmonics (``_Levels``: the larger of the calibrated tail and the
        difference to the level below; one level only where its tail is below
        rtol / SINGLE_LEVEL_SAFETY). An estimate, not a bound: on random weakly damped
        columns 0-2.4 % of converged onsets lie beyond it, up to ~8x, where two levels agree
        by chance (``python -m tooling.estimate_audit``; docs/physics.md 6.5).
    log_slope : float
        |d margin / d ln A0| at onset (how fast the margin falls through zero).
    calibration : float
        ``error_bound`` over the raw spectral tail estimate of the accepted level (how
        far the tail under- or overestimated on this scene; NaN where a single level was
        trusted alone): a continuation to a neighbouring frequency starts from it.
    next_harmonics : int
        The H this onset's calibrated tail predicts for rtol / 2 (where a continuation
        to a neighbouring frequency starts; at least 0.6 times this onset's H).
    """

    gamma: float
    amplitude: float
    orbit: PeriodicOrbit
    iterations: int
    factorizations: int
    converged: bool
    message: str
    wall_time: float
    error_bound: float = math.inf
    log_slope: float = math.nan
    calibration: float = math.nan
    next_harmonics: int = 0


#: the bracketed Newton on A0 hands over to the bordered Newton below this relative step
BORDERED_SWITCH = 1e-3
#: a start with an open contact is scaled down by these fractions, in turn
START_BACKOFF = (0.003, 0.01, 0.03)
#: the bordered Newton follows a local minimum of f_top at most this many samples
#: downhill from where it was (``interpolant_min_near``); its zero is the onset unless
#: another local minimum is below -BRANCH_TOL g there
BRANCH_REACH = 3
BRANCH_TOL = 1e-12
#: the bordered Newton gives up at the step after this many in a row that did not halve
#: its smallest step (the 4th; near a grazing top contact at low w0 it can wander for all
#: its iterations, each an elimination, before the slower phases take over)
BORDERED_STALL = 3

#: brentq (the onset search's last phase) stops at this fraction of the onset's rtol in
#: A0: a thousandth of the tolerance moves neither the answer nor the level sequence's
#: differences (which are compared with rtol); to 1e-14 it took ~20 orbit solves where
#: ~8 do (N = 55, beta = 28, 22.5 rad/s: 41 of the onset's 113 eliminations)
BRENT_FRACTION = 1e-3
#: a brentq root whose top force is further from zero than this (in g) or than 100 x
#: brentq's tolerance closed on a fold or a lost orbit, not on a zero (``_onset_search``)
BRENT_ROOT_TOL = 1e-8


def _tau_gap(t1: float, t2: float) -> float:
    """|t1 - t2| on the circle (rad)."""
    return abs((t1 - t2 + math.pi) % (2.0 * math.pi) - math.pi)


class _OnsetSearch:
    """The root of m(A0) = min_t f_top(t) on the orbit family at one frequency (internal).

    Three phases, each falling back to the next:

    1. Newton on m(A0) with the orbit re-solved at each amplitude (warm-started along
       dw/dA0), kept inside a bracket [lo, hi]: lo holds (m >= 0), hi has m < 0 or no
       closed-contact orbit. The margin typically falls ever faster towards onset, so an
       unguarded step from below overshoots, often beyond the orbit's existence.
    2. Within ``BORDERED_SWITCH`` of the root: Newton on the bordered system (orbit and A0
       together, min_t f_top = 0 as the extra equation), one elimination per step,
       quadratic.
    3. If the minimum jumps between two local minima of f_top (at low drive frequencies the
       top bead floats nearly weightless over part of the cycle and the column's ringing
       puts several shallow minima there, so m(A0) has kinks) the Newton phases cycle:
       then scipy's brentq on the bracket, each evaluation an orbit solve.
    """

    def __init__(self, solver: _Solver, rtol: float = 1e-14):
        self.s = solver
        self.rtol = rtol  # the onset's tolerance: brentq's is BRENT_FRACTION of it
        self.lo = 0.0
        self.hi = math.inf  # lowest A0 known not to hold: a negative margin or a failure
        self.hi_negative = math.inf  # lowest A0 with a negative margin
        self.points: list[tuple[float, np.ndarray, np.ndarray]] = []  # (amp, w, dw/dA0)
        self.iterations = 0
        self.slope = math.nan
        self.root_margin = 0.0  # top force / g left at brentq's root (0: a Newton root)

    def _book(self, amp: float, f: float) -> None:
        if f >= 0:
            self.lo = max(self.lo, amp)
            if amp >= self.hi and self.hi_negative > amp:
                # an orbit holds at or above where a solve failed: that failure was the
                # solver's (from a poorer start), not the family's end
                self.hi = self.hi_negative
        else:
            self.hi = min(self.hi, amp)
            self.hi_negative = min(self.hi_negative, amp)

    def add(self, amp: float, w: np.ndarray, sens: np.ndarray) -> float:
        """Record a converged orbit; returns its top force minimum (m/s²)."""
        self.s.state(w, amp)
        f, _ = self.s.top_min()
        self._book(amp, f)
        self.points.append((amp, w, sens))
        return f

    def solve_at(self, amp: float) -> float | None:
        """Top force minimum of the orbit at amp, warm-started from the nearest point."""
        a0, w0, sens0 = min(self.points, key=lambda p: abs(p[0] - amp))
        pred = np.ascontiguousarray(w0 + sens0 * (amp - a0))
        w, its, _, sens = self.s.newton(pred, amp)
        self.iterations += its
        if w is None:
            self.hi = min(self.hi, amp)
            return None
        return self.add(amp, w, sens)

    def newton_phase(self) -> bool:
        """Phase 1; True once within BORDERED_SWITCH of the root."""
        s = self.s
        amp, w, sens = self.points[-1]
        for _ in range(40):
            s.state(w, amp)
            f, tau = s.top_min()
            slope = s.margin_slope(tau, sens)
            a_new = amp - f / slope if slope < 0 else (2.0 * amp if f > 0 else 0.5 * amp)
            if not self.lo < a_new < self.hi:
                a_new = 0.5 * (self.lo + self.hi) if math.isfinite(self.hi) else 2.0 * amp
            if abs(a_new - amp) <= BORDERED_SWITCH * amp:
                return True
            if self.solve_at(a_new) is not None:
                amp, w, sens = self.points[-1]
            elif self.hi - self.lo <= 1e-12 * self.hi:
                return False
        return False

    def bordered_phase(self, maxit: int = 12, max_change: float = 0.3,
                       start: tuple[float, np.ndarray] | None = None
                       ) -> tuple[np.ndarray, float] | None:
        """Phase 2 from the last point (or ``start`` = (A0, w), which need not be a
        converged orbit): damped Newton on the bordered system.

        Each step: one elimination with the two right-hand sides R and dR/dA0, then
        dA0 = (u.x1 - f) / (m_A - u.x2) by the bordering lemma. The amplitude changes by
        at most ``max_change`` (relative) per step, and a step that would open a contact is
        halved. A start whose overlap is open (e.g. a finer level's resampled onset: its
        interpolant dips below the coarse samples' minimum) is scaled down by up to 3 %
        first.

        Where f_top has several local minima (low drive frequencies: ``_OnsetSearch``)
        the global minimum can jump from one to another between steps, and Newton on it
        would cycle. Each branch f_i(A0) (one local minimum) is smooth, and the onset is
        the first zero of min_i f_i: so after a jump the iteration follows the local
        minimum it was on (``_Solver.top_min_near``) to its own zero, then looks at the
        global minimum there. If another local minimum is already below zero, the onset
        lies on that one, at a lower A0, and this phase gives up (the later phases work
        on the global minimum: with the hand-over forced at every root they find the
        same onsets, a test); else this is the onset. (A guard: in 216 onsets of
        ``tooling.onset_survey`` seeds 7 and 11 the followed minimum differed from the
        global one at 32 of 676 look-ups, but never at a root.) Returns (w, A0) at the
        root, or None (no convergence, the followed minimum lost, or another one below
        zero).
        """
        s = self.s
        amp, w = start if start is not None else self.points[-1][:2]
        lo = s.state(w, amp)
        if start is not None and not lo > 0:
            for back in START_BACKOFF:
                w_b = np.ascontiguousarray(w * (1.0 - back))
                lo = s.state(w_b, amp * (1.0 - back))
                if lo > 0:
                    amp, w = amp * (1.0 - back), w_b
                    break
        tau_prev = None
        best = math.inf  # the smallest step so far, and the steps since it last halved
        stalled = 0
        size_prev = math.inf
        chord = False  # the last step was a full one: try the kept factorisation
        was_chord = False
        spacing = 2.0 * math.pi / s.m
        for _ in range(maxit):
            if not lo > 0:
                return None
            f, tau = s.top_min()
            if tau_prev is not None and _tau_gap(tau, tau_prev) > 2.0 * spacing:
                # the global minimum is on another local minimum now: follow this one
                f, tau = s.top_min_near(tau_prev, BRANCH_REACH)
                if not math.isfinite(f):
                    return None
            tau_prev = tau
            got = self._bordered_step(f, tau, amp, fresh=not chord)
            was_chord = chord
            if chord and not (got is not None and got[2] <= CHORD_RATE * size_prev):
                got = self._bordered_step(f, tau, amp, fresh=True)
                was_chord = False
            self.iterations += 1
            if got is None:
                return None
            step, d_amp, size = got
            if size <= 0.5 * best:
                best, stalled = size, 0
            else:
                stalled += 1
                if stalled > BORDERED_STALL:
                    return None
            lam = min(1.0, max_change * amp / abs(d_amp)) if d_amp != 0 else 1.0
            while True:
                w_try = np.ascontiguousarray(w + lam * step)
                a_try = amp + lam * d_amp
                lo = s.state(w_try, a_try) if a_try > 0 else -1.0
                if lo > 0:
                    break
                lam *= 0.5
                if lam < 1.0 / 64:
                    return None
            w, amp = w_try, a_try
            # the next step, predicted: ~ (size / size_prev²) size² in Newton's quadratic
            # regime, ~ (size / size_prev) size for a chord step (linear)
            nxt = size * (size / size_prev) if was_chord else \
                size * (size / size_prev**2) * size
            if lam == 1.0 and (size < STEP_TOL or (size_prev < 1e-2
                                                   and nxt < 0.1 * STEP_TOL)):
                f_here, tau_here = s.top_min_near(tau, BRANCH_REACH)
                f_glob, tau_glob = s.top_min()
                if not math.isfinite(f_here):
                    return None  # the followed minimum is lost at the root
                if (_tau_gap(tau_glob, tau_here) > 2.0 * spacing
                        and f_glob < -BRANCH_TOL * s.column.gravity):
                    # another local minimum is below zero here: the onset lies on that
                    # one, at a lower A0; the later phases (on the global minimum) find it
                    return None
                self._slope_at(tau_here)
                return w, amp
            chord = lam == 1.0
            size_prev = size if lam == 1.0 else math.inf
        return None

    def _slope_at(self, tau: float) -> None:
        """self.slope = d(min f_top)/dA0 along the orbit family at the root, the solver's
        current state, the top force's minimum at tau, from the sensitivity refined once
        (``_Solver.sensitivity``), not the last step's."""
        s = self.s
        # dw/dA0 = -J^{-1} dR/dA0, refined once: error <= q² of the chord's contraction
        self.slope = s.margin_slope(tau, -s.sensitivity(refine=1))

    def _bordered_step(self, f: float, tau: float, amp: float, fresh: bool):
        """One step of the bordered system at the current state: (dw, dA0, size) or None.

        One elimination (``fresh``) or chord solve with the two right-hand sides R and
        dR/dA0, then dA0 = (u.x1 - f) / (m_A - u.x2) by the bordering lemma, u the top
        force's gradient at this state (exact, whichever Jacobian solved the block part).
        """
        s = self.s
        s.solve2(fresh=fresh)
        x1, x2 = s.sol[0], s.sol[1]
        u = s._top_gradient(tau)
        gx1 = s.top_projection(u, x1)
        gx2 = s.top_projection(u, x2)
        denom = s.table_term(u) - gx2
        if denom == 0.0 or not math.isfinite(denom):
            return None
        d_amp = (gx1 - f) / denom
        self.slope = denom  # d(min f_top)/dA0 at this point, (m/s²)/m
        step = -x1 - x2 * d_amp
        size = max(s.strain_step(step, d_amp), abs(d_amp) / amp)
        if not math.isfinite(size):
            return None
        return step, d_amp, size

    def brent_phase(self) -> tuple[np.ndarray, float] | None:
        """Phase 3: brentq on the bracket; a drive without an orbit counts as negative."""
        from scipy.optimize import brentq

        if not (self.lo > 0 and math.isfinite(self.hi)):
            return None
        g = self.s.column.gravity

        def fun(amp: float) -> float:
            f = self.solve_at(amp)
            return -1.0 if f is None else f / g

        tol = max(1e-14, BRENT_FRACTION * self.rtol)
        root = None
        for attempt in range(2):
            try:
                root = brentq(fun, self.lo, self.hi, xtol=tol * self.hi, rtol=tol,
                              maxiter=200)
                break
            except (RuntimeError, ValueError):
                # no sign change: the orbit held at the bracket's top after all (a failed
                # solve there had closed it, ``_book`` reopened it). Once: on the bracket
                # that left, bounded again from above first if nothing bounds it now
                if attempt == 1 or not self.lo > 0:
                    return None
                if not math.isfinite(self.hi):
                    self._probe(above=True)
                if not self.lo < self.hi < math.inf:
                    return None
        if root is None:
            return None
        # the root's own orbit (an existing orbit within the final bracket)
        f_root = fun(root)
        if f_root == -1.0:
            return None
        # a root is where the top force reaches zero; brentq also closes on an amplitude
        # where the orbit solve starts to fail (counted negative) with the top force still
        # positive: the family folds or is lost there, not at the onset (N = 7,
        # beta = 6.4, 34.8 rad/s: closed at a margin of +0.0247 g, orbits 1 % above it
        # hold). ``_onset_search`` judges the margin left at the root: beyond 100 x the
        # tolerance the level has no onset, within it |m| / |dm / d ln A0| adds to its
        # error
        self.root_margin = f_root
        amp, w, _ = min(self.points, key=lambda p: abs(p[0] - root))
        return w, amp

    def _probe(self, above: bool) -> None:
        """Bound an open bracket by orbits just beyond its bounded end, s = 1e-4, 4e-4, ...

        * above (hi = inf, e.g. after the Newton phases stalled just below a fold where
          the orbit ceases to exist with the top force still positive): at lo (1 + s), s
          up to 1, until one fails or its top force pulls;
        * below (lo = 0, e.g. a finer level started on the coarser onset, whose orbit
          pulls at this level, and Newton phases that approached the root from the
          pulling side only, as a concave margin makes them): at hi (1 - s), s up to 0.4,
          until one holds.
        """
        step = 1e-4
        while step <= (1.0 if above else 0.4):
            if math.isfinite(self.hi) if above else self.lo > 0:
                return
            self.solve_at(self.lo * (1.0 + step) if above else self.hi * (1.0 - step))
            step *= 4.0

    def run(self) -> tuple[np.ndarray | None, float, str]:
        got = self.bordered_phase()  # from the start orbit: usually enough
        if got is not None:
            return got[0], got[1], "converged"
        first = self.points[-1]
        if self.newton_phase():
            # from a new point only: from the same one it repeats the failure step by step
            got = self.bordered_phase() if self.points[-1] is not first else None
            if got is not None:
                return got[0], got[1], "converged"
        if self.lo > 0 and not math.isfinite(self.hi):
            self._probe(above=True)
        elif not self.lo > 0 and math.isfinite(self.hi) and self.points:
            self._probe(above=False)
        got = self.brent_phase()
        if got is not None:
            return got[0], got[1], "converged (brentq: the top force minimum has kinks)"
        return None, math.nan, (f"the onset search did not converge (A0 bracket "
                                f"[{self.lo:.6g}, {self.hi:.6g}] m)")


@_blas_threads
def onset_orbit(column: Column, omega: float, *, rtol: float = 1e-6,
                harmonics: int | str = "auto", stability: bool = True,
                guess: OnsetOrbit | None = None,
                budget_flops: float | None = None) -> OnsetOrbit:
    """Gamma_c of the force criterion on the periodic orbit at drive frequency omega.

    Start: ``guess`` (the onset at a nearby frequency, for continuation: its orbit and
    Gamma) or the orbit at 0.8 x the linear model's threshold; then ``_OnsetSearch``.
    With harmonics="auto", H is raised as the onset orbit's spectral tail predicts and the
    search re-run from the resampled onset, until the truncation error estimate meets rtol.

    ``budget_flops`` caps the block elimination's work (4.7 N M³ flops each; None: no
    cap). A search that would exceed it stops and returns a failed onset saying so: the
    broad spectra of low drive frequencies on weakly damped columns can cost a minute
    (H ~ 100-200, hundreds of eliminations where the top force minimum has kinks), and a
    caller with a cheaper alternative (the curve model's fallback) may rather not wait.

    Parameters
    ----------
    column : Column
    omega : float
        Drive angular frequency w0 in rad/s, > 0 and, with harmonics="auto", at least
        ``lowest_supported_omega(column)`` (below it: a ValueError naming the time-domain
        model).
    rtol : float
        Relative tolerance of Gamma_c, in [1e-12, 1): the truncation error estimate must
        meet it (``error_bound``).
    harmonics : int or "auto"
        H (M = 2 H + 1 samples per period), an integer in [MIN_HARMONICS, MAX_HARMONICS],
        fixed; or "auto": raised level by level until the estimate meets rtol.
    stability : bool
        Compute the onset orbit's Floquet multipliers; an unstable onset orbit is not
        ``converged``.
    guess : OnsetOrbit or None
        The onset at a nearby frequency (continuation in w0), or None (the linear start).
    budget_flops : float or None
        Cap on the eliminations' flops (> 0), or None.

    Returns
    -------
    OnsetOrbit
        ``gamma`` NaN and ``converged`` False where no onset was found (``message`` says
        why); never an exception for a scene within the checked ranges.
    """
    wall0 = time.perf_counter()
    check_instance("column", column, Column)
    omega = check_positive("omega", omega, unit="rad/s")
    rtol = check_rtol(rtol)
    harmonics = check_harmonics(harmonics)
    stability = check_bool("stability", stability)
    _check_frequency(column, omega, harmonics)
    if guess is not None and not isinstance(guess, OnsetOrbit):
        raise ValueError(f"guess must be an OnsetOrbit or None, got {type(guess).__name__}")
    if budget_flops is not None:
        budget_flops = check_positive("budget_flops", budget_flops, unit="flops")
    budget = _Budget(budget_flops) if budget_flops is not None else None
    try:
        return _onset_search(column, omega, rtol, harmonics, stability, guess, budget,
                             wall0)
    except _OverBudget:
        return _failed_onset(
            column, omega, f"the onset search exceeded its budget of {budget_flops:.3g} "
            f"flops of block elimination (budget_flops) after {budget.count} eliminations",
            0, budget.count, wall0)


def _onset_search(column: Column, omega: float, rtol: float, harmonics, stability: bool,
                  guess: OnsetOrbit | None, budget: _Budget | None,
                  wall0: float) -> OnsetOrbit:
    """The body of ``onset_orbit`` (validated input)."""
    g = column.gravity
    auto = harmonics == "auto"
    h = default_harmonics(column, omega) if auto else int(harmonics)
    start_w = None
    start_amp = math.nan
    prior = None
    if guess is not None and guess.orbit.found and guess.orbit.w is not None:
        start_amp = guess.gamma * g / omega**2
        # the neighbour's orbit scaled with the amplitude (at the same Gamma, A0 goes as
        # 1 / w0²): unscaled, the table moves less than the beads above it and the
        # bottom contact of a weightless-top orbit opens (on the paper's column below
        # ~60 rad/s every continued onset then restarted from the linear state)
        start_w = np.ascontiguousarray(guess.orbit.w[:, 1:].T * (start_amp
                                                                 / guess.amplitude))
        if auto and math.isfinite(guess.calibration) and \
                guess.orbit.harmonics < MAX_HARMONICS:
            # continuation: start at the H the neighbour's calibrated tail predicts for
            # rtol / 2, with its calibration (one level instead of two or three); the
            # level sequence goes on from there if this frequency needs more. Not from a
            # neighbour at the H cap: its tail is not geometric there, so its prediction
            # is its own H and every later point would stay at the cap (measured: 20 s
            # per onset at 10-40 rad/s on the paper's column, against 0.07-1.3 s alone);
            # its orbit still starts each level
            h = max(default_harmonics(column, omega), guess.next_harmonics)
            prior = (guess.calibration, 0)
    iterations = factorizations = 0
    levels = _Levels(rtol, prior)
    while True:
        solver = _Solver(column, omega, 2 * h + 1, budget)
        search = _OnsetSearch(solver, rtol)
        got = None
        if start_w is not None:  # a nearby onset: polish it directly
            sw = start_w if start_w.shape[1] == solver.m else _resample(start_w, solver.m)
            sw = np.ascontiguousarray(sw)
            got = search.bordered_phase(start=(start_amp, sw))
            if got is None:
                w0, its, _, sens = solver.newton(sw, start_amp)
                iterations += its
                if w0 is not None:
                    search.add(start_amp, w0, sens)
        if got is None and not search.points:
            with np.errstate(all="ignore"):
                swing = float(abs(linear_response(column, omega)))
            g_lin = 1.0 / swing if swing > 0 else math.inf  # 0: the response underflows
            if not (math.isfinite(g_lin) and g_lin > 0):
                g_lin = 1.0
            amp0 = 0.8 * min(g_lin, 1.0) * g / omega**2
            # the bordered Newton straight from the linear steady state, else from the
            # converged orbit there
            got = search.bordered_phase(start=(amp0, _linear_guess(column, omega, amp0,
                                                                   solver.m)))
            if got is None:
                w0, its, _, why, sens = _continue(solver, amp0, None)
                iterations += its
                if w0 is None:
                    factorizations += solver.factorizations
                    return _failed_onset(column, omega, why, iterations, factorizations,
                                         wall0)
                search.add(amp0, w0, sens)
        if got is not None:
            w, amp, msg = got[0], got[1], "converged"
        else:
            w, amp, msg = search.run()
        iterations += search.iterations
        factorizations += solver.factorizations
        if w is None:
            return _failed_onset(column, omega, msg, iterations, factorizations, wall0)
        sol = _Solution(solver, w, amp, iterations, 0, msg)
        meas = _measure(sol)
        slope = search.slope
        if not math.isfinite(slope):  # (the brentq path) one more elimination
            solver.state(w, amp)
            solver.solve2()
            factorizations += 1
            slope = solver.margin_slope(solver.top_min()[1], -solver.sol[1])
        log_slope, ln_tail = _ln_amp_tail(meas, amp, slope, g)
        tail = ln_tail.estimate
        # a brentq root that is not a zero of the top force: no onset at this level, or
        # one uncertain by the margin left there (``_root_error``)
        root_margin = search.root_margin
        root_error = _root_error(root_margin, log_slope, rtol)
        if auto and not math.isfinite(root_error):
            # brentq closed on a fold or a lost orbit: the level has no onset, and its
            # amplitude, not being one, neither judges nor calibrates the other levels
            # (N = 97, beta = 4.7 m²/s, 46.1 rad/s: a fold at H = 192 with a spectral tail
            # of 1e-10, 3.3e-3 from the roots at H = 96 and 200, calibrated the tail of
            # H = 200 by 3e7 and gave Gamma_c an error bound of 5.8e4)
            ok, gamma_error = False, math.inf
        else:
            ok, gamma_error = levels.add(math.log(amp), ln_tail)
            if ok and auto and prior is not None and len(levels.history) == 1:
                # a continued onset accepted on its first level with the neighbour's
                # calibration: the answer has not yet been seen not to move with H; solve
                # it on a coarser level too (cheaper: (2/3)³ of an elimination per step,
                # from this orbit) and judge the pair as any two levels
                below, its, facts = _coarser_onset(column, omega, h, w, amp, rtol, budget)
                iterations += its
                factorizations += facts
                ok, gamma_error = (levels.add_below(*below) if below is not None
                                   else (False, gamma_error))
            if root_error:
                gamma_error += root_error
                ok = ok and gamma_error <= rtol
        if not auto or ok or h >= MAX_HARMONICS:
            if not auto:
                gamma_error = tail + root_error
            break
        h = _next_harmonics(h, meas["tail"].harmonics_for(rtol * log_slope))
        start_w, start_amp = w, amp
    drive = Drive(amp, omega)
    # the onset orbit keeps its samples: a neighbouring frequency continues from them
    orbit = _make_orbit(column, drive, sol, meas, msg, rtol, stability, wall0, True,
                        at_onset=True)
    converged = bool(orbit.converged and gamma_error <= rtol and orbit.stable is not False
                     and orbit.contacts_hold)
    message = orbit.message
    if gamma_error > rtol and root_error > rtol:
        message = (f"brentq closed where the orbit solve starts to fail with the top force "
                   f"at {root_margin:+.3g} g, not zero: a fold or a lost orbit, not the "
                   "onset")
    elif gamma_error > rtol and message.startswith("converged"):
        message = (f"Gamma_c error estimate {gamma_error:.2g} > rtol {rtol:g} at H = "
                   f"{orbit.harmonics}")
    if not orbit.contacts_hold:
        rel = orbit.forces[:, :-1] / column.static_loads[None, :-1]  # below the top
        k = int(np.argmin(rel.min(axis=0)))
        message += (f"; contact {k} (bead {k} on bead {k + 1}) unloads before the top one "
                    f"(min force {rel[:, k].min():.3g} of its static value): the orbit is "
                    "not the physical state there, and this is not the physical onset")
    calibration = levels.calibration if len(levels.history) > 1 or prior else math.nan
    tail = meas["tail"]
    target = 0.5 * rtol * log_slope / max(1.0, calibration)
    next_h = tail.harmonics_at(target) if math.isfinite(calibration) else orbit.harmonics
    if math.isfinite(calibration):
        # where the spectrum has fallen to its rounding floor the geometric fit is flat
        # and predicts this H again (a continuation down from the H cap then stayed
        # near it to 40 rad/s on the paper's column); the envelope bounds it directly
        next_h = min(next_h, max(MIN_HARMONICS, _needed_harmonics(sol, target)))
    return OnsetOrbit(gamma=drive.froude(g), amplitude=amp, orbit=orbit,
                      iterations=iterations, factorizations=factorizations,
                      converged=converged, message=message, error_bound=gamma_error,
                      log_slope=log_slope, wall_time=time.perf_counter() - wall0,
                      calibration=float(calibration), next_harmonics=int(next_h))


def _coarser_onset(column: Column, omega: float, h: int, w: np.ndarray, amp: float,
                   rtol: float, budget: _Budget | None):
    """The onset on the level below H (H / HARMONIC_GROWTH harmonics), by the bordered
    Newton from the onset (w, amp) at H truncated to it: ((ln A0, tail of ln A0) or None
    where it fails or there is no coarser level, Newton steps, eliminations)."""
    h_c = max(MIN_HARMONICS, int(h / HARMONIC_GROWTH))
    if h_c >= h:
        return None, 0, 0
    solver = _Solver(column, omega, 2 * h_c + 1, budget)
    search = _OnsetSearch(solver, rtol)
    got = search.bordered_phase(start=(amp, np.ascontiguousarray(_resample(w, solver.m))))
    if got is None:
        return None, search.iterations, solver.factorizations
    w_c, amp_c = got
    meas = _measure(_Solution(solver, w_c, amp_c, 0, 0, "converged"))
    _, ln_tail = _ln_amp_tail(meas, amp_c, search.slope, column.gravity)
    return (math.log(amp_c), ln_tail), search.iterations, solver.factorizations


def _ln_amp_tail(meas: dict, amp: float, slope: float, g: float) -> tuple[float, _Tail]:
    """At an onset: |d margin / d ln A0| (units of g) and the truncation tail of ln A0,
    the margin's truncation error over that slope (the margin falls by |A0 dm/dA0| per
    unit ln A0), for ``_Levels``."""
    log_slope = abs(amp * slope) / g
    t = meas["tail"]
    est = meas["truncation_error"] / log_slope if log_slope > 0 else math.inf
    return log_slope, _Tail(est, t.rho, t.top, t.harmonics)


def _root_error(root_margin: float, log_slope: float, rtol: float) -> float:
    """Relative Gamma_c error of a level from the top force left at its root (in g):
    0 for a Newton root (0 left); inf for a brentq root beyond BRENT_ROOT_TOL and 100 x
    brentq's tolerance (it closed on a fold or a lost orbit, where the margin's slope says
    nothing of a zero: at a fold it is infinite); else the margin over the slope."""
    if root_margin == 0.0:
        return 0.0
    if abs(root_margin) > max(BRENT_ROOT_TOL, 100.0 * BRENT_FRACTION * rtol):
        return math.inf
    return abs(root_margin) / log_slope if log_slope > 0 else math.inf


def _failed_onset(column, omega, why, iterations, factorizations, wall0) -> OnsetOrbit:
    nan = math.nan
    orbit = _make_orbit(column, Drive(0.0, omega), None, None, why, 1.0, False, wall0, False)
    return OnsetOrbit(gamma=nan, amplitude=nan, orbit=orbit, iterations=iterations,
                      factorizations=factorizations, converged=False, message=why,
                      wall_time=time.perf_counter() - wall0, error_bound=math.inf)


# --------------------------------------------------------------------------- branches
@dataclass(frozen=True)
class OrbitBranch:
    """A branch of periodic orbits traced by pseudo-arclength continuation.

    Attributes
    ----------
    parameter : str
        "amplitude" (w0 fixed, A0 varies) or "omega" (Gamma fixed, w0 varies).
    column : Column
    omega : ndarray
        Drive frequency of each point, rad/s.
    gamma : ndarray
        Froude number of each point.
    margin_force : ndarray
        The orbit's top force margin at each point.
    response : ndarray of complex
        A_N / A0 of the fundamental.
    truncation_error : ndarray
        Tail estimate of the margins at each point (the harmonics are fixed on a branch).
    folds : tuple of int
        Indices after which the parameter turns back (a saddle-node fold: coexisting
        orbits and hysteresis between the fold's two sides), where the orbits on both
        sides are resolved (truncation error <= ``FOLD_TRUNCATION``) and hold (top margin
        > 0): physical folds.
    unresolved_folds : tuple of int
        Turning points that miss those conditions (the harmonics too few there, or the
        orbit already pulling): not claimed as folds.
    harmonics : int
    message : str
        Why the continuation stopped.
    """

    parameter: str
    column: Column
    omega: np.ndarray
    gamma: np.ndarray
    margin_force: np.ndarray
    response: np.ndarray
    truncation_error: np.ndarray
    folds: tuple[int, ...]
    harmonics: int
    message: str
    unresolved_folds: tuple[int, ...] = ()

    @property
    def fold_values(self) -> list[float]:
        """The parameter (Gamma or w0) at each fold."""
        vals = self.gamma if self.parameter == "amplitude" else self.omega
        return [float(0.5 * (vals[i] + vals[i + 1])) for i in self.folds]


#: a turning point of a branch counts as a fold only where the orbits' truncation error is
#: at most this (a spurious turn of an under-resolved branch is not a fold)
FOLD_TRUNCATION = 1e-4


def _residual_at(column: Column, omega: float, amp: float, m: int, w: np.ndarray):
    s = _Solver(column, omega, m)
    if not s.state(w, amp) > 0:
        return None
    return s.res.copy()


@_blas_threads
def orbit_branch(column: Column, *, omega: float | None = None, gamma: float | None = None,
                 start: float, stop: float, harmonics: int = 24, step: float = 0.02,
                 max_points: int = 400, stop_at_onset: bool = True) -> OrbitBranch:
    """Trace a branch of orbits in the drive amplitude (``omega`` given) or frequency
    (``gamma`` given), from ``start`` to ``stop`` (Gamma or w0 in rad/s), by
    pseudo-arclength continuation, and report its folds.

    Unknowns (orbit W, p) with p = ln A0 or ln w0; each corrector step solves the bordered
    system (collocation equations plus the arclength condition) by the bordering lemma on
    one elimination of the Jacobian, so the branch is followed through folds, where the
    orbit's Jacobian alone is singular and the parameter turns back. The step in arclength
    (``step``, in units of ln p and of the relative orbit change) grows after easy steps
    and halves after failed ones. ``stop_at_onset`` ends an amplitude branch once the top
    force margin turns negative.
    """
    if (omega is None) == (gamma is None):
        raise ValueError("give exactly one of omega= (continue in the amplitude) and "
                         "gamma= (continue in the frequency)")
    check_instance("column", column, Column)
    start = check_positive("start", start)
    stop = check_positive("stop", stop)
    harmonics = check_harmonics(harmonics)
    if harmonics == "auto":
        raise ValueError("orbit_branch needs a fixed number of harmonics, got 'auto'")
    m = 2 * harmonics + 1
    g = column.gravity
    by_amp = omega is not None
    if by_amp:
        omega = check_positive("omega", omega, unit="rad/s")
    else:
        gamma = check_positive("gamma", gamma)
    direction = 1.0 if stop > start else -1.0

    def unpack(p: float) -> tuple[float, float]:
        """(omega, amp) of the parameter value p."""
        if by_amp:
            return omega, math.exp(p) * g / omega**2
        w = math.exp(p)
        return w, gamma * g / w**2

    solver_fixed = _Solver(column, omega, m) if by_amp else None

    def solver_at(p: float) -> _Solver:
        return solver_fixed if by_amp else _Solver(column, unpack(p)[0], m)

    def solve_pair(s: _Solver, w: np.ndarray, p: float):
        """(J^{-1} R, J^{-1} dR/dp) at (w, p), or None if a contact is open."""
        wv, amp = unpack(p)
        if not s.state(w, amp) > 0:
            return None
        if by_amp:  # dR/d ln A0 = A0 dR/dA0, analytic
            rp = _amp_column(s) * amp
        else:  # dR/d ln w0 at fixed Gamma, central differences
            h = 1e-6
            rpl = _residual_at(column, *unpack(p + h), m, w)
            rmi = _residual_at(column, *unpack(p - h), m, w)
            if rpl is None or rmi is None:
                return None
            rp = (rpl - rmi) / (2 * h)
            s.state(w, amp)
        s.rhs[0] = s.res
        s.rhs[1] = rp
        s.solve_rhs(s.rhs, s.y_store, s.sol)
        return s.sol[0].copy(), s.sol[1].copy()

    # the first orbit, by Newton (with continuation in amplitude from rest)
    p0 = math.log(start)
    w, _, _, why, _ = _continue(solver_at(p0), unpack(p0)[1], None)
    if w is None:
        raise ValueError(f"no orbit at the start of the branch: {why}")
    scale = float(np.sqrt(np.mean(w * w))) or 1.0

    def dot(u: np.ndarray, v: np.ndarray) -> float:  # W in units of the start's RMS
        return float(np.sum(u * v)) / (scale * scale * u.size)

    pair = solve_pair(solver_at(p0), w, p0)
    t_w, t_p = -pair[1] * direction, direction  # J t_w + R_p t_p = 0
    nrm = math.sqrt(dot(t_w, t_w) + t_p * t_p)
    t_w, t_p = t_w / nrm, t_p / nrm
    pts_p, pts_w = [p0], [w]
    ds = step
    folds: list[int] = []
    message = f"max_points = {max_points} reached"
    p_stop = math.log(stop)
    while len(pts_p) < max_points:
        p_prev, w_prev = pts_p[-1], pts_w[-1]
        ok = False
        for _ in range(8):  # predictor-corrector, halving ds on failure
            p = p_prev + ds * t_p
            w = np.ascontiguousarray(w_prev + ds * t_w)
            for _it in range(10):
                s = solver_at(p)
                pair = solve_pair(s, w, p)
                if pair is None:
                    break
                x1, x2 = pair
                nres = dot(t_w, w - w_prev) + t_p * (p - p_prev) - ds
                dp = (dot(t_w, x1) - nres) / (t_p - dot(t_w, x2))
                dw = -x1 - x2 * dp
                w = np.ascontiguousarray(w + dw)
                p = p + dp
                if max(math.sqrt(dot(dw, dw)), abs(dp)) < 1e-10:
                    ok = solver_at(p).state(w, unpack(p)[1]) > 0
                    break
            if ok:
                break
            ds *= 0.5
        if not ok:
            message = "the corrector failed (a contact opens, or the step fell below 1/256)"
            break
        dw_sec = w - w_prev  # the new tangent from the secant: robust through folds
        dp_sec = p - p_prev
        nrm = math.sqrt(dot(dw_sec, dw_sec) + dp_sec * dp_sec)
        new_tw, new_tp = dw_sec / nrm, dp_sec / nrm
        if new_tp * t_p < 0:
            folds.append(len(pts_p) - 1)
        t_w, t_p = new_tw, new_tp
        pts_p.append(p)
        pts_w.append(w)
        ds = min(ds * 1.3, 4 * step)
        if stop_at_onset and by_amp:
            s = solver_at(p)
            s.state(w, unpack(p)[1])
            if s.top_min()[0] < 0:
                message = "the top force margin turned negative (onset)"
                break
        if (p - p_stop) * direction >= 0 and t_p * direction > 0:
            message = f"reached {stop:g}"
            break
    om_arr, gam_arr, mf, resp, trunc = [], [], [], [], []
    for p, w in zip(pts_p, pts_w, strict=True):
        wv, amp = unpack(p)
        s = _Solver(column, wv, m)
        meas = _measure(_Solution(s, w, amp, 0, 0, "converged"))
        om_arr.append(wv)
        gam_arr.append(amp * wv**2 / g)
        mf.append(meas["margin_force"])
        resp.append(meas["response"])
        trunc.append(meas["truncation_error"])
    good, bad = [], []
    for i in folds:
        ok = (max(trunc[i], trunc[i + 1]) <= FOLD_TRUNCATION
              and min(mf[i], mf[i + 1]) > 0.0)
        (good if ok else bad).append(i)
    return OrbitBranch(parameter="amplitude" if by_amp else "omega", column=column,
                       omega=np.array(om_arr), gamma=np.array(gam_arr),
                       margin_force=np.array(mf), response=np.array(resp),
                       truncation_error=np.array(trunc), folds=tuple(good),
                       harmonics=harmonics, message=message, unresolved_folds=tuple(bad))


def _amp_column(s: _Solver) -> np.ndarray:
    """dR/dA0 (N, M): only bead 1's row, -G_0 cos(tau)."""
    out = np.zeros((s.n, s.m))
    out[0] = -(s.a[0] * s.cos_tau + s.b[0] * s.dcos)
    return out


# --------------------------------------------------------------------------- sensitivities
@_blas_threads
def onset_sensitivities(onset: OnsetOrbit) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of an onset in (ln kappa, ln beta) by the implicit-function theorem on
    the bordered onset system at fixed harmonics.

    kappa scales the elastic forces and beta the damping forces of every contact at fixed
    strains: dF_k / d ln kappa = (2/3) a_k delta_k - (1/3) b_k delta_k' (the static
    overlaps Xi_k ~ kappa^{-2/3} move with kappa) and dF_k / d ln beta = b_k delta_k'. With
    the onset's bordered system (collocation equations plus min_t f_top = 0, unknowns the
    orbit and A0), the derivatives of A0 follow from one solve per parameter
    (``analysis.inverse`` uses them for its Jacobian).

    One block elimination of the collocation Jacobian with three right-hand sides
    (dR/dA0, dR/d ln kappa, dR/d ln beta). Returns (d ln Gamma_c / d ln p, shape (2,);
    dW / d ln p of the onset orbit's bead samples, shape (2, N, M) in m), the second for
    the first-order prediction of the onset orbit at nearby parameters.
    """
    orbit = onset.orbit
    col = orbit.column
    amp = onset.amplitude
    m = 2 * orbit.harmonics + 1
    s = _Solver(col, orbit.drive.omega, m)
    w = np.ascontiguousarray(orbit.w[:, 1:].T)
    if not s.state(w, amp) > 0:
        raise ValueError("the onset orbit has an open contact")
    _, tau = s.top_min()
    n = s.n
    d_force = np.empty((2, n, m))  # dF_k / d ln p at fixed strains
    d_force[0] = (2.0 / 3.0) * s.a * s.delta - (1.0 / 3.0) * s.b * s.ddelta
    d_force[1] = s.b * s.ddelta
    rhs = np.zeros((3, n, m))
    rhs[0, 0] = -(s.a[0] * s.cos_tau + s.b[0] * s.dcos)  # dR/dA0
    for r in range(2):  # R_j = L w_j - F_{j-1} + F_j
        rhs[r + 1] = -d_force[r]
        rhs[r + 1, :-1] += d_force[r, 1:]
    y_store = np.empty((3, n, m))
    sol = np.empty((3, n, m))
    s.solve_rhs(rhs, y_store, sol)
    u = s._top_gradient(tau)  # d f_top(tau) = u . d delta_top; also fills s.weights
    g = [s.top_projection(u, sol[r]) for r in range(3)]
    denom = s.table_term(u) - g[0]  # d(min f_top)/dA0 along the bordered system
    dlog = np.empty(2)
    dw = np.empty((2, n, m))
    for r in range(2):
        m_p = float(s.weights @ d_force[r, -1])
        d_amp = -(m_p - g[r + 1]) / denom
        dlog[r] = d_amp / amp
        dw[r] = -sol[0] * d_amp - sol[r + 1]  # J dw + R_A dA + R_p dp = 0
    return dlog, dw
