"""Text tables of the continuum theory's numbers (markdown, or CSV for machines)."""

from __future__ import annotations

import csv as _csv
import io
import math

import numpy as np

from analysis import theory
from shakenv.column import Column

__all__ = ["critical_table", "theory_grid_table", "theory_table"]


def _fmt(x: float, digits: int = 6) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def _freq(w: float) -> str:
    return _fmt(w) if math.isinf(w) else f"{w:.4f}"


def theory_table(column: Column) -> str:
    """Markdown table of the theory's summary numbers for ``column``.

    Rows: the first three elastic resonances w_1..w_3 (rad/s), the global minimum of
    R^{-1} (its frequency in rad/s and its value), and w_max, the upper end of the
    amplifying range R^{-1} < 1 (rad/s; inf for beta = 0).
    """
    res = theory.resonances(column, 3)
    rmin = theory.response_minimum(column)
    wmax = theory.omega_max(column)
    rows = [
        *[(f"elastic resonance w_{k + 1}", _freq(w), "rad/s") for k, w in enumerate(res)],
        ("response minimum: omega", _freq(rmin.omega), "rad/s"),
        ("response minimum: R^{-1}", _fmt(rmin.value), "1"),
        ("omega_max (R^{-1} = 1)", _freq(wmax), "rad/s"),
    ]
    lines = [
        f"Continuum theory for {column.describe()}",
        "",
        "| quantity | value | unit |",
        "|---|---:|---|",
        *[f"| {q} | {v} | {u} |" for q, v, u in rows],
    ]
    return "\n".join(lines)


_GRID_COLUMNS = ("omega_rad_s", "R_inv", "R_inv_elastic", "R_inv_taylor2", "R_inv_taylor4")


def theory_grid_table(column: Column, omegas, csv: bool = False) -> str:
    """R^{-1} on a frequency grid: continuum, elastic, Taylor order 2 and order 4.

    Parameters
    ----------
    column : Column
        The column.
    omegas : array_like
        Frequencies in rad/s (finite, >= 0), shape (n,).
    csv : bool
        CSV with a header line (columns ``omega_rad_s, R_inv, R_inv_elastic,
        R_inv_taylor2, R_inv_taylor4``) instead of a markdown table.

    Returns
    -------
    str
        The table, one row per frequency.
    """
    w = np.atleast_1d(np.asarray(omegas, dtype=np.float64))
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"omegas must be a non-empty 1-d array of rad/s, got shape {w.shape}")
    cols = np.column_stack([
        w,
        theory.inverse_response(column, w),
        theory.inverse_response_elastic(column, w),
        theory.taylor_inverse_response(column, w, order=2),
        theory.taylor_inverse_response(column, w, order=4),
    ])
    if csv:
        return _to_csv(cols)
    lines = [
        "| omega (rad/s) | R^-1 | R^-1 elastic | Taylor order 2 | Taylor order 4 |",
        "|---:|---:|---:|---:|---:|",
        *["| " + " | ".join(_fmt(x, 8) for x in row) + " |" for row in cols],
    ]
    return "\n".join(lines)


def _to_csv(cols: np.ndarray) -> str:
    buf = io.StringIO()
    writer = _csv.writer(buf, lineterminator="\n")
    writer.writerow(_GRID_COLUMNS)
    writer.writerows([[repr(float(x)) for x in row] for row in cols])
    return buf.getvalue().rstrip("\n")


def critical_table(column: Column, omegas=(50.0, 100.0, 120.0, 150.0, 180.0),
                   rtol: float = 1e-3, progress: bool = True) -> str:
    """Markdown table: R^{-1} (continuum, discrete linear) and the nonlinear Gamma_c
    (geometric and force criteria to ``rtol``, by ``auto``: the header names the models
    that answered) with their deviations from theory."""
    from analysis.critical import critical_curve, linear_threshold

    om = np.asarray(omegas, dtype=float)
    geo = critical_curve(column, om, rtol=rtol, criterion="geometric", progress=progress)
    force = critical_curve(column, om, rtol=rtol, criterion="force", progress=progress)
    cont = theory.inverse_response(column, om)
    lin = linear_threshold(column, om)
    def models(results) -> str:
        return " / ".join(dict.fromkeys(r.model for r in results))

    lines = [f"Column: {column.describe()}; Gamma_c to rtol {rtol:g} by model auto: "
             f"geometric answered by {models(geo)}, force by {models(force)}.",
             "",
             f"| w0 (rad/s) | R^-1 continuum | R^-1 linear (N = {column.n_beads}) | "
             "Gamma_c geometric | Gamma_c force | geometric vs theory | force vs theory |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    for w, c, li, g, f in zip(om, cont, lin, geo, force, strict=True):
        lines.append(f"| {w:g} | {c:.4f} | {li:.4f} | {g.gamma:.4f} | {f.gamma:.4f} | "
                     f"{g.gamma / c - 1:+.1%} | {f.gamma / c - 1:+.1%} |")
    return "\n".join(lines)
