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

from analysis.sweep.executors import EXECUTORS
from analysis.sweep.run import SweepSummary, run_sweep
from analysis.sweep.spec import AXES, MAX_POINTS, SweepSpec, point_id
from analysis.sweep.store import StoreLockedError, check_store, load_results

__all__ = ["AXES", "EXECUTORS", "MAX_POINTS", "StoreLockedError", "SweepSpec", "SweepSummary",
           "check_store", "load_results", "point_id", "run_sweep"]
