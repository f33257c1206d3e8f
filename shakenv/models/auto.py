"""``auto``: the cheapest model whose error bound meets the tolerance, in one place.

For a threshold (the critical drive at one frequency) the candidates are tried in order of
their estimated cost on the scene (``Model.cost_estimate``: the closed forms cost
microseconds, the periodic model ~N M³, the time-domain model its planned bead-steps, so
that at low drive frequencies, where the orbit needs many harmonics while transients die
within a period, the time domain comes first), each taken only if it supports the scene
and its a-priori bound against the full nonlinear physics (``Model.error_bound``) meets
rtol; the first converged answer wins, the time-domain model closes the list. For a
single drive (the env) the same order with ``Model.margin_bound`` at that drive: the closed
forms answer drives so small that the Hertz contacts stay linear to rtol, the periodic
model answers the force criterion, the time-domain model whatever the others cannot
(geometric criterion, drives below the periodic model's frequency range, unstable orbits).
The answer's ``model`` says which model answered and its message why.
"""

from __future__ import annotations

import math
from dataclasses import replace

from shakenv.column import Column, check_positive
from shakenv.drive import Drive
from shakenv.models.base import Answer, Model, check_criterion

__all__ = ["AutoModel"]


class AutoModel(Model):
    """The cheapest adequate model (see the module docstring).

    Options
    -------
    rtol : float
        Tolerance on the margin of an evaluated drive (default 1e-3); thresholds take the
        rtol of the search.
    models : tuple of str
        Candidate model names (default: all but auto), tried in order of cost.
    model_options : dict
        Options per candidate, ``{"periodic": {"rtol": 1e-6}, "timedomain": {...}}``.
    """

    name = "auto"
    options = {"rtol": 1e-3, "models": ("continuum", "linear", "periodic", "timedomain"),
               "model_options": None}

    def check_options(self, options):
        from shakenv.models import get_model  # the table imports this module

        check_positive("rtol", options["rtol"])
        per = dict(options["model_options"] or {})
        unknown = set(per) - set(options["models"])
        if unknown:
            raise ValueError(f"model_options names model(s) {sorted(unknown)} that are not "
                             f"among the candidates {list(options['models'])}")
        cands = [get_model(name, **per.get(name, {})) for name in options["models"]]
        if any(isinstance(c, AutoModel) for c in cands):
            raise ValueError("auto cannot be its own candidate")
        self.candidates = cands
        return options

    def _by_cost(self, column: Column, omega: float, threshold: bool) -> list[Model]:
        """The candidates in increasing order of their estimated cost on this scene."""
        return sorted(self.candidates,
                      key=lambda m: m.cost_estimate(column, omega, threshold))

    def supports(self, column: Column, omega: float, criterion: str) -> str | None:
        whys = [c.supports(column, omega, criterion) for c in self.candidates]
        return None if any(w is None for w in whys) else "; ".join(w for w in whys if w)

    def threshold_candidates(self, column: Column, omega: float, criterion: str,
                             rtol: float) -> list[Model]:
        check_criterion(criterion)
        ordered = [c for c in self._by_cost(column, omega, True)
                   if c.supports(column, omega, criterion) is None
                   and c.error_bound(column, omega, criterion, rtol) <= rtol]
        return ordered or self.candidates[-1:]

    def threshold_curve(self, column: Column, omegas, criterion: str, rtol: float,
                        progress=None, workers: int = 1):
        """The frequencies whose first candidate can continue (the periodic model) are
        swept by its ``threshold_curve``; the others are left to the caller (None)."""
        om = [float(w) for w in omegas]
        firsts = [self.threshold_candidates(column, w, criterion, rtol)[0] for w in om]
        groups: dict[int, list[int]] = {}
        for i, c in enumerate(firsts):
            groups.setdefault(id(c), []).append(i)
        out = [None] * len(om)
        any_curve = False
        for idx in groups.values():
            c = firsts[idx[0]]
            curve = c.threshold_curve(column, [om[i] for i in idx], criterion, rtol,
                                      progress=progress, workers=workers)
            if curve is None:
                continue
            any_curve = True
            for i, thr in zip(idx, curve, strict=True):
                out[i] = thr
        return out if any_curve else None

    def evaluate(self, column: Column, drive: Drive, criterion: str = "force") -> Answer:
        check_criterion(criterion)
        rtol = self.config["rtol"]
        tried = []
        last = None
        order = self._by_cost(column, drive.omega, False)
        for c in order:
            if c.supports(column, drive.omega, criterion) is not None:
                continue
            bound = c.margin_bound(column, drive, criterion)
            if not bound <= rtol:
                continue
            ans = c.evaluate(column, drive, criterion)
            last = ans
            if ans.converged:
                why = (f"auto: {c.name} (margin bound {bound:.2g} <= rtol {rtol:g})"
                       + (f" after {', '.join(tried)}" if tried else ""))
                return replace(ans, message=f"{why}; {ans.message}")
            tried.append(f"{c.name} ({ans.message})")
        if last is None:
            raise ValueError(f"no candidate model answers this scene: "
                             f"{self.supports(column, drive.omega, criterion)}")
        return replace(last, message="auto: no model converged: " + "; ".join(tried))

    def error_bound(self, column, omega, criterion="force", rtol=1e-3) -> float:
        return min((c.error_bound(column, omega, criterion, rtol) for c in self.candidates
                    if c.supports(column, omega, criterion) is None), default=math.inf)
