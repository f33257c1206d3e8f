"""The time-domain model: the nonlinear simulator ``shakenv.simulate`` as a ``Model``.

It integrates the full dynamics (clamped contacts, both criteria) through a transient and
judges the steady periods; it is the reference the other models are measured against,
and the most expensive. Its onset is found by the critical search on its margin
(``analysis.critical``), so ``threshold`` returns None.
"""

from __future__ import annotations

import math

import numpy as np

from shakenv.column import Column
from shakenv.drive import Drive
from shakenv.models.base import Answer, Model, check_criterion
from shakenv.models.timedomain.simulate import simulate

__all__ = ["TimeDomainModel", "SIM_OPTIONS"]

#: The options of ``shakenv.simulate`` a time-domain model may set (None: its default).
SIM_OPTIONS = ("periods", "method", "dt", "start", "transient", "max_bead_steps",
               "margin_tol")


class TimeDomainModel(Model):
    """``shakenv.simulate`` (model name "timedomain"; "nonlinear" is its older name).

    Margin: ``SimResult.margin`` of the criterion; ``error_bound`` its ``margin_error``
    (the run's own convergence estimate; inf when it did not converge within its budget),
    ``converged`` its ``converged`` and ``stable``; cost the simulated seconds. Options:
    those of ``simulate`` (``SIM_OPTIONS``), checked when the model is built.
    """

    name = "timedomain"
    options = {k: None for k in SIM_OPTIONS}
    #: bead-steps per second of the kernels and runs per threshold search, for
    #: ``cost_estimate``
    BEAD_STEPS_PER_SECOND = 3e7
    RUNS_PER_SEARCH = 9
    #: the planned ``n_steps`` is the run's budget; the adaptive transient stops once the
    #: margin has converged, well before it: measured wall time over the estimate without
    #: this factor, 0.03-0.07 (force search, rtol 1e-3, paper's column, 15-120 rad/s)
    BUDGET_USED = 0.06
    #: the initial state of every run (``restarted``), None: the ``start`` option's
    _state: tuple | None = None

    def check_options(self, options):
        from shakenv.models.timedomain.simulate import check_options

        set_ = {k: v for k, v in options.items() if v is not None}
        return {**options, **check_options(set_, allowed=SIM_OPTIONS)}

    def sim_options(self) -> dict:
        """The options passed to ``simulate`` (those set)."""
        return {k: v for k, v in self.config.items() if v is not None}

    def evaluate(self, column: Column, drive: Drive, criterion: str = "force") -> Answer:
        check_criterion(criterion)
        res = simulate(column, drive, criterion=criterion, state=self._state,
                       **self.sim_options())
        return self.answer_from_result(res, criterion)

    def _at_step(self, answer: Answer, factor: float, **options) -> TimeDomainModel | None:
        """The same runs at ``factor`` times the step of ``answer``'s run and with its
        method (so that ``method="auto"`` does not switch integrators with the step), and
        ``options`` changed, or None where the answer has no run behind it."""
        res = answer.detail
        dt = getattr(res, "dt", math.nan)
        if not (math.isfinite(dt) and dt > 0):
            return None
        return type(self)(**{**self.config, "dt": factor * dt, "method": res.method,
                             **options})

    def refined(self, answer: Answer) -> TimeDomainModel | None:
        """The same runs at half the step of ``answer``'s (and its method)."""
        return self._at_step(answer, 0.5)

    def tightened(self, answer: Answer, margin_tol: float) -> TimeDomainModel | None:
        """The same runs (step and method of ``answer``'s run) judging their margins to
        ``margin_tol``, or None where that run's tolerance was no looser."""
        used = getattr(answer.detail, "margin_tol", math.nan)
        if not (math.isfinite(used) and margin_tol < used):
            return None
        out = self._at_step(answer, 1.0, margin_tol=float(margin_tol))
        if out is not None:
            out._state = self._state
        return out

    def restarted(self, answer: Answer) -> TimeDomainModel | None:
        """The same runs (same step and method as ``answer``'s run) started from the state
        that run ended in (``SimResult.final_state``, at drive phase 0), or None where it
        has none."""
        state = getattr(answer.detail, "final_state", None)
        out = self._at_step(answer, 1.0) if state is not None else None
        if out is not None:
            out._state = state
        return out

    @classmethod
    def answer_from_result(cls, res, criterion: str) -> Answer:
        """The ``Answer`` of one ``SimResult`` (also of a ``simulate_batch`` run)."""
        converged = bool(res.converged and res.stable)
        msg = res.status if not res.stable else (
            "converged" if res.converged else res.convergence)
        return Answer(model=cls.name, criterion=criterion, separated=bool(res.separated),
                      margin=float(res.margin), response=res.response,
                      error_bound=float(res.margin_error), converged=converged,
                      stable=bool(res.stable), message=msg,
                      wall_time=float(res.wall_time), cost=float(res.n_steps * res.dt),
                      detail=res)

    def cost_estimate(self, column: Column, omega: float, threshold: bool = False) -> float:
        """Bead-steps of the planned run at the linear model's threshold amplitude."""
        from shakenv.models.bounds import linear_threshold
        from shakenv.models.timedomain.simulate import plan_simulation

        try:
            with np.errstate(all="ignore"):
                gam = float(linear_threshold(column, omega))
            if not (math.isfinite(gam) and gam > 0):
                gam = 1.0
            plan = plan_simulation(column, Drive(gam * column.gravity / omega**2, omega),
                                   **self.sim_options())
        except ValueError:
            return math.inf
        runs = self.RUNS_PER_SEARCH if threshold else 1
        return (runs * self.BUDGET_USED * plan.n_steps * column.n_beads
                / self.BEAD_STEPS_PER_SECOND)

    def error_bound(self, column, omega, criterion="force", rtol=1e-3) -> float:
        return 0.0  # the reference physics: the search on it meets rtol itself

    def margin_bound(self, column, drive, criterion="force") -> float:
        return 0.0
