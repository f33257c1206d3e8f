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
    return parser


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
