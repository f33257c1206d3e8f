"""``curve``: the periodic model's force onset Gamma_c(w0), cached per column and
interpolated, answering one drive in microseconds where the interpolant decides.

A drive (Gamma, w0) separates by the force criterion exactly when Gamma >= Gamma_c(w0)
(the margin falls with the drive: the assumption every critical search and the periodic
model's own verdict beyond onset make). So the verdict only needs Gamma_c at w0, and
only as far as Gamma is from it. Per column this model keeps *nodes*: the periodic
model's onsets (``onset_orbit``, rtol ``node_rtol``, with the stability check) on a fixed
grid ln w0 = k h (h = ``spacing``), computed lazily, the first time a drive falls into a
grid cell (each from the linear start: a node depends only on the column, w0 and the
options, so answers do not depend on the order of the drives). Between two
adjacent nodes it interpolates

    q(w) = ln(Gamma_c(w) |W_N(w)|)     (the onset over the linear threshold, in log)

linearly in ln w: dividing out the linear response |W_N| (exact, ~10 µs) removes the
resonance's own shape, which is what makes Gamma_c(w) sharp. The interpolant's error is
estimated, not proven, as

    band = max(node errors) + max |q_{k+1} - q_k| over the cell and its two neighbours

(a smooth q deviates from its chord by ~h² q'' / 8, far below the variation of q over the
neighbouring cells; a feature narrower than one cell with flat ends is invisible to any
sampling, see ``tests/test_env.py`` for the check against the periodic model at random
drives, sharp resonances included). A drive with |ln(Gamma / Gamma_c)| > band is answered
from the interpolant ("curve"); inside the band the onset is solved at this very w0 and
inserted as a node (the curve refines where drives land near it), and the drive answered
from it ("periodic"); a drive within that onset's own error, a failed onset (unstable
orbit, a lower contact unloading first, a search over ``node_budget``) and frequencies
below ``min_omega_ratio`` times
the first eigenfrequency (where the orbit needs ~2 w_1 / w0 harmonics and its onset
costs seconds to minutes) go to the ``fallback`` model (the periodic orbit at the drive
without the onset, then the time domain), whose name the answer carries.

Margin: 1 - Gamma / Gamma_c(w0) (``margin_kind="onset"``), the same form as the linear
model's 1 - Gamma / Gamma_lin: 1 at rest, 0 at onset, < 0 beyond; its ``error_bound`` is
the band (relative error of Gamma_c) times Gamma / Gamma_c. Fallback answers carry the
fallback model's own margin.

The caches live in the model instance (one per column, least recently used dropped beyond
``max_columns``); nothing is computed before the first drive. Share one instance between
envs (``BeadColumnEnv(model=instance)``; the vector env does) to share the caches.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from shakenv.column import Column, check_bool, check_int, check_positive
from shakenv.drive import Drive
from shakenv.models.base import Answer, Model, check_criterion
from shakenv.models.linear import eigenfrequencies, linear_response

__all__ = ["CurveModel", "ColumnCurve", "Node"]



@dataclass(frozen=True)
class Node:
    """One onset of the periodic model at ``omega`` (rad/s).

    ``gamma`` is Gamma_c, ``error`` its relative error bound, ``q`` = ln(Gamma_c |W_N|),
    ``ok`` whether the onset converged (False: the cell around it is left to the
    fallback), ``wall_time`` seconds, ``on_grid`` whether it is a grid node (else
    inserted at a drive's frequency).
    """

    omega: float
    gamma: float
    error: float
    q: float
    ok: bool
    wall_time: float
    on_grid: bool
    message: str = ""


@dataclass
class ColumnCurve:
    """The nodes of one column: grid nodes by index k (w0 = exp(k h)) and onsets inserted
    at drives' own frequencies (used only at exactly that w0, so that an answer never
    depends on the drives before it)."""

    column: Column
    grid: dict[int, Node] = field(default_factory=dict)
    extra: dict[float, Node] = field(default_factory=dict)
    onset_seconds: float = 0.0
    lowest: float | None = None

    @property
    def nodes(self) -> list[Node]:
        """Every node, sorted by w0."""
        return sorted([*self.grid.values(), *self.extra.values()], key=lambda n: n.omega)


class CurveModel(Model):
    """The cached, interpolated onset curve of the periodic model (module docstring).

    Options
    -------
    spacing : float
        Grid spacing h of the nodes in ln w0 (default 0.03: 3 % in frequency).
    node_rtol : float
        Tolerance of each node's onset (default 1e-3).
    min_omega_ratio : float
        Nodes only at w0 >= this times the column's first eigenfrequency (default 1/7,
        which puts the paper's column's nodes below the env's 20 rad/s floor; with
        1/6 the drives at 20-20.6 rad/s went to the fallback, ~0.3 s each in the time
        domain); below, every drive goes to the fallback. ``node_budget`` bounds what
        the lowest nodes cost.
    stability : bool
        Check each node's Floquet multipliers (default True: an unstable orbit is not the
        physical state, and its node is marked failed).
    fallback : str
        Model answering what the curve cannot decide (default "periodic-timedomain": the
        periodic orbit at the drive, without solving the onset, then the time domain).
    fallback_options : dict
        Options of the time-domain fallback (``shakenv.simulate``'s).
    max_columns : int
        Columns whose curves are kept (default 256, least recently used dropped).
    node_budget : float or None
        Flops of block elimination one node's onset search may spend (default 3e10, ~3 s
        here; None: no cap). Measured at rtol 1e-3: every node of the paper's column
        needs <= 8e9 (20.5 rad/s, H = 96), but low drive frequencies on weakly damped
        columns (beta ~ 15-40 m²/s, w0 / w_1 ~ 0.17-0.2) need 1-3e11 (15-60 s each);
        a node over the budget is marked failed and its cells go to the fallback.
    """

    name = "curve"
    options = {"spacing": 0.03, "node_rtol": 1e-3, "min_omega_ratio": 1.0 / 7.0,
               "stability": True, "fallback": "periodic-timedomain",
               "fallback_options": None, "max_columns": 256, "node_budget": 3e10}
    criteria = ("force",)

    def check_options(self, options):
        check_positive("spacing", options["spacing"])
        if not options["spacing"] <= 0.5:
            raise ValueError(f"spacing must be in (0, 0.5] (ln w0), got {options['spacing']!r}")
        rt = check_positive("node_rtol", options["node_rtol"])
        if not rt < 0.1:
            raise ValueError(f"node_rtol must be in (0, 0.1), got {rt!r}")
        check_positive("min_omega_ratio", options["min_omega_ratio"], allow_zero=True)
        check_bool("stability", options["stability"])
        check_int("max_columns", options["max_columns"], minimum=1, maximum=10**6)
        if options["node_budget"] is not None:
            check_positive("node_budget", options["node_budget"])
        if options["fallback"] not in ("periodic-timedomain", "timedomain"):
            raise ValueError("fallback must be 'periodic-timedomain' or 'timedomain', got "
                             f"{options['fallback']!r}")
        from shakenv.models.periodic import PeriodicModel
        from shakenv.models.timedomain import TimeDomainModel

        self._periodic = PeriodicModel(rtol=rt, stability=options["stability"])
        self._orbit_only = PeriodicModel(rtol=rt, stability=options["stability"],
                                         certify=False)
        self._timedomain = TimeDomainModel(**dict(options["fallback_options"] or {}))
        self._curves: OrderedDict[Column, ColumnCurve] = OrderedDict()
        self.stats = {"curve": 0, "periodic": 0, "fallback": 0, "nodes": 0}
        return options

    # ------------------------------------------------------------------ the cache
    def curve(self, column: Column) -> ColumnCurve:
        """The column's cache (created empty on first use)."""
        cur = self._curves.get(column)
        if cur is None:
            cur = ColumnCurve(column)
            self._curves[column] = cur
            while len(self._curves) > self.config["max_columns"]:
                self._curves.popitem(last=False)
        else:
            self._curves.move_to_end(column)
        return cur

    def node_range(self, column: Column) -> float:
        """The lowest w0 (rad/s) that gets nodes on this column."""
        from shakenv.models.periodic.orbit import lowest_supported_omega

        cur = self.curve(column)
        if cur.lowest is None:
            w1 = float(eigenfrequencies(column, "extremes")[0])
            cur.lowest = max(self.config["min_omega_ratio"] * w1,
                             lowest_supported_omega(column))
        return cur.lowest

    def _onset(self, cur: ColumnCurve, omega: float, on_grid: bool, rtol: float) -> Node:
        from shakenv.models.periodic.orbit import onset_orbit

        t0 = time.perf_counter()
        with np.errstate(all="ignore"):
            # no continuation guess: a node is a pure function of (column, w0, options),
            # so answers do not depend on which drives came before (measured: a guess
            # saves nothing at rtol 1e-3 on the paper's column)
            on = onset_orbit(cur.column, omega, rtol=rtol, stability=self.config["stability"],
                             budget_flops=self.config["node_budget"])
            lin = abs(complex(linear_response(cur.column, omega)))
        ok = bool(on.converged and math.isfinite(on.gamma) and on.gamma > 0)
        q = math.log(on.gamma * lin) if ok and lin > 0 else math.nan
        node = Node(omega=omega, gamma=float(on.gamma), error=float(on.error_bound), q=q,
                    ok=ok and math.isfinite(q), wall_time=time.perf_counter() - t0,
                    on_grid=on_grid, message=on.message)
        cur.onset_seconds += node.wall_time
        self.stats["nodes"] += 1
        return node

    def _grid_node(self, cur: ColumnCurve, k: int) -> Node:
        node = cur.grid.get(k)
        if node is None:
            node = self._onset(cur, math.exp(k * self.config["spacing"]), True,
                               self.config["node_rtol"])
            cur.grid[k] = node
        return node

    def _cell(self, omega: float) -> int:
        """Index k of the grid cell [exp(k h), exp((k + 1) h)) that holds omega."""
        return math.floor(math.log(omega) / self.config["spacing"] + 1e-12)

    def interpolate(self, column: Column, omega: float, build: bool = True):
        """(ln Gamma_c, band) at omega from the nodes, or None where they cannot say.

        ``build`` computes the missing grid nodes of the cell (and its neighbours) first.
        """
        cur = self.curve(column)
        h = self.config["spacing"]
        x = math.log(omega)
        k = self._cell(omega)
        if build:
            for j in (k - 1, k, k + 1, k + 2):
                if math.exp(j * h) >= self.node_range(column):
                    self._grid_node(cur, j)
        g = cur.grid
        na, nb = g.get(k), g.get(k + 1)
        if na is None or nb is None or not (na.ok and nb.ok):
            return None
        t = x / h - k
        q = (1 - t) * na.q + t * nb.q
        # variation over this cell and its neighbours (where those were computed)
        var = abs(nb.q - na.q)
        for lo in (k - 1, k + 1):
            n1, n2 = g.get(lo), g.get(lo + 1)
            if n1 is not None and n2 is not None and n1.ok and n2.ok:
                var = max(var, abs(n2.q - n1.q))
        band = max(na.error, nb.error) + var
        with np.errstate(all="ignore"):
            lin = abs(complex(linear_response(column, omega)))
        return q - math.log(lin), band

    # ------------------------------------------------------------------ the contract
    def _from_onset(self, lng: float, band: float, drive: Drive, gamma: float, who: str,
                    t0: float, msg: str) -> Answer:
        gc = math.exp(lng)
        return Answer(model=who, criterion="force", separated=bool(gamma >= gc),
                      margin=1.0 - gamma / gc, response=None,
                      error_bound=float(band * gamma / gc), converged=True,
                      message=msg, wall_time=time.perf_counter() - t0,
                      margin_kind="onset", detail=gc)

    def evaluate(self, column: Column, drive: Drive, criterion: str = "force") -> Answer:
        check_criterion(criterion)
        self.require(column, drive.omega, criterion)
        t0 = time.perf_counter()
        gamma = drive.froude(column.gravity)
        omega = drive.omega
        if gamma == 0:
            return Answer(model=self.name, criterion=criterion, separated=False, margin=1.0,
                          response=None, error_bound=0.0, converged=True,
                          message="the static column", wall_time=0.0, margin_kind="onset")
        lg = math.log(gamma)
        if omega >= self.node_range(column):
            got = self.interpolate(column, omega)
            if got is not None and abs(lg - got[0]) > got[1]:
                self.stats["curve"] += 1
                return self._from_onset(got[0], got[1], drive, gamma, self.name, t0,
                                        f"interpolated onset Gamma_c = {math.exp(got[0]):.5g}"
                                        f" (band {got[1]:.2g} in ln Gamma)")
            # near the curve: the onset at this very frequency (not where the cell's grid
            # nodes failed: the onset would fail there too)
            cur = self.curve(column)
            k = self._cell(omega)
            cell = [cur.grid.get(j) for j in (k, k + 1)]
            node = None
            if all(n is not None and n.ok for n in cell):
                node = cur.extra.get(omega)
                if node is None:
                    node = self._onset(cur, omega, False, self.config["node_rtol"])
                    cur.extra[omega] = node
            if node is not None and node.ok and abs(lg - math.log(node.gamma)) > node.error:
                self.stats["periodic"] += 1
                return self._from_onset(math.log(node.gamma), node.error, drive, gamma,
                                        "periodic", t0, f"onset at this w0: Gamma_c = "
                                        f"{node.gamma:.6g} (rel. error {node.error:.2g})")
        self.stats["fallback"] += 1
        return self._fallback(column, drive, criterion)

    def _fallback(self, column: Column, drive: Drive, criterion: str) -> Answer:
        if self.config["fallback"] == "periodic-timedomain" and \
                self._orbit_only.supports(column, drive.omega, criterion) is None:
            ans = self._orbit_only.evaluate(column, drive, criterion)
            if ans.converged and abs(ans.margin) > ans.error_bound:
                return ans
        return self._timedomain.evaluate(column, drive, criterion)

    def cost_estimate(self, column: Column, omega: float, threshold: bool = False) -> float:
        return 1e-5

    def margin_bound(self, column, drive, criterion="force") -> float:
        return self._periodic.margin_bound(column, drive, criterion)

    def error_bound(self, column, omega, criterion="force", rtol=1e-3) -> float:
        return self._periodic.error_bound(column, omega, criterion, rtol)
