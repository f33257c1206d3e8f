"""Oracle tests of the time-domain simulator (shakenv.simulate and shakenv.kernels).

Each test compares against something the simulator does not compute itself: the discrete
linear model at small amplitude, an independent solve_ivp reference of the same equations
(tests/reference.py), the conserved energy of the elastic column, the exact static
equilibrium, the restitution series of a single impact, and invariants (no pulling, no
passing, bounded energy, determinism). Tolerances carry their reason next to them.

Run: ``python -m pytest -q tests/test_simulate.py`` (and ``-m slow`` for the slow ones).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from shakenv import (
    Column,
    Drive,
    SimResult,
    linear_response,
    simulate,
    simulate_batch,
    stability_limits,
)
from shakenv.models.timedomain import kernels as K
from shakenv.models.timedomain.simulate import MAX_RETRIES, passing_energy, plan_simulation

try:  # tests/ as a package (tests/__init__.py) or as a plain rootdir-inserted folder
    from tests import reference as ref
except ImportError:  # pragma: no cover
    import reference as ref


# ----------------------------------------------------------------------------- helpers
def _kernel_arrays(col: Column):
    return (np.ascontiguousarray(col.static_compressions, dtype=np.float64),
            np.ascontiguousarray(col.static_loads, dtype=np.float64),
            np.ascontiguousarray(col.linear_dampings, dtype=np.float64),
            2.0 * col.radius)


def _run_kernel(method: int, col: Column, w: np.ndarray, v: np.ndarray, dt: float,
                n_steps: int, *, rec_every: int = 0, amp: float = 0.0, omega: float = 1.0):
    """kernels.run_column on copies of (w, v); returns (w, v, diag, t, W, V, E) records."""
    xi, load, damp, two_r = _kernel_arrays(col)
    w = np.array(w, dtype=np.float64)
    v = np.array(v, dtype=np.float64)
    n1 = col.n_beads + 1
    n_rec = n_steps // rec_every if rec_every else 0
    rt, rw, rv, re_ = (np.empty(n_rec), np.empty((n_rec, n1)), np.empty((n_rec, n1)),
                       np.empty(n_rec)) if rec_every else (
        np.empty(0), np.empty((0, 1)), np.empty((0, 1)), np.empty(0))
    diag = np.zeros(K.N_DIAG)
    got = K.run_column(method, xi, load, damp, two_r, amp, omega, 0.0, dt, n_steps, 1, 1, w, v,
                       rec_every, rt, rw, rv, re_, diag)
    return w, v, diag, rt[:got], rw[:got], rv[:got], re_[:got]


def _numeric_fields(res: SimResult) -> dict[str, float]:
    out = {}
    for f in dataclasses.fields(res):
        val = getattr(res, f.name)
        if isinstance(val, bool) or f.name in ("t", "w", "v", "energy"):
            continue
        if isinstance(val, int | float):
            out[f.name] = float(val)
        elif isinstance(val, complex):
            out[f.name + ".real"], out[f.name + ".imag"] = val.real, val.imag
    if res.inverse_response is not None:
        out["inverse_response"] = res.inverse_response
    return out


def _same_result(a: SimResult, b: SimResult) -> None:
    """Bit-identical except the wall time (a timing, not a result)."""
    for f in dataclasses.fields(a):
        if f.name == "wall_time":
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "final_state":  # a (w, v) pair of arrays
            assert x is not None and y is not None, f.name
            assert all(np.array_equal(p, q) for p, q in zip(x, y, strict=True)), f.name
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None, f.name
            assert x.shape == y.shape and np.array_equal(x, y), f.name
        else:
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), \
                (f.name, x, y)


# ===================================================== 1. small amplitude = linear model
SMALL_STRAIN = 1e-3


@pytest.mark.parametrize("n_beads", [2, 10, 60, 500])
@pytest.mark.parametrize("beta", [0.0, 10.0, 127.0, 1000.0])
@pytest.mark.parametrize("omega", [5.0, 30.0, 120.0, 250.0, 400.0])
def test_small_amplitude_matches_linear_model(n_beads, beta, omega):
    col = Column.paper(n_beads).replace(beta=beta)
    wk = linear_response(col, omega, full=True)
    strain = np.abs(wk[:-1] - wk[1:]) / col.static_compressions
    amp = SMALL_STRAIN / float(np.max(strain))  # largest linear contact strain = 1e-3
    drive = Drive(amp, omega)
    res = simulate(col, drive, periods=1, transient=drive.period)
    assert res.stable, res.status
    linear = 1.0 / abs(wk[-1])
    err = res.inverse_response / linear - 1.0
    # 2e-3: the nonlinearity at strain 1e-3 enters the fundamental at O(strain²) ~ 1e-6;
    # what remains is the time step (second order, >= 256 steps per period: phase error
    # ~ (2 pi / 256)² ~ 6e-4, amplified where |W_N| is small) and the not-quite-linear
    # start. Measured max 7.2e-4 (N=2, beta=127, w0=400).
    assert abs(err) <= 2e-3, f"R^-1 sim/linear - 1 = {err:.3e} (linear R^-1 = {linear:.4g})"
    # the phase too: the complex response is W_N; the time step's phase error adds to the
    # modulus error (measured max 1.9e-3, N=2 above its resonance)
    cerr = abs(res.response / wk[-1] - 1.0)
    assert cerr <= 5e-3, f"|response / W_N - 1| = {cerr:.3e}"


def test_verlet_damping_limit_is_real():
    """stability_limits()["damping"] (1 / lambda_max, Gershgorin) is where explicit Verlet's
    damping kick turns unstable: below it a perturbation of the paper's column decays;
    1.5x above it grows (docs/physics.md §5: silently, without NaN). At 0.99x the limit the
    small-amplitude response still matches the linear model."""
    col = Column.paper(60)
    limit = stability_limits(col)["damping"]
    rng = np.random.default_rng(3)
    strain = rng.uniform(-1e-3, 1e-3, col.n_beads)
    w0 = np.zeros(col.n_beads + 1)
    w0[1:] = -np.cumsum(strain * col.static_compressions)
    growth = {}
    for f in (0.9, 1.5):
        *_, diag, _, _, _, _ = _run_kernel(0, col, w0, np.zeros_like(w0), f * limit, 20_000)
        growth[f] = diag[K.D_ENERGY_LAST] / diag[K.D_ENERGY_FIRST]
    # measured: 5e-4 (decays over 20000 steps) and 9e4 (grows)
    assert growth[0.9] < 1e-2 and growth[1.5] > 1e2, growth
    wk = linear_response(col, 120.0, full=True)
    drive = Drive(SMALL_STRAIN / np.max(np.abs(wk[:-1] - wk[1:]) / col.static_compressions),
                  120.0)
    res = simulate(col, drive, method="verlet", dt=0.99 * limit, periods=1,
                  transient=drive.period)
    assert res.stable
    # as test_small_amplitude_matches_linear_model (measured 3.4e-6)
    assert abs(res.inverse_response * abs(wk[-1]) - 1.0) <= 2e-3


# ================================================= 2. the independent solve_ivp reference
REF_N = 10
REF_OMEGA = 120.0
REF_PERIODS = 3  # judged periods after a 2-period ramp: 5 drive periods in all


def _ref_case(gamma: float, n_beads: int = REF_N, **options):
    col = Column.paper(n_beads)
    drive = Drive.from_froude(gamma, REF_OMEGA)
    kw = dict(periods=REF_PERIODS, start="rest", record=64, transient=2.0 * drive.period)
    kw.update(options)
    return col, drive, kw


def _simulate_and_reference(gamma: float, variants, n_beads: int = REF_N,
                            ref_method: str = "LSODA"):
    """Run simulate for each (method, dt) variant, then one reference on all their times.

    Returns (reference max |w|, [(result, relative max error of w over beads 1..N)]).
    """
    col, drive, kw = _ref_case(gamma, n_beads)
    plan = plan_simulation(col, drive, **kw)
    runs = [simulate(col, drive, method=m, dt=dt, **kw) for m, dt in variants]
    times = np.unique(np.concatenate([r.t for r in runs]))
    _, w_ref, _ = ref.solve_column(col, drive.amplitude, drive.omega, times,
                                   ramp_time=plan.ramp_time, method=ref_method)
    scale = float(np.max(np.abs(w_ref[:, 1:])))
    out = []
    for r in runs:
        assert r.stable, r.status
        idx = np.searchsorted(times, r.t)
        assert np.array_equal(times[idx], r.t)
        # the table (bead 0) with its ramp, as the reference writes it: rounding only
        assert np.max(np.abs(r.w[:, 0] - w_ref[idx, 0])) <= 1e-12 * drive.amplitude
        out.append((r, float(np.max(np.abs(r.w[:, 1:] - w_ref[idx, 1:]))) / scale))
    return scale, out


def test_reference_solvers_agree():
    """The reference itself: two unrelated stiff solvers (Radau, LSODA) on the flying case."""
    col, drive, kw = _ref_case(0.8)
    plan = plan_simulation(col, drive, **kw)
    t = drive.period / 64 * np.arange(1, 64 * 5 + 1)
    _, w1, v1 = ref.solve_column(col, drive.amplitude, drive.omega, t,
                                 ramp_time=plan.ramp_time, method="LSODA")
    _, w2, v2 = ref.solve_column(col, drive.amplitude, drive.omega, t,
                                 ramp_time=plan.ramp_time, method="Radau")
    # rtol 1e-10 each; the contact kinks (impacts) cost a few digits: measured 1.4e-8 of
    # max|w| and 8.5e-8 of max|v|. 1e-6 is still 50x below the tightest simulator
    # tolerance built on the reference (5e-5, N = 60 at dt = P/32768).
    assert np.max(np.abs(w1 - w2)) <= 1e-6 * np.max(np.abs(w1))
    assert np.max(np.abs(v1 - v2)) <= 1e-6 * np.max(np.abs(v1))


@pytest.mark.parametrize("method", ["verlet", "imex"])
def test_reference_contact_holding_second_order(method):
    """Gamma = 0.15 at resonance: strongly nonlinear (top overlap swings by ~36%) but no
    contact opens, so the forces are smooth and both schemes must converge at order 2."""
    period = Drive.from_froude(0.15, REF_OMEGA).period
    dts = [period / 512, period / 1024, period / 2048]
    _, runs = _simulate_and_reference(0.15, [(method, dt) for dt in dts])
    errs = [e for _, e in runs]
    assert all(not r.separated for r, _ in runs)
    # second-order global error at 512 steps per period: (w dt)² ~ 1.5e-4 times an O(1)
    # constant (resonant amplification); measured 4e-5 (imex), 6e-5 (verlet).
    assert errs[0] <= 2e-4, errs
    orders = np.diff(-np.log2(errs))
    # order 2 with halving; +-0.15 leaves room for the O(dt^4) term (measured 2.00, 2.00)
    assert np.all(np.abs(orders - 2.0) <= 0.15), (errs, orders)


@pytest.mark.parametrize("method", ["verlet", "imex"])
def test_reference_flying_column(method):
    """Gamma = 0.8 at resonance (R^-1 ~ 0.27): the top beads fly and land.

    An impact starts with f ~ d xi^{1/2} xi' ~ sqrt(t - t_impact): a fixed-step second-order
    scheme integrates that with a local velocity error ~ dt^{3/2}, so with impacts the
    global order drops to ~1.5 (measured 1.4-1.9 between successive halvings).
    """
    period = Drive.from_froude(0.8, REF_OMEGA).period
    if method == "imex":
        base = None  # the auto step (256 per period at N = 10)
        col, drive, kw = _ref_case(0.8)
        dt0 = plan_simulation(col, drive, method="imex", **kw).dt
        # at the auto dt: ~1.5e-3 measured; order 1.5 from the impacts at 256 steps/period
        tol = 3e-3
    else:
        base = dt0 = period / 1024  # explicit: 2.4x below its damping limit 1 / lambda_max
        tol = 3e-4  # measured 1.3e-4
    _, runs = _simulate_and_reference(0.8, [(method, base), (method, dt0 / 4)])
    (r0, e0), (r1, e1) = runs
    assert r0.separated and r1.separated and r0.margin < -1.0  # really flying
    assert e0 <= tol, e0
    # 4x smaller step: at order >= 1.2 the error falls by >= 4^1.2 = 5.3 (measured 9.3, 9.4)
    assert e1 <= e0 / 5.3, (e0, e1)


def test_reference_paper_column_n60():
    """N = 60, the paper's column: the auto step (imex) against the reference, holding and
    flying; an explicit run at a tiny step shows the reference and the kernel agree."""
    period = Drive.from_froude(0.8, REF_OMEGA).period
    _, runs = _simulate_and_reference(0.2, [("auto", None), ("verlet", period / 32768)],
                                      n_beads=60)
    (auto, e_auto), (fine, e_fine) = runs
    assert auto.method == "imex" and not auto.separated
    # contacts hold: second order at the auto dt (~P/523): measured 3.6e-5
    assert e_auto <= 2e-4, e_auto
    # (w dt)² at dt = P/32768 is ~4e-8: measured 1.2e-8 (the reference's own ~1e-8)
    assert e_fine <= 1e-6, e_fine
    _, runs = _simulate_and_reference(0.8, [("auto", None), ("verlet", period / 32768)],
                                      n_beads=60)
    (auto, e_auto), (fine, e_fine) = runs
    assert auto.separated and fine.separated
    # flying, the order-1.5 impact error at the auto dt is large at N = 60 (measured 8.8e-3
    # of max|w|, margin off by 1%); 2e-2 guards against worse, not a claim of accuracy
    assert e_auto <= 2e-2, e_auto
    # dt = P/32768 (verlet, below its damping limit): measured 8.7e-6
    assert e_fine <= 5e-5, e_fine


# ========================================== 3. beta = 0: energy conserved (symplectic)
def _perturbed_elastic_column(seed: int = 1, strain: float = 0.1):
    col = Column.paper(10).replace(beta=0.0)
    rng = np.random.default_rng(seed)
    e = rng.uniform(-strain, strain, col.n_beads)  # contact strains of up to 10% of Xi_k
    w = np.zeros(col.n_beads + 1)
    w[1:] = -np.cumsum(e * col.static_compressions)  # xi_k = Xi_k (1 + e_k)
    return col, w, np.zeros_like(w)


def test_energy_conserved_no_drift_beta0():
    col, w0, v0 = _perturbed_elastic_column()
    dt = 0.2 * stability_limits(col)["elastic"]
    n_steps, every = 1_000_000, 10
    w, v, diag, t, rw, rv, re_ = _run_kernel(0, col, w0, v0, dt, n_steps, rec_every=every)
    assert diag[K.D_STATUS] == K.STATUS_OK
    e0 = diag[K.D_ENERGY_FIRST]
    h = ref.hamiltonian(col, rw, rv)
    h0 = ref.hamiltonian(col, w0, v0)[0]
    # the kernel's excess energy is the Hamiltonian (written independently in the reference)
    # minus a constant: equal to rounding (~30 E0 eps; measured 8e-14 E0)
    assert np.max(np.abs((re_ - e0) - (h - h0))) <= 1e-10 * e0
    dev = np.abs(re_ - e0)
    window = 100_000 // every
    first, last = dev[:window].max(), dev[-window:].max()
    # no secular drift over 1e6 steps: a symplectic scheme's energy error oscillates
    # (measured first 3.06e-2 E0, last 3.03e-2 E0)
    assert last <= 1.5 * first, (first, last)
    # the error is O((w_max dt)²): at w_max dt = 0.4, < (w_max dt)²/2 = 8% (measured 3.1%)
    assert dev.max() <= 0.08 * e0


def test_energy_error_second_order_beta0():
    col, w0, v0 = _perturbed_elastic_column()
    dt = 0.2 * stability_limits(col)["elastic"]
    errs = []
    for f in (1, 2, 4):  # the same physical time (1e5 base steps) at dt, dt/2, dt/4
        *_, diag, _, _, _, re_ = _run_kernel(0, col, w0, v0, dt / f, 100_000 * f, rec_every=f)
        errs.append(np.max(np.abs(re_ - diag[K.D_ENERGY_FIRST])))
    slope = np.polyfit(np.log([1.0, 0.5, 0.25]), np.log(errs), 1)[0]
    assert abs(slope - 2.0) <= 0.3, (errs, slope)  # measured 2.00


def _open_contact_column(seed: int = 7, strain: float = 0.1):
    """N = 60 elastic, random strains of 10%: energy gathers at the top, whose contacts
    then open and close (measured: the top overlap reaches -6 Xi_top, ~0.3% of the time)."""
    col = Column.paper(60).replace(beta=0.0)
    rng = np.random.default_rng(seed)
    e = rng.uniform(-strain, strain, col.n_beads)
    w = np.zeros(col.n_beads + 1)
    w[1:] = -np.cumsum(e * col.static_compressions)
    return col, w, np.zeros_like(w)


def test_energy_conserved_with_open_contacts_n60():
    """The integrator (energy from the reference's Hamiltonian of the recorded states)."""
    col, w0, v0 = _open_contact_column()
    h0 = ref.hamiltonian(col, w0, v0)[0]
    dt = 0.2 * stability_limits(col)["elastic"]
    *_, diag, _, rw, rv, _ = _run_kernel(0, col, w0, v0, dt, 1_000_000, rec_every=10)
    e0 = diag[K.D_ENERGY_FIRST]
    xi = col.static_compressions + rw[:, :-1] - rw[:, 1:]
    assert np.mean(xi < 0) > 1e-3  # contacts really opened
    dev = np.abs(ref.hamiltonian(col, rw, rv) - h0)
    window = 100_000 // 10
    first, last = dev[:window].max(), dev[-window:].max()
    assert last <= 1.5 * first, (first, last)  # no drift (measured 1.39e-2, 1.48e-2 E0)
    assert dev.max() <= 0.08 * e0  # (w_max dt)²/2 as above; measured 1.5e-2
    errs = []
    for f in (1, 2, 4):  # contacts open and close: the potential is still C^1 at xi = 0
        *_, rw, rv, _ = _run_kernel(0, col, w0, v0, dt / f, 100_000 * f, rec_every=10 * f)
        errs.append(np.max(np.abs(ref.hamiltonian(col, rw, rv) - h0)))
    slope = np.polyfit(np.log([1.0, 0.5, 0.25]), np.log(errs), 1)[0]
    assert abs(slope - 2.0) <= 0.3, (errs, slope)  # measured 1.99


def test_excess_energy_with_open_contacts():
    """kernels.excess_energy must equal the Hamiltonian minus its static value for every
    state, open contacts included (section 1: potential (2/5) c xi_+^{5/2} + gravity).

    For an open contact the Bregman term is (2/5) c (0 - Xi^{5/2}) - S (xi - Xi)
    = S Xi (-2/5 - e) with e = (xi - Xi) / Xi <= -1: continuous with the closed branch
    0.4 ((1 + e)^{5/2} - 1) - e, which is 0.6 at e = -1."""
    col = Column.paper(3).replace(beta=0.0)
    xi, load, _, _ = _kernel_arrays(col)
    rest = ref.hamiltonian(col, np.zeros(4), np.zeros(4))[0]
    unit = load[-1] * xi[-1]  # S_top Xi_top, the energy scale of the top contact
    for e_top in (-0.5, -0.999999, -1.0 - 1e-6, -1.5, -4.0):
        w = np.zeros(4)
        w[3] = -e_top * xi[2]  # the top bead lifted: top contact at strain e_top
        v = np.zeros(4)
        kernel = K.excess_energy(w, v, xi, load)
        exact = ref.hamiltonian(col, w, v)[0] - rest
        # rounding of O(10 unit) sums: 1e-9 unit
        assert abs(kernel - exact) <= 1e-9 * unit, (e_top, (kernel - exact) / unit)
    # continuity across the opening: the two branches meet
    w_in, w_out = np.zeros(4), np.zeros(4)
    w_in[3], w_out[3] = xi[2] * (1 - 1e-9), xi[2] * (1 + 1e-9)
    jump = K.excess_energy(w_out, w_in * 0, xi, load) - K.excess_energy(w_in, w_in * 0, xi, load)
    assert abs(jump) <= 1e-6 * unit, jump / unit


# ============================================================ 4. static column stays static
def test_static_column_stays_static_n5000():
    col = Column.paper(5000)
    plan = plan_simulation(col, Drive(0.0, 1.0), periods=1, max_bead_steps=1e30)
    method = {"verlet": 0, "imex": 1}[plan.method]  # imex for this column
    lim = stability_limits(col)
    dt = 0.5 * (lim["elastic"] if method == 1 else min(lim.values()))  # the auto dt's rule
    n = col.n_beads + 1
    w, v, diag, t, rw, rv, _ = _run_kernel(method, col, np.zeros(n), np.zeros(n), dt,
                                           100_000, rec_every=1000)
    xi_top = col.static_compressions[-1]  # ~1.5 nm at N = 5000
    assert diag[K.D_STATUS] == K.STATUS_OK and len(t) == 100
    # 1e-3 Xi_top (~1.5 pm): an inconsistent static state (loads and overlaps off by one
    # bead, gravity counted twice, a table that moves at zero amplitude) displaces the top
    # by ~Xi_top / N or more; integrating the perturbation about an exact equilibrium
    # leaves it at rest (measured: exactly 0).
    assert np.max(np.abs(rw)) <= 1e-3 * xi_top
    assert np.max(np.abs(w)) <= 1e-3 * xi_top
    assert np.max(np.abs(rv)) <= 1e-3 * xi_top / dt


@pytest.mark.parametrize("beta", [0.0, 127.0])
def test_static_column_zero_drive(beta):
    """simulate with a zero-amplitude drive: the column at rest, margin exactly 1."""
    col = Column.paper(60).replace(beta=beta)
    res = simulate(col, Drive(0.0, 50.0), periods=2)
    assert res.stable and not res.separated and res.response is None
    assert abs(res.margin_geometric - 1.0) <= 1e-12  # xi_top / Xi_top at rest
    assert abs(res.margin_force - 1.0) <= 1e-12  # f_top / g at rest
    assert res.max_energy <= 1e-20  # exactly 0 up to rounding of a sum of zeros


# ================================================ 5. contact law: restitution on the table
def _restitution_column(x: float, speed: float = 1.0) -> Column:
    """N = 1 on the table, g = 1e-6 m/s² (gravity's impulse over the collision is ~6e-10 of
    the momentum), r = 5 mm, kappa = 2.8e4, beta chosen so that b v^{1/5} = x."""
    base = Column(n_beads=1, length=0.01, kappa=2.8e4, beta=0.0, gravity=1e-6)
    c = base.hertz_constant
    return base.replace(beta=x * base.kappa / (c ** 0.4 * speed ** 0.2))


def _kernel_restitution(method: int, col: Column, speed: float, steps_per_collision: int):
    c = col.hertz_constant
    x_max = (1.25 * speed ** 2 / c) ** 0.4  # undamped maximal overlap on a wall
    t_c = 3.22 * x_max / speed  # collision duration ~ 3.2 x_max / v (Hertz)
    dt = t_c / steps_per_collision
    xi0 = col.static_compressions[0]
    # w_1 = Xi_0: the bead just touches (xi = 0) at t = 0 and moves down at `speed`
    w, v, diag, *_ = _run_kernel(method, col, [0.0, xi0], [0.0, -speed], dt,
                                 2 * steps_per_collision)
    assert diag[K.D_STATUS] == K.STATUS_OK
    assert col.static_compressions[0] + w[0] - w[1] < 0.0  # it has left the table
    return v[1] / speed, diag


@pytest.mark.parametrize("method", [0, 1], ids=["verlet", "imex"])
@pytest.mark.parametrize("x", [0.001, 0.002, 0.005, 0.01])
def test_restitution_series_kernel(method, x):
    speed = 1.0
    col = _restitution_column(x, speed)
    c, d = col.hertz_constant, col.damping_constant
    b = (col.beta / col.kappa) * c ** 0.4  # wall: c, not 2 c
    assert abs(b * speed ** 0.2 - x) <= 1e-12
    e_kernel, diag = _kernel_restitution(method, col, speed, 4000)
    assert diag[K.D_MIN_FORCE] >= 0.0  # the clamp was needed and worked
    e_series = ref.restitution_series(x)
    # the series truncation is ~2e-6 at x = 0.01 (docs/physics.md §5.5: ~3e-6), 4000 steps per
    # collision cost < 1e-7 (measured 5e-8): 1e-5 as the brief asks
    assert abs(e_kernel - e_series) <= 1e-5, (e_kernel, e_series)
    # stronger: the reference collision (rtol 1e-11, no gravity); measured <= 5e-8
    e_ref = ref.restitution_wall(c, d, speed)
    assert abs(e_kernel - e_ref) <= 2e-7, (e_kernel, e_ref)


def test_restitution_reference_vs_series():
    """The reference collision reproduces the series where it holds (docs/physics.md §5.5)."""
    for x, tol in [(0.001, 1e-7), (0.01, 5e-6), (0.03, 5e-5)]:
        col = _restitution_column(x)
        e = ref.restitution_wall(col.hertz_constant, col.damping_constant, 1.0)
        # documented truncation: ~2e-8, ~3e-6, ~2e-5; tolerances 2-5x above
        assert abs(e - ref.restitution_series(x)) <= tol, (x, e)
    # and the series is wrong where it should be (x = 0.3: a real test of the comparison)
    col = _restitution_column(0.3)
    e = ref.restitution_wall(col.hertz_constant, col.damping_constant, 1.0)
    assert abs(e - ref.restitution_series(0.3)) > 1e-3


# ==================================================== 6. hard driving: beads fly and land
@pytest.mark.parametrize("start", ["linear", "rest"])
@pytest.mark.parametrize("omega", [120.0, 30.0])
def test_gamma5_flying_column(omega, start):
    col = Column.paper(60)
    drive = Drive.from_froude(5.0, omega)
    res = simulate(col, drive, record=64, start=start)
    assert res.stable, res.status
    assert res.separated and res.margin < -1.0
    for name, val in _numeric_fields(res).items():
        assert math.isfinite(val), name
    assert np.all(np.isfinite(res.w)) and np.all(np.isfinite(res.v))
    assert res.min_contact_force >= 0.0
    assert res.max_overlap_fraction < 1.0
    # no bead passes its neighbour: z_{k+1} - z_k = 2 r - xi_k > 0 at every record
    rc = ref.RefColumn.of(col)
    xi = rc.xi_static + res.w[:, :-1] - res.w[:, 1:]
    assert np.max(xi) < 2.0 * rc.r
    # no pulling, seen from the motion: the top bead's acceleration is f_{N-1} - g >= -g,
    # and the column's centre of mass accelerates at f_0 / N - g >= -g. Both bound the
    # velocity change between records from below (1e-9 relative: rounding of the sums).
    g = col.gravity
    dt_rec = np.diff(res.t)
    top = np.diff(res.v[:, -1]) / dt_rec
    com = np.diff(res.v[:, 1:].mean(axis=1)) / dt_rec
    assert top.min() >= -g * (1 + 1e-9), top.min()
    assert com.min() >= -g * (1 + 1e-9), com.min()
    assert top.min() < -0.99 * g  # the top bead really was in free fall at times
    # energy bounded: rigid co-motion with the table carries N (A0 w)²/2; the linear
    # column amplifies the amplitude by at most 1 / min R^{-1} ~ 3.7 (docs/physics.md §2), so
    # ~7 N (A0 w)², and a flight's potential energy equals its launch kinetic energy.
    # An unstable integrator (10x amplitudes, docs/physics.md §5) gives ~100x. Measured 0.97-3.4.
    scale = col.n_beads * (drive.amplitude * omega) ** 2
    assert res.max_energy <= 10.0 * scale, res.max_energy / scale
    assert np.max(res.energy) <= 10.0 * scale


# ============================================ 6b. the diagnostics are what they claim
@pytest.mark.parametrize("gamma", [0.30, 0.32])  # just below / above the geometric onset
def test_diagnostics_match_the_record(gamma):
    """Record every step and recompute margins, separation time and response from the
    recorded states with the reference's own constants (docs/physics.md §4, 6)."""
    col = Column.paper(60)
    drive = Drive.from_froude(gamma, 120.0)
    spp = plan_simulation(col, drive).steps_per_period
    res = simulate(col, drive, record=spp)  # one record per step
    assert res.stable and len(res.t) == res.n_steps
    rc = ref.RefColumn.of(col)
    judged = res.t > res.transient + 0.5 * res.dt
    w, v, t = res.w[judged], res.v[judged], res.t[judged]
    xi = rc.xi_static[-1] + w[:, -2] - w[:, -1]
    geo = xi / rc.xi_static[-1]
    root = np.sqrt(np.maximum(xi, 0.0))
    force = np.where(xi > 0, (rc.c * root ** 3 + rc.d * root * (v[:, -2] - v[:, -1]))
                     / rc.gravity, geo)
    # the same numbers by another formula: rounding only (1e-9 of the unit margin)
    assert abs(res.margin_geometric - geo.min()) <= 1e-9
    assert abs(res.margin_force - force.min()) <= 1e-9
    assert res.separated == (geo.min() < 0)
    assert (res.separation_time is None) == (geo.min() >= 0)
    if res.separation_time is not None:
        assert res.separation_time == pytest.approx(t[np.argmax(geo < 0)], abs=1e-12)
    # the response: A_N / A0 = 2 / (A0 n) sum w_N exp(-i w t) over the last whole periods
    n = res.periods * spp
    tail_t, tail_w = res.t[-n:], res.w[-n:, -1]
    proj = 2.0 / (drive.amplitude * n) * np.sum(tail_w * np.exp(-1j * drive.omega * tail_t))
    assert abs(res.response - proj) <= 1e-9 * abs(proj)
    # the recorded table follows the drive exactly (start="linear": no ramp)
    table = np.array([ref.table_motion(tt, drive.amplitude, drive.omega) for tt in res.t])
    assert np.max(np.abs(res.w[:, 0] - table[:, 0])) <= 1e-12 * drive.amplitude
    assert np.max(np.abs(res.v[:, 0] - table[:, 1])) <= 1e-12 * drive.amplitude * drive.omega


# ============================================================== 7. bad input: ValueError
_COL = Column.paper(10)
_DRIVE = Drive.from_froude(0.5, 100.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(periods=0), "periods"),
    (dict(periods=-3), "periods"),
    (dict(periods=2.5), "periods"),
    (dict(periods=True), "periods"),
    (dict(dt=0.0), "dt"),
    (dict(dt=-1e-5), "dt"),
    (dict(dt=float("nan")), "dt"),
    (dict(dt=float("inf")), "dt"),
    (dict(dt=1.0, method="verlet"), "dt"),  # beyond the explicit stability limit
    (dict(method="rk4"), "method"),
    (dict(method=None), "method"),
    (dict(criterion="energy"), "criterion"),
    (dict(start="steady"), "start"),
    (dict(record=0), "record"),
    (dict(record=-1), "record"),
    (dict(record=2.5), "record"),
    (dict(transient=-1.0), "transient"),
    (dict(transient=float("nan")), "transient"),
    (dict(max_bead_steps=0.0), "max_bead_steps"),
    (dict(max_bead_steps=float("nan")), "max_bead_steps"),
    (dict(max_bead_steps=10.0), "max_bead_steps"),  # the budget refusal names its knob
])
def test_simulate_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(_COL, _DRIVE, **kwargs)


@pytest.mark.parametrize("make, match", [
    (lambda: Drive(float("nan"), 10.0), "amplitude"),
    (lambda: Drive(float("inf"), 10.0), "amplitude"),
    (lambda: Drive(-1e-3, 10.0), "amplitude"),
    (lambda: Drive(1e-3, 0.0), "omega"),
    (lambda: Drive(1e-3, -5.0), "omega"),
    (lambda: Drive(1e-3, float("nan")), "omega"),
    (lambda: Drive(1e-3, float("inf")), "omega"),
    (lambda: Drive.from_froude(-1.0, 10.0), "gamma"),
    (lambda: Drive.from_froude(float("nan"), 10.0), "gamma"),
    (lambda: Drive.from_froude(1.0, 0.0), "omega"),
    (lambda: Column(n_beads=0), "n_beads"),
    (lambda: Column(n_beads=2.5), "n_beads"),
    (lambda: Column(length=0.0), "length"),
    (lambda: Column(kappa=float("nan")), "kappa"),
    (lambda: Column(beta=-1.0), "beta"),
    (lambda: Column(gravity=0.0), "gravity"),
    (lambda: simulate("column", _DRIVE), "column"),
    (lambda: simulate(_COL, (1e-3, 10.0)), "drive"),
    (lambda: simulate_batch(_COL, [_DRIVE], record=4), "record"),
    (lambda: simulate_batch(_COL, [_DRIVE], perods=3), "perods"),
    (lambda: simulate_batch([_COL, _COL], [_DRIVE]), "length"),
])
def test_bad_parameters(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# ===================================================================== 8. fuzzing
def _log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n_beads=st.one_of(st.integers(1, 2000), st.integers(1, 40)),  # half small: they run
       beta=st.one_of(st.just(0.0), st.floats(0.0, 2000.0)),
       kappa=_log_uniform(1e3, 1e9),
       length=_log_uniform(0.01, 10.0),
       gamma=_log_uniform(0.01, 10.0),
       omega=_log_uniform(0.5, 5000.0),
       method=st.sampled_from(["auto", "verlet", "imex"]),
       criterion=st.sampled_from(["geometric", "force"]),
       start=st.sampled_from(["linear", "rest"]),
       periods=st.integers(1, 4),
       transient_periods=st.one_of(st.none(), st.floats(0.0, 3.0)))
def test_fuzz_finite_or_valueerror(n_beads, beta, kappa, length, gamma, omega, method,
                                   criterion, start, periods, transient_periods):
    """Every call returns finite numbers or refuses with a clear ValueError; never NaN.

    The budget (2e6 bead-steps, ~0.05 s) refuses the stiff scenes up front; the drawn
    transient (None = the default, else a few periods) lets many others run (~40%)."""
    try:
        col = Column(n_beads=n_beads, length=length, kappa=kappa, beta=beta)
        drive = Drive.from_froude(gamma, omega, col.gravity)
    except ValueError as exc:  # the constructors may refuse extreme scenes, clearly
        assert str(exc)
        event("column or drive refused")
        return
    transient = None if transient_periods is None else transient_periods * drive.period
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = simulate(col, drive, method=method, criterion=criterion, start=start,
                           periods=periods, transient=transient, max_bead_steps=2e6)
    except ValueError as exc:
        msg = str(exc)
        assert len(msg) > 20, msg  # a sentence, e.g. the budget estimate or the dt limit
        event("simulate refused: " + ("budget" if "max_bead_steps" in msg else msg[:40]))
        return
    event(f"ran ({res.method}, {res.start}, {'stable' if res.stable else res.status})")
    # the only warning allowed is simulate's own "unstable" one (no numpy overflow etc.),
    # and it must come exactly when the result says unstable
    msgs = [str(w.message) for w in caught]
    assert all(m.startswith("simulation unstable") for m in msgs), msgs
    assert bool(msgs) == (not res.stable), (msgs, res.status)
    fields = _numeric_fields(res)
    # margin_error is inf where it cannot be estimated (documented), never NaN, and then
    # the run does not claim convergence
    assert not math.isnan(fields.pop("margin_error"))
    # a converged run's margin error meets its tolerance; the converse does not hold: a run
    # is also refused convergence for a transient too short to compare windows, no damping,
    # a fixed transient or a cap (SimResult.convergence says which)
    if res.converged:
        assert res.stable and res.margin_error <= res.margin_tol * max(1.0, abs(res.margin))
    else:
        assert res.convergence.startswith("not converged"), res.convergence
    bad = {k: v for k, v in fields.items() if not math.isfinite(v)}
    assert not bad, (col.describe(), drive, res.status, bad)
    # the response is measured only over a completed judged window (documented: None
    # when an unstable run ended before it)
    if res.stable and res.inverse_response is None:  # the top did not move measurably
        assert res.response is not None and abs(res.response) < 1e-300, res.response
    elif res.stable:
        assert res.inverse_response > 0.0
    else:
        assert res.inverse_response is None or res.inverse_response > 0.0
    assert res.min_contact_force >= 0.0
    if res.stable:
        assert res.max_overlap_fraction < 1.0


def test_aborted_run_reports_finite_margins():
    """Found by the fuzz test above. An elastic bead on a soft contact (N = 1, L = 1 m,
    kappa = 1e3, beta = 0) driven at Gamma = 1, w0 = 1 rad/s (A0 = 9.81 m) bounces ever
    higher during a 200-period transient of a rest start (the default before the adaptive
    transient, which runs an undamped column for the shortest time only), until its
    overlap exceeds its diameter (physical: Hertz breaks down there). The run stops before
    the judged window. Reporting that as stable=False with a warning is right; reporting
    margin = inf and separated = False ("holds, infinitely far from separation") is not:
    a bisection on the margin would take it for a drive below threshold."""
    col = Column(n_beads=1, length=1.0, kappa=1000.0, beta=0.0)
    drive = Drive.from_froude(1.0, 1.0, col.gravity)
    with pytest.warns(RuntimeWarning, match="unstable"):
        res = simulate(col, drive, start="rest", periods=1, transient=200 * drive.period)
    assert not res.stable and "passed" in res.status
    assert not res.converged and "not stable" in res.convergence
    fields = _numeric_fields(res)
    assert fields.pop("margin_error") == math.inf  # documented: no estimate, not NaN
    bad = {k: v for k, v in fields.items() if not math.isfinite(v)}
    assert not bad, bad


# ============================================================ 9. linear model sanity
@pytest.mark.parametrize("n_beads", [1, 7, 60, 800])
def test_linear_response_static_limit(n_beads):
    for beta in (0.0, 127.0):
        wk = linear_response(Column.paper(n_beads).replace(beta=beta), 0.0, full=True)
        # omega = 0: the column follows rigidly, W_k = 1, up to the rounding of the banded
        # solve: its forward error is at most the chain's condition number (~N²: the
        # lowest mode's stiffness falls as 1 / N²) times eps (1.95e-12 at N = 800 with
        # scipy 1.17's solve_banded, 0.005 N² eps)
        tol = max(1, n_beads) ** 2 * np.finfo(float).eps
        assert np.max(np.abs(wk - 1.0)) <= tol


@pytest.mark.parametrize("beta", [0.0, 127.0, 1000.0])
@pytest.mark.parametrize("n_beads", [3, 60, 400])
def test_linear_response_solves_its_equations(n_beads, beta):
    """Residual of section 4's equations, with s_k, d_k from the reference's constants."""
    col = Column.paper(n_beads).replace(beta=beta)
    rc = ref.RefColumn.of(col)
    s = 1.5 * rc.c * np.sqrt(rc.xi_static)
    dmp = rc.d * np.sqrt(rc.xi_static)
    for w in (7.0, 121.0, 333.0, 2000.0):
        wk = linear_response(col, w, full=True)
        kk = np.append(s + 1j * w * dmp, 0.0)  # K_0..K_{N-1}, K_N = 0
        j = np.arange(1, n_beads + 1)
        lhs = -w * w * wk[j]
        upper = np.append(wk[2:], 0.0)  # W_{j+1}, irrelevant at j = N (K_N = 0)
        rhs = kk[j - 1] * (wk[j - 1] - wk[j]) - kk[j] * (wk[j] - upper)
        size = np.abs(kk[j - 1] * wk[j - 1]).max() + np.abs(lhs).max()
        # tridiagonal LU with partial pivoting (LAPACK zgtsv): backward-stable, residual
        # ~ N eps of the terms
        assert np.max(np.abs(lhs - rhs)) <= 1e-12 * n_beads * size


def test_linear_response_of_many_frequencies_solves_each_alone():
    """An array of frequencies is solved in chunks of rows built at once (2500 here,
    beyond one chunk): each frequency's answer is the same float for float as a call with
    that frequency alone (the rows are built element by element the same way), and every
    row solves section 4's equations (as above)."""
    from shakenv.models.linear import _CHUNK

    col = Column.paper(30).replace(beta=50.0)
    rng = np.random.default_rng(5)
    om = np.concatenate([[0.0], rng.uniform(0.0, 3000.0, 2499)])
    assert om.size > _CHUNK
    many = linear_response(col, om, full=True)
    for i in range(0, om.size, 97):
        assert np.array_equal(many[i], linear_response(col, float(om[i]), full=True))
    assert np.array_equal(many[:, -1], linear_response(col, om))
    rc = ref.RefColumn.of(col)
    s = 1.5 * rc.c * np.sqrt(rc.xi_static)
    dmp = rc.d * np.sqrt(rc.xi_static)
    j = np.arange(1, col.n_beads + 1)
    for w, wk in zip(om, many, strict=True):
        kk = np.append(s + 1j * w * dmp, 0.0)
        lhs = -w * w * wk[j]
        rhs = kk[j - 1] * (wk[j - 1] - wk[j]) - kk[j] * (wk[j] - np.append(wk[2:], 0.0))
        size = np.abs(kk[j - 1] * wk[j - 1]).max() + np.abs(lhs).max()
        assert np.max(np.abs(lhs - rhs)) <= 1e-12 * col.n_beads * size


def _elastic_stiffness_sum(col: Column):
    rc = ref.RefColumn.of(col)
    s = 1.5 * rc.c * np.sqrt(rc.xi_static)
    return s, float(np.sum((col.n_beads - np.arange(col.n_beads)) / s))


@pytest.mark.parametrize("n_beads", [5, 60, 1000])
def test_linear_response_small_omega(n_beads):
    col = Column.paper(n_beads).replace(beta=0.0)
    # quasi-static acceleration: contact k carries (N - k) w² extra, so
    # R^-1 = 1 - w² sum_k (N - k) / s_k + O(w^4)
    _, coef = _elastic_stiffness_sum(col)
    w = math.sqrt(1e-4 / coef)
    rinv = 1.0 / abs(linear_response(col, w))
    # O(w^4) relative to the w² term is ~1e-4 here
    assert abs((1.0 - rinv) / (w * w * coef) - 1.0) <= 1e-3
    # the continuum's T-coefficient (docs/physics.md §2) is the large-N limit of the same sum
    # (~1/N convergence; measured 1.4e-2 at N = 60, 8.3e-4 at N = 1000)
    if n_beads == 1000:
        assert abs(coef / (0.4 * col.time_scale) - 1.0) <= 1e-2


def _eigenfrequencies(col: Column, count: int = 3) -> np.ndarray:
    """Undamped eigenfrequencies (rad/s) of the fixed-base chain, dense numpy."""
    s, _ = _elastic_stiffness_sum(col)
    s_hi = np.append(s[1:], 0.0)
    kmat = np.diag(s + s_hi) - np.diag(s[1:], 1) - np.diag(s[1:], -1)
    return np.sqrt(np.linalg.eigvalsh(kmat)[:count])


@pytest.mark.parametrize("n_beads", [1, 2, 60])
def test_eigenfrequencies_by_index_are_the_dense_ones(n_beads):
    """eigenfrequencies(column, (i, j)) (bisection) against numpy's dense eigvalsh of the
    same stiffness chain: agree to rounding (1e-10 relative); indices past N are clipped;
    a bad selection is refused with the allowed forms."""
    from shakenv.models.linear import eigenfrequencies

    col = Column.paper(n_beads)
    dense = _eigenfrequencies(col, n_beads)
    got = eigenfrequencies(col, (0, 1))
    assert got.shape == (min(2, n_beads),)
    assert np.allclose(got, dense[:2], rtol=1e-10, atol=0.0)
    with pytest.raises(ValueError, match="pair"):
        eigenfrequencies(col, (1, 0))


@pytest.mark.parametrize("n_beads", [5, 60, 1000])
def test_linear_response_undamped_resonances(n_beads):
    """At the eigenfrequencies of the stiffness matrix W_N blows up: R^-1 -> 0.

    An exactly singular solve may return inf (R^-1 = 0); raising LinAlgError is a bug
    (simulate calls linear_response for its start state)."""
    col = Column.paper(n_beads).replace(beta=0.0)
    for om in _eigenfrequencies(col):
        with np.errstate(all="ignore"):
            rinv = 1.0 / abs(linear_response(col, om))
        assert rinv <= 1e-6  # rounding leaves |W_N| ~ 1 / (eps cond) at the eigenvalue
        # and 1% off the resonance it is finite and well away from 0
        assert 1.0 / abs(linear_response(col, om * 1.01)) > 1e-3


def test_simulate_at_exact_undamped_resonance():
    """simulate's docstring: start="linear" falls back to "rest" at an undamped resonance."""
    col = Column.paper(5).replace(beta=0.0)
    om = float(_eigenfrequencies(col, 1)[0])  # 111.859... rad/s
    res = simulate(col, Drive(1e-7, om), periods=1)
    assert res.start == "rest" and res.stable


def test_linear_converges_to_continuum():
    theory = pytest.importorskip("analysis.theory")
    for w, tol60 in [(100.0, 0.025), (121.5, 0.006), (150.0, 0.025)]:
        errs = []
        for n in (60, 120, 240):
            col = Column.paper(n)
            errs.append(abs(1.0 / abs(linear_response(col, w))
                            / theory.inverse_response(col, w) - 1.0))
        # docs/physics.md §3: ~0.5% at the first resonance and ~2% at 100, 150 rad/s for N = 60
        # (measured 0.26%, 1.8%, 1.9%)
        assert errs[0] <= tol60, (w, errs)
        # ~1/N: doubling N halves the error (measured ratios 0.5-0.6); 0.7 allows slack
        assert errs[1] <= 0.7 * errs[0] and errs[2] <= 0.7 * errs[1], (w, errs)


# ================================================ 10. simulate_batch = simulate, exactly
def test_batch_reproduces_simulate():
    cols = [Column.paper(60), Column.paper(10).replace(beta=0.0)]
    pairs = [(cols[0], Drive.from_froude(0.3, 120.0)), (cols[1], Drive.from_froude(0.5, 40.0)),
             (cols[0], Drive.from_froude(0.9, 30.0)), (cols[1], Drive.from_froude(2.0, 200.0)),
             (cols[0], Drive(0.0, 80.0))]
    for options in (dict(), dict(criterion="force", periods=2, start="rest")):
        batch = simulate_batch([c for c, _ in pairs], [d for _, d in pairs], **options)
        assert len(batch) == len(pairs)
        for (c, d), b in zip(pairs, batch, strict=True):
            _same_result(simulate(c, d, **options), b)
    # one column for all drives
    drives = [Drive.from_froude(g, 60.0) for g in (0.2, 0.6, 1.0)]
    for d, b in zip(drives, simulate_batch(cols[0], drives), strict=True):
        _same_result(simulate(cols[0], d), b)
    assert simulate_batch(cols[0], []) == []


# ============================================= 11. force criterion fires before geometric
def test_force_criterion_fires_first():
    from scipy.optimize import brentq

    col = Column.paper(60)
    omega = 120.0

    def margins(gamma):
        r = simulate(col, Drive.from_froude(gamma, omega))
        return r.margin_force, r.margin_geometric

    g_force = brentq(lambda g: margins(g)[0], 0.1, 1.0, xtol=1e-7)
    g_geom = brentq(lambda g: margins(g)[1], 0.1, 1.0, xtol=1e-7)
    # damping makes the top force vanish before the overlap does: lower threshold. The gap
    # is ~1% (docs/physics.md §4; measured 0.80% at 120 rad/s); 0.1%..5% says "a real effect of
    # the damping term, not a different physics"
    assert g_force < g_geom
    assert 1e-3 <= g_geom / g_force - 1.0 <= 5e-2, (g_force, g_geom)
    mid = math.sqrt(g_force * g_geom)
    drive = Drive.from_froude(mid, omega)
    rf = simulate(col, drive, criterion="force")
    rg = simulate(col, drive, criterion="geometric")
    assert rf.separated and rf.separation_time is not None and rf.margin < 0
    assert not rg.separated and rg.separation_time is None and rg.margin > 0
    assert rf.margin_geometric == rg.margin and rg.margin_force == rf.margin
    # above both thresholds the force criterion also fires first in time
    drive = Drive.from_froude(1.02 * g_geom, omega)
    rf = simulate(col, drive, criterion="force")
    rg = simulate(col, drive, criterion="geometric")
    assert rf.separated and rg.separated
    assert rf.separation_time <= rg.separation_time
    # the margin is continuous and monotone within 1e-4 of the threshold (docs/physics.md §8)
    ms = [simulate(col, Drive.from_froude(g_geom * (1 + k * 2e-5), omega)).margin
          for k in range(-5, 6)]
    assert np.all(np.diff(ms) < 0), ms
    assert max(abs(m) for m in ms) <= 5e-3  # continuous: within 1e-4 in Gamma, ~1e-3


# ======================================================================= 12. determinism
def test_determinism():
    col = Column.paper(60)
    for drive, options in [(Drive.from_froude(0.5, 120.0), dict(record=16)),
                           (Drive.from_froude(3.0, 30.0), dict(record=8, start="rest")),
                           (Drive.from_froude(0.5, 120.0), dict(method="verlet",
                                                                dt=2e-6, periods=1))]:
        _same_result(simulate(col, drive, **options), simulate(col, drive, **options))
    drives = [Drive.from_froude(g, 90.0) for g in (0.3, 0.8, 1.5)]
    for a, b in zip(simulate_batch(col, drives), simulate_batch(col, drives), strict=True):
        _same_result(a, b)


# The scene hypothesis found (test_fuzz_paper_like_invariants): undamped, shaken into
# flight at a low frequency, its impacts speed up as the table pumps energy in; the
# planned step is too coarse for them, and a retry at half the step needs more
# bead-steps than 5e7 (its transient waits 4 periods of 3 s).
_BLOCKED = (Column.paper(80).replace(beta=1.5e-140), Drive.from_froude(1.0, 2.05))


def test_retry_blocked_by_budget():
    """An unstable auto run whose retry the budget forbids says so and what it needs."""
    col, drive = _BLOCKED
    with pytest.warns(RuntimeWarning, match="needs max_bead_steps >= "):
        res = simulate(col, drive, periods=2, max_bead_steps=5e7)
    assert not res.stable and res.retries == 0
    assert "a bead passed its neighbour; not retried at half the step" in res.status


def test_passing_beyond_hertz():
    """A bouncing bead pumped past what a Hertz contact can stop (hypothesis' draw: N = 1,
    beta = 0.125, Gamma = 3.16 at 3.16 rad/s): the bead still passes the table at dt / 16
    with its contact resolved, and the status says the energy exceeds the passing
    energy."""
    col = Column.paper(1).replace(beta=0.125)
    drive = Drive.from_froude(10**0.5, 10**0.5)
    with pytest.warns(RuntimeWarning, match="may outgrow the Hertz model"):
        res = simulate(col, drive, periods=2)
    assert not res.stable and res.retries == MAX_RETRIES
    assert res.max_energy >= passing_energy(col)
    # the oracle for the threshold: (2/5) c (2r)^{5/2} with c = g / Xi^{3/2} for one bead
    xi = col.static_compressions[0]
    assert passing_energy(col) == pytest.approx(0.4 * col.gravity / xi**1.5 * 0.6**2.5,
                                                rel=1e-12)


@pytest.mark.slow
def test_retry_within_budget_is_stable():
    """The same scene with the budget for its retries: stable at a quarter of the step,
    no bead passed its neighbour (measured: 2 retries, 7.6 s)."""
    col, drive = _BLOCKED
    res = simulate(col, drive, periods=2, max_bead_steps=1e9)
    assert res.stable and res.retries >= 1, res.status
    assert res.max_overlap_fraction < 1.0 and res.min_contact_force >= 0.0


# ================================================================ slow: longer oracles
@pytest.mark.slow
@pytest.mark.parametrize("method", ["verlet", "imex"])
def test_reference_flying_radau_long(method):
    """The flying N = 10 case over 12 periods, against Radau (the other reference solver)."""
    col = Column.paper(REF_N)
    drive = Drive.from_froude(0.8, REF_OMEGA)
    kw = dict(periods=10, start="rest", record=32, transient=2.0 * drive.period)
    dt = drive.period / 2048 if method == "verlet" else None
    res = simulate(col, drive, method=method, dt=dt, **kw)
    plan = plan_simulation(col, drive, method=method, dt=dt, **kw)
    _, w_ref, _ = ref.solve_column(col, drive.amplitude, drive.omega, res.t,
                                   ramp_time=plan.ramp_time, method="Radau")
    err = np.max(np.abs(res.w[:, 1:] - w_ref[:, 1:])) / np.max(np.abs(w_ref[:, 1:]))
    # 12 periods instead of 5: the damping forgets old impact errors, so the 5-period
    # tolerances hold (measured 1.5e-3 imex at the auto dt, 5.9e-5 verlet at P/2048)
    assert err <= (3e-3 if method == "imex" else 2e-4), err


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n_beads=st.integers(1, 300), gamma=_log_uniform(0.05, 6.0),
       omega=_log_uniform(2.0, 800.0), beta=st.floats(0.0, 1500.0))
# found by this test (2026-12-22): a practically undamped bead, bouncing for the long
# transient its tiny decay rate asks for, passes the table with more energy than a full
# overlap stores, but the sampled maximum missed its last, highest state
@example(n_beads=1, gamma=1.0, omega=2.154434690031884, beta=2.2250738585e-313)
def test_fuzz_paper_like_invariants(n_beads, gamma, omega, beta):
    """Physical scenes: always stable (after the auto retries), no pulling, no passing,
    bounded energy."""
    col = Column.paper(n_beads).replace(beta=beta)
    drive = Drive.from_froude(gamma, omega)

    def run(budget):
        try:
            return simulate(col, drive, periods=2, max_bead_steps=budget)
        except ValueError as exc:
            assert "max_bead_steps" in str(exc)
            return None

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = run(5e7)
    if res is not None and not res.stable and "needs max_bead_steps" in res.status:
        # the budget stopped the retry at half the step (test_retry_blocked_by_budget):
        # given the budget, the retries must then make the scene stable
        res = run(1e9)
    if res is None:
        return
    if not res.stable and "may outgrow the Hertz model" in res.status:
        # a bead passed its neighbour with the step refined MAX_RETRIES times and energy
        # enough in the column to drive a contact through (test_passing_beyond_hertz):
        # the Hertz model's own limit, reported as such; the step refinement must have
        # been exhausted for this to count
        assert res.retries == MAX_RETRIES, res.status
        assert res.max_energy >= passing_energy(col)
        return
    assert res.stable, res.status
    assert res.min_contact_force >= 0.0 and res.max_overlap_fraction < 1.0
    fields = _numeric_fields(res)
    assert not math.isnan(fields.pop("margin_error"))  # inf: no estimate (beta = 0, ...)
    for name, val in fields.items():
        assert math.isfinite(val), name
