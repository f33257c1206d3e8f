"""The ``shakenv`` command line: top-level parser; each layer registers its subcommands."""

from __future__ import annotations

import argparse
import sys

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from analysis import cli as analysis_cli

    parser = argparse.ArgumentParser(
        prog="shakenv",
        description="Onset of fluidization in a vertically shaken column of Hertzian beads: "
        "theory, simulation, critical drives, figures, benchmarks, RL agents.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    analysis_cli.add_commands(sub)
    _add_demo(sub)
    return parser


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="the main job: theory, critical drives, figures, agents",
                       description="Print the theory table and the critical-drive table for "
                       "the paper's scene, write the figures, and run a short agent "
                       "leaderboard.")
    p.add_argument("--out", default="out", help="output folder (default out)")
    p.add_argument("--no-agents", action="store_true", help="skip the agents' leaderboard")

    def run(args) -> int:
        from pathlib import Path

        from analysis.figures import write_figures
        from analysis.report import critical_table, theory_table
        from shakenv import Column

        col = Column.paper()
        print("## Continuum theory, paper's scene\n")
        print(theory_table(col))
        print("\n## Critical Froude number: theory against the nonlinear simulation\n")
        print(critical_table(col))
        out = Path(args.out)
        print(f"\n## Figures (in {out / 'figures'})\n")
        for path in write_figures(out / "figures"):
            print(path)
        if not args.no_agents:
            try:
                from agents.leaderboard import demo_leaderboard
            except ImportError:  # the agents layer is optional in a minimal install
                return 0
            print("\n## Agents: short leaderboard\n")
            print(demo_leaderboard(out))
        return 0

    p.set_defaults(func=run)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        rc = args.func(args)
    except ValueError as exc:  # bad user input: one clear line, no traceback
        print(f"shakenv {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
