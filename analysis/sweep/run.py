"""Running a sweep: every point computed and committed to the store as it finishes."""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import socket
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import shakenv
from analysis.progress import progress_bar
from analysis.sweep.executors import choose_executor, dask_client, run_dask, run_serial
from analysis.sweep.point import utc_now
from analysis.sweep.spec import SweepSpec
from analysis.sweep.store import check_store, connect, store_lock, write_row
from shakenv.column import check_int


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
    used = choose_executor(executor, scheduler, spec.model)
    # the resolved path: a symlink to a running store must meet that store's lock
    path = check_store(store, must_exist=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex
    host, pid_ = socket.gethostname(), os.getpid()
    started = utc_now()
    owner = {"pid": pid_, "host": host, "run_id": run_id, "started_at": started}
    with store_lock(path, owner), contextlib.closing(connect(check_store(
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
                    client = stack.enter_context(dask_client(scheduler, n_workers))
                    link = client.dashboard_link
                    hint = "" if importlib.util.find_spec("bokeh") else " (its pages need bokeh)"
                    print(f"dask dashboard: {link}{hint}", file=sys.stderr)
                    results = run_dask(client, todo, run_id)
                else:
                    results = run_serial(todo)
                for pid, row in results:
                    write_row(con, pid, row, run_id)
                    counts[row["status"]] += 1
                    bar.set_postfix(ok=counts["ok"], error=counts["error"], refresh=False)
                    bar.update(1)
            state = "completed"
        finally:
            bar.close()
            wall = time.perf_counter() - t0
            con.execute("update runs set state = ?, finished_at = ?, n_computed = ?, n_ok = ?, "
                        "n_error = ?, wall_time = ? where run_id = ?",
                        (state, utc_now(), sum(counts.values()), counts["ok"], counts["error"],
                         wall, run_id))
    return SweepSummary(store=path, run_id=run_id, executor=used, n_points=len(ids),
                        n_skipped=n_skipped, n_computed=sum(counts.values()),
                        n_ok=counts["ok"], n_error=counts["error"], wall_time=wall,
                        dashboard_link=link)
