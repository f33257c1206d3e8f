"""The sweep store: one SQLite file, a committed row per point, one writer (``analysis.sweep``)."""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

class StoreLockedError(RuntimeError):
    """The store is being written by another sweep."""


# --------------------------------------------------------------------------- the store
SCHEMA_VERSION = "1"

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


def connect(path: Path) -> sqlite3.Connection:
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


def write_row(con: sqlite3.Connection, pid: str, row: Mapping[str, Any], run_id: str) -> None:
    vals = {**row, "point_id": pid, "run_id": run_id, "attempts": 1}
    con.execute(_UPSERT, [vals.get(c) for c in _COLS])  # autocommit: one transaction


@contextlib.contextmanager
def store_lock(path: Path, owner: Mapping[str, Any]) -> Iterator[None]:
    """Hold an exclusive flock on ``<store>.lock``; refuse (StoreLockedError) if held."""
    lock_path = path.with_name(path.name + ".lock")
    if fcntl is None:  # pragma: no cover - not POSIX
        import warnings

        warnings.warn("no fcntl on this platform: concurrent writers to the store are not "
                      "detected", RuntimeWarning, stacklevel=3)
        yield
        return
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:  # the store's folder cannot be written
        raise ValueError(f"store {path}: cannot write in {path.parent} "
                         f"({exc.strerror or type(exc).__name__})") from None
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
