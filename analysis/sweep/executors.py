"""Where the points of a sweep run: serially or on dask.distributed (see ``analysis.sweep``)."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import logging
from collections.abc import Iterator

import shakenv
from analysis.sweep.point import compute_point, utc_now

EXECUTORS = ("auto", "serial", "dask")


def _have_dask() -> bool:
    # dask is optional (the `distributed` extra) and imported only when used: importing it
    # costs ~0.3 s, which every `shakenv` command would pay
    return importlib.util.find_spec("distributed") is not None


def choose_executor(executor: str, scheduler: str | None, model: str) -> str:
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


def run_serial(todo: list[tuple[str, dict]]) -> Iterator[tuple[str, dict]]:
    for pid, params in todo:
        yield pid, compute_point(params)


@contextlib.contextmanager
def dask_client(scheduler: str | None, n_workers: int):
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


def run_dask(client, todo: list[tuple[str, dict]], run_id: str
              ) -> Iterator[tuple[str, dict]]:
    import distributed

    # the run id in the key keeps a resumed run's tasks apart from a dead run's on a
    # long-lived scheduler
    futs = {client.submit(compute_point, params, key=f"critical_froude-{pid}-{run_id[:8]}"):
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
                           version=shakenv.__version__, finished_at=utc_now())
            yield pid, row
    finally:
        client.cancel([f for f in futs if not f.done()])
