"""The sweep specification: axes, fixed options, validation, point ids (``analysis.sweep``)."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import itertools
import json
import math
import os
import sqlite3
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analysis.critical import SEARCHES, amplitude_scale, check_sim_options
from analysis.sweep.store import check_store
from shakenv import Column
from shakenv.column import MAX_BEADS, check_finite, check_int, check_rtol, show
from shakenv.models import get_model, model_names

AXES = ("omega", "beta", "n_beads", "kappa", "length", "criterion")
CRITERIA = ("geometric", "force")
LAYOUTS = ("grid", "list")
_FIXED = ("gravity", "rtol", "model", "search", "max_gamma", "sim_options")
_PAPER = Column.paper()
# the grid is enumerated with omega innermost: a column's frequencies run back to back
_ENUM_ORDER = ("n_beads", "length", "kappa", "beta", "criterion", "omega")

#: Most points of one spec (each is a critical-drive search; the ids are held in memory).
MAX_POINTS = 1_000_000



# --------------------------------------------------------------------------- the spec
def _axis_value(name: str, i: int, v: Any) -> Any:
    """Validate one value of axis ``name`` (index ``i``); messages name field and range."""
    where = f"sweep spec: {name}[{i}]"
    if name == "criterion":
        if v not in CRITERIA:
            raise ValueError(f"{where} must be one of {CRITERIA}, got {v!r}")
        return v
    if name == "n_beads":  # the library's one rule: no bool, no str (see from_dict)
        try:
            return check_int(where, v, minimum=1, maximum=MAX_BEADS)
        except ValueError as exc:
            raise type(exc)(str(exc)) from None
    try:
        x = check_finite(name, v)
    except ValueError as exc:
        raise type(exc)(f"{where} must be a finite real number, got {show(v)}") from None
    rules = {"omega": (False, "rad/s"), "beta": (True, "m²/s"), "kappa": (False, "m²/s²"),
             "length": (False, "m")}
    allow_zero, unit = rules[name]
    if x < 0 or (x == 0 and not allow_zero):
        raise ValueError(f"{where} must be finite and {'>= 0' if allow_zero else '> 0'} "
                         f"{unit}, got {show(v)}")
    return x


_NUMERIC_OPTIONS = ("periods", "dt", "transient", "max_bead_steps", "margin_tol")


def _number(v: Any) -> Any:
    """A numeric string of a spec file as a number (YAML 1.1 reads 1e-3 as a string); other
    values unchanged (the constructor refuses strings where numbers belong)."""
    if isinstance(v, str):
        try:
            x = float(v)
        except ValueError:
            return v
        return int(x) if x.is_integer() and "." not in v and "e" not in v.lower() else x
    return v


def _numbers_from_text(d: Mapping[str, Any]) -> dict[str, Any]:
    """The file layer's conversion of numeric strings, for the numeric fields only."""
    out = dict(d)
    for k, v in d.items():
        if k in AXES and k != "criterion":
            if isinstance(v, Mapping):
                out[k] = {kk: _number(vv) if kk != "spacing" else vv for kk, vv in v.items()}
            elif isinstance(v, list | tuple):
                out[k] = [_number(x) for x in v]
            else:
                out[k] = _number(v)
        elif k in ("gravity", "rtol", "max_gamma"):
            out[k] = _number(v)
        elif k == "sim_options" and isinstance(v, Mapping):
            out[k] = {kk: _number(vv) if kk in _NUMERIC_OPTIONS else vv for kk, vv in v.items()}
        elif k == "points" and isinstance(v, list):
            out[k] = [{kk: _number(vv) if kk != "criterion" else vv for kk, vv in p.items()}
                      if isinstance(p, Mapping) else p for p in v]
    return out


def _as_tuple(v: Any) -> tuple:
    if isinstance(v, str | bytes) or not isinstance(v, Iterable):
        return (v,)
    return tuple(np.asarray(v).tolist()) if isinstance(v, np.ndarray) else tuple(v)


def _expand_range(name: str, v: Any) -> Any:
    """``{start, stop, num, spacing}`` (spacing "linear" or "log") in a spec file."""
    if not isinstance(v, Mapping):
        return v
    allowed = {"start", "stop", "num", "spacing"}
    if set(v) - allowed or not {"start", "stop", "num"} <= set(v):
        raise ValueError(f"sweep spec: {name} as a range needs keys start, stop, num "
                         f"(optional spacing: linear|log), got {sorted(v)}")
    start, stop = (check_finite(f"sweep spec: {name}.{k}", _number(v[k]))
                   for k in ("start", "stop"))
    num = check_int(f"sweep spec: {name}.num", v["num"], minimum=1, maximum=MAX_POINTS)
    spacing = v.get("spacing", "linear")
    if spacing == "linear":
        return np.linspace(start, stop, num).tolist()
    if spacing == "log":
        if start <= 0 or stop <= 0:
            raise ValueError(f"sweep spec: {name} with log spacing needs start, stop > 0")
        return np.geomspace(start, stop, num).tolist()
    raise ValueError(f"sweep spec: {name}.spacing must be 'linear' or 'log', got {spacing!r}")


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes: axes of values, how to combine them, fixed search options.

    Parameters
    ----------
    omega : sequence of float
        Drive angular frequencies in rad/s (finite, > 0). Required.
    beta : sequence of float
        Dissipative constants in m²/s (finite, >= 0). Default: the paper's 127.
    n_beads : sequence of int
        Numbers of moving beads (>= 1). Default 60.
    kappa : sequence of float
        Elastic constants in m²/s² (> 0). Default 2.8e4.
    length : sequence of float
        Column heights in m (> 0). Default 0.6.
    criterion : sequence of {"geometric", "force"}
        Separation criteria. Default "geometric".
    layout : {"grid", "list"}
        "grid": the cartesian product of the axes (no axis may repeat a value). "list": the
        i-th point takes the i-th value of every axis; axes of length 1 are broadcast, all
        others must have the same length (no point may repeat).
    gravity : float
        g in m/s² (> 0), the same for every point.
    rtol, model, search, max_gamma, sim_options
        Passed to ``critical_froude`` for every point (``model`` in ``MODELS``; ``search``
        in ``SEARCHES``; ``sim_options`` keys as ``critical_froude`` allows, JSON scalar
        values). ``sim_options`` is kept as a sorted tuple of (key, value) pairs.

    Every field is validated here; a bad one raises ValueError naming the field, its index
    and the allowed range. Each distinct column is also built once (``Column`` checks
    that its derived quantities are representable).
    """

    omega: tuple[float, ...] = ()
    beta: tuple[float, ...] = (_PAPER.beta,)
    n_beads: tuple[int, ...] = (_PAPER.n_beads,)
    kappa: tuple[float, ...] = (_PAPER.kappa,)
    length: tuple[float, ...] = (_PAPER.length,)
    criterion: tuple[str, ...] = ("geometric",)
    layout: str = "grid"
    gravity: float = _PAPER.gravity
    rtol: float = 1e-3
    model: str = "nonlinear"
    search: str = "brent"
    max_gamma: float = 20.0
    sim_options: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"sweep spec: layout must be one of {LAYOUTS}, got {self.layout!r}")
        for name in AXES:
            raw = _as_tuple(getattr(self, name))
            if len(raw) > MAX_POINTS:
                raise ValueError(f"sweep spec: {name} has {len(raw)} values; at most "
                                 f"{MAX_POINTS:.0e}")
            if not raw:
                raise ValueError(f"sweep spec: {name} is empty; give at least one value")
            vals = tuple(_axis_value(name, i, v) for i, v in enumerate(raw))
            if self.layout == "grid" and len(set(vals)) != len(vals):
                dup = next(v for v in vals if vals.count(v) > 1)
                raise ValueError(f"sweep spec: {name} repeats the value {dup!r}; a grid axis "
                                 "must have distinct values")
            object.__setattr__(self, name, vals)
        if self.layout == "grid":
            size = math.prod(len(getattr(self, n)) for n in AXES)
            if size > MAX_POINTS:
                raise ValueError(f"sweep spec: the grid has {size:.3g} points; at most "
                                 f"{MAX_POINTS:.0e} (split it into several sweeps)")
        if self.layout == "list":
            lengths = {n: len(getattr(self, n)) for n in AXES if len(getattr(self, n)) > 1}
            if len(set(lengths.values())) > 1:
                raise ValueError("sweep spec: with layout 'list' every axis must have the same "
                                 f"length or length 1, got lengths {lengths}")
        grav = check_finite("sweep spec: gravity", self.gravity)
        if grav <= 0:
            raise ValueError(f"sweep spec: gravity must be finite and > 0 m/s², "
                             f"got {show(self.gravity)}")
        object.__setattr__(self, "gravity", grav)
        for w in self.omega:  # as critical_froude: A0 = Gamma g / w0² must exist
            amplitude_scale(w, grav, where="sweep spec: ")
        # the range critical_froude takes, checked before any point runs
        rtol = check_rtol(self.rtol, name="sweep spec: rtol")
        object.__setattr__(self, "rtol", rtol)
        if self.model not in model_names():
            raise ValueError(f"sweep spec: model must be one of {model_names()}, "
                             f"got {self.model!r}")
        answers = get_model(self.model).criteria
        wrong = [c for c in self.criterion if c not in answers]
        if wrong:  # known before any point runs: every such point would fail
            raise ValueError(f"sweep spec: the {self.model!r} model answers the "
                             f"{' and '.join(answers)} criterion only, not "
                             f"{', '.join(map(repr, wrong))}; choose another model or "
                             "criterion")
        if self.search not in SEARCHES:
            raise ValueError(f"sweep spec: search must be one of {SEARCHES}, "
                             f"got {self.search!r}")
        mg = check_finite("sweep spec: max_gamma", self.max_gamma)
        if mg <= 0:
            raise ValueError(f"sweep spec: max_gamma must be finite and > 0, "
                             f"got {show(self.max_gamma)}")
        object.__setattr__(self, "max_gamma", mg)
        opts = (dict(self.sim_options) if isinstance(self.sim_options, Mapping)
                else dict(tuple(kv) for kv in self.sim_options))
        try:  # names, types and ranges (dt > 0, periods >= 1, ...), before any store
            opts = check_sim_options(opts)
        except ValueError as exc:
            raise type(exc)(f"sweep spec: sim_options: {exc}") from None
        object.__setattr__(self, "sim_options", tuple(sorted(opts.items())))
        points = self._param_points()
        ids = [point_id(p) for p in points]
        if len(set(ids)) != len(ids):
            raise ValueError("sweep spec: the list repeats a point; every point must be "
                             "distinct")
        object.__setattr__(self, "_ids", tuple(ids))
        object.__setattr__(self, "_points", tuple(points))
        for col in {(p["n_beads"], p["length"], p["kappa"], p["beta"]) for p in points}:
            try:
                Column(n_beads=col[0], length=col[1], kappa=col[2], beta=col[3],
                       gravity=self.gravity)
            except (ValueError, ArithmeticError) as exc:  # 1/0 when the radius underflows
                raise ValueError(f"sweep spec: the column n_beads={col[0]}, length={col[1]}, "
                                 f"kappa={col[2]}, beta={col[3]}: {exc}") from None

    # --------------------------------------------------------------- points
    def _param_points(self) -> list[dict[str, Any]]:
        if self.layout == "grid":
            combos = itertools.product(*(getattr(self, n) for n in _ENUM_ORDER))
            named = [dict(zip(_ENUM_ORDER, c, strict=True)) for c in combos]
        else:
            n = max(len(getattr(self, a)) for a in AXES)
            named = [{a: getattr(self, a)[i if len(getattr(self, a)) > 1 else 0] for a in AXES}
                     for i in range(n)]
        fixed = {"gravity": self.gravity, "rtol": self.rtol, "requested_model": self.model,
                 "requested_search": self.search, "max_gamma": self.max_gamma,
                 "sim_options": dict(self.sim_options)}
        return [{**{a: p[a] for a in AXES}, **fixed} for p in named]

    def points(self) -> list[dict[str, Any]]:
        """The points' parameters, in enumeration order (omega innermost for a grid)."""
        return [dict(p, sim_options=dict(p["sim_options"])) for p in self._points]

    def point_ids(self) -> tuple[str, ...]:
        """The points' ids (see :func:`point_id`), in the order of :meth:`points`."""
        return self._ids

    def __len__(self) -> int:
        return len(self._ids)

    # --------------------------------------------------------------- (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict that :meth:`from_dict` turns back into an equal spec."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d = {k: list(v) if k in AXES else v for k, v in d.items()}
        d["sim_options"] = dict(self.sim_options)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepSpec:
        """Build a spec from a mapping (a parsed spec file).

        Axis values may be a scalar, a list or a range ``{start, stop, num, spacing}``.
        Instead of axes, ``points:`` may list explicit points (mappings of axis names;
        missing axes take the default), which implies ``layout: list``. Unknown keys raise
        ValueError.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"sweep spec must be a mapping, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)} | {"points"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"sweep spec: unknown key(s) {sorted(unknown)}; allowed: "
                             f"{sorted(known)}")
        d = _numbers_from_text(d)
        kw = {k: _expand_range(k, v) if k in AXES else v for k, v in d.items() if k != "points"}
        if "points" in d:
            pts = d["points"]
            if any(a in kw for a in AXES) or kw.get("layout", "list") != "list":
                raise ValueError("sweep spec: give either points or axes, not both")
            if not isinstance(pts, Sequence) or isinstance(pts, str) or not pts:
                raise ValueError("sweep spec: points must be a non-empty list of mappings")
            defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.name in AXES}
            for i, p in enumerate(pts):
                if not isinstance(p, Mapping) or set(p) - set(AXES):
                    raise ValueError(f"sweep spec: points[{i}] must map axis names {AXES} to "
                                     f"values, got {p!r}")
            kw.update({a: [p.get(a, defaults[a][0] if defaults[a] else None) for p in pts]
                       for a in AXES})
            kw["layout"] = "list"
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> SweepSpec:
        return cls.from_dict(json.loads(text))

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> SweepSpec:
        """Read a spec from a JSON (``.json``) or YAML (``.yaml``, ``.yml``) file.

        Example (YAML)::

            omega: {start: 50, stop: 400, num: 36}   # rad/s
            beta: {start: 1, stop: 1000, num: 10, spacing: log}   # m²/s
            n_beads: 60
            criterion: [geometric, force]
            model: nonlinear
            rtol: 1.0e-3
        """
        p = Path(path)
        if p.suffix.lower() not in (".yaml", ".yml", ".json"):
            raise ValueError(f"spec file {p} must end in .json, .yaml or .yml")
        text = p.read_text()
        if p.suffix.lower() in (".yaml", ".yml"):
            try:
                import yaml
            except ImportError:
                raise ImportError("reading a YAML spec needs PyYAML (pip install pyyaml); "
                                  "or write the spec as JSON") from None
            try:
                data = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ValueError(f"spec file {p} is not valid YAML: "
                                 f"{' '.join(str(exc).split())}") from None
        else:
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ValueError(f"spec file {p} is not valid JSON: {exc}") from None
        try:
            return cls.from_dict(data)
        except ValueError as exc:
            raise type(exc)(f"{p}: {exc}") from None

    @classmethod
    def from_store(cls, store: str | os.PathLike) -> SweepSpec:
        """The spec of the latest sweep run on ``store``."""
        path = check_store(store)
        uri = f"{path.as_uri()}?mode=ro"
        with contextlib.closing(sqlite3.connect(uri, uri=True)) as con:
            row = con.execute("select spec from runs order by started_at desc, rowid desc "
                              "limit 1").fetchone()
        if row is None:
            raise ValueError(f"store {path} records no sweep")
        return cls.from_json(row[0])


def point_id(params: Mapping[str, Any]) -> str:
    """Stable id of a point: 16 hex digits of the SHA-256 of its canonical JSON.

    Floats are written by ``repr`` (exact round trip), so 100 and 100.0 rad/s give one id
    and any other float another. The software version is deliberately not part of it: a
    resumed sweep keeps the rows of an older version (each row records its version).
    """
    canon = {k: (float(v) if k not in ("n_beads", "criterion", "requested_model",
                                       "requested_search", "sim_options") else v)
             for k, v in params.items()}
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
