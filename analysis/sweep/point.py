"""One point of a sweep: its critical-drive search, as a row of the store (never raises)."""

from __future__ import annotations

import json
import os
import socket
import time
from datetime import UTC, datetime
from typing import Any

import shakenv
from analysis.critical import critical_froude
from shakenv import Column


# --------------------------------------------------------------------------- one point
def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def compute_point(params: dict[str, Any]) -> dict[str, Any]:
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
        msg = res.message
        row["error"] = None if res.converged else (
            msg if msg.startswith("not converged") else f"not converged: {msg}")
    except Exception as exc:  # a failing point is data, not a crash of the sweep
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["version"] = shakenv.__version__
    row["finished_at"] = utc_now()
    row["task_wall_time"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row
