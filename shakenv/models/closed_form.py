"""The closed-form models' shared logic (the discrete linear model and the continuum theory).

Both answer without integration: the top bead's acceleration amplitude Gamma |W_N| g
(with |W_N| = 1 / R^{-1} for the continuum) reaching g is their onset, and their margin is
that of the force criterion in the linear limit, 1 - Gamma |W_N|. They have one threshold
for both criteria (linearised, the top overlap would open only at 1.5 times it, an
artefact; see ``shakenv.models.bounds``), the geometric one carrying the larger bound.
"""

from __future__ import annotations

import math
import time

from shakenv.column import Column
from shakenv.drive import Drive
from shakenv.models.base import Answer, Model, Threshold, check_criterion

__all__ = ["ClosedFormModel"]


class ClosedFormModel(Model):
    """Shared logic: margin 1 - Gamma |W_N|, threshold 1 / |W_N|."""

    def _response(self, column: Column, omega: float) -> complex:
        raise NotImplementedError

    def _threshold(self, column: Column, omega: float) -> float:
        raise NotImplementedError

    def evaluate(self, column: Column, drive: Drive, criterion: str = "force") -> Answer:
        check_criterion(criterion)
        t0 = time.perf_counter()
        resp = self._response(column, drive.omega)
        gamma = drive.froude(column.gravity)
        mag = abs(resp)
        wall = time.perf_counter() - t0
        if not math.isfinite(mag):
            return Answer(model=self.name, criterion=criterion, separated=True,
                          margin=-math.inf, response=None, error_bound=math.inf,
                          converged=False, wall_time=wall,
                          message=f"no finite response at omega = {drive.omega:.6g} rad/s "
                                  "(an undamped resonance)")
        margin = 1.0 - gamma * mag
        bound = self._margin_bound(column, drive, criterion)
        return Answer(model=self.name, criterion=criterion, separated=bool(margin <= 0.0),
                      margin=float(margin), response=resp, error_bound=bound,
                      converged=True, message=f"{self.name} model", wall_time=wall)

    def _margin_bound(self, column: Column, drive: Drive, criterion: str) -> float:
        from shakenv.models.bounds import linear_margin_bound

        return linear_margin_bound(column, drive.amplitude, drive.omega, criterion)

    def margin_bound(self, column: Column, drive: Drive, criterion: str = "force") -> float:
        return self._margin_bound(column, drive, criterion)

    def threshold(self, column: Column, omega: float, criterion: str = "force",
                  rtol: float = 1e-3) -> Threshold:
        check_criterion(criterion)
        t0 = time.perf_counter()
        gamma = self._threshold(column, omega)
        amp = gamma * (column.gravity / omega / omega)
        return Threshold(gamma=float(gamma), amplitude=float(amp), bracket=(amp, amp),
                         converged=bool(math.isfinite(gamma)),
                         error_bound=self.error_bound(column, omega, criterion, rtol),
                         model=self.name, criterion=criterion, omega=omega,
                         message=f"{self.name} model", wall_time=time.perf_counter() - t0)
