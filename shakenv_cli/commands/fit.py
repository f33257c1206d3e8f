"""``shakenv fit``: material constants from a CSV of measured onsets (``analysis.inverse``).

``register(subparsers)`` registers the sub-command; ``read_onsets(path)`` reads and checks
the CSV (columns omega in rad/s, gamma_c, optionally sigma; a header row; blank lines and
lines starting with # are skipped). Every problem with the file or its data is a ValueError
naming the file, the line and the row, which the ``shakenv`` command prints as one line
(exit status 2, no traceback).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

__all__ = ["CSV_COLUMNS", "read_onsets", "register"]

#: Accepted CSV columns (lower case): the required two and the optional sigma.
CSV_COLUMNS = ("omega", "gamma_c", "sigma")
#: Most rows a data file may have (an onset measurement is one row per frequency).
MAX_ROWS = 10_000


def read_onsets(path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, list[str]]:
    """Read a CSV of onsets: (omegas rad/s, gamma_c, sigma or None, row labels).

    The values are not checked beyond being numbers (``analysis.inverse.check_data`` does
    that, with the labels naming the rows: "DATA.csv row 3 (line 5)").

    Raises
    ------
    ValueError
        No header, a missing required column, an unknown or repeated column, a row with
        the wrong number of fields, a field that is not a number, no data rows.
    OSError
        The file cannot be read.
    """
    p = Path(path)
    name = p.name
    with p.open(newline="", encoding="utf-8-sig") as fh:
        try:
            lines = list(enumerate(csv.reader(fh), start=1))
        except csv.Error as exc:
            raise ValueError(f"{name}: not a readable CSV file ({exc})") from None
        except UnicodeDecodeError as exc:
            raise ValueError(f"{name}: not a UTF-8 text file (byte {exc.start}: "
                             f"{exc.reason}); save the CSV as UTF-8") from None
    rows = [(n, [f.strip() for f in r]) for n, r in lines
            if r and any(f.strip() for f in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ValueError(f"{name}: no header row (expected the columns omega, gamma_c and "
                         "optionally sigma)")
    head_line, header = rows[0]
    cols = [h.lower() for h in header]
    for c in cols:
        if c not in CSV_COLUMNS:
            raise ValueError(f"{name} line {head_line}: unknown column {c!r} in the header "
                             f"(expected omega, gamma_c and optionally sigma)")
        if cols.count(c) > 1:
            raise ValueError(f"{name} line {head_line}: column {c!r} appears twice")
    for c in ("omega", "gamma_c"):
        if c not in cols:
            raise ValueError(f"{name} line {head_line}: the header has no {c!r} column "
                             f"(got {', '.join(header)})")
    data = rows[1:]
    if not data:
        raise ValueError(f"{name}: no data rows after the header")
    if len(data) > MAX_ROWS:
        raise ValueError(f"{name}: {len(data)} data rows, at most {MAX_ROWS}")
    values = {c: [] for c in cols}
    labels = []
    for i, (line, fields) in enumerate(data, start=1):
        label = f"{name} row {i} (line {line})"
        if len(fields) != len(cols):
            raise ValueError(f"{label}: {len(fields)} field(s), the header has {len(cols)}")
        for c, f in zip(cols, fields, strict=True):
            try:
                v = float(f)
            except ValueError:
                raise ValueError(f"{label}: {c} = {f!r} is not a number") from None
            values[c].append(v)
        labels.append(label)
    sigma = np.array(values["sigma"]) if "sigma" in values else None
    return np.array(values["omega"]), np.array(values["gamma_c"]), sigma, labels


def _finite_or_none(v):
    return v if isinstance(v, float | int) and math.isfinite(v) else None


def _json_safe(obj):
    """obj with every non-finite float replaced by None (strict JSON has no NaN or
    Infinity), recursively through dicts, lists and tuples."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _interval_end(v):
    """An interval end for JSON: None where it is open (the profile reached the search
    bound: ln p = -inf or +inf, i.e. p = 0 or inf) or undetermined (NaN)."""
    return v if isinstance(v, float | int) and math.isfinite(v) and v > 0 else None


def _fit_json(fit) -> dict:
    """The numbers of a MaterialFit as JSON-ready values."""
    out = {"model": fit.model, "criterion": fit.criterion, "fitted": list(fit.fitted),
           "kappa": fit.kappa, "beta": fit.beta,
           "kappa_stderr": _finite_or_none(fit.kappa_stderr),
           "beta_stderr": _finite_or_none(fit.beta_stderr),
           "intervals": {k: [_interval_end(a), _interval_end(b)]
                         for k, (a, b) in fit.intervals.items()},
           "interval_method": fit.interval_method, "level": fit.level,
           "linear_intervals": {k: [_interval_end(a), _interval_end(b)]
                                for k, (a, b) in fit.linear_intervals.items()},
           "covariance": np.asarray(fit.covariance).tolist(), "chi2": fit.chi2,
           "dof": fit.dof, "p_value": _finite_or_none(fit.p_value),
           "sigma_estimated": fit.sigma_estimated,
           "omegas": fit.omegas.tolist(), "gammas": fit.gammas.tolist(),
           "sigma": fit.sigma.tolist(), "model_gammas": fit.model_gammas.tolist(),
           "residuals": fit.residuals.tolist(), "identifiable": fit.identifiable,
           "identifiability": fit.identifiability, "converged": fit.converged,
           "message": fit.message, "start": fit.start,
           "n_model_evaluations": fit.n_model_evaluations,
           "n_jacobian_evaluations": fit.n_jacobian_evaluations,
           "n_start_evaluations": fit.n_start_evaluations,
           "wall_time": fit.wall_time, "column": {
               "n_beads": fit.column.n_beads, "length": fit.column.length,
               "gravity": fit.column.gravity}}
    return _json_safe(out)


def register(sub: argparse._SubParsersAction) -> None:
    """``shakenv fit DATA.csv --n-beads N --length L``: kappa and beta from onsets."""
    p = sub.add_parser(
        "fit", help="fit the material constants kappa, beta to measured onsets (CSV)",
        description="Fit kappa (m^2/s^2) and beta (m^2/s) of a column of known N, L and g to "
        "measured onsets: a CSV with a header and the columns omega (rad/s), gamma_c "
        "(dimensionless) and optionally sigma (standard error of gamma_c; without it the "
        "relative errors are taken equal and estimated from the scatter). Prints the "
        "estimates with their intervals, the goodness of fit and the identifiability "
        "verdict; with --out writes fit.png, fit.pdf and fit.json. Exit status 0 when the "
        "fit converged, 1 when not, 2 on bad input. --bench runs the benchmark instead.")
    p.add_argument("data", nargs="?", help="CSV file: omega, gamma_c[, sigma]")
    g = p.add_argument_group("column (SI units)")
    g.add_argument("--n-beads", type=int, help="number of moving beads N (required)")
    g.add_argument("--length", type=float, help="column height L in m (required)")
    g.add_argument("--gravity", type=float, default=9.81, help="g in m/s^2 (default 9.81)")
    g.add_argument("--kappa", type=float, default=2.8e4,
                   help="starting kappa in m^2/s^2 (default 2.8e4); the fixed value when "
                   "not fitted")
    g.add_argument("--beta", type=float, default=127.0,
                   help="starting beta in m^2/s (default 127); the fixed value when not "
                   "fitted")
    p.add_argument("--criterion", choices=["force", "geometric"], default="force",
                   help="onset criterion of the data (default force; the periodic model "
                   "answers only it)")
    p.add_argument("--model", choices=["periodic", "continuum", "linear"],
                   default="periodic", help="model fitted (default periodic: nonlinear)")
    p.add_argument("--fit", nargs="+", choices=["kappa", "beta"], default=["kappa", "beta"],
                   help="parameters to fit (default both)")
    p.add_argument("--intervals", choices=["profile", "linear", "bootstrap"],
                   default="profile", help="interval method (default profile likelihood)")
    p.add_argument("--level", type=float, default=0.95,
                   help="coverage probability of the intervals (default 0.95)")
    p.add_argument("--rtol", type=float, default=None,
                   help="tolerance of the periodic onsets (default: a twentieth of the "
                   "smallest relative sigma)")
    p.add_argument("--no-stability", action="store_true",
                   help="skip the Floquet check of the onset orbits at the estimate")
    p.add_argument("--out", default=None, help="folder for fit.png, fit.pdf and fit.json")
    p.add_argument("--bench", action="store_true",
                   help="run the fit benchmark (8 onsets, periodic model) and print it")

    def run(args: argparse.Namespace) -> int:
        from analysis.inverse import bench_fit, fit_material, plot_fit
        from shakenv import Column

        if args.bench:
            print(bench_fit())
            return 0
        if args.data is None:
            raise ValueError("give the data file (DATA.csv), or --bench")
        if args.n_beads is None or args.length is None:
            raise ValueError("--n-beads and --length are required: they are the "
                             "experiment's, not the paper's")
        if args.out is not None:
            from shakenv_cli.common import check_output_dir

            check_output_dir(args.out)
        column = Column(n_beads=args.n_beads, length=args.length, kappa=args.kappa,
                        beta=args.beta, gravity=args.gravity)
        om, ga, sg, labels = read_onsets(args.data)
        # bad rows are named by the file's line (fit_material checks the data first)
        fit = fit_material(column, om, ga, sigma=sg, criterion=args.criterion,
                           model=args.model, fit=tuple(args.fit), intervals=args.intervals,
                           level=args.level, rtol="auto" if args.rtol is None else args.rtol,
                           stability=not args.no_stability, warn=False, labels=labels)
        print(fit.summary())
        if fit.model != "continuum" and fit.start.get("from") == "continuum":
            st = ", ".join(f"{n} = {fit.start[n]:.5g}" for n in fit.fitted)
            print(f"the continuum theory's fit to the same data (the start): {st}")
        if fit.warning:
            print(f"warning: {fit.warning}", file=sys.stderr)
        if args.out is not None:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            theory = None
            if fit.model != "continuum":
                theory = fit_material(column, om, ga, sigma=sg, criterion=args.criterion,
                                      model="continuum", fit=tuple(args.fit),
                                      intervals="linear", warn=False)
            fig = plot_fit(fit, theory_fit=theory)
            for suffix in ("png", "pdf"):
                fig.savefig(out / f"fit.{suffix}", dpi=150)
            (out / "fit.json").write_text(json.dumps(_fit_json(fit), indent=2, allow_nan=False))
            for suffix in ("png", "pdf", "json"):
                print(out / f"fit.{suffix}")
        return 0 if fit.converged else 1

    p.set_defaults(func=run)
