"""Property-based tests (hypothesis) of the public API, the env and the command line.

Inputs are drawn across and beyond the valid ranges (absurd magnitudes, NaN, inf, zero,
negatives, bool, str, complex, numpy scalars). The property is the issue's: every call
either returns finite values that pass physical checks, or raises ValueError / TypeError
whose message names the parameter, within a bounded cost (simulations run under a
bead-step budget and must respect it; asserted on the step count, not on the clock).

The default run draws ~2000 examples in all (about a minute on 2 cores); the ``slow``
variants (``make test-slow``) draw ten times as many.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from analysis import theory
from analysis.critical import critical_froude
from shakenv import BeadColumnEnv, Column, Drive, linear_inverse_response, simulate
from shakenv.column import MAX_STATIC_OVERLAP, MIN_STATIC_OVERLAP
from shakenv.models.continuum import inverse_response as continuum_inverse_response
from shakenv_cli.main import main

SLOW = 10  # the slow variants' factor on max_examples
FIELDS = ("n_beads", "length", "kappa", "beta", "gravity")
BUDGET = 2e6  # bead-steps per simulation (~0.05 s)


def _settings(n: int, slow: bool = False):
    return settings(max_examples=n * (SLOW if slow else 1), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture,
                                           HealthCheck.filter_too_much])


# ----------------------------------------------------------------------------- strategies
def log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


wild_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 5e-324, 1e-300, 1e300, 1.7976931348623157e308]),
    log_uniform(1e-12, 1e12),
)
not_a_number = st.one_of(st.booleans(), st.text(max_size=4), st.none(),
                         st.complex_numbers(max_magnitude=10.0), st.just([1.0]),
                         st.just(b"1"))
numpy_scalar = st.one_of(st.floats(0.01, 1e4).map(np.float64), st.integers(1, 100).map(np.int64))


def mostly(valid, *bad, weight: int = 6):
    """``valid`` about ``weight`` times as often as each of the ``bad`` strategies (an
    explicit draw: ``one_of`` does not weight repeated branches)."""
    choices = [valid] * weight + list(bad)
    return st.integers(0, len(choices) - 1).flatmap(lambda i: choices[i])


def field_value(typical):
    """Mostly a physical value, sometimes an absurd or wrongly typed one."""
    return mostly(typical, wild_float, not_a_number, numpy_scalar, weight=12)


column_kwargs = st.fixed_dictionaries({}, optional={
    "n_beads": field_value(st.integers(1, 80)) | st.integers(-5, 2 * 10**6),
    "length": field_value(log_uniform(0.05, 5.0)),
    "kappa": field_value(log_uniform(1e2, 1e9)),
    "beta": field_value(st.one_of(st.just(0.0), log_uniform(1e-3, 1e4), log_uniform(1e4, 1e20))),
    "gravity": field_value(log_uniform(0.1, 100.0)),
})


def _names_one(exc: BaseException, names) -> bool:
    text = str(exc)
    return any(n in text for n in names)


def _check_column(col: Column) -> None:
    """Physical checks of a built column (docs/physics.md §1)."""
    xi = col.static_compressions
    assert xi.shape == (col.n_beads,) and np.all(np.isfinite(xi)) and np.all(xi > 0)
    assert np.all(np.diff(xi) < 0) or col.n_beads == 1
    # contact k carries N - k beads: c Xi^{3/2} = (N - k) g (rounding of a 2/3 power)
    np.testing.assert_allclose(col.hertz_constant * xi**1.5, col.static_loads, rtol=1e-12)
    frac = xi[0] / (2.0 * col.radius)
    assert MIN_STATIC_OVERLAP * (1 - 1e-9) <= frac <= MAX_STATIC_OVERLAP * (1 + 1e-9)
    assert np.all(np.isfinite(col.linear_stiffnesses)) and np.all(col.linear_dampings >= 0)


# ----------------------------------------------------------------------------- Column
def _prop_column(kw):
    try:
        col = Column(**kw)
    except (ValueError, TypeError) as exc:
        assert _names_one(exc, FIELDS), exc
        assert "np." not in str(exc), exc  # plain numbers in messages
        event(f"refused ({type(exc).__name__})")
        return
    event("built")
    _check_column(col)


test_column_is_valid_or_refused = _settings(600)(given(column_kwargs)(_prop_column))
test_column_is_valid_or_refused_slow = pytest.mark.slow(
    _settings(600, slow=True)(given(column_kwargs)(_prop_column)))


# ----------------------------------------------------------------------------- Drive
drive_args = st.tuples(field_value(log_uniform(1e-4, 10.0)), field_value(log_uniform(0.1, 1e4)))


def _prop_drive(args):
    gamma, omega = args
    try:
        d = Drive.from_froude(gamma, omega)
    except (ValueError, TypeError) as exc:
        assert _names_one(exc, ("gamma", "omega")), exc
        return
    assert math.isfinite(d.amplitude) and d.amplitude >= 0 and math.isfinite(d.period)
    assert d.froude() == pytest.approx(float(gamma), rel=1e-12, abs=1e-300)


test_drive_is_valid_or_refused = _settings(300)(given(drive_args)(_prop_drive))
test_drive_is_valid_or_refused_slow = pytest.mark.slow(
    _settings(300, slow=True)(given(drive_args)(_prop_drive)))


# ----------------------------------------------------------------------------- simulate
physical_column = st.builds(
    lambda n, length, kappa, beta: (n, length, kappa, beta),
    st.one_of(st.integers(1, 12), st.integers(1, 200)), log_uniform(0.05, 3.0),
    log_uniform(1e3, 1e8),
    st.one_of(st.just(0.0), log_uniform(1e-2, 3e3), log_uniform(1e5, 1e12)))
options = st.fixed_dictionaries({}, optional={
    "periods": mostly(st.integers(1, 6), st.sampled_from([0, -1, 2.5, True, "4"])),
    "method": mostly(st.sampled_from(["auto", "verlet", "imex"]), st.sampled_from(["rk4", None])),
    "criterion": mostly(st.sampled_from(["geometric", "force"]), st.just("energy")),
    "start": mostly(st.sampled_from(["linear", "rest"]), st.just("steady")),
    "dt": mostly(st.one_of(st.none(), log_uniform(1e-7, 1e-2)),
                 st.sampled_from([0.0, -1.0, math.nan])),
    "transient": mostly(st.one_of(st.none(), st.floats(0.0, 1.0)),
                        st.sampled_from([-1.0, math.inf])),
    "margin_tol": mostly(log_uniform(1e-8, 1e-1), st.sampled_from([0.0, -1e-3, math.nan])),
})
OPTION_NAMES = ("max_bead_steps", "periods", "method", "criterion", "start", "dt", "transient",
                "margin_tol", "beta", "omega", "record")


def _prop_simulate(col_args, gamma, omega, opts):
    n, length, kappa, beta = col_args
    try:
        col = Column(n_beads=n, length=length, kappa=kappa, beta=beta)
        drive = Drive.from_froude(gamma, omega, col.gravity)
    except ValueError as exc:
        assert _names_one(exc, FIELDS + ("gamma", "omega")), exc
        return
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = simulate(col, drive, max_bead_steps=BUDGET, **opts)
        except (ValueError, TypeError) as exc:
            assert _names_one(exc, OPTION_NAMES), exc
            event("simulate refused: " + next(n for n in OPTION_NAMES if n in str(exc)))
            return
    event(f"ran: {'converged' if res.converged else 'not converged'}, "
          f"{'separated' if res.separated else 'holds'}")
    msgs = [str(w.message) for w in caught]
    assert all(m.startswith("simulation unstable") for m in msgs), msgs  # no numpy warnings
    assert res.n_steps * col.n_beads <= BUDGET * (1 + 1e-12)  # the cost bound
    fields = {k: v for k, v in vars(res).items() if isinstance(v, float)}
    assert not math.isnan(fields.pop("margin_error"))  # inf: cannot be estimated
    bad = {k: v for k, v in fields.items() if not math.isfinite(v)}
    assert not bad, (col.describe(), drive, opts, bad)
    assert res.separated == (res.margin < 0) and res.min_contact_force >= 0.0
    if res.converged:  # the claim, checked against its own definition
        assert res.stable and res.margin_error <= res.margin_tol * max(1.0, abs(res.margin))
    if res.stable:
        assert res.max_overlap_fraction < 1.0
    if res.response is not None:
        assert math.isfinite(res.response.real) and math.isfinite(res.response.imag)


simulate_args = (physical_column, log_uniform(1e-4, 10.0), log_uniform(0.5, 5000.0), options)
test_simulate_is_finite_or_refused = _settings(200)(given(*simulate_args)(_prop_simulate))
test_simulate_is_finite_or_refused_slow = pytest.mark.slow(
    _settings(200, slow=True)(given(*simulate_args)(_prop_simulate)))


# ----------------------------------------------------------------------------- theory
omega_values = st.one_of(st.floats(0.0, 1e300), st.sampled_from([0.0, 5e-324, 1e17, 1e300]),
                         st.lists(st.floats(0.0, 1e6), min_size=1, max_size=5))
bad_omega = st.one_of(st.floats(max_value=-1e-300), st.just(math.nan), st.just(math.inf),
                      st.booleans(), st.text(max_size=4), st.none(),
                      st.complex_numbers(max_magnitude=10.0), st.just([1.0, math.nan]))


def _prop_theory(col_args, omega, bad):
    n, length, kappa, beta = col_args
    try:
        col = Column(n_beads=n, length=length, kappa=kappa, beta=beta)
    except ValueError:
        return
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow or division warning either
        for f in (theory.inverse_response, theory.inverse_response_elastic,
                  continuum_inverse_response, linear_inverse_response,
                  lambda c, w: theory.taylor_inverse_response(c, w, 4)):
            vals = np.atleast_1d(f(col, omega))
            assert not np.any(np.isnan(vals)), (f, col.describe(), omega, vals)
            with pytest.raises((ValueError, TypeError), match="omega"):
                f(col, bad)
    r = np.atleast_1d(theory.inverse_response(col, omega))
    assert np.all(r >= 0.0)


test_theory_never_nan = _settings(300)(given(physical_column, omega_values,
                                             bad_omega)(_prop_theory))
test_theory_never_nan_slow = pytest.mark.slow(_settings(300, slow=True)(
    given(physical_column, omega_values, bad_omega)(_prop_theory)))


def test_theory_at_a_huge_frequency_overflows_to_inf_without_a_warning():
    # found by the slow run (2026-12-18): one bead, beta = 1 m²/s at 2.2e5 rad/s; the
    # scaled Bessel factor came out finite just below the float limit and the Gamma(3/5)
    # factor overflowed it with a RuntimeWarning
    _prop_theory((1, 0.6135112075158956, 109904.53800572951, 1.0), 220563.0, math.nan)


# ----------------------------------------------------------------------------- critical
def _prop_critical_models(col_args, omega, model, criterion, rtol):
    n, length, kappa, beta = col_args
    try:
        col = Column(n_beads=n, length=length, kappa=kappa, beta=beta)
    except ValueError:
        return
    try:
        res = critical_froude(col, omega, model=model, criterion=criterion, rtol=rtol)
    except (ValueError, TypeError) as exc:
        assert _names_one(exc, ("omega", "rtol", "criterion", "model")), exc
        return
    assert not math.isnan(res.gamma) and not math.isnan(res.error_bound)
    if res.converged:
        assert math.isfinite(res.gamma) and 0.0 <= res.gamma <= 20.0


critical_args = (physical_column, log_uniform(1e-3, 1e8), st.sampled_from(["linear",
                                                                          "continuum"]),
                 st.sampled_from(["geometric", "force"]),
                 st.one_of(log_uniform(1e-6, 0.9), st.sampled_from([0.0, 1.0, math.nan])))
test_critical_models_never_nan = _settings(200)(given(*critical_args)(_prop_critical_models))


small_column = st.builds(lambda n, beta: Column.paper(n).replace(beta=beta), st.integers(1, 8),
                         st.one_of(st.just(0.0), log_uniform(1.0, 3e3)))


def _prop_critical_nonlinear(col, omega, criterion):
    """A converged answer's bracket is honest: re-simulated with the same options (and the
    step the search ended with), A- holds and A+ separates (the search's own definition,
    checked outside the search)."""
    opts = {"max_bead_steps": 5e6}
    try:
        res = critical_froude(col, omega, criterion=criterion, rtol=1e-2, sim_options=opts,
                              model="timedomain")
    except ValueError as exc:
        assert "max_bead_steps" in str(exc), exc
        return
    assert not math.isnan(res.gamma)
    event("converged" if res.converged else "not converged")
    if res.converged:
        lo, hi = res.bracket
        # the step and margin tolerance the bracket's runs used (the search's step check
        # may have halved the step, its slope check tightened the tolerance)
        fine = res.refined_model.sim_options() if res.refined_model is not None else {}
        step = {k: fine[k] for k in ("dt", "method") if k in fine}
        tol = fine.get("margin_tol", 0.1 * 1e-2)
        for amp, sep in ((lo, False), (hi, True)):
            if amp == 0.0:
                continue
            r = simulate(col, Drive(amp, omega), criterion=criterion,
                         margin_tol=tol, **opts, **step)
            assert r.separated is sep, (col.describe(), omega, amp, r.margin)


test_critical_nonlinear_bracket_is_honest = _settings(12)(given(
    small_column, log_uniform(20.0, 600.0), st.sampled_from(["geometric", "force"]))(
    _prop_critical_nonlinear))
test_critical_nonlinear_bracket_is_honest_slow = pytest.mark.slow(_settings(12, slow=True)(
    given(small_column, log_uniform(20.0, 600.0), st.sampled_from(["geometric", "force"]))(
        _prop_critical_nonlinear)))


# ----------------------------------------------------------------------------- env
env_kwargs = st.fixed_dictionaries({"model": st.sampled_from(["linear", "continuum", "auto",
                                                              "nonlinear"])}, optional={
    "budget": mostly(st.integers(1, 6), st.sampled_from([0, -1, True, 2.5, "3"])),
    "gamma_range": mostly(st.tuples(log_uniform(1e-3, 0.5), log_uniform(0.5, 5.0)),
                          st.tuples(wild_float, wild_float), not_a_number),
    "omega_range": mostly(st.tuples(log_uniform(1.0, 100.0), log_uniform(100.0, 1e3)),
                          st.tuples(wild_float, wild_float)),
    "trial_cost": mostly(st.floats(0.0, 0.1), wild_float),
    "sim_options": st.one_of(st.just({"max_bead_steps": BUDGET}), options),
})
actions = st.one_of(
    st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)).map(
        lambda a: np.array(a, dtype=np.float32)),
    st.just(np.array([np.nan, 0.0])), st.just(np.zeros(3)), st.just(np.zeros((2, 1))),
    st.just(np.array([True, False])), st.just(np.array([1j, 0.0])))
ENV_NAMES = ("budget", "gamma_range", "omega_range", "trial_cost", "sim_options", "model")


def _prop_env(kw, acts, seed):
    kw = dict(kw)
    kw["column"] = Column.paper(6)  # small: nonlinear steps stay cheap
    opts = dict(kw.get("sim_options") or {})
    opts["max_bead_steps"] = BUDGET
    kw["sim_options"] = opts
    kw["timing"] = False
    try:
        env = BeadColumnEnv(**kw)
    except (ValueError, TypeError) as exc:
        assert _names_one(exc, ENV_NAMES + OPTION_NAMES), exc
        event("env refused")
        return
    event(f"env built ({env.model})")
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    lo, hi = env.gamma_range
    total = 0.0
    for a in acts:
        try:
            obs, reward, term, trunc, info = env.step(a)
        except ValueError as exc:
            assert "action" in str(exc), exc
            continue
        assert env.observation_space.contains(obs), obs
        assert math.isfinite(reward)
        assert not any(isinstance(v, float) and math.isnan(v) for v in info.values()), info
        total += reward
        if term or trunc:
            break
    # the return telescopes: bounded by ln(Gmax / Gmin) and the trial costs
    assert -env.trial_cost * env.budget - 1e-9 <= total <= math.log(hi / lo) + 1e-9


env_args = (env_kwargs, st.lists(actions, min_size=1, max_size=6), st.integers(0, 2**16))
test_env_steps_are_finite_or_refused = _settings(100)(given(*env_args)(_prop_env))
test_env_steps_are_finite_or_refused_slow = pytest.mark.slow(
    _settings(100, slow=True)(given(*env_args)(_prop_env)))


# ----------------------------------------------------------------------------- CLI
cli_number = st.one_of(st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e308", "1e-300",
                                        "abc", "1e8", "", "2.5", "True"]),
                       log_uniform(1e-3, 1e6).map(repr))
cli_argv = st.one_of(
    st.builds(lambda a, b, c, k: ["theory", "--omega-min", a, "--omega-max", b, "--points", c,
                                  "--kappa", k],
              cli_number, cli_number, st.sampled_from(["2", "5", "0", "-3", "1e8", "x"]),
              cli_number),
    st.builds(lambda w, m, b, r, n: ["critical", "--omega", w, "--model", m, "--beta", b,
                                     "--rtol", r, "--n-beads", n],
              cli_number, st.sampled_from(["linear", "continuum", "quantum"]), cli_number,
              cli_number, st.sampled_from(["1", "10", "60", "0", "2.5", "1000000000"])),
)


def _prop_cli(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse: a usage line and one error line
        rc = exc.code
        err = capsys.readouterr().err
        assert rc == 2 and err.splitlines()[-1].startswith("shakenv")
        return
    out, err = capsys.readouterr()
    assert isinstance(rc, int)
    if rc == 0:
        assert out.strip()
    else:
        assert "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith(("shakenv ", "omega = ")), err


@_settings(150)
@given(argv=cli_argv)
def test_command_line_never_raises(argv, capsys):
    _prop_cli(argv, capsys)


@pytest.mark.slow
@_settings(150, slow=True)
@given(argv=cli_argv)
def test_command_line_never_raises_slow(argv, capsys):
    _prop_cli(argv, capsys)
