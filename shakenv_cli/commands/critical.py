"""``shakenv critical``: the critical Froude number at one or more frequencies."""

from __future__ import annotations

import argparse
import sys

from shakenv.models import model_names
from shakenv_cli.common import (
    MAX_CRITICAL_OMEGAS,
    add_column_options,
    column_from_args,
)


def register(sub: argparse._SubParsersAction) -> None:
    """``shakenv critical``: Gamma_c at one or more frequencies."""
    p = sub.add_parser("critical", help="critical Froude number Gamma_c(w0) of a column",
                       description="Find the critical Froude number at each --omega with "
                       "the chosen model and search; prints a table.")
    add_column_options(p)
    p.add_argument("--omega", type=float, nargs="+", default=[120.0],
                   help="drive frequencies in rad/s (default 120)")
    p.add_argument("--rtol", type=float, default=1e-3, help="relative tolerance (default 1e-3)")
    p.add_argument("--criterion", choices=["geometric", "force"], default="geometric")
    p.add_argument("--model", choices=model_names(), default="nonlinear",
                   help="the model (shakenv.models.MODELS; nonlinear = timedomain, the "
                   "default; periodic answers the force criterion only)")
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
