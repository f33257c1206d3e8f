"""Numba kernels of the bead-column simulator: plain arrays and scalars in, arrays out.

Everything here is ``@njit(cache=True)`` with fastmath off (``run_column`` also releases
the GIL so that independent searches can share the cores from threads), allocation-free in the step
loops, and free of Python objects and random numbers. The public, validating layer is
``shakenv.simulate``; nothing here checks its input.

State and units
---------------
Beads j = 0..N; bead 0 is the table. ``w[j]`` is the displacement perturbation about the
static column (m), ``v[j]`` its velocity (m/s). Contact k (k = 0..N-1) joins beads k and
k+1; its overlap is ``xi_k = Xi_k + w[k] - w[k+1]`` (docs/physics.md §1: integrating the
perturbation keeps the micrometre overlaps free of the 0.6 m absolute positions).

With ``S_k = (N - k) g`` the static load of contact k and ``e = (w[k] - w[k+1]) / Xi_k``,
the per-mass contact force is

    f_k = S_k (1 + e)^{3/2} + D_k (v[k] - v[k+1]),   D_k = d Xi_k^{1/2} (1 + e)^{1/2},

clamped to f_k >= 0 (contacts push, never pull) and 0 when the contact is open (e <= -1).
The kernels work with the perturbation force ``F_k = f_k - S_k``; since S_{j-1} - S_j = g,
the acceleration of bead j is ``F_{j-1} - F_j`` exactly, and the static column is an exact
equilibrium in floating point. ``S_k ((1 + e)^{3/2} - 1)`` is evaluated as
``S_k e (1 + (1 + e) / (sqrt(1 + e) + 1))``, an identity free of cancellation at small e.

Integrators (``method`` codes)
------------------------------
0 ``verlet``: velocity Verlet. The elastic part is the symplectic Stoermer-Verlet scheme
  (exactly that at beta = 0); the damping force of the closing kick is evaluated at the
  extrapolated velocity v_{n+1/2} + dt/2 a_n, which keeps the scheme second order.
  Explicit, so stable only for dt below both the elastic limit 2 / omega_max and the
  damping limit 1 / lambda_max. (For v' = -lambda v the step is a two-term recurrence
  with characteristic polynomial mu² - (1 - 3z/2) mu - z/2, z = dt lambda, which has the
  root mu = -1 at z = 1: half the 2 / lambda of the plain lagged-velocity kick, the price
  of second order. Running at z = 1 silently gives wrong amplitudes.)
1 ``imex``: the same elastic kicks and drift, with the damping taken by the trapezoidal
  rule: the closing kick solves ``(I + dt/2 M(w_{n+1})) v_{n+1} = rhs`` with M the
  tridiagonal damping matrix (Thomas algorithm, O(N) per step). Second order and stable
  at any beta; only the elastic limit remains. The no-pull clamp makes the damping
  piecewise linear; an active-set iteration (usually one pass) finds the clamped contacts.

Adaptive runs (``run_column_adaptive``)
---------------------------------------
With ``steps_per_period`` > 0 the kernel keeps a per-period record (the minima of both
margins and of the top force, the first separation times, the response projection) in a
ring buffer, and from ``min_steps`` on it stops at the end of any period where
``window_error`` finds the judged margin converged (or the column far above onset), at most
``n_steps``. The result's margins, times and response are those of the last ``window``
periods. ``run_column`` is the same loop with exactly ``n_steps`` steps and no record.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Slots of the diagnostics vector written by ``run_column``.
D_MARGIN_GEOMETRIC = 0  # min over the judged window of xi_top / Xi_top
D_MARGIN_FORCE = 1  # min of the unclamped top force / S_top, continued by xi_top / Xi_top
D_SEP_TIME_GEOMETRIC = 2  # first judged time with xi_top < 0, or -1
D_SEP_TIME_FORCE = 3  # first judged time with unclamped top force < 0 (or open), or -1
D_MIN_TOP_FORCE = 4  # min unclamped top contact force per mass in the window, m/s²
D_RESPONSE_RE = 5  # projection of w_N on exp(i w t) over whole judged periods, / A0
D_RESPONSE_IM = 6
D_STIFF_RATIO = 7  # max over steps of dt * omega_gershgorin / 2 (elastic stability <1)
D_DAMP_RATIO = 8  # max over steps of dt * lambda_gershgorin (explicit damping < 1)
D_ENERGY_MAX = 9  # max sampled excess energy per mass (the last state included), m²/s²
D_ENERGY_FIRST = 10  # excess energy at step 0
D_ENERGY_LAST = 11  # excess energy at the last step
D_STATUS = 12  # 0 ok, 1 non-finite state, 2 bead passed its neighbour
D_STEPS = 13  # steps taken
D_MAX_OVERLAP = 14  # max over contacts and steps of xi_k / (2 r)
D_MIN_FORCE = 15  # min over contacts and steps of the clamped force (>= 0 by construction)
D_ACTIVE_ITERS = 16  # max active-set passes of the implicit solve (imex)
D_TRANSIENT_END = 17  # time at which judging started, s
# Convergence bookkeeping (run_column_adaptive; see ``window_error``):
D_MARGIN_ERROR = 18  # estimated error of the judged margin (criterion's), margin units
D_WINDOW_DRIFT = 19  # |min over the judged window - min over the window before|
D_PERIODS_DONE = 20  # whole drive periods integrated
D_STOP = 21  # STOP_* code: why the run ended
D_CONVERGED = 22  # 1.0 when D_MARGIN_ERROR <= the tolerance at the end, else 0.0
N_DIAG = 23

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_PASSED = 2

# Why an adaptive run ended.
STOP_MAX_STEPS = 0  # it used all the steps it was given
STOP_CONVERGED = 1  # the judged margin agreed with the earlier windows to the tolerance
STOP_FAR_SEPARATED = 2  # separated by far (margin < -1), the verdict beyond doubt
STOP_ABORTED = 3  # unstable or non-finite: ended early

# Per-period record of the adaptive runs: one row per drive period, these columns.
P_MARGIN_GEOMETRIC = 0
P_MARGIN_FORCE = 1
P_MIN_TOP_FORCE = 2
P_SEP_GEOMETRIC = 3  # first time in the period with xi_top < 0, or -1
P_SEP_FORCE = 4
P_RESPONSE_RE = 5  # sum over the period's steps of w_N cos(w t)
P_RESPONSE_IM = 6  # sum of -w_N sin(w t)
N_PERIOD_COLS = 7
#: Earlier windows compared with the judged one (the ring buffer holds MAX_BASELINE + 1).
MAX_BASELINE = 64


@njit(cache=True)
def table_motion(amp, omega, ramp_time, t):
    """Table displacement (m) and velocity (m/s) at time t, with an optional smooth ramp.

    z0 = a(t) cos(omega t), a(t) = amp (1 - cos(pi t / ramp_time)) / 2 for t < ramp_time.
    """
    c = math.cos(omega * t)
    s = math.sin(omega * t)
    if ramp_time > 0.0 and t < ramp_time:
        ph = math.pi * t / ramp_time
        a = 0.5 * amp * (1.0 - math.cos(ph))
        da = 0.5 * amp * math.sin(ph) * math.pi / ramp_time
        return a * c, da * c - a * omega * s
    return amp * c, -amp * omega * s


@njit(cache=True)
def elastic_state(w, xi_static, load, damp_static, two_r, elastic, damping, stiffness):
    """Per-contact elastic perturbation force, damping rate and tangent stiffness.

    Writes ``elastic[k] = S_k ((1+e)^{3/2} - 1)`` (m/s²; ``-S_k`` when open),
    ``damping[k] = D_k`` (1/s; 0 when open), ``stiffness[k] = dF/dxi`` (1/s²).
    Returns the largest overlap fraction xi_k / (2 r).
    """
    n = xi_static.shape[0]
    max_xi = 0.0
    for k in range(n):
        inv_xi = 1.0 / xi_static[k]
        e = (w[k] - w[k + 1]) * inv_xi
        if e <= -1.0:
            elastic[k] = -load[k]
            damping[k] = 0.0
            stiffness[k] = 0.0
        else:
            s = math.sqrt(1.0 + e)
            elastic[k] = load[k] * e * (1.0 + (1.0 + e) / (s + 1.0))
            damping[k] = damp_static[k] * s
            stiffness[k] = 1.5 * load[k] * s * inv_xi
            xi = xi_static[k] * (1.0 + e)
            if xi > max_xi:
                max_xi = xi
    return max_xi / two_r


@njit(cache=True)
def total_forces(v, load, elastic, damping, force):
    """Clamped perturbation forces F_k = f_k - S_k from the elastic state and velocities.

    Returns the smallest clamped force min_k f_k (>= 0).
    """
    n = load.shape[0]
    fmin = np.inf
    for k in range(n):
        f = elastic[k] + damping[k] * (v[k] - v[k + 1])
        if load[k] + f < 0.0:
            f = -load[k]
        force[k] = f
        if load[k] + f < fmin:
            fmin = load[k] + f
    return fmin


@njit(cache=True)
def accelerations(force, acc):
    """Bead accelerations a_j = F_{j-1} - F_j (j = 1..N, F_N = 0); acc[0] is unused."""
    n = force.shape[0]
    for j in range(1, n):
        acc[j] = force[j - 1] - force[j]
    acc[n] = force[n - 1]


@njit(cache=True)
def excess_energy(w, v, xi_static, load):
    """Kinetic plus elastic excess energy per unit mass about the static state (m²/s²).

    E = sum_j v_j²/2 + sum_k phi_k, phi_k = (2/5) c (xi_+^{5/2} - Xi^{5/2}) - S_k (xi - Xi),
    the Bregman divergence of the Hertz potential (>= 0, zero at rest). The gravity terms
    cancel against the static loads except for the table's N g w_0, which is work done by
    the drive. Conserved at beta = 0 without drive.
    """
    n = xi_static.shape[0]
    en = 0.0
    for j in range(1, n + 1):
        en += 0.5 * v[j] * v[j]
    for k in range(n):
        e = (w[k] - w[k + 1]) / xi_static[k]
        sx = load[k] * xi_static[k]  # c Xi^{5/2}
        if e <= -1.0:
            en += sx * (-0.4 - e)  # (2/5) c (0 - Xi^{5/2}) - S_k Xi_k e
        else:
            s = math.sqrt(1.0 + e)
            en += sx * (0.4 * ((1.0 + e) * (1.0 + e) * s - 1.0) - e)
    return en


@njit(cache=True)
def _implicit_velocity(v, v_half, dt, load, elastic, damping, active, force, sub, diag, sup,
                       rhs):
    """Solve the trapezoidal damping kick for v[1..N] with the active set given.

    Row j: v_j - dt/2 (F_{j-1} - F_j) = v_half_j, F_k = E_k + D_k (v_k - v_{k+1}) for active
    contacts and -S_k for clamped ones; v[0] (the table) is known.
    """
    n = load.shape[0]
    h2 = 0.5 * dt
    for j in range(1, n + 1):
        k_lo = j - 1
        dlo = damping[k_lo] if active[k_lo] else 0.0
        flo = elastic[k_lo] if active[k_lo] else -load[k_lo]
        if j < n:
            dhi = damping[j] if active[j] else 0.0
            fhi = elastic[j] if active[j] else -load[j]
        else:
            dhi = 0.0
            fhi = 0.0
        diag[j] = 1.0 + h2 * (dlo + dhi)
        sub[j] = -h2 * dlo
        sup[j] = -h2 * dhi
        rhs[j] = v_half[j] + h2 * (flo - fhi)
    # the known table velocity moves to the right-hand side of row 1
    rhs[1] -= sub[1] * v[0]
    sub[1] = 0.0
    # Thomas algorithm (symmetric positive definite and diagonally dominant: no pivoting);
    # diag[] holds the inverted pivots, one division per row
    diag[1] = 1.0 / diag[1]
    for j in range(2, n + 1):
        m = sub[j] * diag[j - 1]
        diag[j] = 1.0 / (diag[j] - m * sup[j - 1])
        rhs[j] -= m * rhs[j - 1]
    v[n] = rhs[n] * diag[n]
    for j in range(n - 1, 0, -1):
        v[j] = (rhs[j] - sup[j] * v[j + 1]) * diag[j]
    # forces consistent with the solved velocities; report active-set violations
    changed = 0
    for k in range(n):
        if active[k]:
            f = elastic[k] + damping[k] * (v[k] - v[k + 1])
            if load[k] + f < 0.0:
                active[k] = False
                changed += 1
                f = -load[k]
        else:
            f_try = elastic[k] + damping[k] * (v[k] - v[k + 1])
            if damping[k] > 0.0 and load[k] + f_try > 0.0:
                active[k] = True
                changed += 1
            f = -load[k]
        force[k] = f
    return changed


@njit(cache=True)
def _window_min(ring, n_done, window, col, k):
    """min of column ``col`` over the k-th window before the last (k = 0: the last)."""
    size = ring.shape[0]
    m = np.inf
    for i in range(window):
        x = ring[(n_done - k * window - 1 - i) % size, col]
        if x < m:
            m = x
    return m


@njit(cache=True)
def window_error(ring, n_done, window, col, q, baseline, tol):
    """Judged margin and its estimated error from the per-period record (adaptive runs).

    ``ring`` holds the last ``ring.shape[0]`` periods (row ``p % ring.shape[0]`` for period
    p); ``n_done`` periods are complete. The judged window W_0 is the last ``window``
    periods, W_k the ``window`` periods k windows earlier, m_k the minimum of column
    ``col`` over W_k, for k = 1..J, J = min(``baseline``, windows available). The error
    estimate is the largest of

    * agreement: max_k |m_0 - m_k|, the judged margin against every earlier window (the
      baseline reaches one e-fold of the slowest linear transient back, so that a slow
      beat cannot hide a transient between two windows);
    * the linear tail: |m_0 - m_k| q^k / (1 - q^k), what is left of a transient decaying
      like the slowest linear mode, q = exp(-rate window T) per window (q = 1, beta = 0:
      any difference makes it infinite);
    * the measured tail: with drifts d_k = |m_{k-1} - m_k| shrinking by
      rho = (d_1 / d_J)^(1/(J-1)) per window (a nonlinear transient, flying beads, decays
      far more slowly than the linear modes), d_1 rho / (1 - rho) (drifts below 1e-3
      ``tol`` count as 1e-3 ``tol``: rounding); if the drifts do not shrink, infinite,
      unless the judged margin agrees with every earlier window to a tenth of ``tol``
      (stationary: rounding, or a modulation far below the tolerance).

    Returns ``(m_0, error, d_1)``; error is inf with fewer than two windows before W_0.
    """
    size = ring.shape[0]
    m0 = np.inf
    for i in range(min(window, n_done)):
        x = ring[(n_done - 1 - i) % size, col]
        if x < m0:
            m0 = x
    avail = n_done // window - 1
    if size // window - 1 < avail:
        avail = size // window - 1
    j_max = min(baseline, avail)
    if j_max < 1:
        return m0, np.inf, np.inf
    floor = 1e-3 * tol * max(1.0, abs(m0))
    agree = 0.0
    lin = 0.0
    d_first = np.inf
    d_last = np.inf
    prev = m0
    for k in range(1, j_max + 1):
        mk = _window_min(ring, n_done, window, col, k)
        diff = abs(m0 - mk)
        if diff > agree:
            agree = diff
        qk = q**k
        if qk >= 1.0:
            est = np.inf if diff > 0.0 else 0.0
        else:
            est = diff * qk / (1.0 - qk)
        if est > lin:
            lin = est
        d = abs(prev - mk)
        if k == 1:
            d_first = d
        d_last = d
        prev = mk
    if j_max < 2:
        return m0, np.inf, d_first
    d1 = max(d_first, floor)
    dj = max(d_last, floor)
    rho = (d1 / dj) ** (1.0 / (j_max - 1))
    if rho < 1.0:
        tail = d1 * rho / (1.0 - rho)
    else:  # not shrinking: stationary within a tenth of the tolerance, or not converging
        tail = agree if agree <= 0.1 * tol * max(1.0, abs(m0)) else np.inf
    err = agree
    if lin > err:
        err = lin
    if tail > err:
        err = tail
    return m0, err, d_first


@njit(cache=True, nogil=True)
def run_column(method, xi_static, load, damp_static, two_r, amp, omega, ramp_time, dt,
               n_steps, judge_start, resp_start, w, v, rec_every, rec_t, rec_w, rec_v,
               rec_e, diag_out):
    """Integrate one column for exactly ``n_steps`` steps (``run_column_adaptive`` without
    its per-period bookkeeping; the same parameters)."""
    ring = np.empty((0, N_PERIOD_COLS))
    return run_column_adaptive(method, xi_static, load, damp_static, two_r, amp, omega,
                               ramp_time, dt, n_steps, judge_start, resp_start, w, v,
                               rec_every, rec_t, rec_w, rec_v, rec_e, diag_out,
                               0, n_steps, 1, 0, 1.0, 0.0, 1, ring)


@njit(cache=True, nogil=True)
def run_column_adaptive(method, xi_static, load, damp_static, two_r, amp, omega, ramp_time,
                        dt, n_steps, judge_start, resp_start, w, v, rec_every, rec_t, rec_w,
                        rec_v, rec_e, diag_out, steps_per_period, min_steps, window,
                        criterion, decay_q, margin_tol, baseline, ring):
    """Integrate one column from the state (w, v) in place, at most ``n_steps`` steps of ``dt``.

    Parameters
    ----------
    method : int
        0 verlet (explicit), 1 imex (implicit damping).
    xi_static, load, damp_static : (N,) float64
        Xi_k (m), S_k = (N - k) g (m/s²), d Xi_k^{1/2} (1/s).
    two_r : float
        Bead diameter 2 r (m), for the passing check.
    amp, omega, ramp_time : float
        Drive amplitude A0 (m), angular frequency (rad/s), ramp duration (s; 0 = none).
    dt : float
        Time step (s).
    n_steps, judge_start, resp_start : int
        Most steps to take; first step judged for separation by the running accumulators;
        first step of their response projection (which runs to the end). The adaptive
        judgement below replaces both when the run completes.
    w, v : (N+1,) float64
        Initial perturbation state at t = 0 (w[0], v[0] are overwritten by the table).
    rec_every : int
        Record every this many steps into rec_t, rec_w, rec_v, rec_e (0 = no record).
    diag_out : (N_DIAG,) float64
        Diagnostics, see the D_* slots.
    steps_per_period : int
        Steps per drive period (> 0: whole periods are judged and the run may stop early;
        0: no per-period bookkeeping, exactly ``n_steps`` steps, the D_* margins are the
        running accumulators).
    min_steps : int
        Steps before the run may stop (a multiple of ``steps_per_period``).
    window : int
        Judged periods: the margins, separation times and response of the result are those
        of the last ``window`` periods.
    criterion : int
        0 geometric, 1 force: the margin whose convergence decides the stop.
    decay_q : float
        exp(-rate window T), the slowest linear transient's decay over one window.
    margin_tol : float
        Stop once ``window_error`` <= margin_tol max(1, |margin|).
    baseline : int
        Earlier windows ``window_error`` compares with (<= MAX_BASELINE).
    ring : (R, N_PERIOD_COLS) float64
        Scratch for the per-period record, R >= (baseline + 1) window rows.

    Returns
    -------
    int
        Records written.
    """
    n = xi_static.shape[0]
    elastic = np.empty(n)
    damping = np.empty(n)
    stiffness = np.empty(n)
    force = np.empty(n)
    acc = np.zeros(n + 1)
    v_half = np.empty(n + 1)
    v_pred = np.empty(n + 1)
    active = np.ones(n, dtype=np.bool_)
    sub = np.empty(n + 1)
    diag = np.empty(n + 1)
    sup = np.empty(n + 1)
    rhs = np.empty(n + 1)
    spp = steps_per_period
    ring_size = ring.shape[0]
    col = 0 if criterion == 0 else 1

    w[0], v[0] = table_motion(amp, omega, ramp_time, 0.0)
    max_overlap = elastic_state(w, xi_static, load, damp_static, two_r, elastic, damping,
                                stiffness)
    fmin = total_forces(v, load, elastic, damping, force)
    accelerations(force, acc)

    margin_g = np.inf
    margin_f = np.inf
    sep_g = -1.0
    sep_f = -1.0
    min_top = np.inf
    resp_re = 0.0
    resp_im = 0.0
    stiff_ratio = 0.0
    damp_ratio = 0.0
    status = STATUS_OK
    max_iters = 0
    e0 = excess_energy(w, v, xi_static, load)
    emax = e0
    n_rec = 0
    energy_stride = max(1, n_steps // 4096)
    xi_top = xi_static[n - 1]
    load_top = load[n - 1]
    steps_done = 0
    stop = STOP_MAX_STEPS

    for step in range(n_steps):
        t1 = (step + 1) * dt
        # opening kick and drift
        for j in range(1, n + 1):
            v_half[j] = v[j] + 0.5 * dt * acc[j]
            w[j] += dt * v_half[j]
        w[0], v[0] = table_motion(amp, omega, ramp_time, t1)
        v_half[0] = v[0]
        ov = elastic_state(w, xi_static, load, damp_static, two_r, elastic, damping, stiffness)
        if ov > max_overlap:
            max_overlap = ov
        if method == 0:
            # explicit closing kick: damping at the extrapolated end-of-step velocity
            # v_half + dt/2 a_n (second order; exact Stoermer-Verlet when beta = 0)
            for j in range(1, n + 1):
                v_pred[j] = v_half[j] + 0.5 * dt * acc[j]
            v_pred[0] = v[0]
            fmin_s = total_forces(v_pred, load, elastic, damping, force)
            accelerations(force, acc)
            for j in range(1, n + 1):
                v[j] = v_half[j] + 0.5 * dt * acc[j]
        else:
            for k in range(n):
                active[k] = load[k] + elastic[k] + damping[k] * (v_half[k] - v_half[k + 1]) >= 0.0
            iters = 0
            for _ in range(8):
                iters += 1
                if _implicit_velocity(v, v_half, dt, load, elastic, damping, active, force,
                                      sub, diag, sup, rhs) == 0:
                    break
            if iters > max_iters:
                max_iters = iters
            fmin_s = np.inf
            for k in range(n):
                if load[k] + force[k] < fmin_s:
                    fmin_s = load[k] + force[k]
            accelerations(force, acc)
        if fmin_s < fmin:
            fmin = fmin_s

        # stability monitors (Gershgorin bounds of the tangent stiffness and damping)
        om2 = 2.0 * stiffness[0] + 2.0 * (stiffness[1] if n > 1 else 0.0)
        lam = 2.0 * damping[0] + 2.0 * (damping[1] if n > 1 else 0.0)
        for j in range(2, n + 1):
            s_hi = stiffness[j] if j < n else 0.0
            d_hi = damping[j] if j < n else 0.0
            o = 2.0 * (stiffness[j - 1] + s_hi)
            if o > om2:
                om2 = o
            lm = 2.0 * (damping[j - 1] + d_hi)
            if lm > lam:
                lam = lm
        r = 0.5 * dt * math.sqrt(om2)
        if r > stiff_ratio:
            stiff_ratio = r
        r = dt * lam
        if r > damp_ratio:
            damp_ratio = r

        # judge separation of the top contact
        e_top = (w[n - 1] - w[n]) / xi_top
        mg = 1.0 + e_top
        if e_top <= -1.0:
            f_un = 0.0
            mf = mg
        else:
            s = math.sqrt(1.0 + e_top)
            f_un = load_top * (1.0 + e_top) * s + damping[n - 1] * (v[n - 1] - v[n])
            mf = f_un / load_top
        if step + 1 == judge_start:
            # the judged window starts: forget the transient. A run that ends before this
            # step keeps the whole run's values instead of reporting +inf.
            margin_g = margin_f = min_top = np.inf
            sep_g = sep_f = -1.0
        if f_un < min_top:
            min_top = f_un
        if mg < margin_g:
            margin_g = mg
        if mf < margin_f:
            margin_f = mf
        if mg < 0.0 and sep_g < 0.0:
            sep_g = t1
        if mf < 0.0 and sep_f < 0.0:
            sep_f = t1
        if step + 1 >= resp_start or spp > 0:
            # rectangle rule over whole periods (spectrally accurate for periodic signals)
            ph = omega * t1
            p_re = w[n] * math.cos(ph)
            p_im = -w[n] * math.sin(ph)
            if step + 1 >= resp_start:
                resp_re += p_re
                resp_im += p_im
            if spp > 0:
                row = (step // spp) % ring_size
                if step % spp == 0:  # a period begins
                    ring[row, P_MARGIN_GEOMETRIC] = np.inf
                    ring[row, P_MARGIN_FORCE] = np.inf
                    ring[row, P_MIN_TOP_FORCE] = np.inf
                    ring[row, P_SEP_GEOMETRIC] = -1.0
                    ring[row, P_SEP_FORCE] = -1.0
                    ring[row, P_RESPONSE_RE] = 0.0
                    ring[row, P_RESPONSE_IM] = 0.0
                if mg < ring[row, P_MARGIN_GEOMETRIC]:
                    ring[row, P_MARGIN_GEOMETRIC] = mg
                if mf < ring[row, P_MARGIN_FORCE]:
                    ring[row, P_MARGIN_FORCE] = mf
                if f_un < ring[row, P_MIN_TOP_FORCE]:
                    ring[row, P_MIN_TOP_FORCE] = f_un
                if mg < 0.0 and ring[row, P_SEP_GEOMETRIC] < 0.0:
                    ring[row, P_SEP_GEOMETRIC] = t1
                if mf < 0.0 and ring[row, P_SEP_FORCE] < 0.0:
                    ring[row, P_SEP_FORCE] = t1
                ring[row, P_RESPONSE_RE] += p_re
                ring[row, P_RESPONSE_IM] += p_im

        if (step + 1) % energy_stride == 0 or step + 1 == n_steps:
            en = excess_energy(w, v, xi_static, load)
            if not math.isfinite(en):
                status = STATUS_NONFINITE
            elif en > emax:
                emax = en
        if rec_every > 0 and (step + 1) % rec_every == 0 and n_rec < rec_t.shape[0]:
            rec_t[n_rec] = t1
            for j in range(n + 1):
                rec_w[n_rec, j] = w[j]
                rec_v[n_rec, j] = v[j]
            rec_e[n_rec] = excess_energy(w, v, xi_static, load)
            n_rec += 1
        steps_done = step + 1
        if status != STATUS_OK:
            break
        if not math.isfinite(w[n]) or not math.isfinite(v[n]):
            status = STATUS_NONFINITE
            break
        if max_overlap > 1.0:
            status = STATUS_PASSED
            break
        if spp > 0 and (step + 1) % spp == 0 and step + 1 >= min_steps:
            # a period ends: stop once the judged margin has converged (or is far below 0)
            m0, err, _ = window_error(ring, (step + 1) // spp, window, col, decay_q, baseline,
                                      margin_tol)
            if err <= margin_tol * max(1.0, abs(m0)):
                stop = STOP_CONVERGED
                break
            if m0 < -1.0 and err < 0.5 * abs(m0):
                stop = STOP_FAR_SEPARATED
                break

    if status != STATUS_OK:
        stop = STOP_ABORTED
    n_resp = n_steps - resp_start + 1
    scale = 2.0 / (amp * n_resp) if amp > 0.0 and n_resp > 0 else 0.0
    diag_out[D_MARGIN_GEOMETRIC] = margin_g
    diag_out[D_MARGIN_FORCE] = margin_f
    diag_out[D_SEP_TIME_GEOMETRIC] = sep_g
    diag_out[D_SEP_TIME_FORCE] = sep_f
    diag_out[D_MIN_TOP_FORCE] = min_top
    diag_out[D_RESPONSE_RE] = resp_re * scale
    diag_out[D_RESPONSE_IM] = resp_im * scale
    diag_out[D_STIFF_RATIO] = stiff_ratio
    diag_out[D_DAMP_RATIO] = damp_ratio
    e_last = excess_energy(w, v, xi_static, load)
    # the maximum counts the last state too: the energy is sampled every few steps, and
    # a run stopped by a passing bead ends between samples, often at its highest energy
    # (one bead, beta = 1e-300 m²/s, Gamma = 1 at 2.15 rad/s: sampled 10,630 m²/s², the
    # last state 11,303, above the 11,200 a contact stores at full overlap)
    diag_out[D_ENERGY_MAX] = max(emax, e_last)
    diag_out[D_ENERGY_FIRST] = e0
    diag_out[D_ENERGY_LAST] = e_last
    diag_out[D_STATUS] = status
    diag_out[D_STEPS] = steps_done
    diag_out[D_MAX_OVERLAP] = max_overlap
    diag_out[D_MIN_FORCE] = fmin
    diag_out[D_ACTIVE_ITERS] = max_iters
    diag_out[D_TRANSIENT_END] = judge_start * dt
    diag_out[D_STOP] = stop
    diag_out[D_MARGIN_ERROR] = np.inf
    diag_out[D_WINDOW_DRIFT] = np.inf
    diag_out[D_CONVERGED] = 0.0
    n_done = steps_done // spp if spp > 0 else 0
    diag_out[D_PERIODS_DONE] = n_done
    if spp > 0 and stop != STOP_ABORTED and n_done >= window:
        # the result is the last `window` whole periods
        m0, err, drift = window_error(ring, n_done, window, col, decay_q, baseline,
                                      margin_tol)
        diag_out[D_MARGIN_ERROR] = err
        diag_out[D_WINDOW_DRIFT] = drift
        diag_out[D_CONVERGED] = 1.0 if err <= margin_tol * max(1.0, abs(m0)) else 0.0
        mgw = np.inf
        mfw = np.inf
        topw = np.inf
        sgw = -1.0
        sfw = -1.0
        rre = 0.0
        rim = 0.0
        for i in range(window):  # oldest first, for the first separation time
            row = (n_done - window + i) % ring_size
            mgw = min(mgw, ring[row, P_MARGIN_GEOMETRIC])
            mfw = min(mfw, ring[row, P_MARGIN_FORCE])
            topw = min(topw, ring[row, P_MIN_TOP_FORCE])
            if sgw < 0.0 and ring[row, P_SEP_GEOMETRIC] >= 0.0:
                sgw = ring[row, P_SEP_GEOMETRIC]
            if sfw < 0.0 and ring[row, P_SEP_FORCE] >= 0.0:
                sfw = ring[row, P_SEP_FORCE]
            rre += ring[row, P_RESPONSE_RE]
            rim += ring[row, P_RESPONSE_IM]
        scale_w = 2.0 / (amp * window * spp) if amp > 0.0 else 0.0
        diag_out[D_MARGIN_GEOMETRIC] = mgw
        diag_out[D_MARGIN_FORCE] = mfw
        diag_out[D_SEP_TIME_GEOMETRIC] = sgw
        diag_out[D_SEP_TIME_FORCE] = sfw
        diag_out[D_MIN_TOP_FORCE] = topw
        diag_out[D_RESPONSE_RE] = rre * scale_w
        diag_out[D_RESPONSE_IM] = rim * scale_w
        diag_out[D_TRANSIENT_END] = (n_done - window) * spp * dt
    return n_rec


@njit(cache=True, parallel=True)
def run_batch(method, n_beads, xi_static, load, damp_static, two_r, amp, omega, ramp_time, dt,
              n_steps, judge_start, resp_start, w, v, diag_out, steps_per_period, min_steps,
              window, criterion, decay_q, margin_tol, baseline, ring_rows):
    """``run_column_adaptive`` over a batch of independent columns and drives (numba prange).

    Row b uses the first ``n_beads[b]`` contacts of the padded (B, Nmax) arrays and the
    first ``n_beads[b] + 1`` entries of the (B, Nmax+1) state rows; scalars are (B,) arrays
    (``ring_rows[b]``: the size of row b's per-period record).
    """
    batch = n_beads.shape[0]
    rec_t = np.empty(0)
    rec_2 = np.empty((0, 1))
    for b in prange(batch):
        nb = n_beads[b]
        ring = np.empty((ring_rows[b], N_PERIOD_COLS))
        run_column_adaptive(method[b], xi_static[b, :nb], load[b, :nb], damp_static[b, :nb],
                            two_r[b], amp[b], omega[b], ramp_time[b], dt[b], n_steps[b],
                            judge_start[b], resp_start[b], w[b, :nb + 1], v[b, :nb + 1], 0,
                            rec_t, rec_2, rec_2, rec_t, diag_out[b], steps_per_period[b],
                            min_steps[b], window[b], criterion[b], decay_q[b], margin_tol[b],
                            baseline[b], ring)


@njit(cache=True)
def contact_forces(w, v, xi_static, load, damp_static, out):
    """Clamped contact forces f_k (per mass, m/s², >= 0) for a recorded state (w, v)."""
    n = xi_static.shape[0]
    elastic = np.empty(n)
    damping = np.empty(n)
    stiffness = np.empty(n)
    force = np.empty(n)
    elastic_state(w, xi_static, load, damp_static, np.inf, elastic, damping, stiffness)
    total_forces(v, load, elastic, damping, force)
    for k in range(n):
        out[k] = load[k] + force[k]
