"""``shakenv sweep``: a resumable parameter sweep of Gamma_c into a SQLite store."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from analysis.critical import SEARCHES
from analysis.sweep import AXES, EXECUTORS, MAX_POINTS, StoreLockedError, SweepSpec, run_sweep
from analysis.sweep.spec import CRITERIA, LAYOUTS
from shakenv.models import model_names
from shakenv_cli.common import check_output_dir


def sweep_figures(store, out_dir, **kw):
    """Phase diagram and w_max(beta) figures of a store (``tooling.sweep_figures``)."""
    from tooling.sweep_figures import sweep_figures as figures

    return figures(store, out_dir, **kw)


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
    how = (f"by {s.executor} in {s.wall_time:.1f} s" if s.n_computed else
           "nothing left to compute")
    print(f"{s.store}: {s.n_points} points, {s.n_skipped} already stored, {s.n_computed} "
          f"computed ({s.n_ok} ok, {s.n_error} error) {how}")
    if args.figures is not None:
        for p in sweep_figures(args.store, args.figures):
            print(p)
    if s.n_computed and not s.n_ok:
        print(f"shakenv sweep: every computed point failed ({s.n_error}); their error rows "
              "say why", file=sys.stderr)
        return 1
    return 0


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``shakenv sweep``: a resumable sweep of critical drives into a store."""
    p = sub.add_parser(
        "sweep", help="critical drive over a grid of frequencies and columns (resumable)",
        description="Compute Gamma_c at every point of a grid (or list) of frequencies and "
        "columns, writing each point to a SQLite store as it finishes. Run the same command "
        "again to resume; --store alone resumes the store's latest sweep. Exit status 0 "
        "when the sweep ran (points that failed are stored as error rows), 1 when every "
        "point it computed failed, 2 on bad input, 3 when another sweep is writing the "
        "store.")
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

