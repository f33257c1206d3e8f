"""Subcommands of the ``shakenv`` command line that live in the analysis layer.

Each subcommand is a function ``add_<name>(subparsers)`` that registers a parser whose
``func`` attribute runs it; ``add_commands`` registers them all. The top-level parser is
built in ``agents.cli`` (the top layer), so that every layer registers its own commands.
"""

from __future__ import annotations

import argparse

from shakenv import Column

__all__ = ["add_commands", "add_column_options", "column_from_args"]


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
