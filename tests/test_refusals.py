"""Issue 13: input refused at construction, never NaN, one-line command-line errors, a
store that refuses what it does not own. The reported examples, with the reason for each
expectation beside it."""

from __future__ import annotations

import hashlib
import math
import os
import sqlite3
import sys
import time
from contextlib import closing

import numpy as np
import pytest

from analysis import theory
from analysis.critical import critical_froude
from analysis.sweep import StoreLockedError, SweepSpec, run_sweep
from analysis.sweep.store import store_lock
from shakenv import (
    BeadColumnEnv,
    Column,
    Drive,
    linear_inverse_response,
    linear_response,
    periodic_orbit,
    simulate,
)
from shakenv.column import ParameterTypeError
from shakenv.models.continuum import inverse_response as continuum_inverse_response
from shakenv.models.timedomain.simulate import simulate_batch, stability_limits
from shakenv_cli.main import main
from tooling.report import theory_grid_table


# ------------------------------------------------------------- 4. Column and Drive
@pytest.mark.parametrize("kw, bound", [
    (dict(kappa=1e300), r"kappa <= "),  # overflowed an eigenvalue solve (LinAlgError)
    (dict(kappa=1e-300), r"kappa >= "),  # ZeroDivisionError
    (dict(length=1e300), r"kappa >= "),  # OverflowError
    (dict(kappa=1.0), r"at most 0\.1"),  # accepted with a static overlap of 3.3 diameters
])
def test_meaningless_columns_are_refused_naming_parameter_and_bound(kw, bound):
    with pytest.raises(ValueError, match=r"kappa = .*length = .*static overlap") as info:
        Column(**kw)
    assert info.match(bound)


def test_static_overlap_bound_is_the_closed_form():
    """Xi_0 / (2 r) = (2 sqrt(2) g L / kappa)^{2/3} / 2, independent of N: the bound 0.1 puts
    the softest column of L = 0.6 m at kappa = 2 sqrt(2) g L / 0.2^{3/2} = 186.2 m²/s²."""
    k_min = 2 * math.sqrt(2) * 9.81 * 0.6 / 0.2**1.5
    for n in (1, 60, 5000):
        col = Column(n_beads=n, kappa=1.01 * k_min)
        frac = col.static_compressions[0] / (2 * col.radius)
        assert 0.098 < frac < 0.1  # (1/1.01)^{2/3} of the bound
        with pytest.raises(ValueError, match="static overlap"):
            Column(n_beads=n, kappa=0.99 * k_min)


def test_sizes_are_checked_before_allocating():
    """Before: Column(n_beads=10**9) allocated its arrays (a sweep was OOM-killed at 24 GB);
    simulate at N = 1e7 refused on its budget after 11 s and 2 GB."""
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"n_beads must be an integer >= 1 and <= 1000000"):
        Column(n_beads=10**9)
    big = Column(n_beads=1_000_000)  # the largest allowed: closed-form checks, no arrays
    assert "static_compressions" not in big.__dict__
    with pytest.raises(ValueError, match="max_bead_steps"):
        simulate(big, Drive.from_froude(0.3, 120.0))
    assert "static_compressions" not in big.__dict__  # refused before any O(N) work
    assert time.perf_counter() - t0 < 5.0  # a guard against allocating, not a benchmark


def test_sweep_sizes_are_checked_before_allocating():
    """Before: a sweep with n_beads 1e9 was killed by the out-of-memory killer at 24 GB."""
    with pytest.raises(ValueError, match=r"n_beads\[0\] must be an integer >= 1 and <= "):
        SweepSpec(omega=[100.0], n_beads=[10**9])
    with pytest.raises(ValueError, match="at most"):  # 1e4 x 1e3: 1e7 points, refused
        SweepSpec(omega=np.linspace(1.0, 500.0, 10_000), beta=np.linspace(0.0, 1e3, 1000))


@pytest.mark.parametrize("make, name", [
    (lambda: Drive.from_froude(0.3, 1e-300), "omega"),  # ZeroDivisionError before
    (lambda: Drive(1e300, 1e10), "amplitude"),  # A0 omega² overflows
    (lambda: Drive(1.0, 1e300), "omega"),  # omega² overflows
    (lambda: Drive(1e-3, 1e-320), "omega"),
])
def test_unrepresentable_drives_are_refused(make, name):
    with pytest.raises(ValueError, match=name):
        make()


@pytest.mark.parametrize("value", [True, False, "1", b"1", 1 + 0j, None, [1.0]])
def test_one_rule_for_numeric_arguments(value):
    """bool and str are refused everywhere (kappa="1" and kappa=True were accepted while
    periods=True was refused): ParameterTypeError, a TypeError that is also a ValueError."""
    for make in (lambda: Column(kappa=value), lambda: Drive(value, 10.0),
                 lambda: simulate(Column.paper(5), Drive(1e-6, 100.0), periods=value),
                 lambda: critical_froude(Column.paper(5), value),
                 lambda: BeadColumnEnv(budget=value)):
        with pytest.raises((TypeError, ValueError)) as info:
            make()
        if isinstance(value, bool | str | bytes | complex):
            assert isinstance(info.value, ParameterTypeError), info.value


def test_integral_floats_are_integers_everywhere():
    assert Column(n_beads=5.0).n_beads == 5
    res = simulate(Column.paper(5), Drive(1e-7, 100.0), periods=2.0)
    assert res.periods == 2 and type(res.periods) is int


@pytest.mark.parametrize("make, text", [
    (lambda: Column(kappa=np.float64(0.0)), "got 0.0"),
    (lambda: Column(n_beads=np.int64(0)), "got 0"),
    (lambda: Drive(np.float64(-1.0), 10.0), "got -1.0"),
    (lambda: simulate(Column.paper(5), Drive(1e-6, 100.0), dt=np.float64(-1.0)), "got -1.0"),
])
def test_messages_show_plain_numbers(make, text):
    with pytest.raises(ValueError) as info:
        make()
    assert text in str(info.value) and "np." not in str(info.value), str(info.value)


# ------------------------------------------------------------- 6. never NaN
OMEGAS = np.array([0.0, 1e-300, 1.0, 120.0, 1e6, 1e12, 1e17, 1e100, 1e300])


@pytest.mark.parametrize("beta", [0.0, 127.0, 1e5, 1e300])
def test_theory_and_linear_model_never_nan(beta):
    """Before: theory.inverse_response(paper, 1e300) was NaN (scipy's jve fails beyond
    |z| ~ 1e16); linear_inverse_response(Column(beta=1e300), [1e7]) NaN (w d overflowed).
    R^{-1} >= 0, exactly 1 at w = 0, may be inf far above the chain's modes (the response
    vanishes), never NaN, and no warning."""
    col = Column(beta=beta)
    # an invalid operation (what makes a NaN) raises; so does any warning
    with np.errstate(invalid="raise"), __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error")
        for f in (theory.inverse_response, theory.inverse_response_elastic,
                  lambda c, w: theory.taylor_inverse_response(c, w, 2),
                  lambda c, w: theory.taylor_inverse_response(c, w, 4),
                  continuum_inverse_response, linear_inverse_response):
            vals = np.asarray(f(col, OMEGAS))
            assert not np.any(np.isnan(vals)), (f, vals)
    for f in (theory.inverse_response, continuum_inverse_response):
        vals = np.asarray(f(col, OMEGAS))
        assert vals[0] == 1.0 and np.all(vals >= 0.0)  # exactly 1 (the series branch)
    vals = linear_inverse_response(col, OMEGAS)
    # w = 0: the column follows rigidly, W = 1 to the rounding of a tridiagonal solve
    assert abs(vals[0] - 1.0) <= 1e-12 and np.all(vals >= 0.0)


def test_continuum_asymptotic_branch_joins_scipy():
    """Where scipy's jve stops (|z| > ~1e16) Hankel's expansion takes over; at |z| = 1e8..1e14
    both are available and agree to the expansion's O(1/z) (plus the phase rounding of a
    real z: ~1e-4 in log at 1e12)."""
    from scipy.special import jve

    from shakenv.models.continuum import _log_abs_bessel_asymptotic

    for z in (1e8 + 1e8j, 1e9 + 3e8j, 3e10 + 1e10j):
        z = np.array([z])
        ref = np.log(np.abs(jve(-0.4, z))) + np.abs(z.imag)
        assert abs(_log_abs_bessel_asymptotic(z)[0] - ref[0]) <= 1e-7 * abs(ref[0])


def test_theory_table_prints_minus_infinity():
    """Before: -inf printed as "inf". The order-2 Taylor form is 1 - (2/5) T w², which
    overflows to -inf at w = 1e200 rad/s."""
    table = theory_grid_table(Column.paper(), [0.0, 1e200])
    assert "| -inf |" in table


def test_continuum_far_above_is_not_converged_nor_80_digits():
    """Before: `critical --model continuum --omega 1e6` printed Gamma with 80 digits, an
    error bound of 8.5e51 and converged=True."""
    res = critical_froude(Column.paper(), 1e6, model="continuum")
    assert res.gamma > 1e70 and not res.converged and "max_gamma" in res.message


# ------------------------------------------------------------- env
@pytest.mark.parametrize("kw, name", [
    (dict(gamma_range=(1e-300, 1e300)), "gamma_range"),  # float32 overflow, reward 690
    (dict(omega_range=(1e-300, 5.0)), "omega_range"),
    (dict(sim_options={"dt": -1}), "dt"),  # accepted before; every step then failed
    (dict(sim_options={"periods": 0}), "periods"),
    (dict(sim_options={"periods": True}), "periods"),
    (dict(sim_options={"margin_tol": 0.0}), "margin_tol"),
    (dict(sim_options={"record": 4}), "record"),
    (dict(column_distribution={"kappa": (1.0, 10.0)}), "static overlap"),
    (dict(budget=0), "budget"),
])
def test_env_arguments_are_checked_at_construction(kw, name):
    with pytest.raises(ValueError, match=name):
        BeadColumnEnv(**kw)


@pytest.mark.parametrize("action", [
    np.array([0.1 + 1j, 0.0]), np.array([True, False]), np.zeros((2, 1)), np.zeros((1, 2)),
    np.zeros(3), "ab", None, [[0.0], [0.0]],
])
def test_env_actions_are_not_cast(action):
    """Before: complex, bool and (2, 1) actions were silently cast."""
    env = BeadColumnEnv(model="linear", timing=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    # a refused action changes nothing: the next valid step is the episode's first
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["trials_left"] == env.budget - 1


def test_env_reports_convergence():
    env = BeadColumnEnv(timing=False)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-0.5, 0.2], dtype=np.float32))
    assert info["converged"] is True or info["converged"] is False
    assert "failure" not in info


# ------------------------------------------------------------- sweep specs
@pytest.mark.parametrize("opts, name", [({"dt": -1}, "dt"), ({"periods": 0}, "periods"),
                                        ({"transient": math.nan}, "transient"),
                                        ({"method": "rk4"}, "method")])
def test_sweep_spec_refuses_bad_sim_options_up_front(opts, name, tmp_path, capsys):
    """Before: accepted, every point became an error row and the command exited 0."""
    with pytest.raises(ValueError, match=rf"sim_options.*{name}"):
        SweepSpec(omega=[100.0], sim_options=opts)
    spec = tmp_path / "s.json"
    spec.write_text(__import__("json").dumps({"omega": [100.0], "sim_options": opts}))
    store = tmp_path / "s.sqlite"
    rc = main(["sweep", "--store", str(store), "--spec", str(spec), "--executor", "serial"])
    assert rc != 0 and not store.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shakenv sweep: error:") and name in err[0]


def test_spec_files_keep_yaml_numbers_but_the_api_refuses_strings():
    """YAML 1.1 reads 1e-3 as a string: the file layer converts it; SweepSpec itself follows
    the library's rule (no str where a number belongs)."""
    assert SweepSpec.from_dict({"omega": ["100"], "rtol": "1e-3"}).rtol == 1e-3
    with pytest.raises(ValueError, match=r"kappa\[0\]"):
        SweepSpec(omega=[100.0], kappa=["2.8e4"])
    with pytest.raises(ValueError, match=r"n_beads\[0\]"):
        SweepSpec(omega=[100.0], n_beads=[True])


# ------------------------------------------------------------- 7. the command line
def _run(argv, capsys):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture
def files(tmp_path):
    (tmp_path / "regular").write_text("x")
    (tmp_path / "bad.yml").write_text("omega: [100\n beta: :\n")
    (tmp_path / "bad.json").write_text('{"omega": [1,')
    (tmp_path / "hp.yml").write_text("a: [1\n")
    return tmp_path


CLI_MISTAKES = [
    (["figures", "--out", "{t}/regular/figs", "--only", "fig2"], "is a file"),
    (["bench", "work-precision", "--quick", "--out", "{t}/regular/b"], "is a file"),
    (["sweep", "--store", "{t}/regular/s.sqlite", "--omega", "100"], "is a file"),
    (["sweep", "--store", "{t}/s.sqlite", "--spec", "{t}/missing.yml"], "No such file"),
    (["sweep", "--store", "{t}/s.sqlite", "--spec", "{t}/bad.yml"], "not valid YAML"),
    (["sweep", "--store", "{t}/s.sqlite", "--spec", "{t}/bad.json"], "not valid JSON"),
    (["sweep", "--store", "{t}/regular", "--omega", "100", "--model", "continuum"],
     "not an SQLite database"),
    (["evaluate", "--agent", "random", "--env-kwargs", '{"bogus": 1}', "--out", "{t}/ev"],
     "unknown key"),
    (["evaluate", "--agent", "random", "--out", "{t}/regular/ev"], "is a file"),
    (["evaluate", "--agent", "nosuchagent", "--out", "{t}/ev2", "--no-figure"], "nosuchagent"),
    (["train", "--algo", "ppo", "--out", "{t}/tr", "--hyperparams", "{t}/missing.yml"],
     "No such file"),
    (["train", "--algo", "ppo", "--out", "{t}/tr", "--hyperparams", "{t}/hp.yml"],
     "not valid YAML"),
    (["train", "--algo", "ppo", "--out", "{t}/regular/tr"], "is a file"),
    (["train", "--algo", "ppo", "--out", "{t}/tr", "--env-kwargs", '{"bogus": 1}'],
     "unknown key"),
    (["theory", "--points", "100000000"], "--points"),  # ran for minutes before
    (["theory", "--kappa", "1"], "static overlap"),
    (["theory", "--omega-max", "nan"], "omega"),
    (["critical", "--beta", "1e17", "--n-beads", "10"], "validity range"),
    (["critical", "--n-beads", "2.5"], "invalid int"),  # argparse's own message
    (["demo", "--out", "{t}/regular/d", "--no-agents"], "is a file"),
]


@pytest.mark.parametrize("argv, text", CLI_MISTAKES, ids=lambda a: " ".join(a)[:40]
                         if isinstance(a, list) else None)
def test_user_mistakes_give_one_line_and_nonzero_exit(argv, text, files, capsys):
    argv = [a.replace("{t}", str(files)) for a in argv]
    try:
        rc, out, err = _run(argv, capsys)
    except SystemExit as exc:  # argparse: usage, then one error line
        rc, err = exc.code, capsys.readouterr().err
    assert rc != 0
    lines = err.strip().splitlines()
    assert "Traceback" not in err
    last = lines[-1]
    assert last.startswith("shakenv") and "error:" in last and text in last, err
    if not err.startswith("usage:"):  # ours (argparse prints its usage, then one line)
        assert len(lines) == 1, err
    assert "\r" not in err  # no progress-bar fragment on the error line


# ------------------------------------------------------------- 8. the store
def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("content", [b"", b"not a database at all", b"SQLite format 3\x00" +
                                     b"\x00" * 200, "foreign"])
def test_store_refuses_empty_corrupt_or_foreign_files_unmodified(content, tmp_path):
    """Before: a foreign database got tables added and was switched to WAL before the
    error. Now refused with a message, byte for byte unmodified, no -wal/-shm beside it."""
    store = tmp_path / "s.sqlite"
    if content == "foreign":
        with closing(sqlite3.connect(store)) as con:
            con.execute("create table people (name text)")
            con.execute("insert into people values ('ada')")
            con.commit()
    else:
        store.write_bytes(content)
    before = _digest(store)
    spec = SweepSpec(omega=[100.0], model="continuum")
    with pytest.raises(ValueError, match=r"store .*(empty|not an SQLite|not a sweep store|"
                                         r"corrupt)"):
        run_sweep(spec, store, executor="serial", progress=False)
    assert _digest(store) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.sqlite"]


def test_lock_is_taken_on_the_resolved_path(tmp_path):
    """Before: a symlink to a running store got a second writer (3 points computed twice,
    the live run marked killed)."""
    real = tmp_path / "real.sqlite"
    spec = SweepSpec(omega=[100.0, 200.0], model="continuum")
    run_sweep(spec, real, executor="serial", progress=False)
    link = tmp_path / "link.sqlite"
    os.symlink(real, link)
    owner = {"pid": 4242, "host": "elsewhere", "run_id": "x", "started_at": "now"}
    with store_lock(real.resolve(), owner):
        with pytest.raises(StoreLockedError, match="pid 4242"):
            run_sweep(spec, link, executor="serial", progress=False)
    s = run_sweep(SweepSpec(omega=[100.0, 200.0, 300.0], model="continuum"), link,
                  executor="serial", progress=False)
    assert (s.n_skipped, s.n_computed) == (2, 1)  # the symlink resumes the same store


# ------------------------------------------------------------- 10. progress bars
def test_progress_bars_only_on_a_terminal_and_one_per_job(monkeypatch):
    from analysis import progress

    monkeypatch.delenv("SHAKENV_PROGRESS", raising=False)
    assert not progress.progress_enabled()  # pytest's stderr is not a terminal
    monkeypatch.setenv("SHAKENV_PROGRESS", "1")
    outer = progress.progress_bar(total=2, desc="job")
    assert not outer.disable
    inner = progress.progress_bar(range(3), desc="inner")
    assert inner.disable  # one bar per job: inner loops stay quiet
    list(inner)
    outer.close()
    again = progress.progress_bar(total=1)
    assert not again.disable
    again.close()
    monkeypatch.setenv("SHAKENV_PROGRESS", "0")
    assert progress.progress_bar(total=1).disable


def test_a_failing_job_leaves_no_bar_on_the_error_line(monkeypatch, capsys):
    """An error inside a job with an open bar: the bar is closed before the message."""
    from analysis import progress

    monkeypatch.setenv("SHAKENV_PROGRESS", "1")
    bar = progress.progress_bar(total=10, desc="job")
    bar.update(3)
    from shakenv_cli.main import _error_line

    _error_line("test", "boom")
    err = capsys.readouterr().err
    assert err.endswith("shakenv test: error: boom\n")
    assert err.splitlines()[-1] == "shakenv test: error: boom"
    assert not progress._open
    assert sys.stderr is not None


# ------------------------------------------------------------- 11. a new user's audit
# Found by a fresh-eyes audit of the public API (2026-12-22); each test failed before.
PAPER = Column.paper()


def test_the_up_and_down_sweep_drives_at_the_columns_own_gravity():
    """Before: sweep_up_down built its drives with g = 9.81 whatever column.gravity, so
    at g = 4.905 m/s² it drove twice the Froude number it was asked for. Oracle: the
    periodic onset of this column (N = 2, 50 rad/s) is Gamma_c = 0.82 in its own g;
    drives at 0.5 and 0.6 hold (they separated before: 1.0 and 1.2 in the column's g)."""
    from analysis.folds import sweep_up_down

    col = Column(n_beads=2, gravity=4.905)
    onset = critical_froude(col, 50.0, criterion="force", model="periodic")
    assert onset.converged and 0.7 < onset.gamma < 0.9
    hs = sweep_up_down(col, 50.0, [0.5, 0.6])
    assert not hs.separated_up.any() and not hs.separated_down.any()


def test_model_options_are_checked_when_the_env_is_made():
    """Before: harmonics=0 reached the periodic model only at the first trial, and every
    trial then failed with a penalty instead of an error at gym.make."""
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"harmonics must be 'auto' or an integer in \[4, "):
        gym.make("shakenv/BeadColumn-v0", model="periodic", model_options={"harmonics": 0})
    with pytest.raises(ValueError, match=r"rtol must lie in \[1e-12, 1\), got 0"):
        gym.make("shakenv/BeadColumn-v0", model="periodic", model_options={"rtol": 0})


def test_the_critical_curve_checks_what_critical_froude_checks():
    """Before: critical_curve took max_gamma=-1, search="foo", a misspelt keyword and a
    2-d omegas without a word, reported a bad rtol as margin_tol, and called an onset
    beyond max_gamma converged where critical_froude does not."""
    from analysis.critical import critical_curve

    kw = dict(model="periodic", criterion="force", progress=False)
    for bad, match in [(dict(max_gamma=-1), "max_gamma must be"),
                       (dict(search="foo"), "search must be one of"),
                       (dict(check_discretisation="no"), "check_discretisation must be"),
                       (dict(rtol=-1), r"rtol must lie in \[1e-12, 1\)"),
                       (dict(rtol=math.nan), r"rtol must lie in \[1e-12, 1\)"),
                       (dict(rtol=1e-20), r"rtol must lie in \[1e-12, 1\)")]:
        with pytest.raises(ValueError, match=match):
            critical_curve(PAPER, [120.0], **kw, **bad)
    with pytest.raises(TypeError, match="unknown keyword argument.*maxgamma"):
        critical_curve(PAPER, [120.0], maxgamma=0.1, **kw)
    with pytest.raises(ValueError, match="omegas must be a 1-d sequence"):
        critical_curve(PAPER, [[100.0, 120.0]], model="linear", progress=False)
    # the paper's force onset at 120 rad/s is 0.3127: beyond max_gamma = 0.1 both say so
    one = critical_froude(PAPER, 120.0, max_gamma=0.1, **{k: kw[k] for k in kw
                                                          if k != "progress"})
    curve = critical_curve(PAPER, [120.0], max_gamma=0.1, **kw)[0]
    assert not one.converged and not curve.converged
    assert "beyond max_gamma" in curve.message


def test_a_given_bracket_without_a_sign_change_has_no_gamma():
    """Before: gamma = max_gamma (20) for a bracket (0.1, 0.2) below the onset (0.315),
    a number outside the bracket that read like an answer; the linear search's give-up
    (nothing separates up to max_gamma) keeps max_gamma, a lower bound."""
    res = critical_froude(PAPER, 120.0, bracket=(0.1, 0.2), model="timedomain",
                          check_discretisation=False)
    assert not res.converged and math.isnan(res.gamma) and "holds no sign change" in res.message
    with pytest.raises(ValueError, match=r"got \(0\.5, 0\.1\)"):
        critical_froude(PAPER, 120.0, bracket=(0.5, 0.1), model="timedomain")


def test_a_start_state_with_beads_through_each_other_is_refused():
    """Before: bead 1 placed 5 cm into the table (5 diameters) ran, with a warning, to a
    margin that looked like a result."""
    w = np.r_[0.0, -0.05 * np.ones(60)]
    with pytest.raises(ValueError, match=r"state: bead 1 overlaps the table by 0\.05"):
        simulate(PAPER, Drive.from_froude(0.3, 120.0), state=(w, np.zeros(61)))
    # a state within a diameter runs (the static column itself: w = 0)
    res = simulate(PAPER, Drive.from_froude(0.3, 120.0), state=(np.zeros(61), np.zeros(61)))
    assert res.converged and not res.separated


@pytest.mark.parametrize("call, match", [
    (lambda: theory.resonances(PAPER, 10**9), r"count must be an integer in \[1, 100000\]"),
    (lambda: stability_limits("col"), "column must be a shakenv.Column, got str"),
    (lambda: simulate_batch(PAPER, Drive.from_froude(0.3, 120.0)),
     "drives must be a sequence of shakenv.Drive"),
    (lambda: periodic_orbit(None, Drive.from_froude(0.3, 120.0)),
     "column must be a shakenv.Column, got NoneType"),
    (lambda: periodic_orbit(PAPER, Drive.from_froude(0.3, 120.0), stability="yes"),
     "stability must be True or False, got 'yes'"),
    (lambda: linear_response(PAPER, 120.0, full="yes"), "full must be True or False"),
])
def test_more_bad_arguments_name_the_parameter(call, match):
    """Before: a 119 GiB allocation, raw AttributeError / TypeError from inside, and
    truthy strings taken as True."""
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_env_flags_are_booleans():
    import gymnasium as gym

    with pytest.raises(ParameterTypeError, match="timing must be True or False"):
        gym.make("shakenv/BeadColumn-v0", timing="yes")


def test_a_sweep_of_a_model_that_cannot_answer_its_criterion_fails_at_once(tmp_path, capsys):
    """Before: `shakenv sweep --model periodic` (geometric criterion by default) started a
    dask cluster, exited 0 and left the reason only in the store's error rows."""
    rc = main(["sweep", "--store", str(tmp_path / "s.db"), "--omega", "120", "--model",
               "periodic"])
    assert rc == 2
    assert "answers the force criterion only" in capsys.readouterr().err
    assert not (tmp_path / "s.db").exists()
    with pytest.raises(ValueError, match="answers the force criterion only"):
        SweepSpec(omega=[120.0], model="periodic")
    assert SweepSpec(omega=[120.0], model="periodic", criterion=["force"]).model == "periodic"


def test_the_critical_command_offers_every_model(capsys):
    """Before: `shakenv critical --model` offered nonlinear, linear, continuum and auto
    only; the periodic model answers the force criterion from the command line now."""
    rc = main(["critical", "--model", "periodic", "--criterion", "force", "--omega", "120"])
    row = capsys.readouterr().out.splitlines()[-1].split("|")
    assert rc == 0 and row[4].strip() == "periodic" and row[6].strip() == "yes"
    # the command's rtol is 1e-3; the oracle the same model at rtol 1e-8 (0.3127344)
    ref = critical_froude(PAPER, 120.0, criterion="force", model="periodic", rtol=1e-8)
    assert float(row[2]) == pytest.approx(ref.gamma, rel=1e-3)


# ------------------------------------------------------------- 12. a second audit
# env, agents, training, testing helpers (2026-12-22); each test failed before.
def test_the_vector_env_and_reset_name_bad_arguments():
    """Before: a bare KeyError 'FOO', "'float' object is not iterable", and a dict
    update error for options="column"."""
    from shakenv.env.vector import BeadColumnVectorEnv

    with pytest.raises(ValueError, match="autoreset_mode must be one of 'NextStep'"):
        BeadColumnVectorEnv(2, autoreset_mode="foo", model="linear")
    venv = BeadColumnVectorEnv(3, model="linear")
    for bad in (1.5, True, "a", [0, -1, 2]):
        with pytest.raises(ValueError, match="seed must be None, an integer >= 0"):
            venv.reset(seed=bad)
    venv.reset(seed=[1, None, 2])  # still accepted
    with pytest.raises(ValueError, match="options must be a dict"):
        BeadColumnEnv(model="linear").reset(options="column")


def test_hyperparameters_out_of_range_fail_in_one_line(tmp_path):
    """Before: gamma = 2 trained without a word, batch_size = 0 ended in SB3's assert."""
    from agents.sb3.hyperparams import load_hyperparams

    for text, match in [("gamma: 2.0", r"gamma must lie in \(0, 1\]"),
                        ("batch_size: 0", r"batch_size must lie in \[2, inf\)"),
                        ("n_envs: 0", r"n_envs must lie in \[1, inf\)")]:
        path = tmp_path / "hp.yml"
        path.write_text(f"shakenv/BeadColumn-v0:\n  {text}\n")
        with pytest.raises(ValueError, match=match):
            load_hyperparams("ppo", path)
    for name in ("ppo", "ppo_fast", "ppo_tuned", "rppo", "sac"):  # the shipped files pass
        algo = "rppo" if name == "rppo" else ("sac" if name == "sac" else "ppo")
        load_hyperparams(algo, f"agents/hyperparams/{name}.yml")


def test_the_testing_helpers_refuse_impossible_input():
    """Before: a negative best passed with below_rtol = 2, a NaN best read as "no
    separating drive", and onset_minimum of the periodic model under the geometric
    criterion said it converged nowhere."""
    from shakenv.testing import assert_agent_near_minimum, onset_minimum

    for best, kw in [(-0.3, dict(below_rtol=2)), (0.0, dict(below_rtol=1.0))]:
        with pytest.raises(ValueError, match="below_rtol must lie in"):
            assert_agent_near_minimum(best, 0.3, **kw)
    for best in (-0.3, math.nan, 0.0):
        with pytest.raises(ValueError, match="best must be a Gamma > 0, or inf"):
            assert_agent_near_minimum(best, 0.3)
    with pytest.raises(AssertionError, match="found no separating drive"):
        assert_agent_near_minimum(math.inf, 0.3)
    with pytest.raises(ValueError, match="answers the force criterion only"):
        onset_minimum(PAPER, model="periodic", criterion="geometric")


def test_a_curve_margin_is_not_compared_as_a_force_without_saying_so():
    """The curve model's margin is 1 - Gamma / Gamma_c: the failure note says so (before:
    "margins are in units of g")."""
    from shakenv.testing import assert_margin_close

    drive = Drive.from_froude(0.2, 120.0)
    with pytest.raises(AssertionError, match=r"1 - Gamma / Gamma_c\(w0\) \(margin_kind "
                                             r"'onset'\), not a force"):
        assert_margin_close(5.0, PAPER, drive, model="curve")


def test_a_sweep_error_row_says_not_converged_once(monkeypatch):
    """Before: a search whose message begins "not converged: ..." (the time-domain
    search's own) was stored as "not converged: not converged: ..."."""
    from dataclasses import replace

    from analysis.sweep import point

    spec = SweepSpec(omega=[100.0], n_beads=[5], model="continuum")
    params = spec.points()[0]
    real = point.critical_froude

    def unconverged(*args, **kw):
        return replace(real(*args, **kw), converged=False,
                       message="not converged: bracket width 0.1 >= rtol 0.001")

    monkeypatch.setattr(point, "critical_froude", unconverged)
    row = point.compute_point(dict(params))
    assert row["error"] == "not converged: bracket width 0.1 >= rtol 0.001"
    monkeypatch.setattr(point, "critical_froude", lambda *a, **k: replace(
        real(*a, **k), converged=False, message="no separation up to Gamma = 20"))
    assert point.compute_point(dict(params))["error"] == (
        "not converged: no separation up to Gamma = 20")


# ------------------------------------------------------------- 13. a third audit (fit, sweep)
def test_the_periodic_model_refuses_frequencies_whose_amplitude_scale_underflows():
    """Before: onset_orbit at 1e300 rad/s raised a raw OverflowError (omega**2) and, where
    the linear response underflowed to 0, a ZeroDivisionError; the fit showed the
    traceback. Now a ValueError names omega and the range; at the range's end the search
    runs and answers NaN, not converged, without numpy warnings."""
    import warnings

    from shakenv.models import get_model
    from shakenv.models.periodic.orbit import highest_supported_omega, onset_orbit

    top = highest_supported_omega(PAPER)
    assert top == pytest.approx(math.sqrt(PAPER.gravity / 1e-290))
    with pytest.raises(ValueError, match=r"omega = 1e\+300 rad/s is above the periodic "
                                         r"model's range"):
        onset_orbit(PAPER, 1e300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        on = onset_orbit(PAPER, top, stability=False)
    assert math.isnan(on.gamma) and not on.converged
    assert "above the periodic model's range" in get_model("periodic").supports(
        PAPER, 1e300, "force")


def test_fit_refuses_rows_above_the_periodic_range_and_tiny_sigma():
    from analysis.inverse import check_data, fit_material

    with pytest.raises(ValueError, match=r"row 3 \(omega = 3e\+300 rad/s\): above the "
                                         r"periodic model's range"):
        fit_material(PAPER, [1e300, 2e300, 3e300], [0.5, 0.5, 0.5])
    # sigma = 1e-300 overflowed the weighted residuals (scipy: "array must not contain
    # infs or NaNs"); it is below any model's precision
    with pytest.raises(ValueError, match=r"row 1 \(omega = 50 rad/s\): sigma = 1e-300 is "
                                         r"below 1e-12 x gamma_c"):
        check_data([50.0, 70.0, 90.0], [0.76, 0.74, 0.51], [1e-300] * 3)


def test_a_fit_the_data_do_not_inform_is_not_converged():
    """Before: onsets at 1e-300 rad/s (or a sigma of 1e300) leave chi2 flat in kappa and
    beta: the covariance is infinite, the Gauss-Newton step test passed trivially, and
    the start came back as a converged fit (exit 0)."""
    from analysis.inverse import fit_material

    for om, sg in (([1e-300, 2e-300, 3e-300], None), ([50.0, 70.0, 90.0], 1e300)):
        fit = fit_material(PAPER, om, [0.76, 0.74, 0.51], sigma=sg, model="continuum",
                           warn=False)
        assert not fit.converged
        assert "covariance is singular" in fit.message
        assert not math.isfinite(fit.kappa_stderr)


def test_a_profile_that_keeps_finding_lower_minima_gives_an_unconverged_fit():
    """Before: when the profile found a lower chi2 on its last allowed restart, the
    intervals of the parameters it had not reached were zipped short: "zip() argument 2
    is shorter than argument 1". Oracle of the path: the message of the exhausted
    restarts."""
    from analysis.inverse import MAX_RESTARTS, fit_material

    fit = fit_material(PAPER, [1e5, 2e5, 3e5], [0.5, 0.5, 0.5], model="continuum",
                       warn=False)
    assert not fit.converged
    assert f"after {MAX_RESTARTS} restarts" in fit.message
    assert set(fit.intervals) == {"kappa", "beta"}


def test_fit_json_is_strict_json_where_a_fit_has_infinite_entries(tmp_path, capsys):
    """Before: the covariance was written as Infinity (not JSON: jq and JavaScript refuse
    it) and an interval open at the search bound as [0.0, null]."""
    import json

    data = tmp_path / "t.csv"
    data.write_text("omega,gamma_c\n1e-300,0.5\n2e-300,0.5\n3e-300,0.5\n")
    rc, _, _ = _run(["fit", data, "--n-beads", 60, "--length", 0.6, "--model", "continuum",
                     "--out", tmp_path / "o"], capsys)
    assert rc == 1  # not converged (the test above)

    def strict(name):
        raise ValueError(f"non-JSON constant {name}")

    d = json.loads((tmp_path / "o" / "fit.json").read_text(), parse_constant=strict)
    assert d["covariance"] == [[None, None], [None, None]]
    assert d["intervals"] == {"kappa": [None, None], "beta": [None, None]}
    assert d["converged"] is False


def test_a_sweep_spec_refuses_what_every_point_would_refuse():
    """Before: rtol 1e-13 and omega 1e300 or 1e-300 passed the spec, and every point of
    the sweep became an error row (exit 0)."""
    with pytest.raises(ValueError, match=r"sweep spec: rtol must lie in \[1e-12, 1\)"):
        SweepSpec(omega=[100.0], model="continuum", rtol=1e-13)
    for w in (1e300, 1e-300):
        with pytest.raises(ValueError, match=r"sweep spec: omega = .* is not a "
                                             r"representable amplitude scale"):
            SweepSpec(omega=[w], model="continuum")


def test_an_output_folder_that_refuses_writes_is_refused_before_the_work(tmp_path,
                                                                        monkeypatch):
    """Before: os.access says yes to root everywhere, and knows nothing of read-only or
    pseudo file systems, so `shakenv fit ... --out /proc/x` ran the whole fit and failed
    only when writing. A read-only file system is simulated here (the folder exists and
    os.access allows it; creating a file in it fails with EROFS), so the test runs on any
    platform and as any user."""
    import errno
    import tempfile

    from shakenv_cli.common import check_output_dir

    out = tmp_path / "ro"
    out.mkdir()
    assert os.access(out, os.W_OK | os.X_OK)  # the old check passed this folder

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "NamedTemporaryFile", read_only)
    with pytest.raises(ValueError, match=r"--out .*ro: cannot write there \(Read-only "
                                         r"file system\)"):
        check_output_dir(out)


def test_fit_names_the_file_and_line_where_the_model_refuses_a_row(tmp_path, capsys):
    """Before: the CLI checked the rows with the file's labels, but fit_material's own
    refusals (the periodic model's range, "no onset at row 2") said only "row 3"."""
    data = tmp_path / "h.csv"
    data.write_text("omega,gamma_c\n50,0.76\n70,0.74\n3e300,0.5\n")
    rc, _, err = _run(["fit", data, "--n-beads", 60, "--length", 0.6], capsys)
    assert rc == 2
    assert "h.csv row 3 (line 4) (omega = 3e+300 rad/s): above the periodic model's range" \
        in err


def test_a_sweep_whose_every_point_failed_exits_1(tmp_path, capsys, monkeypatch):
    """Before: a sweep whose points all failed printed "(0 ok, 1 error)" and exited 0,
    like a good one; a resumed sweep with nothing left said "by dask in 0.0 s"."""
    from dataclasses import replace

    from analysis.sweep import point

    real = point.critical_froude
    monkeypatch.setattr(point, "critical_froude", lambda *a, **k: replace(
        real(*a, **k), converged=False, message="no separation up to Gamma = 20"))
    argv = ["sweep", "--store", tmp_path / "s.sqlite", "--omega", 100, "--model",
            "continuum", "--executor", "serial", "--no-progress"]
    rc, out, err = _run(argv, capsys)
    assert rc == 1 and "(0 ok, 1 error)" in out and "every computed point failed" in err
    monkeypatch.setattr(point, "critical_froude", real)
    rc, out, _ = _run(argv, capsys)  # resumed: the error row is kept, nothing to compute
    assert rc == 0 and "nothing left to compute" in out


def test_a_fit_with_as_many_points_as_parameters_says_chi2_tests_nothing():
    from analysis.inverse import fit_material

    fit = fit_material(PAPER, [50.0, 150.0], [0.76, 0.54], sigma=0.01, model="continuum",
                       warn=False)
    assert fit.dof == 0 and "dof = 0" in fit.message
