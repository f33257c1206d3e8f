"""The periodic-orbit model as a ``Model``: force-criterion answers without time stepping.

See ``shakenv.models.periodic.orbit`` for the method. The model answers the force
criterion only: the geometric criterion (the top overlap opens) is not a property of the
unclamped orbit.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from concurrent.futures import as_completed

import numpy as np

from shakenv.column import Column, check_bool, check_rtol
from shakenv.drive import Drive
from shakenv.models.base import Answer, Model, Threshold, check_criterion, fork_pool
from shakenv.models.linear import linear_response
from shakenv.models.periodic.orbit import (
    HOLD_TOLERANCE,
    MAX_HARMONICS,
    MAX_WORKSPACE,
    check_harmonics,
    default_harmonics,
    elimination_flops,
    highest_supported_omega,
    lowest_frequency,
    lowest_supported_omega,
    onset_orbit,
    periodic_orbit,
)

__all__ = ["PeriodicModel"]

#: Drives beyond the orbit's existence are decided by the onset at their frequency, solved
#: to this tolerance (a verdict needs Gamma well above Gamma_c, not Gamma_c's last digits).
CERTIFY_RTOL = 1e-3
#: onsets a PeriodicModel keeps for its separated drives (least recently used dropped;
#: each holds its orbit's samples, N x M floats)
ONSET_CACHE = 32
#: Drives whose linear top-force swing Gamma |W_N| exceeds this skip the orbit solve: the
#: unclamped orbit loses its top contact within a few per cent above onset, and onsets
#: lie at 0.6..2.7 x the linear threshold on the default columns, so this only saves time
FUTILE_SWING = 4.0


#: ``threshold_curve`` continues from a neighbour's onset only up to this H: at the broad
#: spectra of low w0 a continued onset inherits levels of harmonics it does not need
#: and lost to a fresh solve (measured on the paper's column, rtol 1e-4, 17 onsets at
#: 9-38 rad/s: 55 s continued against 9.4 s fresh, H 55-200); above (40-400 rad/s,
#: H <= 48) it saves two thirds of the eliminations
CONTINUE_MAX_HARMONICS = 64
#: ``threshold_curve`` continues along runs of this many consecutive frequencies, each
#: run from a fresh onset, so that runs can go to separate processes; fixed (not set by
#: the number of workers), so a curve is the same whatever the workers. Measured on the
#: paper's column, rtol 1e-4, 2 cores: 200 onsets over 40-400 rad/s 3.6 s as one run,
#: 3.8 s in runs of 12 and 2.1 s on 2 workers; the 63 of them over 10-40 rad/s 26.6 s and
#: 14.3 s (runs of 25 balanced them worse: 19.2 s)
CURVE_RUN = 12


class PeriodicModel(Model):
    """The steady periodic orbit of the column (``shakenv.periodic_orbit``).

    Margin: the orbit's ``margin_force`` (min over the period of the unclamped top force
    over g, on the trigonometric interpolant). Where no orbit with every contact closed
    exists (beyond onset: the unclamped orbit loses a contact shortly after its top force
    crosses zero), the onset Gamma_c at this frequency decides: a drive above it separates
    (the margin decreases with the drive, the assumption every critical search makes), and
    the margin is continued from the onset to first order, -|dm/d ln A0| ln(Gamma /
    Gamma_c) (``margin_kind="extrapolated"``: continuous and with the orbit's slope at
    Gamma_c, not an orbit property). An unstable orbit, a contact below the top that
    unloads first, a drive within the onset's error, or no orbit found give
    ``converged=False`` with the reason: ``auto`` then falls back on the time-domain
    model.

    Options
    -------
    rtol : float
        Truncation tolerance of the margins (default 1e-6).
    harmonics : int or "auto"
    stability : bool
        Check the Floquet multipliers (default True).
    certify : bool
        Where no closed-contact orbit exists at the drive, solve the onset at its
        frequency to decide (default True). False: answer ``converged=False`` there at once
        (the onset can cost seconds to minutes at low w0, where a caller may prefer the
        time domain).
    """

    name = "periodic"
    options = {"rtol": 1e-6, "harmonics": "auto", "stability": True, "certify": True}
    criteria = ("force",)
    #: cost model of one block elimination, t = N (4.7 M³ / ELIMINATION_FLOPS +
    #: BEAD_OVERHEAD) seconds (LAPACK at 10-20 Gflop/s on the large blocks, per-bead
    #: call and chord overheads on the small ones), and eliminations per answer (a few
    #: Newton steps on two levels of harmonics), for ``cost_estimate``
    ELIMINATION_FLOPS = 15e9
    BEAD_OVERHEAD = 6e-6
    ELIMINATIONS = 12
    #: an onset (``threshold=True``) is solved where the top of the column is weightless
    #: once a cycle, and its spectrum is far broader than the first guess, the more so
    #: the weaker the damping: H ~ ONSET_HARMONICS (w_c / w0) (w_1 / w_c)^0.41 with
    #: w_c = 2 / c the frequency at which the contacts' damping ratio c w / 2 reaches 1
    #: (c the damping-to-stiffness ratio of the contacts). Fitted to the onsets' H at
    #: rtol 1e-3 on the paper's column (beta = 127), on N = 300 and on beta = 15 and 1000
    #: (w_c = 662, 5600 and 84 rad/s), 10-300 rad/s: within ~20 % where H is not capped;
    #: eliminations per onset measured 2-25 (up to 107 where the top force minimum has
    #: kinks and brentq takes over)
    ONSET_HARMONICS = 3.7
    ONSET_ELIMINATIONS = 15

    def check_options(self, options):
        # checked here, not at the first drive (an env built with a bad option would
        # otherwise fail every trial)
        check_rtol(options["rtol"])
        check_harmonics(options["harmonics"])
        for key in ("stability", "certify"):
            check_bool(key, options[key])
        return options

    def supports(self, column: Column, omega: float, criterion: str) -> str | None:
        why = super().supports(column, omega, criterion)
        if why:
            return why + (" (the geometric onset is not a property of the unclamped orbit:"
                          " use the time-domain model)")
        if self.config["harmonics"] == "auto" and omega < lowest_supported_omega(column):
            return (f"omega = {omega:.4g} rad/s is below the periodic model's range "
                    f"(>= {lowest_supported_omega(column):.4g} rad/s for this column); use "
                    "the time-domain model")
        if omega > highest_supported_omega(column):
            return (f"omega = {omega:.4g} rad/s is above the periodic model's range "
                    f"(<= {highest_supported_omega(column):.4g} rad/s, where g / omega² stays a "
                    "normal float)")
        h = default_harmonics(column, omega) if self.config["harmonics"] == "auto" else \
            int(self.config["harmonics"])
        if column.n_beads * (2 * h + 1) ** 2 > MAX_WORKSPACE:
            return (f"N = {column.n_beads} needs more than MAX_WORKSPACE = "
                    f"{MAX_WORKSPACE:.3g} floats of Jacobian workspace; use the time-domain "
                    "model")
        return None

    def cost_estimate(self, column: Column, omega: float, threshold: bool = False) -> float:
        """~ELIMINATIONS block eliminations, M from the first guess of the harmonics and
        one level above it; for an onset, ONSET_ELIMINATIONS at the onset orbit's
        breadth (the class attributes). Seconds: 0.12-1.4 x the measured times of
        ``critical_froude(model="periodic", rtol=1e-3)`` on the paper's column, N = 300
        and beta = 15, 10-300 rad/s (pessimistic where H is capped or low w0 on long
        columns), so that auto picks the orbit there wherever it was measured faster."""
        w = max(omega, lowest_supported_omega(column))
        if self.config["harmonics"] != "auto":
            h = int(self.config["harmonics"])
        elif threshold:
            w1 = lowest_frequency(column)
            ratio = float(column.linear_dampings[-1] / column.linear_stiffnesses[-1])
            w_c = 2.0 / ratio if ratio > 0 else math.inf
            breadth = (self.ONSET_HARMONICS * w1 / w) if not math.isfinite(w_c) else (
                self.ONSET_HARMONICS * (w_c / w) * (w1 / w_c) ** 0.41)
            h = min(MAX_HARMONICS, max(default_harmonics(column, w), math.ceil(breadth)))
        else:
            h = default_harmonics(column, w)
        m = 2 * math.ceil(1.5 * h) + 1 if not threshold else 2 * h + 1
        count = self.ONSET_ELIMINATIONS if threshold else self.ELIMINATIONS
        n = column.n_beads
        return 1e-3 + count * (elimination_flops(n, m) / self.ELIMINATION_FLOPS
                               + n * self.BEAD_OVERHEAD)

    def _orbit(self, column: Column, drive: Drive):
        c = self.config
        return periodic_orbit(column, drive, rtol=c["rtol"], harmonics=c["harmonics"],
                              stability=c["stability"])

    def evaluate(self, column: Column, drive: Drive, criterion: str = "force") -> Answer:
        self.require(column, drive.omega, criterion)
        t0 = time.perf_counter()
        if drive.amplitude == 0:
            return Answer(model=self.name, criterion=criterion, separated=False, margin=1.0,
                          response=None, error_bound=0.0, converged=True,
                          message="the static column", wall_time=0.0)
        # far above the linear model's threshold the unclamped orbit has lost a contact
        # long since: go straight to the onset (this only saves a futile orbit solve)
        with np.errstate(all="ignore"):
            swing = drive.froude(column.gravity) * abs(complex(linear_response(
                column, drive.omega)))
        orbit = None
        if not swing > FUTILE_SWING:
            orbit = self._orbit(column, drive)
            if orbit.found:
                return self._answer(orbit, criterion, t0)
        if not self.config["certify"]:
            why = orbit.message if orbit is not None else (
                f"linear swing {swing:.3g} > {FUTILE_SWING:g}")
            return Answer(model=self.name, criterion=criterion, separated=True,
                          margin=-math.inf, response=None, error_bound=math.inf,
                          converged=False, wall_time=time.perf_counter() - t0,
                          message=f"no closed-contact orbit at this drive ({why}); not "
                                  "certified by the onset (certify=False)")
        # no closed-contact orbit at this drive: the onset at this frequency decides
        onset, cached = self._certifying_onset(column, drive.omega)
        gamma = drive.froude(column.gravity)
        wall = time.perf_counter() - t0
        if not (onset.converged and math.isfinite(onset.gamma)):
            why = orbit.message if orbit is not None else (
                f"linear swing {swing:.3g} > {FUTILE_SWING:g}")
            return Answer(model=self.name, criterion=criterion, separated=True,
                          margin=-math.inf, response=None, error_bound=math.inf,
                          converged=False, wall_time=wall, detail=onset,
                          message=f"no closed-contact orbit at this drive ({why}) "
                                  f"and no onset found ({onset.message})")
        ratio = gamma / onset.gamma
        margin = -onset.log_slope * math.log(ratio)
        cost = 0.0 if cached else float(onset.factorizations)
        if ratio <= 1.0:
            # below the onset the orbit should exist: its solve failed, so nothing is decided
            return Answer(model=self.name, criterion=criterion, separated=False,
                          margin=float(margin), response=None, error_bound=math.inf,
                          converged=False, wall_time=wall, cost=cost,
                          detail=onset, margin_kind="extrapolated",
                          message=f"the orbit solve failed at Gamma = {gamma:.4g}, below the "
                                  f"onset Gamma_c = {onset.gamma:.5g} ({ratio:.3g} x): not "
                                  "decided")
        decided = ratio > 1.0 + 10.0 * max(onset.error_bound, CERTIFY_RTOL)
        msg = (f"no closed-contact orbit at this drive; Gamma = {gamma:.4g} is {ratio:.3g} x "
               f"the onset Gamma_c = {onset.gamma:.5g}: separated; margin continued from "
               f"the onset, -|dm/dln A0| ln(Gamma / Gamma_c)") if decided else (
            f"no closed-contact orbit at this drive, {ratio:.4g} x Gamma_c = "
            f"{onset.gamma:.5g}, within ten times the onset's error: not decided")
        return Answer(model=self.name, criterion=criterion, separated=True,
                      margin=float(margin), response=None, error_bound=math.inf,
                      converged=bool(decided), message=msg, wall_time=wall,
                      cost=cost, detail=onset,
                      margin_kind="extrapolated")

    def _certifying_onset(self, column: Column, omega: float):
        """(onset at this frequency to CERTIFY_RTOL, whether it came from the cache).

        The model keeps the last ONSET_CACHE of them: a search that probes one frequency
        at several amplitudes (the paper's bisection, a secant in Gamma, an agent's
        trials) pays each onset once. onset_orbit is deterministic, so a kept onset is
        the one a new solve would give."""
        cache = self.__dict__.setdefault("_onsets", OrderedDict())
        key = (column, float(omega), self.config["harmonics"])
        onset = cache.get(key)
        if onset is not None:
            cache.move_to_end(key)
            return onset, True
        onset = onset_orbit(column, omega, rtol=CERTIFY_RTOL,
                            harmonics=self.config["harmonics"], stability=False)
        cache[key] = onset
        if len(cache) > ONSET_CACHE:
            cache.popitem(last=False)
        return onset, False

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_onsets", None)  # the orbits' samples: rebuilt where needed
        return state

    def _answer(self, orbit, criterion: str, t0: float) -> Answer:
        ok = orbit.converged and orbit.stable is not False
        msg = orbit.message
        if orbit.min_lower_contact_force < -HOLD_TOLERANCE:
            # a contact below the top pulls on this orbit: the physical column clamps it,
            # so the orbit is not its state, whatever the top margin says
            ok = False
            msg += ("; a contact below the top unloads (min force "
                    f"{orbit.min_lower_contact_force:.3g} of its static value): the orbit is "
                    "not the physical state and the top verdict is not decided")
        return Answer(model=self.name, criterion=criterion,
                      separated=bool(orbit.margin_force < 0.0), margin=orbit.margin_force,
                      response=orbit.response, error_bound=orbit.truncation_error,
                      converged=bool(ok), message=msg, wall_time=time.perf_counter() - t0,
                      cost=float(orbit.newton_iterations), detail=orbit)

    def threshold(self, column: Column, omega: float, criterion: str = "force",
                  rtol: float = 1e-3) -> Threshold:
        self.require(column, omega, criterion)
        c = self.config
        on = onset_orbit(column, omega, rtol=rtol, harmonics=c["harmonics"],
                         stability=c["stability"])
        amp = on.amplitude
        return Threshold(gamma=on.gamma, amplitude=amp, bracket=(amp, amp),
                         converged=on.converged, error_bound=on.error_bound,
                         model=self.name, criterion=criterion, omega=omega,
                         message=on.message, wall_time=on.wall_time, evaluations=1,
                         cost=float(on.factorizations), detail=on)

    def threshold_curve(self, column: Column, omegas, criterion: str, rtol: float,
                        progress=None, workers: int = 1) -> list[Threshold | None]:
        """Onsets by continuation in w0: the frequencies in increasing order, in runs of
        CURVE_RUN; within a run each onset starts from its neighbour's (orbit and Gamma)
        when the two lie within 25 % in w0 and the neighbour needed at most
        CONTINUE_MAX_HARMONICS harmonics (``onset_orbit(guess=...)``); unsupported
        frequencies give None. ``workers`` > 1: the runs go to that many forked
        processes (Linux, outside daemonic processes; else one after the other), the
        lowest frequencies, the costliest, first; the answers do not depend on it."""
        check_criterion(criterion)
        om = [float(w) for w in omegas]
        out: list[Threshold | None] = [None] * len(om)
        todo = []
        for i in sorted(range(len(om)), key=lambda k: om[k]):
            if self.supports(column, om[i], criterion) is None:
                todo.append(i)
            elif progress is not None:
                progress.update(1)
        runs = [todo[k:k + CURVE_RUN] for k in range(0, len(todo), CURVE_RUN)]
        pool = fork_pool(min(workers, len(runs)))
        if pool is None:
            for run in runs:
                for i, thr in zip(run, self._continued(column, [om[i] for i in run],
                                                          criterion, rtol, progress),
                                  strict=True):
                    out[i] = thr
            return out
        with pool:
            futures = {pool.submit(self._continued, column, [om[i] for i in run], criterion,
                                   rtol): run
                       for run in runs}
            for fut in as_completed(futures):
                run = futures[fut]
                for i, thr in zip(run, fut.result(), strict=True):
                    out[i] = thr
                if progress is not None:
                    progress.update(len(run))
        return out

    def _continued(self, column: Column, omegas: list[float], criterion: str,
                   rtol: float, progress=None) -> list[Threshold]:
        """Onsets at increasing, supported frequencies, each continued from the last
        (``progress`` advanced per onset)."""
        out = []
        prev = None
        prev_w = None
        for w in omegas:
            guess = prev if (prev is not None and abs(math.log(w / prev_w)) < 0.25
                             and prev.orbit.harmonics <= CONTINUE_MAX_HARMONICS) else None
            on = onset_orbit(column, w, rtol=rtol, harmonics=self.config["harmonics"],
                             stability=self.config["stability"], guess=guess)
            if math.isfinite(on.gamma):
                prev, prev_w = on, w
            out.append(Threshold(gamma=on.gamma, amplitude=on.amplitude,
                                 bracket=(on.amplitude, on.amplitude),
                                 converged=on.converged, error_bound=on.error_bound,
                                 model=self.name, criterion=criterion, omega=w,
                                 message=on.message, wall_time=on.wall_time, evaluations=1,
                                 cost=float(on.factorizations), detail=on))
            if progress is not None:
                progress.update(1)
        return out

    def margin_bound(self, column, drive, criterion="force") -> float:
        ok = criterion in self.criteria and self.supports(column, drive.omega,
                                                          criterion) is None
        return self.config["rtol"] if ok else math.inf

    def error_bound(self, column, omega, criterion="force", rtol=1e-3) -> float:
        # for the force criterion the orbit is the physics (while it holds and is stable):
        # its only error is the truncation, which the model drives below rtol
        check_criterion(criterion)
        return rtol if self.supports(column, omega, criterion) is None else math.inf
