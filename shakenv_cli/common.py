"""Helpers shared by the commands: column options, output folders, argument types."""

from __future__ import annotations

import argparse

from shakenv import Column

__all__ = ["MAX_CRITICAL_OMEGAS", "MAX_THEORY_POINTS", "add_column_options",
           "check_output_dir", "column_from_args", "count", "json_dict"]

#: Most frequencies of ``shakenv theory``'s grid (a table of 100k rows is already a file).
MAX_THEORY_POINTS = 100_000
#: Most frequencies of one ``shakenv critical`` call.
MAX_CRITICAL_OMEGAS = 1000


def check_output_dir(path, option: str = "--out"):
    """Refuse (ValueError) an output folder that cannot be created or written, before any
    work: a component that is a regular file, a folder without write permission, or one
    where creating it or a file in it fails. Creates the folder."""
    import os
    import tempfile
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
    # and try it: os.access says yes to root everywhere, and knows nothing of read-only
    # or pseudo file systems (/proc); the folder is made now, as the command would
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".shakenv-probe-"):
            pass
    except OSError as exc:
        raise ValueError(f"{option} {p}: cannot write there "
                         f"({exc.strerror or type(exc).__name__})") from None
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


def count(lo: int, hi: int):
    """An argparse type: an integer in [lo, hi] (counts that would otherwise run unbounded)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {value}")
        return value

    parse.__name__ = "int"
    return parse


def json_dict(text: str) -> dict:
    import json

    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not valid JSON ({e}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value
