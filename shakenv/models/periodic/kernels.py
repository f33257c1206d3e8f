"""Numba kernels of the periodic-orbit model: plain arrays and scalars in, arrays out.

The public, validating layer is ``shakenv.models.periodic.orbit``; nothing here checks its input.

Discretisation (trigonometric collocation)
------------------------------------------
One drive period is mapped to tau = omega t in [0, 2 pi) and sampled at M = 2 H + 1
equispaced points tau_m = 2 pi m / M (M odd, so that no Nyquist mode needs special care).
Bead j = 1..N is the vector ``W[j-1, :]`` of its displacement perturbation w_j(tau_m) (m);
the table's w_0(tau) = A0 cos(tau) is known. Time derivatives are spectral:
``d/dt = omega D`` with D the M x M trigonometric differentiation matrix (exact for
trigonometric polynomials of degree H). With delta_k = w_k - w_{k+1} and
e_k = delta_k / Xi_k, the unclamped contact force per unit mass, less its static part, is

    F_k = S_k ((1 + e_k)^{3/2} - 1) + D_k (1 + e_k)^{1/2} d delta_k / dt,

(``S_k ((1+e)^{3/2} - 1)`` computed as ``S_k e (1 + (1 + e) / (sqrt(1 + e) + 1))``, free
of cancellation at small e; the same form as the time-domain kernels), and the orbit is
the root of the residual (m/s²)

    R_j = omega² D² w_j - F_{j-1} + F_j,   j = 1..N,  F_N = 0.

Jacobian
--------
dF_k = G_k d delta_k with the M x M block G_k = diag(a_k) + diag(b_k) omega D,
a_k = dF_k/d delta_k = (3/2) S_k (1+e)^{1/2} / Xi_k + D_k (1+e)^{-1/2} delta_k' / (2 Xi_k),
b_k = dF_k/d delta_k' = D_k (1+e)^{1/2}. Bead j couples only to j - 1 and j + 1:

    row j:  -G_{j-1} p_{j-1} + (L + G_{j-1} + G_j) p_j - G_j p_{j+1},   L = omega² D²,

a block-tridiagonal matrix, eliminated here from the top bead down (``factor_solve``:
p_j = X_j p_{j-1} + y_j), O(N M³) flops, exact. The right-hand sides (the Newton residual
and the sensitivity to the amplitude, for the bordered onset solve) ride along in the
same sweep. The LU factors of the pivot blocks B_j are kept (N M² floats), and, where
the caller gives room, the X_j too (another N M²), so that the same Jacobian solves
further right-hand sides in O(N M²) (``forward_solve`` + ``back_substitute_x``, or
``back_substitute`` from the LU factors alone): the chord steps of
``shakenv.models.periodic.orbit``'s Newton iterations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload
from numba.np.linalg import F_INT_nbtype as LAPACK_INT_NB
from numba.np.linalg import F_INT_nptype, ensure_lapack

#: the pivots' integer type (int32, or int64 with an ILP64 LAPACK)
LAPACK_INT = F_INT_nptype

ensure_lapack()


@njit(cache=True)
def spectral_derivative(m):
    """The M x M trigonometric differentiation matrix d/dtau on tau_k = 2 pi k / M (M odd)."""
    d = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            if i != j:
                k = i - j
                sign = 1.0 if k % 2 == 0 else -1.0
                d[i, j] = 0.5 * sign / math.sin(math.pi * k / m)
    return d


@njit(cache=True)
def contact_state(w, amp, cos_tau, xi_static, load, damp_static, dt_mat, delta, ddelta,
                  force, a, b):
    """Contact strains, unclamped forces and their derivatives on the collocation grid.

    Parameters
    ----------
    w : (N, M)
        Bead perturbations w_1..w_N at the samples (m).
    amp : float
        Table amplitude A0 (m); w_0 = amp cos_tau.
    cos_tau : (M,)
    xi_static, load, damp_static : (N,)
        Xi_k (m), S_k (m/s²), d Xi_k^{1/2} (1/s).
    dt_mat : (M, M)
        omega D, the time-derivative matrix (1/s).
    delta, ddelta, force, a, b : (N, M) outputs
        delta_k (m), d delta_k/dt (m/s), F_k (m/s²), dF/d delta (1/s²), dF/d delta' (1/s).

    Returns
    -------
    float
        min over contacts and samples of 1 + e_k (the overlap over its static value).
        If it is <= 0 the forces are not defined and the outputs are incomplete.
    """
    n, m = w.shape
    for i in range(m):
        delta[0, i] = amp * cos_tau[i] - w[0, i]
    for k in range(1, n):
        for i in range(m):
            delta[k, i] = w[k - 1, i] - w[k, i]
    # ddelta = delta @ dt_mat.T  (BLAS)
    ddelta[:, :] = delta @ dt_mat.T
    lo = np.inf
    for k in range(n):
        inv_xi = 1.0 / xi_static[k]
        sk = load[k]
        dk = damp_static[k]
        for i in range(m):
            e = delta[k, i] * inv_xi
            if 1.0 + e < lo:
                lo = 1.0 + e
            if e <= -1.0:
                return lo
            s = math.sqrt(1.0 + e)
            force[k, i] = sk * e * (1.0 + (1.0 + e) / (s + 1.0)) + dk * s * ddelta[k, i]
            a[k, i], b[k, i] = _hertz_derivatives(sk, dk, inv_xi, s, ddelta[k, i])
    return lo


@njit(cache=True)
def _hertz_derivatives(sk, dk, inv_xi, s, ddelta):
    """(dF/d delta (1/s²), dF/d delta' (1/s)) of one contact at sqrt(1 + e) = s and
    d delta / dt = ddelta (the collocation Jacobian's and the tangent dynamics')."""
    return 1.5 * sk * s * inv_xi + 0.5 * dk * ddelta * inv_xi / s, dk * s


@njit(cache=True)
def residual(w, force, l_mat, out):
    """R_j = L w_j - F_{j-1} + F_j (m/s²), L = omega² D², F_N = 0; out is (N, M)."""
    n, m = w.shape
    out[:, :] = w @ l_mat.T
    for j in range(n):
        for i in range(m):
            out[j, i] -= force[j, i]
            if j + 1 < n:
                out[j, i] += force[j + 1, i]


def _gesv(a, piv, b, m, ncols):
    """LAPACK's xgesv on column-major a (M, M) and b (ncols, M) in place, in a's precision
    (dgesv for float64, sgesv for float32), through numba's own binding (the symbol
    numba's np.linalg.solve calls): it leaves the LU factors and pivots in place, which
    ``np.linalg.solve`` discards, so that later right-hand sides cost O(M²) per bead
    instead of O(M³) (``forward_solve``)."""
    raise NotImplementedError  # only the compiled overload below exists


@overload(_gesv)
def _gesv_overload(a, piv, b, m, ncols):
    fn = types.ExternalFunction("numba_xgesv", types.intc(
        types.char, types.intp, types.intp, types.CPointer(a.dtype), types.intp,
        types.CPointer(LAPACK_INT_NB), types.CPointer(a.dtype), types.intp))
    kind = ord("s") if a.dtype == types.float32 else ord("d")

    def impl(a, piv, b, m, ncols):
        return fn(kind, m, ncols, a.ctypes, m, piv.ctypes, b.ctypes, m)
    return impl


@njit(cache=True)
def factor_solve(a, b, dt_mat, l_mat, rhs, lu_store, piv_store, y_store, x_store):
    """Eliminate the block-tridiagonal Jacobian from the top bead down, with all RHS,
    keeping the factors of each pivot block for later right-hand sides.

    Parameters
    ----------
    a, b : (N, M)
        Jacobian coefficients of the contacts (see the module docstring).
    dt_mat, l_mat : (M, M)
        omega D and omega² D².
    rhs : (R, N, M)
        R right-hand sides.
    lu_store : (N, M, M), piv_store : (N, M) LAPACK integers, y_store : (R, N, M)
        Outputs: the LU factors of B_j (column-major, LAPACK's layout) and the y_j of
        p_j = X_j p_{j-1} + y_j (p_0 = 0), X_j = B_j^{-1} G_j.
    x_store : (N, M, M) or (0, M, M)
        Output: X_j^T in lu_store's precision, for ``back_substitute_x`` (one product
        per bead instead of a product with D and two triangular solves); an empty
        array drops the X_j on the way (``back_substitute`` applies X_j as B_j^{-1} G_j).

    Returns 0, or LAPACK's info of the first singular pivot block (then nothing after it
    is valid).
    """
    n, m = a.shape
    nr = rhs.shape[0]
    dt_t = np.ascontiguousarray(dt_mat.T)
    # the pivot blocks in lu_store's precision (float64, or float32 where the caller
    # refines the solutions: ``_Solver.solve_rhs``)
    dt_w = dt_t.astype(lu_store.dtype)
    rt = np.empty((m + nr, m), lu_store.dtype)  # column-major (M, M + R): [G_j | rhs_j]
    xt_own = np.empty((m, m), lu_store.dtype)  # X_{j+1}^T where x_store has no room
    xt = xt_own
    dxt = np.empty((m, m), lu_store.dtype)  # (omega D X_{j+1})^T = X^T (omega D)^T
    gy = np.empty(m)
    for j in range(n - 1, -1, -1):
        # B_j = L + G_j + G_{j+1} - G_{j+1} X_{j+1}, built transposed (= column-major);
        # L = omega² D² is symmetric; G^T[c, i] = b_i D[i, c] + a_i delta_ic
        bt = lu_store[j]
        bt[:, :] = l_mat
        for c in range(m):
            for i in range(m):
                bt[c, i] += b[j, i] * dt_t[c, i]
            bt[c, c] += a[j, c]
        if j + 1 < n:
            np.dot(xt, dt_w, dxt)
            for c in range(m):
                for i in range(m):
                    bt[c, i] += (b[j + 1, i] * dt_t[c, i] - a[j + 1, i] * xt[c, i]
                                 - b[j + 1, i] * dxt[c, i])
                bt[c, c] += a[j + 1, c]
        # right-hand sides, column by column: G_j, then r_j + G_{j+1} y_{j+1}
        for c in range(m):
            for i in range(m):
                rt[c, i] = b[j, i] * dt_t[c, i]
            rt[c, c] += a[j, c]
        for r in range(nr):
            if j + 1 < n:
                yn = y_store[r, j + 1]
                np.dot(dt_mat, yn, gy)
                for i in range(m):
                    rt[m + r, i] = rhs[r, j, i] + a[j + 1, i] * yn[i] + b[j + 1, i] * gy[i]
            else:
                for i in range(m):
                    rt[m + r, i] = rhs[r, j, i]
        piv = piv_store[j]
        info = _gesv(bt, piv, rt, m, m + nr)
        if info != 0:
            return info
        # X_j^T, for the next bead's pivot block (and kept where x_store has room)
        xt = x_store[j] if x_store.shape[0] == n else xt_own
        xt[:, :] = rt[:m]
        for r in range(nr):
            y_store[r, j] = rt[m + r]
    return 0


@njit(cache=True)
def _matvec(mat, v, out):
    """out = mat @ v without a temporary (the small products of the chord solves)."""
    np.dot(mat, v, out)


@njit(cache=True)
def _lu_solve_all(lu, piv, ys, j):
    """ys[r, j] <- A^{-1} ys[r, j] for every right-hand side r (ys: (R, N, M)) from
    dgesv's factors of A: column-major (``lu[k, i]`` holds row i of column k) with
    1-based pivots (row i swapped with row piv[i] - 1), L unit lower, U upper. One pass
    over the factors: each column of L and U is read once for all sides, and their
    independent updates interleave (1.3-2x faster than one side at a time at
    M = 17-97; the same arithmetic for each side)."""
    nr = ys.shape[0]
    m = lu.shape[0]
    for i in range(m):
        p = piv[i] - 1
        if p != i:
            for r in range(nr):
                ys[r, j, i], ys[r, j, p] = ys[r, j, p], ys[r, j, i]
    for k in range(m):
        col = lu[k]
        for r in range(nr):
            x = ys[r, j]
            xk = x[k]
            if xk != 0.0:
                for i in range(k + 1, m):
                    x[i] -= col[i] * xk
    for k in range(m - 1, -1, -1):
        col = lu[k]
        for r in range(nr):
            x = ys[r, j]
            x[k] /= col[k]
            xk = x[k]
            if xk != 0.0:
                for i in range(k):
                    x[i] -= col[i] * xk


@njit(cache=True)
def forward_solve(a, b, dt_mat, lu_store, piv_store, rhs, y_store):
    """The y_j of new right-hand sides with the factors that ``factor_solve`` kept (and
    the a, b it was given): O(N M²) instead of O(N M³). The products with D are written
    out (column by column of D^T, which vectorises; a BLAS call per bead cost as much as
    its arithmetic at these sizes)."""
    nr, n, m = rhs.shape
    dt_t = np.ascontiguousarray(dt_mat.T)
    for j in range(n - 1, -1, -1):
        for r in range(nr):
            v = y_store[r, j]
            v[:] = rhs[r, j]
            if j + 1 < n:
                yn = y_store[r, j + 1]
                aj = a[j + 1]
                bj = b[j + 1]
                for i in range(m):
                    v[i] += aj[i] * yn[i]
                for c in range(m):
                    yc = yn[c]
                    col = dt_t[c]
                    for i in range(m):
                        v[i] += bj[i] * col[i] * yc
        _lu_solve_all(lu_store[j], piv_store[j], y_store, j)


@njit(cache=True)
def back_substitute(a, b, dt_mat, lu_store, piv_store, y_store, out):
    """p_1 = y_1, p_j = B_j^{-1} (G_j p_{j-1}) + y_j for each right-hand side; out is
    (R, N, M)."""
    nr, n, m = y_store.shape
    dp = np.empty(m)
    for r in range(nr):
        out[r, 0] = y_store[r, 0]
    for j in range(1, n):  # bead outer: as in forward_solve
        for r in range(nr):
            p = out[r, j - 1]
            g = out[r, j]
            _matvec(dt_mat, p, dp)
            for i in range(m):
                g[i] = a[j, i] * p[i] + b[j, i] * dp[i]
        _lu_solve_all(lu_store[j], piv_store[j], out, j)
        for r in range(nr):
            g = out[r, j]
            for i in range(m):
                g[i] += y_store[r, j, i]


@njit(cache=True)
def trig_coefficients(f):
    """Complex Fourier coefficients c_h, h = 0..H, of samples f (M = 2H + 1).

    f(tau) = c_0 + 2 Re sum_{h>=1} c_h e^{i h tau}; c_h = (1/M) sum_m f_m e^{-i h tau_m}
    (the phases from the M roots of unity, indexed by h m mod M: M cosines, not M H).
    """
    m = f.shape[0]
    hmax = (m - 1) // 2
    cw = np.empty(m)
    sw = np.empty(m)
    for k in range(m):
        ph = 2.0 * math.pi * k / m
        cw[k] = math.cos(ph)
        sw[k] = math.sin(ph)
    out = np.zeros(hmax + 1, dtype=np.complex128)
    for h in range(hmax + 1):
        re = 0.0
        im = 0.0
        idx = 0
        for i in range(m):
            re += f[i] * cw[idx]
            im -= f[i] * sw[idx]
            idx += h
            if idx >= m:
                idx -= m
        out[h] = complex(re / m, im / m)
    return out


@njit(cache=True)
def trig_eval(c, tau):
    """(f, f', f'') of the trigonometric interpolant with coefficients c at tau."""
    f = c[0].real
    d1 = 0.0
    d2 = 0.0
    for h in range(1, c.shape[0]):
        cr = c[h].real
        ci = c[h].imag
        co = math.cos(h * tau)
        si = math.sin(h * tau)
        # 2 Re(c e^{i h tau}) = 2 (cr cos - ci sin)
        f += 2.0 * (cr * co - ci * si)
        d1 += 2.0 * h * (-cr * si - ci * co)
        d2 += 2.0 * h * h * (-cr * co + ci * si)
    return f, d1, d2


@njit(cache=True)
def _refine_local_min(c, t0, lo, hi):
    """Safeguarded Newton on f' = 0 inside [lo, hi] from t0; returns (f, tau) of the best."""
    best_f, _, _ = trig_eval(c, t0)
    best_t = t0
    _, dlo, _ = trig_eval(c, lo)
    _, dhi, _ = trig_eval(c, hi)
    if not (dlo <= 0.0 <= dhi):  # the minimum is not inside: keep the sample
        return best_f, best_t
    t = t0
    for _ in range(60):
        fv, d1, d2 = trig_eval(c, t)
        if fv < best_f:
            best_f = fv
            best_t = t
        if d1 > 0.0:
            hi = t
        else:
            lo = t
        tn = t - d1 / d2 if d2 > 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - t) < 1e-15 * (1.0 + abs(t)):
            t = tn
            break
        t = tn
    fv, _, _ = trig_eval(c, t)
    if fv < best_f:
        best_f = fv
        best_t = t
    return best_f, best_t


@njit(cache=True)
def interpolant_min(f):
    """Global minimum of the trigonometric interpolant of samples f over one period.

    Every sample that is a local minimum of the samples, and whose value lies within a
    tenth of the sample range of the smallest sample, is refined by safeguarded Newton on
    f' inside its two neighbouring sample intervals (a resolved interpolant has its local
    minima there); the smallest refined value wins. Returns (f_min, tau_min), tau in
    [0, 2 pi).
    """
    m = f.shape[0]
    c = trig_coefficients(f)
    i0 = 0
    fmax = f[0]
    for i in range(1, m):
        if f[i] < f[i0]:
            i0 = i
        if f[i] > fmax:
            fmax = f[i]
    cut = f[i0] + 0.1 * (fmax - f[i0])
    h = 2.0 * math.pi / m
    best_f = np.inf
    best_t = 0.0
    for i in range(m):
        fi = f[i]
        if fi > cut or fi > f[(i - 1) % m] or fi > f[(i + 1) % m]:
            continue
        fv, tv = _refine_local_min(c, i * h, (i - 1) * h, (i + 1) * h)
        if fv < best_f:
            best_f = fv
            best_t = tv
    if best_f == np.inf:  # flat samples: the smallest one
        best_f, best_t = _refine_local_min(c, i0 * h, (i0 - 1) * h, (i0 + 1) * h)
    return best_f, best_t % (2.0 * math.pi)


@njit(cache=True)
def interpolant_min_near(f, t0, reach):
    """The local minimum of the trigonometric interpolant of samples f nearest tau = t0:
    from the sample nearest t0, downhill over the samples to the first local minimum of
    the samples, at most ``reach`` samples away, refined as in ``interpolant_min``.
    Returns (f_min, tau_min), tau in [0, 2 pi); (nan, nan) where no local minimum lies
    within reach (the one followed has moved further, or merged with another). A deeper
    minimum beyond the first one downhill is not taken: this follows one minimum, the
    global one is ``interpolant_min``'s."""
    m = f.shape[0]
    h = 2.0 * math.pi / m
    i = int(round(t0 / h)) % m
    # downhill: towards the lower neighbour (the lower one where both are lower)
    left = f[(i - 1) % m]
    right = f[(i + 1) % m]
    step = 0
    if left < f[i] or right < f[i]:
        step = -1 if left < right else 1
    for _ in range(reach):
        if step == 0 or not f[(i + step) % m] < f[i]:
            break
        i = (i + step) % m
    if f[(i - 1) % m] < f[i] or f[(i + 1) % m] < f[i]:
        return math.nan, math.nan  # still going down after reach samples
    fv, tv = _refine_local_min(trig_coefficients(f), i * h, (i - 1) * h, (i + 1) * h)
    return fv, tv % (2.0 * math.pi)


@njit(cache=True)
def cardinal_weights(tau, m, out):
    """Weights l_i(tau) of the trigonometric interpolant: f(tau) = sum_i l_i f_i (M odd)."""
    for i in range(m):
        x = tau - 2.0 * math.pi * i / m
        s = math.sin(0.5 * x)
        if abs(s) < 1e-14:
            out[i] = 1.0
        else:
            out[i] = math.sin(0.5 * m * x) / (m * s)


@njit(cache=True)
def resample(f, m_new, out):
    """Trigonometric interpolation of rows of f (R, M) onto M_new equispaced samples."""
    r, m = f.shape
    hmax = (m - 1) // 2
    cw = np.empty(m_new)
    sw = np.empty(m_new)
    for k in range(m_new):
        ph = 2.0 * math.pi * k / m_new
        cw[k] = math.cos(ph)
        sw[k] = math.sin(ph)
    for row in range(r):
        c = trig_coefficients(f[row])
        for i in range(m_new):
            v = c[0].real
            idx = 0
            for h in range(1, hmax + 1):
                if 2 * h >= m_new:  # keep only what the new grid resolves
                    break
                idx += i
                if idx >= m_new:
                    idx -= m_new
                v += 2.0 * (c[h].real * cw[idx] - c[h].imag * sw[idx])
            out[row, i] = v


# --------------------------------------------------------------------------- Floquet
@njit(cache=True)
def _apply_chain(n, kk, x, out):
    """out = K x for the chain matrix of contact coefficients kk (N,), bead 0 fixed.

    (K x)_j = kk_{j-1} (x_j - x_{j-1}) - kk_j (x_{j+1} - x_j), x_0 = 0, kk_N = 0.
    """
    for j in range(n):
        below = x[j] - (x[j - 1] if j > 0 else 0.0)
        v = kk[j] * below
        if j + 1 < n:
            v -= kk[j + 1] * (x[j + 1] - x[j])
        out[j] = v


@njit(cache=True)
def overlap_coefficients(delta):
    """The trigonometric interpolants of every contact's overlap samples delta (N, M):
    (c0 (N,), cr (N, H), ci (N, H)) with delta_k(tau) = c0_k + sum_h cr_kh cos(h tau)
    - ci_kh sin(h tau), h = 1..H (2 Re and 2 Im of ``trig_coefficients``' c_h), from two
    products with the M x (H + 1) cosine and sine tables (one BLAS call each instead of
    N transforms)."""
    n, m = delta.shape
    hmax = (m - 1) // 2
    cw = np.empty(m)  # the M roots of unity; entry (i, h) of the tables is root h i mod M
    sw = np.empty(m)
    for k in range(m):
        ph = 2.0 * math.pi * k / m
        cw[k] = math.cos(ph)
        sw[k] = math.sin(ph)
    ct = np.empty((m, hmax + 1))
    st = np.empty((m, hmax + 1))
    for i in range(m):
        for h in range(hmax + 1):
            k = (h * i) % m
            ct[i, h] = cw[k]
            st[i, h] = sw[k]
    cc = delta @ ct
    ss = delta @ st
    c0 = np.empty(n)
    cr = np.empty((n, hmax))
    ci = np.empty((n, hmax))
    for k in range(n):
        c0[k] = cc[k, 0] / m
        for h in range(hmax):
            cr[k, h] = 2.0 * cc[k, h + 1] / m
            ci[k, h] = -2.0 * ss[k, h + 1] / m
    return c0, cr, ci


@njit(cache=True)
def tangent_coefficients(c0, cr, ci, xi_static, load, damp_static, omega, steps, shift,
                         floor):
    """a_k, b_k of the tangent dynamics at tau_s = 2 pi (s + shift) / steps, (steps, N).

    c0, cr, ci are the contact overlaps' trigonometric interpolants
    (``overlap_coefficients`` of their collocation samples; the two stage times of a step
    share them): between the samples the overlap is the interpolant, d delta / dt its
    derivative. 1 + e is floored at ``floor`` (> 0): on the interpolant it can dip below
    its smallest sample, even below zero where the top overlap nearly vanishes, where
    sqrt(1 + e) -> 0 would make a overflow and the tangent solve divide by zero.
    """
    n, hmax = cr.shape
    cs = np.empty((hmax, steps))
    sn = np.empty((hmax, steps))
    for s in range(steps):
        # e^{i h tau} by repeated rotation (rounding grows ~h eps: 1.2e-13 at H = 200,
        # far below what the tangent coefficients need), 2 instead of 2 H cos/sin calls
        tau = 2.0 * math.pi * (s + shift) / steps
        c1 = math.cos(tau)
        s1 = math.sin(tau)
        c = c1
        sv = s1
        for h in range(hmax):
            cs[h, s] = c
            sn[h, s] = sv
            c, sv = c * c1 - sv * s1, sv * c1 + c * s1
    # delta(tau) = c_0 + 2 Re sum_h c_h e^{i h tau}, its tau-derivative 2 Re sum i h c_h ...
    hr = np.empty((n, hmax))
    hi = np.empty((n, hmax))
    for k in range(n):
        for h in range(hmax):
            hr[k, h] = (h + 1) * omega * cr[k, h]
            hi[k, h] = (h + 1) * omega * ci[k, h]
    d = cr @ cs - ci @ sn  # (N, steps)
    dd = -(hr @ sn + hi @ cs)
    a = np.empty((steps, n))
    b = np.empty((steps, n))
    for k in range(n):
        inv_xi = 1.0 / xi_static[k]
        for s in range(steps):
            sq = math.sqrt(max(1.0 + (c0[k] + d[k, s]) * inv_xi, floor))
            a[s, k], b[s, k] = _hertz_derivatives(load[k], damp_static[k], inv_xi, sq,
                                                  dd[k, s])
    return a, b


@njit(cache=True)
def tangent_factors(a_s, b_s, h):
    """The implicit stage's chain matrices I + h C + h² K at every step, Thomas-factored
    once for all the vectors propagated through them (``propagate_tangent``).

    Returns (low, cp, inv_beta), each (steps, N): the forward sweep's multipliers
    low_j = off_{j-1} / beta_j (low_0 = 0), the eliminated super-diagonal and the
    reciprocal pivots of (I + h C(t_s) + h² K(t_s)), where C = chain(b), K = chain(a)
    (``_apply_chain``) and off its off-diagonal: the sweeps are then one multiply-add per
    bead each (``_stage``)."""
    steps, n = a_s.shape
    off = np.zeros((steps, n))
    cp = np.zeros((steps, n))
    inv_beta = np.empty((steps, n))
    diag = np.empty(n)
    for s in range(steps):
        kk = a_s[s]
        cc = b_s[s]
        for j in range(n):
            diag[j] = 1.0 + h * cc[j] + h * h * kk[j]
            if j + 1 < n:
                diag[j] += h * cc[j + 1] + h * h * kk[j + 1]
                off[s, j] = -(h * cc[j + 1] + h * h * kk[j + 1])
        beta = diag[0]
        inv_beta[s, 0] = 1.0 / beta
        if n > 1:
            cp[s, 0] = off[s, 0] / beta
        for j in range(1, n):
            beta = diag[j] - off[s, j - 1] * cp[s, j - 1]
            inv_beta[s, j] = 1.0 / beta
            if j < n - 1:
                cp[s, j] = off[s, j] / beta
        for j in range(n - 1, 0, -1):
            off[s, j] = off[s, j - 1] * inv_beta[s, j]
        off[s, 0] = 0.0
    return off, cp, inv_beta


@njit(cache=True)
def _stage(n, h, kk, low, cp, inv_beta, zp, zv, p_out, v_out, rhs, tmp):
    """Implicit stage Y = Z + h A(t) Y of p' = v, v' = -K p - C v:
    (I + h C + h² K) v = Zv - h K Zp (its chain factored: ``tangent_factors``),
    p = Zp + h v."""
    _apply_chain(n, kk, zp, tmp)
    # Thomas: the scaled right-hand side (independent per bead), then the forward and
    # back sweeps, each a chain of one multiply-add per bead
    for j in range(n):
        rhs[j] = (zv[j] - h * tmp[j]) * inv_beta[j]
    for j in range(1, n):
        rhs[j] -= low[j] * rhs[j - 1]
    v_out[n - 1] = rhs[n - 1]
    for j in range(n - 2, -1, -1):
        v_out[j] = rhs[j] - cp[j] * v_out[j + 1]
    for j in range(n):
        p_out[j] = zp[j] + h * v_out[j]


@njit(cache=True)
def propagate_tangent(a_s1, f1, a_s2, f2, h, p, v):
    """One period of the tangent (linearised) dynamics by L-stable SDIRK2, in place.

    The tangent system is p_j'' = dF_{j-1} - dF_j, dF_k = a_k(t) q_k + b_k(t) q_k',
    q_k = p_k - p_{k+1} (p_0 = 0: the table is prescribed). a_s1 (S, N) holds the
    stiffness coefficients at the first stage times t_n + gamma h, a_s2 at t_n + h; f1 and
    f2 the stages' factored chains there (``tangent_factors`` of (a, b) with gamma h).
    Alexander's two-stage SDIRK (gamma = 1 - 1/sqrt 2) is second order and L-stable, so
    heavily damped modes get multipliers near 0, not the -1 of the trapezoidal rule.
    """
    steps, n = a_s1.shape
    g = 1.0 - 1.0 / math.sqrt(2.0)
    gh = g * h
    c21 = (1.0 - g) / g  # stage 2 takes (1 - g) h f(Y1) = c21 (Y1 - z)
    low1, cp1, ib1 = f1
    low2, cp2, ib2 = f2
    rhs = np.empty(n)
    tmp = np.empty(n)
    p1 = np.empty(n)
    v1 = np.empty(n)
    zp = np.empty(n)
    zv = np.empty(n)
    for s in range(steps):
        # stage 1: Y1 = z + g h f(Y1)
        _stage(n, gh, a_s1[s], low1[s], cp1[s], ib1[s], p, v, p1, v1, rhs, tmp)
        # stage 2: Y2 = z + (1-g) h f(Y1) + g h f(Y2), f(Y1) = (Y1 - z) / (g h)
        for j in range(n):
            zp[j] = p[j] + c21 * (p1[j] - p[j])
            zv[j] = v[j] + c21 * (v1[j] - v[j])
        _stage(n, gh, a_s2[s], low2[s], cp2[s], ib2[s], zp, zv, p, v, rhs, tmp)


@njit(cache=True)
def back_substitute_x(x_store, y_store, out):
    """``back_substitute`` with the X_j^T that ``factor_solve`` kept: p_1 = y_1,
    p_j = X_j p_{j-1} + y_j, one M x M product per bead and right-hand side (7x faster
    than the triangular solves at M = 17-97, N = 60); out is (R, N, M)."""
    nr, n, m = y_store.shape
    for r in range(nr):
        out[r, 0] = y_store[r, 0]
    for j in range(1, n):
        xt = x_store[j]
        for r in range(nr):
            p = out[r, j - 1]
            g = out[r, j]
            g[:] = y_store[r, j]
            for c in range(m):
                pc = p[c]
                row = xt[c]
                for i in range(m):
                    g[i] += row[i] * pc


# --------------------------------------------------------------------------- checks
@njit(cache=True)
def jvp(p, a, b, dt_mat, l_mat, out):
    """out = J p: the Jacobian of the collocation residual applied to p (N, M).

    Matrix-free, from the same coefficients a, b as ``factor_solve``: the tests check the
    elimination against it, and it against finite differences of the residual.
    """
    n, m = p.shape
    q = np.empty((n, m))
    for i in range(m):
        q[0, i] = -p[0, i]
    for k in range(1, n):
        for i in range(m):
            q[k, i] = p[k - 1, i] - p[k, i]
    dq = q @ dt_mat.T
    out[:, :] = p @ l_mat.T
    for k in range(n):
        for i in range(m):
            df = a[k, i] * q[k, i] + b[k, i] * dq[k, i]
            out[k, i] -= df
            if k >= 1:
                out[k - 1, i] += df



@njit(cache=True)
def spectral_tail(f):
    """Spectral tail of samples f (M = 2H + 1): (estimate, rho, |c_H| envelope).

    The non-increasing envelope of |c_h| (h = 1..H) is fitted on its top third by a
    geometric decay C rho^h (least squares on log|c_h|). See ``shakenv.models.periodic.orbit._tail``
    for how the estimate 4 |c_H| rho / (1 - rho) (or 4 |c_H| H if rho >= 0.9) follows.
    """
    c = trig_coefficients(f)
    hmax = c.shape[0] - 1
    if hmax < 4:
        return np.inf, 1.0, np.inf
    env = np.empty(hmax)
    run = 0.0
    for h in range(hmax, 0, -1):
        v = abs(c[h])
        if v > run:
            run = v
        env[h - 1] = run
    k = max(3, hmax // 3)
    top = env[hmax - 1]
    if top == 0.0:
        return 0.0, 0.0, 0.0
    sx = sy = sxx = sxy = 0.0
    for i in range(k):
        x = float(i)
        y = math.log(max(env[hmax - k + i], 1e-300))
        sx += x
        sy += y
        sxx += x * x
        sxy += x * y
    slope = (k * sxy - sx * sy) / (k * sxx - sx * sx)
    rho = math.exp(min(slope, 0.0))
    if rho >= 0.9:
        return 4.0 * top * hmax, rho, top
    return 4.0 * top * rho / (1.0 - rho), rho, top


@njit(cache=True)
def worst_tail(top_force, strain, strain_weight):
    """The largest tail estimate over the top force (M,) and each contact's strain (N, M),
    the strains weighted by strain_weight. Returns (estimate, rho, top)."""
    best = spectral_tail(top_force)
    for k in range(strain.shape[0]):
        e, r, t = spectral_tail(strain[k])
        if strain_weight * e > best[0]:
            best = (strain_weight * e, r, strain_weight * t)
    return best


@njit(cache=True)
def _envelope_harmonics(f, target):
    """Smallest h whose tail bound 4 env(h + 1) (H - h) is <= target (H if none), env the
    non-increasing envelope of |c_j| (the alias and both signs of j, as in
    ``spectral_tail``; the sum of the tail beyond h is at most (H - h) env(h + 1))."""
    c = trig_coefficients(f)
    hmax = c.shape[0] - 1
    run = 0.0
    best = hmax
    for h in range(hmax - 1, -1, -1):
        v = abs(c[h + 1])
        if v > run:
            run = v
        if 4.0 * run * (hmax - h) <= target:
            best = h
        else:
            break
    return best


@njit(cache=True)
def needed_harmonics(top_force, strain, strain_weight, target):
    """The largest ``_envelope_harmonics`` over the top force (M,) and the contacts'
    strains (N, M) weighted by strain_weight: how many harmonics this resolved orbit
    actually uses to ``target`` (where a continuation to a neighbouring drive starts)."""
    best = _envelope_harmonics(top_force, target)
    for k in range(strain.shape[0]):
        h = _envelope_harmonics(strain[k], target / strain_weight)
        if h > best:
            best = h
    return best
