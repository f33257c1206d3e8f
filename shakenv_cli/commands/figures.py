"""``shakenv figures``: write the figures (PNG and PDF)."""

from __future__ import annotations

import argparse

from shakenv_cli.common import (
    check_output_dir,
)


def register(sub: argparse._SubParsersAction) -> None:
    """``shakenv figures``: write the paper's figures (PNG and PDF) and print their paths."""
    p = sub.add_parser("figures", help="write the paper's figures (PNG and PDF)",
                       description="Write figures as PNG and PDF into --out and print the "
                       "paths. fig1: the paper's Fig. 1 from theory, the linear model, "
                       "simulation and the periodic model, and response: the periodic orbits' "
                       "nonlinear response with folds (about a minute together on 2 idle "
                       "cores, several on a loaded machine); fig2, fig3, fig4: the theory's "
                       "Figs. 2-4 (seconds).")
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--only", nargs="+", metavar="NAME", default=None,
                   help="figure names to write (default: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    def run(args: argparse.Namespace) -> int:
        from tooling.figures import write_figures

        check_output_dir(args.out)
        for path in write_figures(args.out, args.only, progress=not args.no_progress):
            print(path)
        return 0

    p.set_defaults(func=run)
