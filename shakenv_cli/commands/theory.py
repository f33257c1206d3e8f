"""``shakenv theory``: R^{-1} on a frequency grid and the theory's summary numbers."""

from __future__ import annotations

import argparse

from shakenv_cli.common import (
    MAX_THEORY_POINTS,
    add_column_options,
    column_from_args,
)


def register(sub: argparse._SubParsersAction) -> None:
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

        from tooling.report import theory_grid_table, theory_table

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
