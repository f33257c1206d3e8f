"""The ``shakenv`` command line (the top layer: it imports every other layer)."""

from shakenv_cli.main import COMMANDS, build_parser, main

__all__ = ["COMMANDS", "build_parser", "main"]
