"""Figures of a sweep store (``analysis.sweep``): simulation beside the continuum theory.

* ``phase_diagram``: Gamma_c over (w0, beta), a pcolormesh of the stored points (log beta
  axis when beta > 0 spans a decade or more), with the sweep's own Gamma_c = 1 contour,
  the theory's R^{-1} = 1 contour and the theory's minimum locus (for each beta the w0
  of the deepest well of R^{-1}). With a single beta it is Gamma_c(w0) beside R^{-1}(w0).
* ``omega_max``: the paper's Fig. 3, w_max(beta), from the simulation (the upper end of
  the amplifying range Gamma_c < 1, interpolated between sweep frequencies) beside the
  theory's ``omega_max``.

Only rows with status "ok" are drawn. Rows are grouped by everything but (omega, beta):
the column's n_beads, kappa, length, gravity and the criterion and search options; each
group gets its own pair of figures, named by what tells the groups apart when there are
several (``phase_diagram_force.png`` and ``phase_diagram_geometric.png``; ``_1``, ``_2``,
... where the differing values make no plain file name).
Drawn with ``matplotlib.figure.Figure`` (no pyplot state, any backend).
"""

from __future__ import annotations

import contextlib
import math
import os
import sqlite3
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from shakenv import Column
from shakenv.models.continuum import inverse_response

__all__ = ["omega_max_from_sweep", "sweep_figures"]

_GROUP = ("n_beads", "kappa", "length", "gravity", "criterion", "requested_model", "rtol",
          "requested_search", "max_gamma", "sim_options")
_W_LABEL = r"drive frequency $\omega_0$ (rad/s)"
_B_LABEL = r"dissipative constant $\beta$ (m$^2$/s)"
_G_LABEL = r"critical Froude number $\Gamma_c = A_0\omega_0^2/g$"


# --------------------------------------------------------------------------- theory
def _theory() -> tuple[Callable[[Column], float], Callable[[Column], float]]:
    """(omega_max, omega of the minimum of R^{-1}) of the theory, in rad/s."""
    try:
        from analysis.theory import omega_max, response_minimum
    except ImportError:  # analysis.theory absent: dense-grid versions of the same
        return _grid_omega_max, _grid_min_omega
    return omega_max, lambda c: response_minimum(c).omega


def _grid(column: Column) -> tuple[np.ndarray, np.ndarray]:
    # 40 well spacings, 200 points each: resolves the wells of R^{-1}
    spacing = math.pi * math.sqrt(1.5 * column.kappa) / (1.2 * column.length_scale)
    w = np.linspace(spacing / 200, 40 * spacing, 8000)
    return w, inverse_response(column, w)


def _or_nan(f: Callable[[Column], float], column: Column) -> float:
    """f(column), or NaN where the theory refuses the column (e.g. a beta so large that
    1 - min R^{-1} is at the rounding level): the curve is then drawn where it exists,
    and the sweep's own points are drawn whatever the theory says."""
    try:
        return float(f(column))
    except ValueError:
        return math.nan


def _grid_omega_max(column: Column) -> float:
    if column.beta == 0:
        return math.inf
    w, r = _grid(column)
    k = int(np.argmax(r >= 1.0))
    if r[k] < 1.0:
        return math.nan
    return float(np.interp(1.0, [r[k - 1], r[k]], [w[k - 1], w[k]]))


def _grid_min_omega(column: Column) -> float:
    w, r = _grid(column)
    return float(w[np.argmin(r)])


# --------------------------------------------------------------------------- data
def _read_ok(store: Path) -> list[dict]:
    uri = f"{store.resolve().as_uri()}?mode=ro"
    with contextlib.closing(sqlite3.connect(uri, uri=True)) as con:
        con.row_factory = sqlite3.Row
        rows = con.execute("select * from results where status = 'ok' and gamma is not null"
                           ).fetchall()
    return [dict(r) for r in rows]


def omega_max_from_sweep(omega: np.ndarray, gamma: np.ndarray) -> tuple[float, bool]:
    """Upper end of the amplifying range Gamma_c < 1 from a sampled curve Gamma_c(w).

    Like the theory's ``omega_max`` it is the first crossing: starting at the lowest
    sampled w with Gamma_c < 1, the first later sample with Gamma_c >= 1 ends the range,
    and the crossing is linearly interpolated between it and the sample before.

    Parameters
    ----------
    omega : ndarray, shape (n,)
        Frequencies in rad/s, increasing.
    gamma : ndarray, shape (n,)
        Gamma_c at ``omega``.

    Returns
    -------
    (float, bool)
        w_max in rad/s and whether it is only a lower bound (the sweep ends while still
        below 1: then w_max is its largest frequency). (nan, False) if no Gamma_c < 1.
    """
    below = np.flatnonzero(gamma < 1.0)
    if below.size == 0:
        return math.nan, False
    i0 = int(below[0])
    above = np.flatnonzero(gamma[i0:] >= 1.0)
    if above.size == 0:
        return float(omega[-1]), True
    j = i0 + int(above[0])
    g0, g1 = gamma[j - 1], gamma[j]
    return float(omega[j - 1] + (omega[j] - omega[j - 1]) * (1.0 - g0) / (g1 - g0)), False


def _edges(x: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around sorted centres x (geometric midpoints on a log axis)."""
    if x.size == 1:
        return np.array([x[0] * 0.9, x[0] * 1.1]) if x[0] else np.array([-0.5, 0.5])
    y = np.log(x) if log else x
    mid = 0.5 * (y[1:] + y[:-1])
    e = np.concatenate([[y[0] - (mid[0] - y[0])], mid, [y[-1] + (y[-1] - mid[-1])]])
    return np.exp(e) if log else e


def _describe(key: dict) -> str:
    return (f"N={key['n_beads']}, L={key['length']:g} m, kappa={key['kappa']:g} m²/s², "
            f"{key['criterion']}, {key['requested_model']}, rtol={key['rtol']:g}")


def _save(fig: Figure, base: Path, formats: tuple[str, ...]) -> list[Path]:
    out = []
    for ext in formats:
        p = base.with_suffix(f".{ext}")
        fig.savefig(p, dpi=150, bbox_inches="tight")
        out.append(p)
    return out


# --------------------------------------------------------------------------- figures
def _phase_diagram(rows: list[dict], key: dict, base: Path, formats, theory) -> list[Path]:
    omegas = np.array(sorted({r["omega"] for r in rows}))
    betas = np.array(sorted({r["beta"] for r in rows}))
    col = Column(n_beads=key["n_beads"], length=key["length"], kappa=key["kappa"],
                 beta=float(betas[0]), gravity=key["gravity"])
    fig = Figure(figsize=(7.0, 4.8))
    ax = fig.add_subplot()
    w_fine = np.linspace(omegas[0], omegas[-1], 400)
    if betas.size == 1:
        rs = sorted(rows, key=lambda r: r["omega"])
        ax.plot([r["omega"] for r in rs], [r["gamma"] for r in rs], "o-", ms=4,
                label=f"sweep ({key['requested_model']})")
        ax.plot(w_fine, inverse_response(col, w_fine), "k--", lw=1,
                label=r"theory $R^{-1}(\omega_0)$")
        ax.axhline(1.0, color="0.6", lw=0.8)
        ax.set_ylabel(_G_LABEL)
        ax.set_title(f"beta = {betas[0]:g} m²/s; {_describe(key)}", fontsize=8)
        ax.legend(fontsize=8)
    else:
        grid = np.full((betas.size, omegas.size), np.nan)
        bi = {b: i for i, b in enumerate(betas)}
        wi = {w: i for i, w in enumerate(omegas)}
        for r in rows:
            grid[bi[r["beta"]], wi[r["omega"]]] = r["gamma"]
        log_b = bool(betas[0] > 0 and betas[-1] / betas[0] >= 10)
        finite = grid[np.isfinite(grid) & (grid > 0)]
        span = float(max(np.max(finite), 1.0 / np.min(finite), 1.5))
        # diverging around Gamma_c = 1: blue amplifies (the top separates below g)
        mesh = ax.pcolormesh(_edges(omegas, False), _edges(betas, log_b),
                             np.ma.masked_invalid(grid), cmap="RdBu_r",
                             norm=LogNorm(1.0 / span, span), shading="flat")
        fig.colorbar(mesh, ax=ax, label=_G_LABEL)
        if log_b:
            ax.set_yscale("log")
        handles = []
        if omegas.size >= 2 and np.nanmin(grid) < 1.0 < np.nanmax(grid):
            cs = ax.contour(omegas, betas, np.ma.masked_invalid(grid), levels=[1.0],
                            colors="k", linewidths=1.5)
            handles.append((cs.legend_elements()[0][0],
                            f"sweep ({key['requested_model']}) " + r"$\Gamma_c = 1$"))
        b_fine = (np.geomspace(betas[0], betas[-1], 120) if log_b
                  else np.linspace(betas[0], betas[-1], 120))
        rinv = np.array([inverse_response(col.replace(beta=float(b)), w_fine) for b in b_fine])
        if np.nanmin(rinv) < 1.0 < np.nanmax(rinv):
            cs = ax.contour(w_fine, b_fine, rinv, levels=[1.0], colors="k",
                            linestyles="--", linewidths=1.0)
            handles.append((cs.legend_elements()[0][0], r"theory $R^{-1} = 1$"))
        w_min = np.array([_or_nan(theory[1], col.replace(beta=float(b))) for b in b_fine])
        inside = (w_min >= omegas[0]) & (w_min <= omegas[-1])
        if inside.any():
            (ln,) = ax.plot(np.where(inside, w_min, np.nan), b_fine, ":", color="k", lw=1.5)
            handles.append((ln, r"theory: $\omega_0$ of min $R^{-1}$"))
        if handles:
            ax.legend(*zip(*handles, strict=True), fontsize=8, loc="best")
        ax.set_ylabel(_B_LABEL)
        ax.set_title(f"Gamma_c over (omega_0, beta); {_describe(key)}", fontsize=8)
    ax.set_xlabel(_W_LABEL)
    return _save(fig, base, formats)


def _omega_max_figure(rows: list[dict], key: dict, base: Path, formats, theory) -> list[Path]:
    betas = np.array(sorted({r["beta"] for r in rows}))
    col = Column(n_beads=key["n_beads"], length=key["length"], kappa=key["kappa"],
                 beta=float(betas[0]), gravity=key["gravity"])
    sim = []
    for b in betas:
        rs = sorted((r for r in rows if r["beta"] == b), key=lambda r: r["omega"])
        w = np.array([r["omega"] for r in rs])
        g = np.array([r["gamma"] for r in rs])
        sim.append(omega_max_from_sweep(w, g))
    w_sim = np.array([s[0] for s in sim])
    bound = np.array([s[1] for s in sim])
    positive = betas[betas > 0]
    log_b = bool(positive.size and (positive.size == 1 or positive[-1] / positive[0] >= 10))
    if positive.size:
        lo, hi = positive[0], positive[-1]
        if hi / lo < 10:
            lo, hi = lo / 3.0, hi * 3.0
        b_fine = np.geomspace(lo, hi, 80) if log_b else np.linspace(lo, hi, 80)
        w_th = np.array([_or_nan(theory[0], col.replace(beta=float(b))) for b in b_fine])
    fig = Figure(figsize=(6.0, 4.5))
    ax = fig.add_subplot()
    if positive.size:
        ax.plot(b_fine, w_th, "k-", lw=1.2, label=r"theory: $R^{-1}(\omega_{max}) = 1$")
    ok = np.isfinite(w_sim) & ~bound
    who = f"sweep ({key['requested_model']})"
    ax.plot(betas[ok], w_sim[ok], "o", color="C3", label=f"{who}: interpolated crossing")
    if (bound & np.isfinite(w_sim)).any():
        ax.plot(betas[bound], w_sim[bound], "^", mfc="none", color="C3",
                label=who + r": $\geq$ (sweep ends with $\Gamma_c < 1$)")
    if log_b:
        ax.set_xscale("log")
    ax.set_xlabel(_B_LABEL)
    ax.set_ylabel(r"upper end of the amplifying range $\omega_{max}$ (rad/s)")
    ax.set_title(f"Fig. 3: omega_max(beta); {_describe(key)}", fontsize=8)
    ax.legend(fontsize=8)
    return _save(fig, base, formats)


def sweep_figures(store: str | os.PathLike, out_dir: str | os.PathLike, *,
                  formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Write the phase diagram and Fig. 3 (w_max(beta)) of every group of a store.

    Parameters
    ----------
    store : path
        A sweep store (``analysis.sweep``).
    out_dir : path
        Created if missing.
    formats : tuple of str
        File types, each written for every figure.

    Returns
    -------
    list of Path
        The files written (``phase_diagram[_suffix].png``, ``.pdf``,
        ``omega_max[_suffix]...``; ``_group_suffixes``).
    """
    from analysis.sweep import check_store

    path = check_store(store)
    rows = _read_ok(path)
    if not rows:
        raise ValueError(f"store {path} has no successful points to draw")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in _GROUP), []).append(r)
    theory = _theory()
    written: list[Path] = []
    suffixes = _group_suffixes(list(groups))
    for k, rs in sorted(groups.items(), key=lambda kv: str(kv[0])):
        key = dict(zip(_GROUP, k, strict=True))
        suffix = suffixes[k]
        written += _phase_diagram(rs, key, out / f"phase_diagram{suffix}", formats, theory)
        written += _omega_max_figure(rs, key, out / f"omega_max{suffix}", formats, theory)
    return written


#: short names of the grouping fields in file names
_SUFFIX_NAMES = {"n_beads": "N", "kappa": "kappa", "length": "L", "gravity": "g",
                 "criterion": "", "requested_model": "", "rtol": "rtol",
                 "requested_search": "", "max_gamma": "maxgamma", "sim_options": "sim"}


def _group_suffixes(keys: list[tuple]) -> dict[tuple, str]:
    """A file-name suffix per group, from the fields in which the groups differ
    ("_force" and "_geometric" for a store with both criteria; "_N30_force", ...);
    "" for a single group, "_1", "_2", ... where the values make no plain name."""
    if len(keys) == 1:
        return {keys[0]: ""}
    varying = [i for i in range(len(_GROUP)) if len({k[i] for k in keys}) > 1]

    def part(i: int, v) -> str:
        name = _SUFFIX_NAMES[_GROUP[i]]
        text = f"{v:g}" if isinstance(v, float) else str(v)
        return f"{name}{text}"

    named = {k: "_" + "_".join(part(i, k[i]) for i in varying) for k in keys}
    plain = all(all(c.isalnum() or c in "_.+-" for c in sfx) for sfx in named.values())
    if plain and len(set(named.values())) == len(keys):
        return named
    ordered = sorted(keys, key=str)
    return {k: f"_{n}" for n, k in enumerate(ordered, start=1)}
