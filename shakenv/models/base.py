"""The contract every model of the shaken column keeps: one question, one answer type.

A model answers, for a column, a drive and a separation criterion: does the top bead
separate, by which signed margin, with what response, error bound and cost? Every model is
a subclass of ``Model`` (as every scipy ODE solver is an ``OdeSolver``): constructed with
keyword options checked here (unknown ones refused, naming the allowed ones), it
``evaluate``-s a drive into an ``Answer``, may solve its own ``threshold`` (the critical
drive at one frequency) into a ``Threshold``, and states an a-priori ``error_bound`` on
that threshold against the full nonlinear physics, which is what ``auto`` chooses by.
Callers (the critical search, the env, sweeps, scoring) look models up in
``shakenv.models.MODELS`` and never branch on a model's name.
"""

from __future__ import annotations

import math
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, ClassVar

from shakenv.column import Column
from shakenv.drive import Drive

__all__ = ["Answer", "CRITERIA", "Model", "Threshold", "check_criterion"]

CRITERIA = ("geometric", "force")


def check_criterion(criterion) -> str:
    """Return the criterion or raise ValueError naming the allowed ones."""
    if not isinstance(criterion, str) or criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}, "
                         f"got {criterion!r}")
    return criterion


@dataclass(frozen=True)
class Answer:
    """One model's answer for one column, drive and criterion. SI units.

    Attributes
    ----------
    model : str
        Name of the model that answered (``MODELS`` key).
    criterion : str
        "force" (the unclamped top contact force reaches 0) or "geometric" (the top
        overlap opens).
    separated : bool
        The top bead separates under this drive, by the criterion.
    margin : float
        Signed, continuous distance from separation: 1 at rest, > 0 while the top contact
        holds, 0 at onset, < 0 beyond. Its exact definition is the model's (its class
        docstring); every model agrees on sign and on 0 at its own onset. See
        ``margin_kind``.
    response : complex or None
        A_N / A0 of the fundamental (None where the model has none to give).
    error_bound : float
        Estimated absolute error of ``margin`` within the model (truncation,
        discretisation); inf when unknown. Not the model's distance to other physics:
        that is ``Model.error_bound``.
    converged : bool
        The model checked its own answer (see ``message`` when False).
    stable : bool
        The model's computation stayed sound (False: a time-domain run left its stability
        region; do not use the margin at all). An unconverged but stable answer is still
        usable within ``error_bound``.
    message : str
    wall_time : float
        Seconds.
    cost : float
        Model-specific work: simulated seconds (time domain), Jacobian eliminations
        (periodic), 0 (closed forms).
    detail : object
        The model's own result (``SimResult``, ``PeriodicOrbit``) or None.
    margin_kind : str
        "exact" (the model's own margin), or "extrapolated" (continued beyond where the
        model's state exists, e.g. the periodic model above its orbit's existence).
    """

    model: str
    criterion: str
    separated: bool
    margin: float
    response: complex | None
    error_bound: float
    converged: bool
    message: str
    wall_time: float
    cost: float = 0.0
    detail: Any = None
    margin_kind: str = "exact"
    stable: bool = True


@dataclass(frozen=True)
class Threshold:
    """A model's critical drive at one frequency (what ``Model.threshold`` returns).

    Attributes
    ----------
    gamma : float
        Gamma_c = A0 w0² / g (dimensionless).
    amplitude : float
        A0 in m.
    bracket : (float, float)
        (A-, A+) in m around the onset (both equal ``amplitude`` for direct solutions).
    converged : bool
    error_bound : float
        Relative error of ``gamma`` within the model.
    model, criterion : str
    omega : float
        rad/s.
    message : str
    wall_time : float
    evaluations : int
        Model evaluations (time integrations, orbit solves) it took.
    cost : float
        As ``Answer.cost``, summed.
    detail : object
        The model's own result (e.g. ``OnsetOrbit``).
    """

    gamma: float
    amplitude: float
    bracket: tuple[float, float]
    converged: bool
    error_bound: float
    model: str
    criterion: str
    omega: float
    message: str
    wall_time: float
    evaluations: int = 0
    cost: float = 0.0
    detail: Any = None


class Model:
    """Base class of the models (see the module docstring).

    Subclasses set ``name``, ``options`` (allowed keyword options with their defaults) and
    ``criteria`` (the criteria they answer), and implement ``evaluate``; ``threshold``
    returns None unless the model solves its onset directly (the critical search then
    searches on ``evaluate``'s margin); ``cost_estimate`` orders ``auto``'s candidates.
    """

    name: ClassVar[str] = ""
    options: ClassVar[dict[str, Any]] = {}
    criteria: ClassVar[tuple[str, ...]] = CRITERIA
    #: rough seconds of one evaluation, when it does not depend on the scene
    typical_cost: ClassVar[float] = 1.0

    def __init__(self, **options: Any) -> None:
        unknown = set(options) - set(self.options)
        if unknown:
            allowed = ", ".join(sorted(self.options)) or "none"
            raise ValueError(f"unknown option(s) {', '.join(sorted(unknown))} for the "
                             f"{self.name!r} model; allowed: {allowed}")
        merged = {**self.options, **options}
        self.config = self.check_options(merged)

    def check_options(self, options: dict[str, Any]) -> dict[str, Any]:
        """Validate the merged options (override to check values); returns them."""
        return options

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.config.items() if self.options.get(k) != v}
        args = ", ".join(f"{k}={v!r}" for k, v in changed.items())
        return f"{type(self).__name__}({args})"

    # ---------------------------------------------------------------- the contract
    def supports(self, column: Column, omega: float, criterion: str) -> str | None:
        """None if the model can answer this scene, else the reason it cannot."""
        if criterion not in self.criteria:
            return (f"the {self.name} model answers the {' and '.join(self.criteria)} "
                    f"criterion only, not {criterion!r}")
        return None

    def require(self, column: Column, omega: float, criterion: str) -> None:
        """Raise ValueError with ``supports``' reason when the scene is not supported."""
        check_criterion(criterion)
        why = self.supports(column, omega, criterion)
        if why is not None:
            raise ValueError(why)

    def evaluate(self, column: Column, drive: Drive, criterion: str = "force") -> Answer:
        """Answer one drive."""
        raise NotImplementedError

    def threshold(self, column: Column, omega: float, criterion: str = "force",
                  rtol: float = 1e-3) -> Threshold | None:
        """The onset at omega solved directly, or None (search on ``evaluate``)."""
        return None

    def cost_estimate(self, column: Column, omega: float, threshold: bool = False) -> float:
        """Rough seconds of one evaluation (or of a threshold, ``threshold=True``) on this
        scene; only used to order ``auto``'s candidates."""
        return self.typical_cost

    def error_bound(self, column: Column, omega: float, criterion: str = "force",
                    rtol: float = 1e-3) -> float:
        """A-priori relative error of this model's Gamma_c against the full nonlinear
        physics (the time-domain model) at the tolerance rtol; inf when not applicable."""
        return math.inf

    def margin_bound(self, column: Column, drive: Drive, criterion: str = "force") -> float:
        """A-priori error of this model's margin at one drive against the full nonlinear
        physics; inf when not applicable."""
        return math.inf

    def refined(self, answer: Answer) -> Model | None:
        """This model with its discretisation refined once from the one that gave
        ``answer`` (the time-domain model: the step halved), or None (the default: no
        discretisation to refine, or none the search can check).

        A search on ``evaluate``'s margin (``analysis.critical``) evaluates both ends of
        its closed bracket again with the refined model and counts the change of the
        margin beyond the two runs' own margin errors in its error bound: a ``converged``
        onset then no longer moves when the step is refined.
        """
        return None

    def tightened(self, answer: Answer, margin_tol: float) -> Model | None:
        """This model judging its margins to ``margin_tol`` (margin units, g), with the
        discretisation of the run behind ``answer``, or None (the default: the model's
        margins carry no tolerance of their own, or it is already that tight).

        A search whose margin falls slowly through zero (``-dm/d ln A0`` well below 1)
        turns a margin error e into an error e / slope of Gamma_c: it tightens the runs'
        tolerance by that slope (``analysis.critical``).
        """
        return None

    def restarted(self, answer: Answer) -> Model | None:
        """This model with its runs started from the state the run behind ``answer``
        ended in (the time-domain model: its ``final_state``), or None (the default: the
        answer does not depend on a starting state).

        Where the margin of a search jumps across its closed bracket (the separating run
        reached another state), the search runs the separating end again from the holding
        end's steady state, as a slow ramp of the drive would: if the column then holds,
        the verdict depends on the start and the onset is not claimed converged.
        """
        return None

    def threshold_curve(self, column: Column, omegas, criterion: str, rtol: float,
                        progress=None, workers: int = 1) -> list[Threshold | None] | None:
        """Thresholds at many frequencies by continuation, or None (no continuation:
        the caller solves each frequency on its own). Entries may be None where this
        model does not answer; ``progress`` (a tqdm bar) is advanced per frequency;
        ``workers``: processes the model may use (``fork_pool``)."""
        return None

    def threshold_candidates(self, column: Column, omega: float, criterion: str,
                             rtol: float) -> list[Model]:
        """The models that answer this model's thresholds, in the order to try them (a
        plain model: itself; ``auto``: the cheap ones whose bound meets rtol first)."""
        return [self]


def fork_pool(workers: int) -> ProcessPoolExecutor | None:
    """A pool of ``workers`` forked processes, or None where one process must do (one
    worker; not Linux, where fork is the safe default; a daemonic process, which may
    have no children: a dask worker, an SB3 SubprocVecEnv). Forked workers inherit the
    compiled kernels, so they start in milliseconds; the model is pickled to them."""
    if workers <= 1 or not sys.platform.startswith("linux") \
            or multiprocessing.current_process().daemon:
        return None
    return ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("fork"))
