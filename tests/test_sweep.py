"""Sweeps: spec validation, the store's exactly-once and resume guarantees, dask vs serial,
locking, and figures.

Oracles: the serial executor for the dask one (critical_froude is deterministic, so the
results must be bit-identical, not close); the spec's own point ids for the store's
completeness; the theory's omega_max for the w_max read off a continuum sweep. Most
sweeps use the continuum or linear model (~1 ms a point); the nonlinear ones use small
columns or few points so that the file runs in well under a minute and a half.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import textwrap
import time
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest

from analysis.sweep import (
    StoreLockedError,
    SweepSpec,
    load_results,
    point_id,
    run_sweep,
)
from analysis.sweep.store import store_lock
from shakenv_cli.commands.sweep import register as add_cmd_sweep
from tooling.sweep_figures import omega_max_from_sweep, sweep_figures

# fields of CriticalResult that a deterministic search reproduces exactly (not wall_time)
EXACT = ["gamma", "amplitude", "bracket_lo", "bracket_hi", "n_simulations", "simulated_time",
         "converged", "model", "error_bound", "search", "message", "status"]


def _rows(store: Path) -> list[tuple]:
    with closing(sqlite3.connect(store)) as con:
        return con.execute("select point_id, status, run_id from results").fetchall()


@pytest.fixture
def pd():
    """pandas (the `distributed` extra), which ``load_results`` needs."""
    return pytest.importorskip("pandas")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    add_cmd_sweep(sub)
    return p


# --------------------------------------------------------------------------- the spec
@pytest.mark.parametrize("kw, field", [
    ({"omega": [100.0, -5.0]}, r"omega\[1\] must be finite and > 0 rad/s"),
    ({"omega": [100.0, float("inf")]}, r"omega\[1\] must be a finite"),
    ({"omega": [100.0], "beta": [-1.0]}, r"beta\[0\] must be finite and >= 0 m²/s"),
    ({"omega": [100.0], "n_beads": [10, 2.5]}, r"n_beads\[1\] must be an integer >= 1"),
    ({"omega": [100.0], "n_beads": [0]}, r"n_beads\[0\] must be an integer >= 1"),
    ({"omega": [100.0], "kappa": [0.0]}, r"kappa\[0\] must be finite and > 0"),
    ({"omega": [100.0], "length": [-0.6]}, r"length\[0\] must be finite and > 0 m"),
    ({"omega": [100.0], "criterion": ["energy"]}, r"criterion\[0\] must be one of"),
    ({"omega": [100.0], "model": "exact"}, r"model must be one of"),
    ({"omega": [100.0], "search": "golden"}, r"search must be one of"),
    ({"omega": [100.0], "rtol": 1.5}, r"rtol must lie in \[1e-12, 1\)"),
    ({"omega": []}, r"omega is empty"),
    ({"omega": [100.0], "beta": []}, r"beta is empty"),
    ({"omega": [100.0, 100.0]}, r"omega repeats the value 100.0"),
    ({"omega": [100.0, 200.0], "beta": [1.0, 2.0, 3.0], "layout": "list"}, r"same length"),
    ({"omega": [100.0, 100.0], "layout": "list"}, r"repeats a point"),
    ({"omega": [100.0], "sim_options": {"period": 4}}, r"unknown simulation option"),
    ({"omega": [100.0], "layout": "zip"}, r"layout must be one of"),
    ({"omega": [100.0], "kappa": [1e308], "length": [1e-3]},
     r"the column n_beads=.*(not finite|static overlap)"),
    ({"omega": [100.0], "length": [1e-200]}, r"the column n_beads="),
])
def test_bad_spec_names_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        SweepSpec(**kw)


def test_bad_cli_grid_fails_before_the_store_is_touched(tmp_path):
    store = tmp_path / "s.sqlite"
    p = _parser()
    args = p.parse_args(["sweep", "--store", str(store), "--omega", "100", "-3",
                         "--model", "continuum", "--executor", "serial", "--no-progress"])
    with pytest.raises(ValueError, match=r"omega\[1\]"):
        args.func(args)
    assert list(tmp_path.iterdir()) == []  # no store, no lock file
    # an existing store is left byte-for-byte as it was
    ok = p.parse_args(["sweep", "--store", str(store), "--omega", "100", "--model",
                       "continuum", "--executor", "serial", "--no-progress"])
    assert ok.func(ok) == 0
    before = hashlib.sha256(store.read_bytes()).hexdigest()
    bad = p.parse_args(["sweep", "--store", str(store), "--omega", "100", "--beta", "-1",
                        "--model", "continuum", "--executor", "serial", "--no-progress"])
    with pytest.raises(ValueError, match=r"beta\[0\] must be finite and >= 0"):
        bad.func(bad)
    assert hashlib.sha256(store.read_bytes()).hexdigest() == before


def test_grid_and_list_enumeration_and_stable_ids():
    g = SweepSpec(omega=[50.0, 100.0, 150.0], beta=[10.0, 127.0], criterion=["geometric",
                                                                             "force"])
    assert len(g) == 3 * 2 * 2 == len(set(g.point_ids()))
    pts = g.points()
    assert {(p["omega"], p["beta"], p["criterion"]) for p in pts} == {
        (w, b, c) for w in (50.0, 100.0, 150.0) for b in (10.0, 127.0)
        for c in ("geometric", "force")}
    lst = SweepSpec(omega=[50.0, 100.0], beta=[10.0, 127.0], layout="list")
    assert [(p["omega"], p["beta"]) for p in lst.points()] == [(50.0, 10.0), (100.0, 127.0)]
    # the id depends only on the point's parameters: an int and the equal float agree,
    # the enumeration layout and order do not matter, any other option changes it
    a = SweepSpec(omega=[100], beta=[127])
    b = SweepSpec(omega=[200.0, 100.0], beta=[127.0], layout="list")
    assert a.point_ids()[0] == b.point_ids()[1]
    assert SweepSpec(omega=[100.0], rtol=2e-3).point_ids()[0] != a.point_ids()[0]
    # golden value: if the hashing changes, every existing store stops resuming; change it
    # only together with SCHEMA_VERSION
    assert point_id(a.points()[0]) == a.point_ids()[0] == "a6c90ef8d1b973ff"


def test_spec_files_and_round_trip(tmp_path):
    pytest.importorskip("yaml")
    yml = tmp_path / "s.yaml"
    yml.write_text(textwrap.dedent("""\
        omega: {start: 50, stop: 150, num: 3}
        beta: {start: 1, stop: 100, num: 3, spacing: log}
        n_beads: 20
        rtol: 1e-3        # YAML 1.1 reads this as a string; accepted as a number
        model: continuum
        sim_options: {periods: 6}
    """))
    s = SweepSpec.from_file(yml)
    assert s.omega == (50.0, 100.0, 150.0) and s.n_beads == (20,) and s.rtol == 1e-3
    np.testing.assert_allclose(s.beta, [1.0, 10.0, 100.0], rtol=1e-15)
    assert dict(s.sim_options) == {"periods": 6}
    js = tmp_path / "s.json"
    js.write_text(s.to_json())
    assert SweepSpec.from_file(js) == s and SweepSpec.from_json(s.to_json()) == s
    (tmp_path / "p.json").write_text(json.dumps(
        {"points": [{"omega": 80, "beta": 5}, {"omega": 90}], "model": "linear"}))
    p = SweepSpec.from_file(tmp_path / "p.json")
    assert [(q["omega"], q["beta"]) for q in p.points()] == [(80.0, 5.0), (90.0, 127.0)]
    (tmp_path / "bad.json").write_text(json.dumps({"omega": [1.0], "omgea": [2.0]}))
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['omgea'\]"):
        SweepSpec.from_file(tmp_path / "bad.json")


# --------------------------------------------------------------------------- the store
def test_store_opens_with_pandas_and_resume_skips(tmp_path, pd):
    store = tmp_path / "s.sqlite"
    spec = SweepSpec(omega=np.linspace(50, 300, 6), beta=[10.0, 127.0], model="continuum")
    s1 = run_sweep(spec, store, executor="serial", progress=False)
    assert (s1.n_computed, s1.n_skipped, s1.n_ok, s1.n_error) == (12, 0, 12, 0)
    with closing(sqlite3.connect(store)) as con:  # the README recipe
        df = pd.read_sql("select * from results", con)
    assert len(df) == 12 and set(df.point_id) == set(spec.point_ids())
    for col in ("omega", "beta", "n_beads", "kappa", "length", "criterion", "gamma",
                "amplitude", "bracket_lo", "bracket_hi", "n_simulations", "simulated_time",
                "wall_time", "converged", "model", "error_bound", "search", "message",
                "status", "error", "version", "finished_at", "task_wall_time"):
        assert col in df.columns, col
    assert (df.status == "ok").all() and (df.version == __import__("shakenv").__version__).all()
    assert df.gamma.dtype == np.float64 and df.n_beads.dtype == np.int64
    # resume: nothing to do; a larger spec computes only its new points
    s2 = run_sweep(spec, store, executor="serial", progress=False)
    assert (s2.n_computed, s2.n_skipped) == (0, 12)
    bigger = SweepSpec(omega=np.linspace(50, 300, 6).tolist() + [350.0], beta=[10.0, 127.0],
                       model="continuum")
    s3 = run_sweep(bigger, store, executor="serial", progress=False)
    assert (s3.n_computed, s3.n_skipped) == (2, 12)
    assert len(load_results(store)) == 14
    assert SweepSpec.from_store(store) == bigger
    with closing(sqlite3.connect(store)) as con:
        runs = pd.read_sql("select state from runs", con)
    assert list(runs.state) == ["completed"] * 3


def test_failing_points_are_recorded_not_dropped_and_not_retried(tmp_path, pd):
    store = tmp_path / "s.sqlite"
    # max_bead_steps below one period's cost: simulate refuses (ValueError inside the search)
    refuse = SweepSpec(omega=[100.0, 150.0], n_beads=[5], sim_options={"max_bead_steps": 10})
    # max_gamma below the onset (~0.75 at 50 rad/s): the search gives up, converged=False
    give_up = SweepSpec(omega=[50.0], n_beads=[5], max_gamma=0.1)
    s = run_sweep(refuse, store, executor="serial", progress=False)
    assert (s.n_computed, s.n_error) == (2, 2)
    s = run_sweep(give_up, store, executor="serial", progress=False)
    assert (s.n_computed, s.n_error) == (1, 1)
    df = load_results(store).set_index("point_id")
    for pid in refuse.point_ids():
        r = df.loc[pid]
        assert r.status == "error" and r.error.startswith("ValueError:")
        assert "max_bead_steps" in r.error and np.isnan(r.gamma)
    r = df.loc[give_up.point_ids()[0]]
    assert r.status == "error" and r.converged == 0 and "no separation" in r.error
    assert r.gamma == 0.1  # the result fields are kept: Gamma_c > max_gamma
    # an error row counts as done ...
    assert run_sweep(refuse, store, executor="serial", progress=False).n_computed == 0
    # ... unless asked to retry, once per call
    s = run_sweep(refuse, store, executor="serial", progress=False, retry_errors=True)
    assert (s.n_computed, s.n_error) == (2, 2)
    df = load_results(store).set_index("point_id")
    assert list(df.loc[list(refuse.point_ids()), "attempts"]) == [2, 2]
    assert len(df) == 3


def test_concurrent_writer_is_refused(tmp_path):
    store = tmp_path / "s.sqlite"
    spec = SweepSpec(omega=[100.0], model="continuum")
    owner = {"pid": 4242, "host": "elsewhere", "run_id": "r0", "started_at": "t0"}
    with store_lock(store, owner):
        with pytest.raises(StoreLockedError, match=r"pid 4242 on host elsewhere"):
            run_sweep(spec, store, executor="serial", progress=False)
    assert not store.exists()  # refused before the store was opened
    assert run_sweep(spec, store, executor="serial", progress=False).n_computed == 1


# --------------------------------------------------------------------------- executors
def test_dask_two_workers_equals_serial(tmp_path, pd):
    pytest.importorskip("distributed")
    # nonlinear searches on a 6-bead column (~10 ms each): real time integration, so the
    # workers run the numba kernels; the computation is deterministic, so equality is exact
    spec = SweepSpec(omega=[60.0, 120.0, 180.0, 240.0], beta=[30.0, 127.0], n_beads=[6],
                     model="nonlinear")
    a = run_sweep(spec, tmp_path / "serial.sqlite", executor="serial", progress=False)
    b = run_sweep(spec, tmp_path / "dask.sqlite", executor="dask", n_workers=2,
                  progress=False)
    assert a.executor == "serial" and b.executor == "dask" and b.dashboard_link
    ra = load_results(tmp_path / "serial.sqlite").set_index("point_id").sort_index()
    rb = load_results(tmp_path / "dask.sqlite").set_index("point_id").sort_index()
    assert list(ra.index) == sorted(spec.point_ids()) == list(rb.index)
    assert (ra.status == "ok").all()
    for c in EXACT:
        assert (ra[c] == rb[c]).all(), c
    # the work really was spread over two worker processes (not this one)
    workers = set(rb.worker)
    assert len(workers) == 2 and f"{socket.gethostname()}:{os.getpid()}" not in workers


_KILLED_SCRIPT = """
import sys
from analysis.sweep import SweepSpec, run_sweep
spec = SweepSpec.from_json(sys.argv[2])
run_sweep(spec, sys.argv[1], executor="serial", progress=False)
"""


def test_sigkill_then_resume_gives_every_point_exactly_once(tmp_path):
    store = tmp_path / "s.sqlite"
    # the paper's column, nonlinear: ~0.15 s a point, 16 points ~ 3 s: time to kill it
    spec = SweepSpec(omega=np.linspace(60, 300, 16), model="nonlinear")
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_SCRIPT, str(store), spec.to_json()])
    try:
        deadline = time.monotonic() + 60
        n = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if store.exists():
                try:
                    n = len(_rows(store))
                except sqlite3.OperationalError:  # tables not created yet
                    n = 0
                if n >= 3:
                    break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        assert n >= 3
        # while it runs, a second writer is refused and told who holds the store
        with pytest.raises(StoreLockedError, match=rf"pid {proc.pid} on host"):
            run_sweep(spec, store, executor="serial", progress=False)
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    before = _rows(store)
    assert 3 <= len(before) < len(spec)
    s = run_sweep(spec, store, executor="serial", progress=False)  # the lock died with it
    assert s.n_skipped == len(before) and s.n_computed == len(spec) - len(before)
    after = _rows(store)
    ids = [r[0] for r in after]
    assert len(ids) == len(set(ids)) == len(spec) and set(ids) == set(spec.point_ids())
    assert all(st == "ok" for _, st, _ in after)
    # the rows written before the kill were kept, not recomputed
    assert set(before) <= set(after)
    with closing(sqlite3.connect(store)) as con:
        states = [r[0] for r in con.execute("select state from runs order by rowid")]
    assert states == ["killed", "completed"]


# --------------------------------------------------------------------------- CLI, figures
def test_cli_runs_resumes_and_draws(tmp_path, pd):
    store, figs = tmp_path / "s.sqlite", tmp_path / "figs"
    p = _parser()
    args = p.parse_args(["sweep", "--store", str(store), "--omega-range", "20", "400", "39",
                         "--beta", "10", "30", "127", "1000", "--model", "continuum",
                         "--executor", "serial", "--no-progress", "--figures", str(figs)])
    assert args.func(args) == 0
    assert len(load_results(store)) == 39 * 4
    names = sorted(f.name for f in figs.iterdir())
    assert names == ["omega_max.pdf", "omega_max.png", "phase_diagram.pdf",
                     "phase_diagram.png"]
    for f in figs.iterdir():
        head = f.read_bytes()[:8]
        assert head.startswith(b"\x89PNG" if f.suffix == ".png" else b"%PDF")
        assert f.stat().st_size > 5000  # a drawn figure, not an empty canvas
    # --store alone resumes the store's latest spec: nothing left to do
    again = p.parse_args(["sweep", "--store", str(store), "--executor", "serial",
                          "--no-progress"])
    assert again.func(again) == 0
    with closing(sqlite3.connect(store)) as con:
        assert con.execute("select n_computed, n_skipped from runs order by rowid desc"
                           ).fetchone() == (0, 156)


def test_single_beta_figures(tmp_path):
    store = tmp_path / "s.sqlite"
    run_sweep(SweepSpec(omega=np.linspace(20, 300, 15), model="linear"), store,
              executor="serial", progress=False)
    out = sweep_figures(store, tmp_path / "f")
    assert len(out) == 4 and all(p.stat().st_size > 5000 for p in out)


def test_omega_max_from_a_continuum_sweep_matches_the_theory(tmp_path, pd):
    theory = pytest.importorskip("analysis.theory")
    from shakenv import Column

    # continuum model: the sweep samples R^{-1} itself, so the interpolated crossing must
    # lie in the grid cell that brackets the theory's root: |error| < one step (5 rad/s)
    step = 5.0
    w = np.arange(20.0, 1200.0 + step, step)
    store = tmp_path / "s.sqlite"
    betas = [10.0, 30.0, 127.0, 1000.0]
    run_sweep(SweepSpec(omega=w, beta=betas, model="continuum"), store, executor="serial",
              progress=False)
    df = load_results(store)
    for b in betas:
        d = df[df.beta == b].sort_values("omega")
        est, lower_bound = omega_max_from_sweep(d.omega.to_numpy(), d.gamma.to_numpy())
        exact = theory.omega_max(Column(beta=b))
        assert not lower_bound and abs(est - exact) < step, (b, est, exact)


def test_without_dask_auto_runs_serially(tmp_path, monkeypatch):
    import analysis.sweep.executors as executors

    monkeypatch.setattr(executors, "_have_dask", lambda: False)
    spec = SweepSpec(omega=[100.0], n_beads=[5], model="nonlinear")
    assert run_sweep(spec, tmp_path / "s.sqlite", progress=False).executor == "serial"
    with pytest.raises(ImportError, match="needs dask.distributed"):
        run_sweep(spec, tmp_path / "t.sqlite", executor="dask", progress=False)
    assert not (tmp_path / "t.sqlite").exists()


def test_figures_of_several_groups_are_named_by_what_tells_them_apart(tmp_path):
    """Before: a store with both criteria gave phase_diagram_1 and _2, with no hint which
    was which."""
    store = tmp_path / "s.sqlite"
    run_sweep(SweepSpec(omega=np.linspace(20, 300, 8), model="continuum",
                        criterion=["geometric", "force"]), store, executor="serial",
              progress=False)
    names = sorted(p.name for p in sweep_figures(store, tmp_path / "f", formats=("png",)))
    assert names == ["omega_max_force.png", "omega_max_geometric.png",
                     "phase_diagram_force.png", "phase_diagram_geometric.png"]


def test_figures_draw_the_sweep_where_the_theory_refuses_its_beta(tmp_path):
    """Before: beta = 1e300 swept fine, then the figures failed on the theory's refusal of
    the curve's own beta grid (a beta of 3.3e299 the user never gave), exit 2; the theory
    curve is now left out where the theory has none."""
    from analysis.theory import omega_max
    from shakenv import Column

    with pytest.raises(ValueError, match="too large"):  # the refusal the figure meets
        omega_max(Column.paper().replace(beta=1e300 / 3.0))
    store = tmp_path / "s.sqlite"
    run_sweep(SweepSpec(omega=[100.0], beta=[1e300], model="continuum"), store,
              executor="serial", progress=False)
    out = sweep_figures(store, tmp_path / "f", formats=("png",))
    assert sorted(p.name for p in out) == ["omega_max.png", "phase_diagram.png"]
