"""The ``shakenv`` command: the top-level parser and its explicit table of sub-commands.

``COMMANDS`` lists every sub-command in the order ``shakenv --help`` shows them, each a
module of ``shakenv_cli.commands`` with ``register(subparsers)``; a new command is one new
module and one new row. User mistakes (bad values, missing files, bad YAML or JSON, an
optional dependency not installed) end in one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

from shakenv_cli.commands import (
    bench,
    critical,
    demo,
    evaluate,
    figures,
    fit,
    learning_curve,
    sweep,
    theory,
    train,
)

__all__ = ["COMMANDS", "build_parser", "main"]

#: (name, module): the sub-commands, in help order
COMMANDS = (
    ("demo", demo),
    ("theory", theory),
    ("critical", critical),
    ("figures", figures),
    ("sweep", sweep),
    ("fit", fit),
    ("bench", bench),
    ("train", train),
    ("evaluate", evaluate),
    ("learning-curve", learning_curve),
)


def build_parser() -> argparse.ArgumentParser:
    """The ``shakenv`` parser with every command of ``COMMANDS`` registered."""
    parser = argparse.ArgumentParser(
        prog="shakenv",
        description="Onset of fluidization in a vertically shaken column of Hertzian beads: "
        "theory, simulation, critical drives, figures, benchmarks, RL agents.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for _name, module in COMMANDS:
        module.register(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that mean a user mistake (not a bug): reported in one line.

    ValueError (bad values, also ParameterTypeError and JSON decoding), OSError (missing
    files, output paths under a regular file or without permission), ImportError (an
    optional dependency not installed), YAML syntax errors and SQLite errors on a store.
    A TypeError or anything else is a bug and keeps its traceback.
    """
    import sqlite3

    errors: list[type[BaseException]] = [ValueError, OSError, ImportError, sqlite3.Error]
    try:
        import yaml

        errors.append(yaml.YAMLError)
    except ImportError:
        pass
    return tuple(errors)


def _one_line(exc: BaseException) -> str:
    """The exception's message on one line (YAML errors span several)."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.strerror}: {exc.filename}"
        if exc.filename2 is not None:
            text += f" -> {exc.filename2}"
    else:
        text = str(exc) or type(exc).__name__
    if isinstance(exc, ImportError) and not str(exc):
        text = f"missing module {exc.name}"
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        rc = args.func(args)
    except _user_errors() as exc:  # bad user input: one clear line, no traceback
        _error_line(args.command, _one_line(exc))
        return 2
    except KeyboardInterrupt:
        _error_line(args.command, "interrupted")
        return 130
    return int(rc or 0)


def _error_line(command: str, text: str) -> None:
    """Close any progress bar first, so that the message starts a line of its own."""
    from analysis.progress import close_all

    close_all()
    sys.stdout.flush()
    print(f"shakenv {command}: error: {text}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
