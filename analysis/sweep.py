"""Resumable parameter sweeps of the critical drive, on dask.distributed or serially.

A sweep evaluates :func:`analysis.critical.critical_froude` at every point of a
:class:`SweepSpec`: a cartesian grid (or an explicit list) over the drive frequency
``omega`` (rad/s), the column's ``beta`` (m²/s), ``n_beads``, ``kappa`` (m²/s²),
``length`` (m) and the separation ``criterion``, with fixed search options (``rtol``,
``model``, ``search``, ``max_gamma``, ``sim_options``) and ``gravity`` (m/s²). The whole
spec is validated when it is built, before any store is touched or any work starts.

Every point has a stable id, the first 16 hex digits of the SHA-256 of its parameters
(canonical JSON, floats written exactly), so a point keeps its id across runs, specs and
machines: resuming skips exactly the points already in the store, and two specs that
share points share their results.

Store format
------------
One SQLite file (``--store sweep.sqlite``; WAL journal), written only by the driver
process, one committed transaction per finished point. Tables:

``results``
    One row per point, primary key ``point_id``. Columns:

    * parameters: ``omega`` (rad/s), ``beta`` (m²/s), ``n_beads``, ``kappa`` (m²/s²),
      ``length`` (m), ``gravity`` (m/s²), ``criterion``, ``rtol``, ``requested_model``,
      ``requested_search``, ``max_gamma``, ``sim_options`` (JSON text);
    * the :class:`~analysis.critical.CriticalResult` fields: ``gamma``, ``amplitude`` (m),
      ``bracket_lo``, ``bracket_hi`` (m), ``n_simulations``, ``simulated_time`` (s),
      ``wall_time`` (s, of the search), ``converged`` (0/1), ``model`` (the model that
      answered), ``error_bound``, ``search``, ``message`` (NULL where the search raised);
    * bookkeeping: ``status`` ("ok" | "error"), ``error`` (the exception, or why the search
      did not converge; NULL when ok), ``attempts``, ``version`` (``shakenv.__version__`` of
      the process that computed it), ``finished_at`` (UTC, ISO 8601), ``task_wall_time``
      (s, the whole task on the worker), ``worker`` (host:pid), ``run_id``.

    A point whose search did not converge keeps its result fields and has status "error".
``runs``
    One row per :func:`run_sweep` call: ``run_id``, ``state`` (running, completed,
    interrupted, killed), ``started_at``, ``finished_at``, ``pid``, ``host``, ``executor``,
    ``scheduler``, ``version``, ``spec`` (the spec as JSON, :meth:`SweepSpec.from_json`),
    the counts and the wall time.
``meta``
    ``key``, ``value``: the schema version.

Open it with pandas (or :func:`load_results`)::

    import sqlite3
    import pandas as pd

    df = pd.read_sql("select * from results", sqlite3.connect("sweep.sqlite"))
    ok = df[df.status == "ok"]
    table = ok.pivot_table(index="beta", columns="omega", values="gamma")

Resume, exactly once, locking
-----------------------------
A row is committed as soon as its point finishes, so killing a sweep (even SIGKILL) loses
at most the points in flight; running the same spec on the same store again computes only
the points without a row. The primary key makes a second row for a point impossible. An
"error" row counts as done: it is not retried unless ``retry_errors=True``, which re-runs
each error row once per call (``attempts`` counts them). While a sweep writes a store it
holds an exclusive ``flock`` on ``<store>.lock``, which also names the owner (pid, host,
start); a second sweep on the same store is refused with :class:`StoreLockedError`
naming that owner. The kernel drops the lock when its process dies, so a killed sweep
leaves no stale lock. (flock is reliable on local disks; on a network file system run one
sweep per store.)

Execution
---------
``executor="dask"`` runs the points on a ``distributed.LocalCluster`` (``n_workers``
processes, one thread each; the dashboard link is printed) or, with
``scheduler="tcp://host:8786"``, on an existing cluster whose workers have this package
installed. Workers return rows; the driver collects them with ``distributed.as_completed``
and writes them. ``executor="serial"`` runs them in this process. ``"auto"`` uses dask
when a scheduler is given, or when dask is installed and the model is ``nonlinear`` or
``auto`` (linear and continuum points take about a millisecond: a cluster would only add
its ~2 s start); otherwise serial. The dashboard's pages need bokeh. Scripts that start
a LocalCluster need an ``if __name__ == "__main__":`` guard (workers are spawned).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import importlib.util
import itertools
import json
import logging
import math
import os
import socket
import sqlite3
import sys
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

import shakenv
from analysis.critical import SEARCHES, check_sim_options, critical_froude
from analysis.progress import progress_bar
from shakenv import Column
from shakenv.column import MAX_BEADS, check_finite, check_int, show
from shakenv.models import model_names

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["AXES", "EXECUTORS", "StoreLockedError", "SweepSpec", "SweepSummary", "check_store",
           "add_cmd_sweep", "load_results", "point_id", "run_sweep", "spec_from_args",
           "sweep_figures"]

AXES = ("omega", "beta", "n_beads", "kappa", "length", "criterion")
EXECUTORS = ("auto", "serial", "dask")
CRITERIA = ("geometric", "force")
LAYOUTS = ("grid", "list")
SCHEMA_VERSION = "1"
_FIXED = ("gravity", "rtol", "model", "search", "max_gamma", "sim_options")
_PAPER = Column.paper()
# the grid is enumerated with omega innermost: a column's frequencies run back to back
_ENUM_ORDER = ("n_beads", "length", "kappa", "beta", "criterion", "omega")


#: Most points of one spec (each is a critical-drive search; the ids are held in memory).
MAX_POINTS = 1_000_000


class StoreLockedError(RuntimeError):
    """The store is being written by another sweep."""


# --------------------------------------------------------------------------- the spec
def _axis_value(name: str, i: int, v: Any) -> Any:
    """Validate one value of axis ``name`` (index ``i``); messages name field and range."""
    where = f"sweep spec: {name}[{i}]"
    if name == "criterion":
        if v not in CRITERIA:
            raise ValueError(f"{where} must be one of {CRITERIA}, got {v!r}")
        return v
    if name == "n_beads":  # the library's one rule: no bool, no str (see from_dict)
        try:
            return check_int(where, v, minimum=1, maximum=MAX_BEADS)
        except ValueError as exc:
            raise type(exc)(str(exc)) from None
    try:
        x = check_finite(name, v)
    except ValueError as exc:
        raise type(exc)(f"{where} must be a finite real number, got {show(v)}") from None
    rules = {"omega": (False, "rad/s"), "beta": (True, "m²/s"), "kappa": (False, "m²/s²"),
             "length": (False, "m")}
    allow_zero, unit = rules[name]
    if x < 0 or (x == 0 and not allow_zero):
        raise ValueError(f"{where} must be finite and {'>= 0' if allow_zero else '> 0'} "
                         f"{unit}, got {show(v)}")
    return x


_NUMERIC_OPTIONS = ("periods", "dt", "transient", "max_bead_steps", "margin_tol")


def _number(v: Any) -> Any:
    """A numeric string of a spec file as a number (YAML 1.1 reads 1e-3 as a string); other
    values unchanged (the constructor refuses strings where numbers belong)."""
    if isinstance(v, str):
        try:
            x = float(v)
        except ValueError:
            return v
        return int(x) if x.is_integer() and "." not in v and "e" not in v.lower() else x
    return v


def _numbers_from_text(d: Mapping[str, Any]) -> dict[str, Any]:
    """The file layer's conversion of numeric strings, for the numeric fields only."""
    out = dict(d)
    for k, v in d.items():
        if k in AXES and k != "criterion":
            if isinstance(v, Mapping):
                out[k] = {kk: _number(vv) if kk != "spacing" else vv for kk, vv in v.items()}
            elif isinstance(v, list | tuple):
                out[k] = [_number(x) for x in v]
            else:
                out[k] = _number(v)
        elif k in ("gravity", "rtol", "max_gamma"):
            out[k] = _number(v)
        elif k == "sim_options" and isinstance(v, Mapping):
            out[k] = {kk: _number(vv) if kk in _NUMERIC_OPTIONS else vv for kk, vv in v.items()}
        elif k == "points" and isinstance(v, list):
            out[k] = [{kk: _number(vv) if kk != "criterion" else vv for kk, vv in p.items()}
                      if isinstance(p, Mapping) else p for p in v]
    return out


def _as_tuple(v: Any) -> tuple:
    if isinstance(v, str | bytes) or not isinstance(v, Iterable):
        return (v,)
    return tuple(np.asarray(v).tolist()) if isinstance(v, np.ndarray) else tuple(v)


def _expand_range(name: str, v: Any) -> Any:
    """``{start, stop, num, spacing}`` (spacing "linear" or "log") in a spec file."""
    if not isinstance(v, Mapping):
        return v
    allowed = {"start", "stop", "num", "spacing"}
    if set(v) - allowed or not {"start", "stop", "num"} <= set(v):
        raise ValueError(f"sweep spec: {name} as a range needs keys start, stop, num "
                         f"(optional spacing: linear|log), got {sorted(v)}")
    start, stop = (check_finite(f"sweep spec: {name}.{k}", _number(v[k]))
                   for k in ("start", "stop"))
    num = check_int(f"sweep spec: {name}.num", v["num"], minimum=1, maximum=MAX_POINTS)
    spacing = v.get("spacing", "linear")
    if spacing == "linear":
        return np.linspace(start, stop, num).tolist()
    if spacing == "log":
        if start <= 0 or stop <= 0:
            raise ValueError(f"sweep spec: {name} with log spacing needs start, stop > 0")
        return np.geomspace(start, stop, num).tolist()
    raise ValueError(f"sweep spec: {name}.spacing must be 'linear' or 'log', got {spacing!r}")


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes: axes of values, how to combine them, fixed search options.

    Parameters
    ----------
    omega : sequence of float
        Drive angular frequencies in rad/s (finite, > 0). Required.
    beta : sequence of float
        Dissipative constants in m²/s (finite, >= 0). Default: the paper's 127.
    n_beads : sequence of int
        Numbers of moving beads (>= 1). Default 60.
    kappa : sequence of float
        Elastic constants in m²/s² (> 0). Default 2.8e4.
    length : sequence of float
        Column heights in m (> 0). Default 0.6.
    criterion : sequence of {"geometric", "force"}
        Separation criteria. Default "geometric".
    layout : {"grid", "list"}
        "grid": the cartesian product of the axes (no axis may repeat a value). "list": the
        i-th point takes the i-th value of every axis; axes of length 1 are broadcast, all
        others must have the same length (no point may repeat).
    gravity : float
        g in m/s² (> 0), the same for every point.
    rtol, model, search, max_gamma, sim_options
        Passed to ``critical_froude`` for every point (``model`` in ``MODELS``; ``search``
        in ``SEARCHES``; ``sim_options`` keys as ``critical_froude`` allows, JSON scalar
        values). ``sim_options`` is kept as a sorted tuple of (key, value) pairs.

    Every field is validated here; a bad one raises ValueError naming the field, its index
    and the allowed range. Each distinct column is also built once (``Column`` checks
    that its derived quantities are representable).
    """

    omega: tuple[float, ...] = ()
    beta: tuple[float, ...] = (_PAPER.beta,)
    n_beads: tuple[int, ...] = (_PAPER.n_beads,)
    kappa: tuple[float, ...] = (_PAPER.kappa,)
    length: tuple[float, ...] = (_PAPER.length,)
    criterion: tuple[str, ...] = ("geometric",)
    layout: str = "grid"
    gravity: float = _PAPER.gravity
    rtol: float = 1e-3
    model: str = "nonlinear"
    search: str = "brent"
    max_gamma: float = 20.0
    sim_options: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"sweep spec: layout must be one of {LAYOUTS}, got {self.layout!r}")
        for name in AXES:
            raw = _as_tuple(getattr(self, name))
            if len(raw) > MAX_POINTS:
                raise ValueError(f"sweep spec: {name} has {len(raw)} values; at most "
                                 f"{MAX_POINTS:.0e}")
            if not raw:
                raise ValueError(f"sweep spec: {name} is empty; give at least one value")
            vals = tuple(_axis_value(name, i, v) for i, v in enumerate(raw))
            if self.layout == "grid" and len(set(vals)) != len(vals):
                dup = next(v for v in vals if vals.count(v) > 1)
                raise ValueError(f"sweep spec: {name} repeats the value {dup!r}; a grid axis "
                                 "must have distinct values")
            object.__setattr__(self, name, vals)
        if self.layout == "grid":
            size = math.prod(len(getattr(self, n)) for n in AXES)
            if size > MAX_POINTS:
                raise ValueError(f"sweep spec: the grid has {size:.3g} points; at most "
                                 f"{MAX_POINTS:.0e} (split it into several sweeps)")
        if self.layout == "list":
            lengths = {n: len(getattr(self, n)) for n in AXES if len(getattr(self, n)) > 1}
            if len(set(lengths.values())) > 1:
                raise ValueError("sweep spec: with layout 'list' every axis must have the same "
                                 f"length or length 1, got lengths {lengths}")
        grav = check_finite("sweep spec: gravity", self.gravity)
        if grav <= 0:
            raise ValueError(f"sweep spec: gravity must be finite and > 0 m/s², "
                             f"got {show(self.gravity)}")
        object.__setattr__(self, "gravity", grav)
        rtol = check_finite("sweep spec: rtol", self.rtol)
        if not 0 < rtol < 1:
            raise ValueError(f"sweep spec: rtol must lie in (0, 1), got {show(self.rtol)}")
        object.__setattr__(self, "rtol", rtol)
        if self.model not in model_names():
            raise ValueError(f"sweep spec: model must be one of {model_names()}, "
                             f"got {self.model!r}")
        if self.search not in SEARCHES:
            raise ValueError(f"sweep spec: search must be one of {SEARCHES}, "
                             f"got {self.search!r}")
        mg = check_finite("sweep spec: max_gamma", self.max_gamma)
        if mg <= 0:
            raise ValueError(f"sweep spec: max_gamma must be finite and > 0, "
                             f"got {show(self.max_gamma)}")
        object.__setattr__(self, "max_gamma", mg)
        opts = (dict(self.sim_options) if isinstance(self.sim_options, Mapping)
                else dict(tuple(kv) for kv in self.sim_options))
        try:  # names, types and ranges (dt > 0, periods >= 1, ...), before any store
            opts = check_sim_options(opts)
        except ValueError as exc:
            raise type(exc)(f"sweep spec: sim_options: {exc}") from None
        object.__setattr__(self, "sim_options", tuple(sorted(opts.items())))
        points = self._param_points()
        ids = [point_id(p) for p in points]
        if len(set(ids)) != len(ids):
            raise ValueError("sweep spec: the list repeats a point; every point must be "
                             "distinct")
        object.__setattr__(self, "_ids", tuple(ids))
        object.__setattr__(self, "_points", tuple(points))
        for col in {(p["n_beads"], p["length"], p["kappa"], p["beta"]) for p in points}:
            try:
                Column(n_beads=col[0], length=col[1], kappa=col[2], beta=col[3],
                       gravity=self.gravity)
            except (ValueError, ArithmeticError) as exc:  # 1/0 when the radius underflows
                raise ValueError(f"sweep spec: the column n_beads={col[0]}, length={col[1]}, "
                                 f"kappa={col[2]}, beta={col[3]}: {exc}") from None

    # --------------------------------------------------------------- points
    def _param_points(self) -> list[dict[str, Any]]:
        if self.layout == "grid":
            combos = itertools.product(*(getattr(self, n) for n in _ENUM_ORDER))
            named = [dict(zip(_ENUM_ORDER, c, strict=True)) for c in combos]
        else:
            n = max(len(getattr(self, a)) for a in AXES)
            named = [{a: getattr(self, a)[i if len(getattr(self, a)) > 1 else 0] for a in AXES}
                     for i in range(n)]
        fixed = {"gravity": self.gravity, "rtol": self.rtol, "requested_model": self.model,
                 "requested_search": self.search, "max_gamma": self.max_gamma,
                 "sim_options": dict(self.sim_options)}
        return [{**{a: p[a] for a in AXES}, **fixed} for p in named]

    def points(self) -> list[dict[str, Any]]:
        """The points' parameters, in enumeration order (omega innermost for a grid)."""
        return [dict(p, sim_options=dict(p["sim_options"])) for p in self._points]

    def point_ids(self) -> tuple[str, ...]:
        """The points' ids (see :func:`point_id`), in the order of :meth:`points`."""
        return self._ids

    def __len__(self) -> int:
        return len(self._ids)

    # --------------------------------------------------------------- (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict that :meth:`from_dict` turns back into an equal spec."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d = {k: list(v) if k in AXES else v for k, v in d.items()}
        d["sim_options"] = dict(self.sim_options)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepSpec:
        """Build a spec from a mapping (a parsed spec file).

        Axis values may be a scalar, a list or a range ``{start, stop, num, spacing}``.
        Instead of axes, ``points:`` may list explicit points (mappings of axis names;
        missing axes take the default), which implies ``layout: list``. Unknown keys raise
        ValueError.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"sweep spec must be a mapping, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)} | {"points"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"sweep spec: unknown key(s) {sorted(unknown)}; allowed: "
                             f"{sorted(known)}")
        d = _numbers_from_text(d)
        kw = {k: _expand_range(k, v) if k in AXES else v for k, v in d.items() if k != "points"}
        if "points" in d:
            pts = d["points"]
            if any(a in kw for a in AXES) or kw.get("layout", "list") != "list":
                raise ValueError("sweep spec: give either points or axes, not both")
            if not isinstance(pts, Sequence) or isinstance(pts, str) or not pts:
                raise ValueError("sweep spec: points must be a non-empty list of mappings")
            defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.name in AXES}
            for i, p in enumerate(pts):
                if not isinstance(p, Mapping) or set(p) - set(AXES):
                    raise ValueError(f"sweep spec: points[{i}] must map axis names {AXES} to "
                                     f"values, got {p!r}")
            kw.update({a: [p.get(a, defaults[a][0] if defaults[a] else None) for p in pts]
                       for a in AXES})
            kw["layout"] = "list"
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> SweepSpec:
        return cls.from_dict(json.loads(text))

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> SweepSpec:
        """Read a spec from a JSON (``.json``) or YAML (``.yaml``, ``.yml``) file.

        Example (YAML)::

            omega: {start: 50, stop: 400, num: 36}   # rad/s
            beta: {start: 1, stop: 1000, num: 10, spacing: log}   # m²/s
            n_beads: 60
            criterion: [geometric, force]
            model: nonlinear
            rtol: 1.0e-3
        """
        p = Path(path)
        if p.suffix.lower() not in (".yaml", ".yml", ".json"):
            raise ValueError(f"spec file {p} must end in .json, .yaml or .yml")
        text = p.read_text()
        if p.suffix.lower() in (".yaml", ".yml"):
            try:
                import yaml
            except ImportError:
                raise ImportError("reading a YAML spec needs PyYAML (pip install pyyaml); "
                                  "or write the spec as JSON") from None
            try:
                data = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ValueError(f"spec file {p} is not valid YAML: "
                                 f"{' '.join(str(exc).split())}") from None
        else:
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ValueError(f"spec file {p} is not valid JSON: {exc}") from None
        try:
            return cls.from_dict(data)
        except ValueError as exc:
            raise type(exc)(f"{p}: {exc}") from None

    @classmethod
    def from_store(cls, store: str | os.PathLike) -> SweepSpec:
        """The spec of the latest sweep run on ``store``."""
        path = check_store(store)
        uri = f"{path.as_uri()}?mode=ro"
        with contextlib.closing(sqlite3.connect(uri, uri=True)) as con:
            row = con.execute("select spec from runs order by started_at desc, rowid desc "
                              "limit 1").fetchone()
        if row is None:
            raise ValueError(f"store {path} records no sweep")
        return cls.from_json(row[0])


def point_id(params: Mapping[str, Any]) -> str:
    """Stable id of a point: 16 hex digits of the SHA-256 of its canonical JSON.

    Floats are written by ``repr`` (exact round trip), so 100 and 100.0 rad/s give one id
    and any other float another. The software version is deliberately not part of it: a
    resumed sweep keeps the rows of an older version (each row records its version).
    """
    canon = {k: (float(v) if k not in ("n_beads", "criterion", "requested_model",
                                       "requested_search", "sim_options") else v)
             for k, v in params.items()}
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- one point
def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _compute(params: dict[str, Any]) -> dict[str, Any]:
    """Run one point (on a worker); never raises for a failing search: returns its row."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {k: v for k, v in params.items() if k != "sim_options"}
    row["sim_options"] = json.dumps(params["sim_options"], sort_keys=True)
    try:
        col = Column(n_beads=params["n_beads"], length=params["length"], kappa=params["kappa"],
                     beta=params["beta"], gravity=params["gravity"])
        res = critical_froude(col, params["omega"], rtol=params["rtol"],
                              criterion=params["criterion"], model=params["requested_model"],
                              search=params["requested_search"],
                              max_gamma=params["max_gamma"],
                              sim_options=dict(params["sim_options"]))
        row.update(gamma=res.gamma, amplitude=res.amplitude, bracket_lo=res.bracket[0],
                   bracket_hi=res.bracket[1], n_simulations=res.n_simulations,
                   simulated_time=res.simulated_time, wall_time=res.wall_time,
                   converged=int(res.converged), model=res.model,
                   error_bound=res.error_bound, search=res.search, message=res.message)
        row["status"] = "ok" if res.converged else "error"
        row["error"] = None if res.converged else f"not converged: {res.message}"
    except Exception as exc:  # a failing point is data, not a crash of the sweep
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["version"] = shakenv.__version__
    row["finished_at"] = _now()
    row["task_wall_time"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


# --------------------------------------------------------------------------- the store
_RESULT_COLUMNS = [
    ("point_id", "TEXT PRIMARY KEY"),
    ("omega", "REAL"), ("beta", "REAL"), ("n_beads", "INTEGER"), ("kappa", "REAL"),
    ("length", "REAL"), ("gravity", "REAL"), ("criterion", "TEXT"), ("rtol", "REAL"),
    ("requested_model", "TEXT"), ("requested_search", "TEXT"), ("max_gamma", "REAL"),
    ("sim_options", "TEXT"),
    ("gamma", "REAL"), ("amplitude", "REAL"), ("bracket_lo", "REAL"), ("bracket_hi", "REAL"),
    ("n_simulations", "INTEGER"), ("simulated_time", "REAL"), ("wall_time", "REAL"),
    ("converged", "INTEGER"), ("model", "TEXT"), ("error_bound", "REAL"), ("search", "TEXT"),
    ("message", "TEXT"),
    ("status", "TEXT NOT NULL"), ("error", "TEXT"), ("attempts", "INTEGER NOT NULL"),
    ("version", "TEXT"), ("finished_at", "TEXT"), ("task_wall_time", "REAL"),
    ("worker", "TEXT"), ("run_id", "TEXT"),
]
_COLS = [c for c, _ in _RESULT_COLUMNS]
_UPSERT = (
    f"INSERT INTO results ({', '.join(_COLS)}) VALUES ({', '.join('?' * len(_COLS))}) "
    "ON CONFLICT(point_id) DO UPDATE SET "
    + ", ".join(f"{c} = excluded.{c}" for c in _COLS if c not in ("point_id", "attempts"))
    + ", attempts = results.attempts + 1"
)
_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS results ({', '.join(f'{c} {t}' for c, t in _RESULT_COLUMNS)});
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY, state TEXT, started_at TEXT, finished_at TEXT, pid INTEGER,
    host TEXT, executor TEXT, scheduler TEXT, version TEXT, spec TEXT, n_points INTEGER,
    n_skipped INTEGER, n_computed INTEGER, n_ok INTEGER, n_error INTEGER, wall_time REAL);
"""


_SQLITE_HEADER = b"SQLite format 3\x00"
_TABLES = {"meta", "results", "runs"}


def check_store(path: str | os.PathLike, *, must_exist: bool = True) -> Path:
    """Refuse (ValueError) a ``path`` that is not a sweep store, without modifying it.

    A missing path is refused if ``must_exist`` (else returned: a new store). An existing
    one must be a regular file holding an SQLite database (not empty, not corrupt) whose
    tables include ``meta``, ``results`` and ``runs`` and whose schema is this version's;
    it is opened read-only for the check, so a foreign database gets no tables and no
    journal-mode change. Returns the resolved path (symlinks followed).
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"store {p} is a directory; give a file path (e.g. sweep.sqlite)")
    if not p.exists():
        if must_exist:
            raise ValueError(f"store {p} does not exist")
        return p.resolve()
    real = p.resolve()
    if not real.is_file():
        raise ValueError(f"store {p} is not a regular file")
    with open(real, "rb") as f:
        head = f.read(len(_SQLITE_HEADER))
    if not head:
        raise ValueError(f"store {p} is an empty file, not a sweep store; remove it or give "
                         "a new path")
    if head != _SQLITE_HEADER:
        raise ValueError(f"store {p} is not an SQLite database (corrupt, or another kind of "
                         "file); it was left as it is")
    try:
        with contextlib.closing(sqlite3.connect(f"{real.as_uri()}?mode=ro", uri=True)) as con:
            tables = {r[0] for r in con.execute(
                "select name from sqlite_master where type = 'table'")}
            if not _TABLES <= tables:
                raise ValueError(
                    f"store {p} is an SQLite database but not a sweep store (it has no "
                    f"{', '.join(sorted(_TABLES - tables))} table); it was left as it is: "
                    "give a new path")
            have = con.execute("select value from meta where key = 'schema'").fetchone()
            cols = {r[1] for r in con.execute("pragma table_info(results)")}
    except sqlite3.DatabaseError as exc:
        raise ValueError(f"store {p} is a corrupt SQLite database ({exc}); it was left as it "
                         "is") from None
    if have is None or have[0] != SCHEMA_VERSION:
        raise ValueError(f"store {p} has schema {None if have is None else have[0]!r}, this "
                         f"version reads and writes {SCHEMA_VERSION!r}; use a new store")
    missing = set(_COLS) - cols
    if missing:
        raise ValueError(f"store {p}: its results table lacks the columns "
                         f"{sorted(missing)}; it was left as it is")
    return real


def _connect(path: Path) -> sqlite3.Connection:
    """Open (create) the store for writing; the caller has run ``check_store`` on it."""
    con = sqlite3.connect(path, timeout=30.0, isolation_level=None)
    con.execute("PRAGMA journal_mode=WAL")
    # WAL + NORMAL: a commit survives the process being killed (the case that matters
    # here); a power cut may lose the last commits, and resuming recomputes those points.
    con.execute("PRAGMA synchronous=NORMAL")
    con.executescript(_SCHEMA)
    have = con.execute("select value from meta where key='schema'").fetchone()
    if have is None:
        con.execute("insert into meta values ('schema', ?)", (SCHEMA_VERSION,))
    elif have[0] != SCHEMA_VERSION:
        raise ValueError(f"store {path} has schema {have[0]}, this version writes "
                         f"{SCHEMA_VERSION}; use a new store")
    return con


def _write_row(con: sqlite3.Connection, pid: str, row: Mapping[str, Any], run_id: str) -> None:
    vals = {**row, "point_id": pid, "run_id": run_id, "attempts": 1}
    con.execute(_UPSERT, [vals.get(c) for c in _COLS])  # autocommit: one transaction


@contextlib.contextmanager
def _store_lock(path: Path, owner: Mapping[str, Any]) -> Iterator[None]:
    """Hold an exclusive flock on ``<store>.lock``; refuse (StoreLockedError) if held."""
    lock_path = path.with_name(path.name + ".lock")
    if fcntl is None:  # pragma: no cover - not POSIX
        import warnings

        warnings.warn("no fcntl on this platform: concurrent writers to the store are not "
                      "detected", RuntimeWarning, stacklevel=3)
        yield
        return
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                other = json.loads(os.read(fd, 65536).decode() or "{}")
            except (ValueError, UnicodeDecodeError):
                other = {}
            who = (f"pid {other.get('pid', '?')} on host {other.get('host', '?')} "
                   f"(run {other.get('run_id', '?')}, started {other.get('started_at', '?')})")
            raise StoreLockedError(
                f"store {path} is being written by another sweep: {who}; lock file "
                f"{lock_path}. Wait for it to finish or use another --store.") from None
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(dict(owner)).encode())
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the lock; the kernel does the same if we are killed


def load_results(store: str | os.PathLike, *, status: str | None = None):
    """The store's ``results`` table as a pandas DataFrame (optionally one status only)."""
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("load_results needs pandas (pip install 'shakenv[distributed]')"
                          ) from None
    path = check_store(store)
    with contextlib.closing(sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True)) as con:
        if status is None:
            return pd.read_sql("select * from results", con)
        return pd.read_sql("select * from results where status = ?", con, params=(status,))


# --------------------------------------------------------------------------- execution
@dataclass(frozen=True)
class SweepSummary:
    """What one :func:`run_sweep` call did.

    Attributes
    ----------
    store : Path
    run_id : str
    executor : str
        "serial" or "dask" (the one used).
    n_points : int
        Points in the spec.
    n_skipped : int
        Points already in the store, not recomputed.
    n_computed : int
        Points computed and written by this call.
    n_ok, n_error : int
        Status of the computed points.
    wall_time : float
        Wall-clock time of the call in s (cluster start included).
    dashboard_link : str or None
        The dask dashboard, when a cluster was used.
    """

    store: Path
    run_id: str
    executor: str
    n_points: int
    n_skipped: int
    n_computed: int
    n_ok: int
    n_error: int
    wall_time: float
    dashboard_link: str | None = None

    @property
    def throughput(self) -> float:
        """Computed points per second of wall time."""
        return self.n_computed / self.wall_time if self.wall_time > 0 else math.nan


def _have_dask() -> bool:
    # dask is optional (the `distributed` extra) and imported only when used: importing it
    # costs ~0.3 s, which every `shakenv` command would pay
    return importlib.util.find_spec("distributed") is not None


def _choose_executor(executor: str, scheduler: str | None, model: str) -> str:
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    if executor == "dask" or (executor == "auto" and scheduler is not None):
        if not _have_dask():
            raise ImportError("executor 'dask' needs dask.distributed "
                              "(pip install 'shakenv[distributed]')")
        return "dask"
    if executor == "serial":
        if scheduler is not None:
            raise ValueError("a scheduler address needs executor 'dask' or 'auto'")
        return "serial"
    cheap = model in ("linear", "continuum")
    return "dask" if _have_dask() and not cheap else "serial"


def _run_serial(todo: list[tuple[str, dict]]) -> Iterator[tuple[str, dict]]:
    for pid, params in todo:
        yield pid, _compute(params)


@contextlib.contextmanager
def _dask_client(scheduler: str | None, n_workers: int):
    import distributed

    if scheduler is not None:
        with distributed.Client(scheduler) as client:
            yield client
        return
    # CRITICAL: a worker whose heartbeat races the shutdown logs a harmless ERROR; failures
    # that matter reach the driver through the futures and are recorded as error rows
    with distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                  silence_logs=logging.CRITICAL, dashboard_address=":0") as cl, \
            distributed.Client(cl) as client:
        yield client


def _run_dask(client, todo: list[tuple[str, dict]], run_id: str
              ) -> Iterator[tuple[str, dict]]:
    import distributed

    # the run id in the key keeps a resumed run's tasks apart from a dead run's on a
    # long-lived scheduler
    futs = {client.submit(_compute, params, key=f"critical_froude-{pid}-{run_id[:8]}"):
            (pid, params) for pid, params in todo}
    try:
        for fut in distributed.as_completed(list(futs)):
            pid, params = futs[fut]
            try:
                row = fut.result()
            except Exception as exc:  # the worker died or the task was lost: record it
                row = {k: v for k, v in params.items() if k != "sim_options"}
                row.update(sim_options=json.dumps(params["sim_options"], sort_keys=True),
                           status="error", error=f"{type(exc).__name__}: {exc}",
                           version=shakenv.__version__, finished_at=_now())
            yield pid, row
    finally:
        client.cancel([f for f in futs if not f.done()])


def run_sweep(spec: SweepSpec, store: str | os.PathLike, *, executor: str = "auto",
              scheduler: str | None = None, n_workers: int = 2, progress: bool = True,
              retry_errors: bool = False) -> SweepSummary:
    """Compute every point of ``spec`` not yet in ``store``, writing each as it finishes.

    Parameters
    ----------
    spec : SweepSpec
        Validated on construction: a bad spec never reaches this function.
    store : path
        SQLite file (created if missing; see the module docstring for its format).
    executor : {"auto", "serial", "dask"}
        See the module docstring.
    scheduler : str, optional
        Address of a running dask scheduler ("tcp://host:8786"); default: a LocalCluster.
    n_workers : int
        LocalCluster worker processes (one thread each).
    progress : bool
        Show a tqdm progress bar.
    retry_errors : bool
        Re-run the points whose row has status "error", once in this call.

    Returns
    -------
    SweepSummary

    Raises
    ------
    StoreLockedError
        Another sweep is writing ``store``.
    """
    t0 = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        raise ValueError(f"spec must be a SweepSpec, got {type(spec).__name__}")
    n_workers = check_int("n_workers", n_workers, minimum=1, maximum=1024)
    used = _choose_executor(executor, scheduler, spec.model)
    # the resolved path: a symlink to a running store must meet that store's lock
    path = check_store(store, must_exist=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex
    host, pid_ = socket.gethostname(), os.getpid()
    started = _now()
    owner = {"pid": pid_, "host": host, "run_id": run_id, "started_at": started}
    with _store_lock(path, owner), contextlib.closing(_connect(check_store(
            path, must_exist=False))) as con:
        # we hold the lock: any run still marked running was killed
        con.execute("update runs set state = 'killed' where state = 'running'")
        done = dict(con.execute("select point_id, status from results"))
        points = spec.points()
        ids = spec.point_ids()
        todo = [(i, p) for i, p in zip(ids, points, strict=True)
                if i not in done or (retry_errors and done[i] == "error")]
        n_skipped = len(ids) - len(todo)
        con.execute("insert into runs (run_id, state, started_at, pid, host, executor, "
                    "scheduler, version, spec, n_points, n_skipped) values "
                    "(?, 'running', ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (run_id, started, pid_, host, used, scheduler, shakenv.__version__,
                     spec.to_json(), len(ids), n_skipped))
        counts = {"ok": 0, "error": 0}
        link = None
        state = "interrupted"
        bar = progress_bar(total=len(ids), initial=n_skipped, desc=f"sweep {path.name}",
                           unit="point", enabled=progress, smoothing=0.1)
        try:
            with contextlib.ExitStack() as stack:
                if used == "dask" and todo:
                    client = stack.enter_context(_dask_client(scheduler, n_workers))
                    link = client.dashboard_link
                    hint = "" if importlib.util.find_spec("bokeh") else " (its pages need bokeh)"
                    print(f"dask dashboard: {link}{hint}", file=sys.stderr)
                    results = _run_dask(client, todo, run_id)
                else:
                    results = _run_serial(todo)
                for pid, row in results:
                    _write_row(con, pid, row, run_id)
                    counts[row["status"]] += 1
                    bar.set_postfix(ok=counts["ok"], error=counts["error"], refresh=False)
                    bar.update(1)
            state = "completed"
        finally:
            bar.close()
            wall = time.perf_counter() - t0
            con.execute("update runs set state = ?, finished_at = ?, n_computed = ?, n_ok = ?, "
                        "n_error = ?, wall_time = ? where run_id = ?",
                        (state, _now(), sum(counts.values()), counts["ok"], counts["error"],
                         wall, run_id))
    return SweepSummary(store=path, run_id=run_id, executor=used, n_points=len(ids),
                        n_skipped=n_skipped, n_computed=sum(counts.values()),
                        n_ok=counts["ok"], n_error=counts["error"], wall_time=wall,
                        dashboard_link=link)


def sweep_figures(store: str | os.PathLike, out_dir: str | os.PathLike, **kw) -> list[Path]:
    """Phase diagram and w_max(beta) figures of a store (see ``analysis.sweep_figures``)."""
    from analysis.sweep_figures import sweep_figures as figures

    return figures(store, out_dir, **kw)


# --------------------------------------------------------------------------- CLI
def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """The spec the ``sweep`` command's options describe.

    Start from ``--spec FILE`` if given, else (when no axis option is given) from the
    store's latest spec, so that ``shakenv sweep --store S`` resumes; then the options
    given on the command line replace the corresponding fields.
    """
    over: dict[str, Any] = {}
    if args.omega is not None and args.omega_range is not None:
        raise ValueError("give --omega or --omega-range, not both")
    if args.omega_range is not None:
        lo, hi, num = args.omega_range
        try:
            n = float(num)
        except ValueError:
            raise ValueError(f"--omega-range COUNT must be an integer >= 1, got {num!r}"
                             ) from None
        if not n.is_integer() or not 1 <= n <= MAX_POINTS:
            raise ValueError(f"--omega-range COUNT must be an integer >= 1 and <= "
                             f"{MAX_POINTS}, got {num!r}")
        try:
            lo, hi = float(lo), float(hi)
        except ValueError:
            raise ValueError(f"--omega-range MIN MAX must be numbers in rad/s, got {lo!r} "
                             f"and {hi!r}") from None
        over["omega"] = np.linspace(lo, hi, int(n)).tolist()
    for a in AXES:
        v = getattr(args, a, None)
        if v is not None and a not in over:
            over[a] = v
    for k in ("gravity", "rtol", "model", "search", "max_gamma", "layout"):
        if getattr(args, k, None) is not None:
            over[k] = getattr(args, k)
    if args.spec is not None:
        base = SweepSpec.from_file(args.spec).to_dict()
    elif not any(a in over for a in AXES) and Path(args.store).exists():
        base = SweepSpec.from_store(args.store).to_dict()
    else:
        base = {}
    merged = {**base, **over}
    if not merged.get("omega"):
        raise ValueError("no frequencies: give --omega, --omega-range or --spec (or --store "
                         "of an existing sweep to resume it)")
    return SweepSpec.from_dict(merged)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from analysis.cli import check_output_dir

    check_output_dir(Path(args.store).parent, "--store")
    if args.figures is not None:
        check_output_dir(args.figures, "--figures")
    spec = spec_from_args(args)
    try:
        s = run_sweep(spec, args.store, executor=args.executor, scheduler=args.scheduler,
                      n_workers=args.workers, progress=not args.no_progress,
                      retry_errors=args.retry_errors)
    except StoreLockedError as exc:
        print(f"shakenv sweep: error: {exc}", file=sys.stderr)
        return 3
    print(f"{s.store}: {s.n_points} points, {s.n_skipped} already stored, {s.n_computed} "
          f"computed ({s.n_ok} ok, {s.n_error} error) by {s.executor} in {s.wall_time:.1f} s")
    if args.figures is not None:
        for p in sweep_figures(args.store, args.figures):
            print(p)
    return 0


def add_cmd_sweep(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``shakenv sweep``: a resumable sweep of critical drives into a store."""
    p = sub.add_parser(
        "sweep", help="critical drive over a grid of frequencies and columns (resumable)",
        description="Compute Gamma_c at every point of a grid (or list) of frequencies and "
        "columns, writing each point to a SQLite store as it finishes. Run the same command "
        "again to resume; --store alone resumes the store's latest sweep.")
    p.add_argument("--store", required=True, help="SQLite file of results (created if missing)")
    p.add_argument("--spec", help="sweep spec file (.json, .yaml); options below override it")
    g = p.add_argument_group("axes (several values each; default: the paper's column)")
    g.add_argument("--omega", type=float, nargs="+", help="drive frequencies in rad/s")
    g.add_argument("--omega-range", nargs=3, metavar=("MIN", "MAX", "COUNT"),
                   help="COUNT frequencies evenly spaced from MIN to MAX rad/s")
    g.add_argument("--beta", type=float, nargs="+", help="dissipative constants in m^2/s")
    g.add_argument("--n-beads", dest="n_beads", type=int, nargs="+", help="moving beads N")
    g.add_argument("--kappa", type=float, nargs="+", help="elastic constants in m^2/s^2")
    g.add_argument("--length", type=float, nargs="+", help="column heights in m")
    g.add_argument("--criterion", nargs="+", choices=CRITERIA, help="separation criteria")
    g.add_argument("--layout", choices=LAYOUTS,
                   help="grid: cartesian product (default); list: i-th values together")
    f = p.add_argument_group("search (the same for every point)")
    f.add_argument("--model", choices=model_names(), help="default nonlinear")
    f.add_argument("--rtol", type=float, help="relative tolerance of Gamma_c (default 1e-3)")
    f.add_argument("--search", choices=SEARCHES, help="default brent")
    f.add_argument("--max-gamma", dest="max_gamma", type=float, help="default 20")
    f.add_argument("--gravity", type=float, help="g in m/s^2 (default 9.81)")
    e = p.add_argument_group("execution")
    e.add_argument("--executor", choices=EXECUTORS, default="auto")
    e.add_argument("--scheduler", help="address of a running dask scheduler (tcp://host:port)")
    e.add_argument("--workers", type=int, default=2,
                   help="LocalCluster workers (default 2, at most 1024)")
    e.add_argument("--retry-errors", action="store_true",
                   help="re-run the points stored with status error (once)")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--figures", metavar="DIR", help="write the sweep's figures (PNG, PDF) here")
    p.set_defaults(func=_cmd_sweep)
    return p
