"""Subcommands of the ``shakenv`` command line that live in the analysis layer.

Each subcommand is a function ``add_cmd_<name>(subparsers)`` that registers a parser whose
``func`` attribute runs it; ``add_commands`` registers them all. The top-level parser is
built in ``agents.cli`` (the top layer), so that every layer registers its own commands.
"""

from __future__ import annotations

import argparse
import sys

from analysis.inverse_cli import add_cmd_fit  # noqa: F401  (registers `shakenv fit`)
from shakenv import Column

__all__ = ["add_commands", "add_column_options", "check_output_dir", "column_from_args"]

#: Most frequencies of ``shakenv theory``'s grid (a table of 100k rows is already a file).
MAX_THEORY_POINTS = 100_000
#: Most frequencies of one ``shakenv critical`` call.
MAX_CRITICAL_OMEGAS = 1000


def check_output_dir(path, option: str = "--out"):
    """Refuse (ValueError) an output folder that cannot be created or written, before any
    work: a component that is a regular file, or a folder without write permission."""
    import os
    from pathlib import Path

    p = Path(path)
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise ValueError(f"{option} {p}: {probe} is a file, not a folder")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {p}: no permission to write in {probe}")
    return p


def add_column_options(p: argparse.ArgumentParser) -> None:
    """Options that describe a column (defaults: the paper's scene)."""
    g = p.add_argument_group("column (SI units; defaults: the paper's scene)")
    g.add_argument("--n-beads", type=int, default=60, help="number of moving beads N (default 60)")
    g.add_argument("--length", type=float, default=0.6, help="column height L in m (default 0.6)")
    g.add_argument("--kappa", type=float, default=2.8e4,
                   help="elastic constant kappa in m^2/s^2 (default 2.8e4)")
    g.add_argument("--beta", type=float, default=127.0,
                   help="dissipative constant beta in m^2/s (default 127)")
    g.add_argument("--gravity", type=float, default=9.81, help="g in m/s^2 (default 9.81)")


def column_from_args(args: argparse.Namespace) -> Column:
    return Column(n_beads=args.n_beads, length=args.length, kappa=args.kappa, beta=args.beta,
                  gravity=args.gravity)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register every analysis-layer subcommand."""
    for name in sorted(n for n in globals() if n.startswith("add_cmd_")):
        globals()[name](sub)


def add_cmd_theory(sub: argparse._SubParsersAction) -> None:
    """``shakenv theory``: R^{-1} on a frequency grid and the theory's summary numbers."""
    p = sub.add_parser(
        "theory",
        help="continuum theory: R^-1 on a frequency grid, resonances, minimum, omega_max",
        description="Print the continuum theory's inverse response R^-1 (continuum, elastic, "
        "Taylor orders 2 and 4) on a frequency grid, then the elastic resonances, the "
        "response minimum and omega_max. With --csv, stdout holds only the CSV grid and the "
        "summary goes to stderr.",
    )
    add_column_options(p)
    p.add_argument("--omega-min", type=float, default=0.0,
                   help="lowest frequency in rad/s (default 0)")
    p.add_argument("--omega-max", type=float, default=400.0,
                   help="highest frequency in rad/s (default 400)")
    p.add_argument("--points", type=int, default=41, help="number of frequencies (default 41)")
    p.add_argument("--csv", action="store_true", help="CSV grid on stdout (summary on stderr)")

    def run(args: argparse.Namespace) -> int:
        import sys

        import numpy as np

        from analysis.report import theory_grid_table, theory_table

        column = column_from_args(args)
        lo, hi, n = args.omega_min, args.omega_max, args.points
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo < hi):
            raise ValueError(f"need 0 <= --omega-min < --omega-max (finite, rad/s), got "
                             f"{lo!r} and {hi!r}")
        if not 2 <= n <= MAX_THEORY_POINTS:
            raise ValueError(f"--points must be an integer >= 2 and <= {MAX_THEORY_POINTS}, "
                             f"got {n!r}")
        grid = theory_grid_table(column, np.linspace(lo, hi, n), csv=args.csv)
        summary = theory_table(column)
        if args.csv:
            print(grid)
            print(summary, file=sys.stderr)
        else:
            print(grid)
            print()
            print(summary)
        return 0

    p.set_defaults(func=run)


def add_cmd_figures(sub: argparse._SubParsersAction) -> None:
    """``shakenv figures``: write the paper's figures (PNG and PDF) and print their paths."""
    p = sub.add_parser("figures", help="write the paper's figures (PNG and PDF)",
                       description="Write figures as PNG and PDF into --out and print the "
                       "paths. fig1: the paper's Fig. 1 from theory, the linear model and "
                       "simulation (~10 s); fig2, fig3, fig4: the theory's Figs. 2-4.")
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--only", nargs="+", metavar="NAME", default=None,
                   help="figure names to write (default: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    def run(args: argparse.Namespace) -> int:
        from analysis.figures import write_figures

        check_output_dir(args.out)
        for path in write_figures(args.out, args.only, progress=not args.no_progress):
            print(path)
        return 0

    p.set_defaults(func=run)


def add_cmd_bench(sub: argparse._SubParsersAction) -> None:
    """``shakenv bench sim|critical|work-precision|env``: benchmarks that print tables."""
    p = sub.add_parser("bench", help="benchmarks (tables of time and error, no timed asserts)",
                       description="Benchmarks. sim: bead-steps per second per integrator and "
                       "time to 1e-3 in R^-1 against scipy's solve_ivp. critical: the "
                       "critical-drive searches and the paper's procedure. work-precision: "
                       "error against time for every method (PNG + markdown) and cost against "
                       "N. env: environment steps per second. periodic: the periodic-orbit "
                       "model's Gamma_c against the time-domain search, its critical curve, "
                       "its cost against N and its work-precision.")
    p.add_argument("which", choices=["sim", "critical", "work-precision", "env", "periodic"])
    p.add_argument("--quick", action="store_true",
                   help="a reduced run (CI smoke test of the benchmark code)")
    p.add_argument("--out", default="out/bench", help="folder for figures and tables "
                   "(work-precision; default out/bench)")
    p.add_argument("--omega", type=float, default=120.0,
                   help="drive frequency for 'critical' in rad/s (default 120)")

    def run(args: argparse.Namespace) -> int:
        if args.which == "work-precision":
            check_output_dir(args.out)
        if args.which == "sim":
            from analysis.bench import bench_sim

            print(bench_sim(quick=args.quick))
        elif args.which == "critical":
            from analysis.bench import bench_critical

            print(bench_critical(omega=args.omega, quick=args.quick))
        elif args.which == "work-precision":
            from analysis.workprecision import write_report

            print(write_report(args.out, quick=args.quick))
            print(f"\nwrote {args.out}/work_precision_response.png, "
                  f"{args.out}/work_precision_gamma_c.png, {args.out}/scaling.png, "
                  f"{args.out}/work_precision.md")
        elif args.which == "periodic":
            from analysis.bench_periodic import bench_periodic

            print(bench_periodic(quick=args.quick))
        else:
            from analysis.bench_env import bench_env

            print(bench_env(quick=args.quick))
        return 0

    p.set_defaults(func=run)


def add_cmd_critical(sub: argparse._SubParsersAction) -> None:
    """``shakenv critical``: Gamma_c at one or more frequencies."""
    p = sub.add_parser("critical", help="critical Froude number Gamma_c(w0) of a column",
                       description="Find the critical Froude number at each --omega with "
                       "the chosen model and search; prints a table.")
    add_column_options(p)
    p.add_argument("--omega", type=float, nargs="+", default=[120.0],
                   help="drive frequencies in rad/s (default 120)")
    p.add_argument("--rtol", type=float, default=1e-3, help="relative tolerance (default 1e-3)")
    p.add_argument("--criterion", choices=["geometric", "force"], default="geometric")
    p.add_argument("--model", choices=["nonlinear", "linear", "continuum", "auto"],
                   default="nonlinear")
    p.add_argument("--search", choices=["brent", "bisect"], default="brent")

    def run(args: argparse.Namespace) -> int:
        from analysis.critical import critical_curve

        col = column_from_args(args)
        if len(args.omega) > MAX_CRITICAL_OMEGAS:
            raise ValueError(f"--omega takes at most {MAX_CRITICAL_OMEGAS} frequencies, got "
                             f"{len(args.omega)}")
        res = critical_curve(col, args.omega, rtol=args.rtol, criterion=args.criterion,
                             model=args.model, search=args.search)
        print("| omega (rad/s) | Gamma_c | A0 (m) | model | error bound | converged | "
              "simulations | wall (s) |")
        print("|---:|---:|---:|---|---:|---|---:|---:|")
        for r in res:
            print(f"| {r.omega:g} | {r.gamma:.5g} | {r.amplitude:.4e} | {r.model} | "
                  f"{r.error_bound:.1e} | {'yes' if r.converged else 'no'} | "
                  f"{r.n_simulations} | {r.wall_time:.2f} |")
        failed = [r for r in res if not r.converged]
        for r in failed:  # the reason, one line each, after the table
            print(f"omega = {r.omega:g} rad/s: {r.message}", file=sys.stderr)
        return 1 if failed else 0

    p.set_defaults(func=run)


def add_cmd_sweep(sub: argparse._SubParsersAction) -> None:
    """``shakenv sweep``: a resumable parameter sweep of Gamma_c (see analysis.sweep)."""
    from analysis.sweep import add_cmd_sweep as _add

    _add(sub)
