"""Baseline agents for ``shakenv/BeadColumn-v0``: random search, the paper's scan, theory.

Every agent is used the same way::

    env = BeadColumnEnv(model="auto")
    record = ScriptedAgent().run(env, seed=0)          # one episode -> EpisodeRecord
    record = ScanAgent().run(env, seed=0, column=col)  # on a given column

``run`` resets the env (with ``options={"column": column}`` when a column is given), plays
the episode to its end and returns a frozen ``EpisodeRecord``. The agent learns the column
from the reset info (the env reports its parameters there), never from a side channel,
and sees each trial's answer through the step's info (gamma, omega, separated, margin).

* ``RandomAgent``: uniform random actions in [-1, 1]² (log-uniform drives) from its own
  generator seeded by ``run``'s seed.
* ``ScanAgent``: the paper's procedure: a grid of frequencies, and at each a bisection on
  A0 (at fixed w0, on log Gamma), independent of theory.
* ``ScriptedAgent``: theory-guided: the theory's best frequency, a margin-secant search for
  the threshold there, a golden-section search in w0 on the margin, and the rest of the
  budget to close the threshold at the best frequency.

An agent is a Python generator (``_policy``) that yields actions and is sent the result
of each one (``StepResult``); ``Agent.run`` drives the loop, so a new agent only writes
its policy. An agent may stop before the budget is spent (its generator returns); the
episode then ends there and its record says how many trials it used.
"""

from __future__ import annotations

import math
import time
from collections.abc import Generator
from dataclasses import dataclass

import numpy as np

from shakenv.column import Column, show

__all__ = ["Agent", "BayesOptAgent", "DriveSpace", "EpisodeRecord", "RandomAgent", "ScanAgent",
           "ScriptedAgent", "StepResult", "TrialRecord", "column_from_info", "BASELINES",
           "make_baseline"]


# --------------------------------------------------------------------------- records
@dataclass(frozen=True)
class TrialRecord:
    """One trial of an episode.

    Attributes
    ----------
    gamma : float
        Froude number Gamma = A0 w0² / g of the drive tried.
    omega : float
        Drive frequency w0 in rad/s.
    separated : bool
        The top bead separated.
    margin : float
        The env's signed margin (> 0 holds, < 0 opened; NaN after a failed trial).
    model : str
        The model that answered ("nonlinear", "linear", ...).
    """

    gamma: float
    omega: float
    separated: bool
    margin: float
    model: str = ""


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode of one agent.

    Attributes
    ----------
    agent : str
        The agent's name.
    seed : int or None
        The seed ``run`` was called with.
    column : Column
        The episode's column.
    trials : tuple of TrialRecord
        Every trial, in order.
    best_gamma : float
        Smallest separating Gamma (inf if none separated).
    best_omega : float
        Its frequency in rad/s (NaN if none).
    episode_return : float
        Sum of the env's rewards.
    n_trials : int
        Trials run (``len(trials)``).
    improvements : tuple of int
        1-based index of each trial that set a new best.
    budget : int
        The env's budget.
    gamma_range, omega_range : (float, float)
        The env's drive ranges.
    wall_time : float
        Seconds for the whole episode (agent and env).
    failure : str or None
        The env's failure message if the episode ended by failure.
    """

    agent: str
    seed: int | None
    column: Column
    trials: tuple[TrialRecord, ...]
    best_gamma: float
    best_omega: float
    episode_return: float
    n_trials: int
    improvements: tuple[int, ...]
    budget: int
    gamma_range: tuple[float, float]
    omega_range: tuple[float, float]
    wall_time: float
    failure: str | None = None

    @property
    def success(self) -> bool:
        """Some trial separated."""
        return math.isfinite(self.best_gamma)

    def to_dict(self) -> dict:
        """A JSON-ready dict (inf and NaN as strings are avoided: None instead)."""
        def num(x: float):
            return x if math.isfinite(x) else None

        return {
            "agent": self.agent, "seed": self.seed,
            "column": {"n_beads": self.column.n_beads, "length": self.column.length,
                       "kappa": self.column.kappa, "beta": self.column.beta,
                       "gravity": self.column.gravity},
            "trials": [{"gamma": t.gamma, "omega": t.omega, "separated": t.separated,
                        "margin": num(t.margin), "model": t.model} for t in self.trials],
            "best_gamma": num(self.best_gamma), "best_omega": num(self.best_omega),
            "episode_return": self.episode_return, "n_trials": self.n_trials,
            "improvements": list(self.improvements), "budget": self.budget,
            "gamma_range": list(self.gamma_range), "omega_range": list(self.omega_range),
            "wall_time": self.wall_time, "failure": self.failure,
        }


@dataclass(frozen=True)
class StepResult:
    """What a policy is sent after each action: the trial, the env's observation and info."""

    trial: TrialRecord
    obs: np.ndarray
    info: dict
    best_gamma: float  # inf while none


@dataclass(frozen=True)
class DriveSpace:
    """The env's mapping between actions in [-1, 1]² and drives (Gamma, w0).

    Built from the env's public attributes ``gamma_range``, ``omega_range`` and ``budget``.
    """

    gamma_range: tuple[float, float]
    omega_range: tuple[float, float]
    budget: int

    @classmethod
    def of(cls, env) -> DriveSpace:
        u = env.unwrapped
        return cls(tuple(u.gamma_range), tuple(u.omega_range), int(u.budget))

    @staticmethod
    def _to_unit(x: float, lo: float, hi: float) -> float:
        u = 2.0 * (math.log(x) - math.log(lo)) / (math.log(hi) - math.log(lo)) - 1.0
        return min(max(u, -1.0), 1.0)

    def action(self, gamma: float, omega: float) -> np.ndarray:
        """The action (float64, shape (2,)) of a drive, clipped into the box."""
        return np.array([self._to_unit(gamma, *self.gamma_range),
                         self._to_unit(omega, *self.omega_range)], dtype=np.float64)

    def clip_gamma(self, gamma: float) -> float:
        return min(max(gamma, self.gamma_range[0]), self.gamma_range[1])

    def clip_omega(self, omega: float) -> float:
        return min(max(omega, self.omega_range[0]), self.omega_range[1])


def column_from_info(info: dict, env=None) -> Column:
    """The episode's column from ``reset``'s info (or the env's ``active_column``)."""
    keys = ("n_beads", "length", "kappa", "beta", "gravity")
    if all(k in info for k in keys):
        return Column(**{k: info[k] for k in keys})
    if env is not None:
        return env.unwrapped.active_column
    raise ValueError("reset info lacks the column's parameters and no env was given")


Policy = Generator[np.ndarray, StepResult, None]


# --------------------------------------------------------------------------- base
class Agent:
    """Base class: ``run(env, seed=..., column=...) -> EpisodeRecord``.

    Subclasses implement ``_policy(column, space, rng, obs)``, a generator that yields
    actions and receives a ``StepResult`` after each.
    """

    name = "agent"

    def _policy(self, column: Column, space: DriveSpace, rng: np.random.Generator,
                obs: np.ndarray) -> Policy:  # pragma: no cover - abstract
        raise NotImplementedError
        yield

    def run(self, env, *, seed: int | None = None, column: Column | None = None
            ) -> EpisodeRecord:
        """Play one episode on ``env`` and return its record.

        Parameters
        ----------
        env : gymnasium.Env
            A ``BeadColumnEnv`` (possibly wrapped).
        seed : int, optional
            Seeds the env's reset and the agent's own generator.
        column : Column, optional
            Play on this column (``reset(options={"column": column})``).
        """
        t0 = time.perf_counter()
        options = {"column": column} if column is not None else None
        obs, info = env.reset(seed=seed, options=options)
        col = column_from_info(info, env)
        space = DriveSpace.of(env)
        rng = np.random.default_rng(seed)
        policy = self._policy(col, space, rng, obs)
        trials: list[TrialRecord] = []
        improvements: list[int] = []
        best_g, best_w, total, failure = math.inf, math.nan, 0.0, None
        try:
            action = next(policy)
            while True:
                obs, reward, terminated, truncated, info = env.step(action)
                total += float(reward)
                trial = TrialRecord(gamma=float(info["gamma"]), omega=float(info["omega"]),
                                    separated=bool(info["separated"]),
                                    margin=float(info.get("margin", math.nan)),
                                    model=str(info.get("model", "")))
                trials.append(trial)
                if trial.separated and trial.gamma < best_g:
                    best_g, best_w = trial.gamma, trial.omega
                    improvements.append(len(trials))
                if terminated or truncated:
                    failure = info.get("failure")
                    break
                action = policy.send(StepResult(trial, obs, info, best_g))
        except StopIteration:
            pass  # the agent stopped before the budget ran out
        finally:
            policy.close()
        return EpisodeRecord(agent=self.name, seed=seed, column=col, trials=tuple(trials),
                             best_gamma=best_g, best_omega=best_w, episode_return=total,
                             n_trials=len(trials), improvements=tuple(improvements),
                             budget=space.budget, gamma_range=space.gamma_range,
                             omega_range=space.omega_range,
                             wall_time=time.perf_counter() - t0, failure=failure)


# --------------------------------------------------------------------------- random
class RandomAgent(Agent):
    """Uniform random actions in [-1, 1]², i.e. log-uniform Gamma and w0 over the ranges.

    The actions come from ``numpy.random.default_rng(seed)`` of ``run``'s seed (not the
    env's generator), so a seed reproduces the episode.
    """

    name = "random"

    def _policy(self, column, space, rng, obs) -> Policy:
        while True:
            yield rng.uniform(-1.0, 1.0, 2)


# --------------------------------------------------------------------------- scan
def scan_allocation(budget: int, n_frequencies: int | None = None) -> tuple[int, int]:
    """(frequencies, bisection steps per frequency) of ``ScanAgent`` for a budget.

    Default: n_f = max(1, round(sqrt(budget / 2))) frequencies and floor(budget / n_f)
    steps each (budget 32: 4 x 8; 8: 2 x 4; 100: 7 x 14). Eight halvings of the log
    Gamma range 0.05..3 leave a bracket of 60^(1/256) - 1 = 1.6 %; the grid is as coarse
    as the paper's plots. Trials left over (budget mod n_f) go to further bisection at
    the frequency with the lowest separating Gamma.
    """
    if budget < 1:
        raise ValueError(f"budget must be >= 1, got {show(budget)}")
    n_f = n_frequencies if n_frequencies is not None else max(1, round(math.sqrt(budget / 2)))
    n_f = min(max(int(n_f), 1), budget)
    return n_f, budget // n_f


class ScanAgent(Agent):
    """The paper's procedure as an agent: a frequency grid, bisection on A0 at each.

    The frequencies are the centres of ``n_f`` equal bins of log w0 over the env's range
    (5..500 rad/s: 8.9, 28, 89, 281 rad/s for n_f = 4), visited in increasing order; the
    allocation is ``scan_allocation`` (budget 32: 4 frequencies x 8 steps). At each
    frequency the bracket starts as the whole Gamma range and is halved in log Gamma
    (equivalently in log A0, the frequency being fixed): separated -> upper end, held ->
    lower end. It uses neither the theory nor the margin: it is the uninformed baseline.

    Parameters
    ----------
    n_frequencies : int, optional
        Override the number of frequencies.
    """

    name = "scan"

    def __init__(self, n_frequencies: int | None = None) -> None:
        self.n_frequencies = n_frequencies

    def _bisect(self, space: DriveSpace, omega: float, lo: float, hi: float, steps: int):
        """Bisect log Gamma in (lo, hi) at ``omega``; returns (lo, hi) (a sub-generator)."""
        for _ in range(steps):
            mid = math.sqrt(lo * hi)
            res = yield space.action(mid, omega)
            if res.trial.separated:
                hi = mid
            else:
                lo = mid
        return lo, hi

    def _policy(self, column, space, rng, obs) -> Policy:
        n_f, steps = scan_allocation(space.budget, self.n_frequencies)
        w_lo, w_hi = space.omega_range
        g_lo, g_hi = space.gamma_range
        omegas = [math.exp(math.log(w_lo) + (k + 0.5) / n_f * (math.log(w_hi) - math.log(w_lo)))
                  for k in range(n_f)]
        brackets = {}
        for w in omegas:
            brackets[w] = yield from self._bisect(space, w, g_lo, g_hi, steps)
        left = space.budget - n_f * steps
        if left > 0:
            w = min(omegas, key=lambda x: brackets[x][1])
            yield from self._bisect(space, w, *brackets[w], left)


# --------------------------------------------------------------------------- scripted
@dataclass
class _Threshold:
    """Trials at one frequency and the threshold they imply (internal to ScriptedAgent)."""

    points: list[tuple[float, float, bool]]  # (gamma, margin, separated)

    def add(self, trial: TrialRecord) -> None:
        self.points.append((trial.gamma, trial.margin, trial.separated))

    @property
    def lo(self) -> float | None:
        """The highest Gamma that held (None if none)."""
        held = [g for g, m, s in self.points if not s]
        return max(held) if held else None

    @property
    def hi(self) -> float | None:
        """The lowest Gamma that separated (None if none)."""
        sep = [g for g, m, s in self.points if s]
        return min(sep) if sep else None

    def _held_root(self) -> float | None:
        """Root of the margin's secant through the two highest held trials (or through
        (0, 1) and the highest): below the threshold the force margin is close to linear
        in Gamma (1 - Gamma |W_N| in the linear limit, 1 at Gamma = 0)."""
        held = sorted((g, m) for g, m, s in self.points if not s and math.isfinite(m))
        if not held:
            return None
        g2, m2 = held[-1]
        if len(held) >= 2 and held[-2][1] > m2:
            g1, m1 = held[-2]
            return g2 + m2 * (g2 - g1) / (m1 - m2)
        return g2 / (1.0 - m2) if m2 < 1.0 else None

    def estimate(self) -> float:
        """The threshold Gamma_c suggested by the trials' margins.

        Held trials give the secant root ``_held_root`` (the margin of an open contact is
        continued by its gap, in other units, so separated trials only bound the root).
        Without held trials: the line through (0, 1) and the lowest separated trial,
        at most 30 % down.
        """
        lo, hi = self.lo, self.hi
        root = self._held_root()
        if lo is not None:
            if root is None or not math.isfinite(root):
                root = 2.0 * lo
            root = max(root, lo)
            return min(root, hi) if hi is not None else min(root, 4.0 * lo)
        g, m, _ = min(self.points)
        root = g / (1.0 - m) if math.isfinite(m) and m < 0 else 0.7 * g
        return min(max(root, 0.7 * g), g)

    def width(self) -> float:
        """Relative bracket width hi / lo - 1 (inf without a bracket)."""
        lo, hi = self.lo, self.hi
        return hi / lo - 1.0 if lo is not None and hi is not None else math.inf

    def margin_at(self, gamma: float) -> float:
        """The margin at ``gamma``, interpolated (linearly in log Gamma) from the two
        trials nearest to it (the line through (0, 1) if there is only one)."""
        pts = sorted(((g, m) for g, m, _ in self.points if math.isfinite(m)),
                     key=lambda p: abs(math.log(p[0] / gamma)))
        if not pts:
            return math.inf
        if len(pts) == 1 or pts[0][0] == gamma:
            g, m = pts[0]
            return m if g == gamma else 1.0 - (1.0 - m) * gamma / g
        (g1, m1), (g2, m2) = pts[0], pts[1]
        if g1 == g2:
            return m1
        return m1 + math.log(gamma / g1) / math.log(g2 / g1) * (m2 - m1)


class ScriptedAgent(Agent):
    """Theory-guided search: w* from the theory, then the signed margins do the rest.

    Phases (budget B; B = 32 gives 8 + 11 + 13 trials at most):

    1. **Threshold at the theory's frequency.** w* = ``response_minimum(column).omega``
       (clipped into the env's range). The first trial is at the theory's threshold
       Gamma = R^{-1}(w*); every next one aims ``overshoot`` above the threshold estimated
       from the margins (a secant on the held trials' margins, ``_Threshold.estimate``),
       kept within the middle half of the bracket in log Gamma once there is one (so its
       log-width shrinks by at least a quarter per trial). Ends
       once the bracket is narrower than ``tol_a`` or after ceil(B / 4) trials.
    2. **Golden-section search in w0** on [w* / span, w* span] (log w0), one trial per
       point, all at one Gamma g0 just below the best so far. At a fixed Gamma the
       margin is lower where the threshold is lower (1 - g0 / Gamma_c(w) in the linear
       limit), so minimising the margin minimises Gamma_c(w0); a trial that separates at
       g0 is a new best on the way. round(B / 3) trials.
    3. **Close the threshold** at the frequency whose margin at g0 was lowest (w* takes
       part with its margin at g0 interpolated from its phase-1 trials), as in phase 1,
       until the bracket is narrower than ``tol_c``. Then two trials at w0 (1 +- 0.5 %)
       just below the best Gamma, and the rest closing the bracket further.

    Deterministic (no random numbers). Stops early if the best Gamma reaches the env's
    floor ``gamma_range[0]``.

    Parameters
    ----------
    span : float
        Half-width factor of the golden-section window around w* (default 1.3: the
        discrete linear minimum lies within ~1 % of the continuum's and the simulated
        onset's within a few %).
    overshoot : float
        Relative aim above the estimated threshold (default 0.5 %).
    tol_a, tol_c : float
        Relative bracket widths that end phases 1 and 3 (defaults 2 % and 0.2 %).
    """

    name = "scripted"

    def __init__(self, span: float = 1.3, overshoot: float = 0.005, tol_a: float = 0.02,
                 tol_c: float = 0.002) -> None:
        if span <= 1:
            raise ValueError(f"span must be > 1, got {show(span)}")
        self.span, self.overshoot, self.tol_a, self.tol_c = span, overshoot, tol_a, tol_c

    def _probe_gamma(self, th: _Threshold) -> float:
        """Where to try next at this frequency: just above the estimated threshold, and
        inside the middle half of the bracket (log Gamma) when there is one."""
        probe = th.estimate() * (1.0 + self.overshoot)
        lo, hi = th.lo, th.hi
        if lo is not None and hi is not None:
            a, b = math.log(lo), math.log(hi)
            probe = math.exp(min(max(math.log(probe), a + 0.25 * (b - a)), a + 0.75 * (b - a)))
        return probe

    def _policy(self, column, space, rng, obs) -> Policy:
        from analysis.theory import response_minimum

        budget = space.budget
        left = [budget]
        floor = space.gamma_range[0] * (1 + 1e-12)
        top = space.gamma_range[1]
        best = [math.inf]
        at: dict[float, _Threshold] = {}

        def trial(gamma: float, omega: float):
            """One trial (a sub-generator): book it and return its TrialRecord."""
            res = yield space.action(space.clip_gamma(gamma), omega)
            left[0] -= 1
            best[0] = min(best[0], res.best_gamma)
            at.setdefault(omega, _Threshold([])).add(res.trial)
            return res.trial

        def refine(omega: float, n: int, tol: float):
            """Up to ``n`` margin-guided trials at ``omega`` until the width is < tol."""
            th = at[omega]
            for _ in range(n):
                if left[0] <= 0 or best[0] <= floor or th.width() < tol:
                    return
                if th.hi is None and th.lo is not None and th.lo >= top:
                    return  # nothing separates at this frequency within the range
                yield from trial(self._probe_gamma(th), omega)

        th_min = response_minimum(column)
        w_star = space.clip_omega(th_min.omega)
        # phase 1
        yield from trial(th_min.value, w_star)
        yield from refine(w_star, max(1, math.ceil(budget / 4)) - 1, self.tol_a)
        if left[0] <= 0 or best[0] <= floor:
            return
        # phase 2
        t = at[w_star]
        g0 = space.clip_gamma(0.999 * t.hi if t.hi is not None else t.estimate())
        a = math.log(space.clip_omega(w_star / self.span))
        c = math.log(space.clip_omega(w_star * self.span))
        margins: dict[float, float] = {}

        def golden(x: float):
            w = math.exp(x)
            tr = yield from trial(g0, w)
            margins[w] = tr.margin if math.isfinite(tr.margin) else math.inf
            return margins[w]

        n_golden = min(round(budget / 3), left[0] - 1)
        if n_golden >= 2 and c > a:
            phi = (math.sqrt(5.0) - 1.0) / 2.0
            x1, x2 = c - phi * (c - a), a + phi * (c - a)
            f1 = yield from golden(x1)
            f2 = yield from golden(x2)
            for _ in range(n_golden - 2):
                if best[0] <= floor:
                    return
                if f1 <= f2:
                    c, x2, f2 = x2, x1, f1
                    x1 = c - phi * (c - a)
                    f1 = yield from golden(x1)
                else:
                    a, x1, f1 = x1, x2, f2
                    x2 = a + phi * (c - a)
                    f2 = yield from golden(x2)
        if left[0] <= 0 or best[0] <= floor:
            return
        # phase 3
        margins.setdefault(w_star, t.margin_at(g0))
        w_best = min(margins, key=margins.get)
        yield from refine(w_best, left[0], self.tol_c)
        for sign in (1.0, -1.0):
            if left[0] <= 0 or best[0] <= floor or not math.isfinite(best[0]):
                break
            w = space.clip_omega(w_best * (1.0 + sign * 0.005))
            tr = yield from trial(0.999 * best[0], w)
            if tr.separated:
                w_best = w
                break
        yield from refine(w_best, left[0], 0.0)


# --------------------------------------------------------------------------- bayesian
class BayesOptAgent(Agent):
    """Bayesian optimisation (optuna's TPE sampler) over the action box, one trial per env
    step, the same budget as every agent.

    Objective (minimised) of a trial at (Gamma, w0): ln Gamma if the top bead separated,
    else ln Gmax + max(margin, 0) (a holding drive is worse than any separating one, and
    the more so the farther it held). ``n_startup`` random trials first (default 8, a
    quarter of the default budget), then TPE; seeded from ``run``'s seed. Needs optuna
    (the ``rl`` extra).
    """

    name = "bayesopt"

    def __init__(self, n_startup: int = 8) -> None:
        self.n_startup = int(n_startup)

    def _policy(self, column, space, rng, obs) -> Policy:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler = optuna.samplers.TPESampler(n_startup_trials=self.n_startup,
                                             seed=int(rng.integers(2**31)))
        study = optuna.create_study(direction="minimize", sampler=sampler)
        dists = {"a0": optuna.distributions.FloatDistribution(-1.0, 1.0),
                 "a1": optuna.distributions.FloatDistribution(-1.0, 1.0)}
        g_max = space.gamma_range[1]
        while True:
            trial = study.ask(dists)
            res = yield np.array([trial.params["a0"], trial.params["a1"]])
            t = res.trial
            if t.separated:
                value = math.log(t.gamma)
            else:
                m = t.margin if math.isfinite(t.margin) else 1.0
                value = math.log(g_max) + max(m, 0.0)
            study.tell(trial, value)


BASELINES = {"random": RandomAgent, "scan": ScanAgent, "scripted": ScriptedAgent,
             "bayesopt": BayesOptAgent}


def make_baseline(name: str) -> Agent:
    """A baseline agent by name ("random", "scan", "scripted")."""
    try:
        return BASELINES[name]()
    except KeyError:
        raise ValueError(f"unknown baseline {name!r}; choose from {sorted(BASELINES)}") from None
