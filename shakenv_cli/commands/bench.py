"""``shakenv bench ...``: benchmarks that print tables (no timed asserts)."""

from __future__ import annotations

import argparse

from shakenv_cli.common import (
    check_output_dir,
)


def register(sub: argparse._SubParsersAction) -> None:
    """``shakenv bench sim|critical|work-precision|env``: benchmarks that print tables."""
    p = sub.add_parser("bench", help="benchmarks (tables of time and error, no timed asserts)",
                       description="Benchmarks. sim: bead-steps per second per integrator and "
                       "time to 1e-3 in R^-1 against scipy's solve_ivp. critical: the "
                       "critical-drive searches and the paper's procedure. work-precision: "
                       "error against time for every method (PNG + markdown) and cost against "
                       "N. env: environment steps per second. periodic: the periodic-orbit "
                       "model's Gamma_c against the time-domain search, its critical curve, "
                       "its cost against N and its work-precision.")
    p.add_argument("which", choices=["sim", "critical", "work-precision", "env", "periodic", "fit"])
    p.add_argument("--quick", action="store_true",
                   help="a reduced run (CI smoke test of the benchmark code)")
    p.add_argument("--out", default="out/bench", help="folder for figures and tables "
                   "(work-precision, periodic; default out/bench)")
    p.add_argument("--omega", type=float, default=120.0,
                   help="drive frequency for 'critical' in rad/s (default 120)")

    def run(args: argparse.Namespace) -> int:
        if args.which == "work-precision":
            check_output_dir(args.out)
        if args.which == "sim":
            from tooling.bench import bench_sim

            print(bench_sim(quick=args.quick))
        elif args.which == "critical":
            from tooling.bench import bench_critical

            print(bench_critical(omega=args.omega, quick=args.quick))
        elif args.which == "work-precision":
            from tooling.workprecision import write_report

            print(write_report(args.out, quick=args.quick))
            print(f"\nwrote {args.out}/work_precision_response.png, "
                  f"{args.out}/work_precision_gamma_c.png, {args.out}/scaling.png, "
                  f"{args.out}/work_precision.md")
        elif args.which == "fit":
            from analysis.inverse import bench_fit

            print(bench_fit(quick=args.quick))
        elif args.which == "periodic":
            from tooling.bench_periodic import bench_periodic

            check_output_dir(args.out)
            print(bench_periodic(quick=args.quick, out_dir=args.out))
        else:
            from tooling.bench_env import bench_env

            bench_env(quick=args.quick, echo=True)
        return 0

    p.set_defaults(func=run)
