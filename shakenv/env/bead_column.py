"""Gymnasium environment: search for the fluidization onset of a shaken bead column.

``BeadColumnEnv`` is registered as ``shakenv/BeadColumn-v0`` (idempotently, when this module
is imported) with a batched vector entry point (``shakenv.vector_env.BeadColumnVectorEnv``)::

    import gymnasium as gym
    import shakenv.env  # noqa: F401  (registers the id)

    env = gym.make("shakenv/BeadColumn-v0", model="auto")
    envs = gym.make_vec("shakenv/BeadColumn-v0", num_envs=8)   # one numba prange batch

The physics is not copied here: every answer comes from ``shakenv.simulate`` /
``shakenv.simulate_batch`` (nonlinear), ``shakenv.linear_response`` (linear) or
``shakenv.continuum.inverse_response`` (continuum).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shakenv.column import Column, ParameterTypeError, check_int, check_positive, show
from shakenv.drive import Drive
from shakenv.env.distribution import ColumnDistribution, _pair
from shakenv.models.continuum import inverse_response as continuum_inverse_response
from shakenv.models.linear import linear_response
from shakenv.models.timedomain.simulate import OPTIONS, SimResult, check_options, simulate

__all__ = ["BeadColumnEnv", "MODELS", "OBS_NAMES", "DEFAULT_SIM_OPTIONS"]

MODELS = ("nonlinear", "linear", "continuum", "auto")
#: Options passed to ``shakenv.simulate`` unless ``sim_options`` overrides them (see the
#: class docstring, "Arguments", for why).
DEFAULT_SIM_OPTIONS: dict[str, Any] = {"criterion": "force"}
_SIM_OPTION_KEYS = frozenset(OPTIONS) - {"record"}  # record is set by render_mode
#: Allowed span of ``gamma_range`` and ``omega_range`` (rad/s): the observation is float32
#: and the return telescopes to ln(Gmax / best Gamma), so absurd ranges (1e-300, 1e300)
#: would overflow the bounds and pay rewards of hundreds in one step.
GAMMA_LIMITS = (1e-6, 1e3)
OMEGA_LIMITS = (1e-3, 1e6)
MAX_BUDGET = 1_000_000  # trials per episode

OBS_NAMES = (
    "action_gamma", "action_omega", "gamma", "separated", "margin", "log10_response",
    "best_gamma", "best_omega", "budget_left", "log_n_beads", "log_beta", "log_length",
    "log_kappa",
)
MARGIN_CLIP = 10.0  # |asinh(margin)| bound in the observation
LOG_RESPONSE_CLIP = 3.0  # |log10 |A_N/A0|| bound in the observation
NONE_FOUND = 2.0  # obs["best_gamma"] before any separating trial (above every real value)
RECORD_PER_PERIOD = 64  # samples per drive period recorded for rendering


# --------------------------------------------------------------------------- columns
# --------------------------------------------------------------------------- one trial
@dataclass
class _Trial:
    """One drive trial of one env, from the action to the answer (internal)."""

    column: Column
    u: np.ndarray  # the clipped action, float64 (2,)
    clipped: bool
    gamma: float
    omega: float
    amplitude: float
    model: str  # the model that answers
    needs_sim: bool = False
    separated: bool = False
    margin: float = math.nan
    response: float = math.nan  # |A_N / A0|
    wall_time: float = 0.0
    converged: bool = True  # the analytic models are exact for themselves
    failure: str | None = None
    record: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @property
    def drive(self) -> Drive:
        return Drive(self.amplitude, self.omega)


def _check_action(action, shape: tuple[int, ...] = (2,), name: str = "action") -> np.ndarray:
    """The action as float64 of exactly ``shape``; real numbers only (bool, complex, str and
    object arrays are refused, not cast)."""
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError):
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        kind = "no array" if raw is None else f"dtype {raw.dtype}"
        raise ParameterTypeError(f"{name} must be an array of real numbers of shape {shape}, "
                                 f"got {kind}: {show(action)}")
    if raw.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {raw.shape}")
    return raw.astype(np.float64)


def _quiet_simulate(column: Column, drive: Drive, options: dict, record: int | None):
    """``simulate`` with its instability RuntimeWarning silenced (the env reports it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return simulate(column, drive, record=record, **options)


class BeadColumnEnv(gym.Env):
    """
    ## Description

    A vertical column of N viscoelastic Hertzian beads stands on a table shaken as
    A0 cos(w0 t) (Pöschel, Schwager, Salueña, "Onset of fluidization in vertically shaken
    granular material"). Above a critical Froude number Gamma = A0 w0² / g, which depends
    on w0 and dips far below 1 near the column's resonances, the top bead separates.
    An episode is one search on a budget: each step the agent picks a drive
    (Gamma, w0), the column is simulated under it to steady state, and the agent learns
    whether the top bead separated, by how much (a signed margin) and the response. The
    goal is to find separation at the smallest Gamma within the budget.

    Every answer comes from the library, never a copy of the physics: ``shakenv.simulate``
    (model "nonlinear"; the vector env uses the batched kernel ``shakenv.simulate_batch``),
    the discrete linear model ``shakenv.linear_response`` ("linear"), or the continuum
    theory ``shakenv.continuum.inverse_response`` ("continuum").

    ## Action Space

    `Box(-1, 1, (2,), float32)`, mapped on a log scale onto the drive ranges:

    | Num | Action                | Min | Max | Physical value                         |
    |-----|-----------------------|-----|-----|----------------------------------------|
    | 0   | log Froude number     | -1  | 1   | Gamma = Gmin (Gmax / Gmin)^((a0 + 1)/2) |
    | 1   | log angular frequency | -1  | 1   | w0 = wmin (wmax / wmin)^((a1 + 1)/2)    |

    Defaults: Gmin, Gmax = 0.05, 3 (`gamma_range`); wmin, wmax = 5, 500 rad/s
    (`omega_range`). The amplitude follows as A0 = Gamma g / w0² (g of the column). The
    default frequency range covers the paper's column from quasi-static shaking to beyond its second
    resonance (w_1 ≈ 121, w_2 ≈ 339 rad/s). An action outside [-1, 1] is clipped and
    flagged (`info["action_clipped"]`); an action containing NaN raises ValueError, one of
    another shape than (2,) or not of real numbers (bool, complex) too (it is not cast).

    ## Observation Space

    `Box(low, high, (13,), float32)`, all bounds finite (`OBS_NAMES` lists the names):

    | Num | Observation                                                       | Min | Max  |
    |-----|-------------------------------------------------------------------|-----|------|
    | 0   | action[0] of the drive just tried (clipped; normalised log Gamma) | -1  | 1    |
    | 1   | action[1] of the drive just tried (normalised log w0)             | -1  | 1    |
    | 2   | Gamma of the drive just tried                                     | 0   | Gmax |
    | 3   | the top bead separated (1) or not (0)                             | 0   | 1    |
    | 4   | signed margin, asinh(margin) clipped (> 0 holds, < 0 opened)      | -10 | 10   |
    | 5   | log10 of the response \\|A_N / A0\\|, clipped                       | -3  | 3    |
    | 6   | best separating Gamma so far, as normalised log Gamma; 2 if none  | -1  | 2    |
    | 7   | normalised log w0 of that best drive; 0 if none                   | -1  | 1    |
    | 8   | budget left, trials left / budget                                 | 0   | 1    |
    | 9   | column descriptor: normalised log N                               | -1  | 1    |
    | 10  | column descriptor: normalised log beta                            | -1  | 1    |
    | 11  | column descriptor: normalised log L                               | -1  | 1    |
    | 12  | column descriptor: normalised log kappa                           | -1  | 1    |

    The margin is `SimResult.margin` of the criterion in use (default "force": the minimum
    over the judged periods of the top contact force in units of its static value g,
    continued by the opening gap; 1 at rest, 0 at onset). For the linear and continuum
    models it is the same quantity in the linear limit, 1 - Gamma |W_N| (top-bead
    acceleration amplitude Gamma |W_N| g reaching g), with |W_N| = 1 / R^{-1} for the
    continuum (with `sim_options={"criterion": "geometric"}` the simulated margin becomes
    the top overlap's, while the analytic models keep this one). asinh keeps small margins
    linear and compresses deep openings (the gap can reach thousands of static overlaps at
    Gamma ~ 3). The descriptors (9-12) map the column's parameters linearly in log onto
    [-1, 1] by the ranges of `column_distribution` (by the default `ColumnDistribution()`
    ranges when the column is fixed, so they are constants then; clipped). Entries 0-5 are
    0 before the first trial and after a failed one (3-5 only).

    ## Rewards

    With the potential phi(b) = ln(Gmax / b) of the best (smallest) separating Gamma b found
    so far, and phi = 0 while none has been found, the reward of a trial is

    *r_t = [phi(b_t) - phi(b_(t-1))] - c - c (budget - t) [failure only]*

    with the per-trial cost c = `trial_cost` (default 0.01). The return telescopes to

    *G = ln(Gmax / b_final) - c budget* (and -c budget if nothing separated),

    largest when separation is found at the smallest Gamma, finite and bounded:
    -c budget <= G <= ln(Gmax / Gmin) - c budget (default -0.32 .. 3.77). A failed
    simulation ends the episode and is charged the cost of the trials left, so ending an
    episode by failure never pays. `info` carries each term: `reward_improvement`,
    `reward_trial_cost`, `reward_failure`, and the potential `potential`.

    ## Starting State

    The column is `column` (default `Column.paper()`), or a fresh draw from
    `column_distribution` each episode (with the env's `np_random`), or the column passed as
    `reset(options={"column": Column(...)})` for that episode only (no draw then). Nothing
    has been tried: budget left 1, best Gamma "none". `reset`'s info holds the column's
    parameters (n_beads, length, kappa, beta, gravity).

    ## Episode End

    * Truncation: after `budget` trials (default 32), `truncated=True`,
      `terminated=False` (the env is its own time limit; it is registered without
      `max_episode_steps`, so pass `budget=` rather than `max_episode_steps=`). Stepping
      a finished episode without `reset` raises RuntimeError.
    * Termination: only on failure: a simulation that is refused (a `ValueError` from
      `simulate`, e.g. over its `max_bead_steps` budget or a beta beyond the simulator's
      validity range), unstable (`SimResult.stable`
      False after simulate's own retries) or without a finite answer. `terminated=True`,
      `info["failure"]` says why, the observation stays finite. It is a termination, not a
      truncation, because nothing after a failed trial is bootstrapped from a state the
      simulator could not produce.

    ## Arguments

    * `render_mode`: None (default), "rgb_array" (an (H, W, 3) uint8 image of the last
      trial: displacement of the table, bead 1, bead N/2 and the top bead against time
      over the judged periods, in units of A0, and the top overlap, shaded where the top
      contact is open) or "human" (the same in a matplotlib window). The simulation
      records its trajectory only when a render mode is set.
    * `column`: a fixed `Column` (default `Column.paper()`).
    * `column_distribution`: a `ColumnDistribution` (or a dict of its fields, or True for
      the defaults) to draw a column per episode. Not together with `column`.
    * `model`: "nonlinear" (default, `shakenv.simulate`), "linear" (the discrete linear
      model: separated when Gamma >= 1 / |W_N|, margin 1 - Gamma |W_N|, response |W_N|),
      "continuum" (the same with R^{-1} of the continuum theory) or "auto". Auto rule:
      with the linear threshold Gamma_lin = 1 / |W_N| (one O(N) solve), a drive far from it,
      Gamma < `auto_band[0]` Gamma_lin or Gamma > `auto_band[1]` Gamma_lin (default 0.4,
      4), is answered by the linear model, whose verdict (separated or not) is safe there;
      near threshold only the simulator is trusted. The band comes from simulated onsets
      (force criterion): Gamma_c / Gamma_lin is 0.97..1.21 on the paper's column
      (5 to 400 rad/s) but 0.62..2.7 across the sharpest resonance in the default
      distribution (beta = 10: the Hertz contacts soften and detune the peak), so the
      band keeps a factor 1.5 beyond both. Widen it for beta < 10. `info["model"]` says
      which model answered.
    * `budget`: trials per episode (default 32).
    * `gamma_range`: (Gmin, Gmax) of Gamma (default (0.05, 3.0)), within `GAMMA_LIMITS` =
      [1e-6, 1e3] (float32 observations, bounded rewards).
    * `omega_range`: (wmin, wmax) of w0 in rad/s (default (5.0, 500.0)), within
      `OMEGA_LIMITS` = [1e-3, 1e6] rad/s.
    * `trial_cost`: c >= 0 (default 0.01).
    * `auto_band`: (low, high) of the auto rule (default (0.4, 4.0)).
    * `sim_options`: options of `shakenv.simulate` (periods, method, dt, criterion, start,
      transient, max_bead_steps) over the defaults `DEFAULT_SIM_OPTIONS` =
      {"criterion": "force"}: the force criterion is the one the linear and continuum
      models share, so margins mean the same under every model (the geometric one, the
      paper's, differs by ~1 % in threshold). Everything else is simulate's default.
    * `timing`: report the simulation's wall time as `info["wall_time"]` (default True).
      Wall times never repeat, so set False where infos must be reproducible (Gymnasium's
      `check_env` compares the infos of two identical steps).

    `info` of a step: gamma, amplitude (m), omega (rad/s), separated, margin (raw, unclipped),
    response (|A_N/A0|), converged (the simulation's `SimResult.converged`: its margin is
    judged to its tolerance; True for the analytic models; a far-separated, bouncing column
    is often not converged while its verdict is certain), best_gamma (inf while none),
    best_omega (rad/s, absent while none), model, wall_time (s, the simulation's own or
    the analytic model's),
    trials_left, action_clipped, the reward terms, and on failure `failure` (a message)
    in place of margin and response. No value is NaN.

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, *, column: Column | None = None,
                 column_distribution: ColumnDistribution | dict | bool | None = None,
                 model: str = "nonlinear", budget: int = 32,
                 gamma_range: tuple[float, float] = (0.05, 3.0),
                 omega_range: tuple[float, float] = (5.0, 500.0), trial_cost: float = 0.01,
                 auto_band: tuple[float, float] = (0.4, 4.0), sim_options: dict | None = None,
                 timing: bool = True) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        if column is not None and column_distribution is not None:
            raise ValueError("pass either column= (a fixed column) or column_distribution= "
                             "(a column drawn per episode), not both")
        if column is not None and not isinstance(column, Column):
            raise ValueError(f"column must be a shakenv.Column, got {type(column).__name__}")
        if column_distribution is True:
            column_distribution = ColumnDistribution()
        elif isinstance(column_distribution, dict):
            column_distribution = ColumnDistribution(**column_distribution)
        elif column_distribution is not None and not isinstance(column_distribution,
                                                                 ColumnDistribution):
            raise ValueError("column_distribution must be a ColumnDistribution, a dict of its "
                             f"fields or True, got {column_distribution!r}")
        self.column = column if column is not None else Column.paper()
        self.column_distribution = column_distribution
        self._reference = column_distribution or ColumnDistribution()
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        self.model = model
        self.budget = check_int("budget", budget, minimum=1, maximum=MAX_BUDGET,
                                what="trials per episode")
        self.gamma_range = _pair("gamma_range", gamma_range, limits=GAMMA_LIMITS)
        self.omega_range = _pair("omega_range", omega_range, limits=OMEGA_LIMITS,
                                 unit="rad/s")
        self.trial_cost = check_positive("trial_cost", trial_cost, allow_zero=True)
        self.auto_band = _pair("auto_band", auto_band)
        self.sim_options = self._check_sim_options(sim_options)
        self.timing = bool(timing)

        self._log_gamma = (math.log(self.gamma_range[0]), math.log(self.gamma_range[1]))
        self._log_omega = (math.log(self.omega_range[0]), math.log(self.omega_range[1]))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low = np.array([-1, -1, 0, 0, -MARGIN_CLIP, -LOG_RESPONSE_CLIP, -1, -1, 0,
                        -1, -1, -1, -1], dtype=np.float32)
        high = np.array([1, 1, self.gamma_range[1], 1, MARGIN_CLIP, LOG_RESPONSE_CLIP,
                         NONE_FOUND, 1, 1, 1, 1, 1, 1], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

        self._active_column = self.column
        self._descriptors = self._reference.descriptors(self.column)
        self._steps = 0
        self._best_gamma: float | None = None
        self._best_u: np.ndarray | None = None
        self._last: _Trial | None = None
        self._done = False
        self._window = None  # matplotlib figure of render_mode="human"

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _check_sim_options(sim_options: dict | None) -> dict:
        """The defaults updated with ``sim_options``, every value checked now (names,
        types, ranges: ``shakenv.simulate.check_options``), not at the first step."""
        opts = dict(DEFAULT_SIM_OPTIONS)
        opts.update(check_options(sim_options, where="sim_options",
                                  allowed=tuple(sorted(_SIM_OPTION_KEYS))))
        return opts

    @property
    def active_column(self) -> Column:
        """The column of the current episode."""
        return self._active_column

    @property
    def best_gamma(self) -> float | None:
        """The smallest separating Gamma found in this episode (None while none)."""
        return self._best_gamma

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"column"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: 'column'")
        col = options.get("column")
        if col is not None:
            if not isinstance(col, Column):
                raise ValueError(f"options['column'] must be a shakenv.Column, "
                                 f"got {type(col).__name__}")
        elif self.column_distribution is not None:
            col = self.column_distribution.sample(self.np_random)
        else:
            col = self.column
        self._active_column = col
        self._descriptors = self._reference.descriptors(col)
        self._steps = 0
        self._best_gamma = None
        self._best_u = None
        self._last = None
        self._done = False
        obs = self._observation(None)
        info = {"n_beads": col.n_beads, "length": col.length, "kappa": col.kappa,
                "beta": col.beta, "gravity": col.gravity, "best_gamma": math.inf,
                "trials_left": self.budget}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        trial = self._prepare(action)
        if trial.needs_sim:
            self._simulate(trial)
        out = self._finish(trial)
        if self.render_mode == "human":
            self.render()
        return out

    # ------------------------------------------------------------------ step, in parts
    def _prepare(self, action) -> _Trial:
        """Validate and map the action, choose the model, answer analytic models.

        Changes no episode state (the vector env prepares all sub-envs before simulating).
        """
        if self._done:
            raise RuntimeError("the episode is over (terminated or truncated); call reset()")
        a = _check_action(action)
        if np.isnan(a).any():
            raise ValueError(f"action contains NaN: {a.tolist()}; an action is "
                             "(normalised log Gamma, normalised log omega) in [-1, 1]^2")
        clipped = bool(np.any((a < -1.0) | (a > 1.0)))
        u = np.clip(a, -1.0, 1.0)
        col = self._active_column
        lg, lw = self._log_gamma, self._log_omega
        gamma = math.exp(lg[0] + 0.5 * (u[0] + 1.0) * (lg[1] - lg[0]))
        omega = math.exp(lw[0] + 0.5 * (u[1] + 1.0) * (lw[1] - lw[0]))
        trial = _Trial(column=col, u=u, clipped=clipped, gamma=gamma, omega=omega,
                       amplitude=gamma * col.gravity / omega**2, model=self.model)
        if self.model == "nonlinear":
            trial.needs_sim = True
            return trial
        t0 = time.perf_counter()
        if self.model == "continuum":
            with np.errstate(all="ignore"):
                rinv = float(continuum_inverse_response(col, omega))
            resp = 1.0 / rinv if rinv > 0 else math.inf
        else:  # linear or auto: one tridiagonal solve
            with np.errstate(all="ignore"):
                resp = float(abs(linear_response(col, omega)))
            if self.model == "auto":
                ratio = gamma * resp
                lo, hi = self.auto_band
                if not math.isfinite(ratio) or lo <= ratio <= hi:
                    trial.model = "nonlinear"
                    trial.needs_sim = True
                    return trial
                trial.model = "linear"
        trial.wall_time = time.perf_counter() - t0
        if not math.isfinite(resp):
            trial.failure = (f"the {trial.model} model has no finite response at "
                             f"omega = {omega:.6g} rad/s (an undamped resonance)")
            return trial
        trial.response = resp
        trial.margin = 1.0 - gamma * resp
        trial.separated = gamma * resp >= 1.0
        return trial

    def _record(self) -> int | None:
        return RECORD_PER_PERIOD if self.render_mode is not None else None

    def _simulate(self, trial: _Trial) -> None:
        try:
            res = _quiet_simulate(trial.column, trial.drive, self.sim_options, self._record())
        except ValueError as e:
            self._refused(trial, e)
            return
        self._accept(trial, res)

    @staticmethod
    def _refused(trial: _Trial, err: Exception) -> None:
        trial.failure = f"simulation refused: {err}"

    @staticmethod
    def _accept(trial: _Trial, res: SimResult) -> None:
        """Fill ``trial`` from a simulation result (or mark it failed)."""
        trial.wall_time = res.wall_time
        if not res.stable:
            trial.failure = f"simulation unstable: {res.status}"
            return
        resp = abs(res.response) if res.response is not None else math.nan
        if not (math.isfinite(res.margin) and math.isfinite(resp)):
            trial.failure = (f"simulation gave no finite answer (margin {res.margin!r}, "
                             f"response {resp!r})")
            return
        trial.separated = bool(res.separated)
        trial.margin = float(res.margin)
        trial.response = resp
        trial.converged = bool(res.converged)
        if res.t is not None and res.w is not None and len(res.t):
            # keep the judged periods only (the record also covers the transient)
            keep = res.t >= res.t[-1] - res.periods * 2.0 * math.pi / trial.omega * (1 + 1e-9)
            trial.record = (res.t[keep].copy(), res.w[keep].copy())

    def _potential(self) -> float:
        if self._best_gamma is None:
            return 0.0
        return math.log(self.gamma_range[1] / self._best_gamma)

    def _finish(self, trial: _Trial):
        """Book the trial: best so far, reward, observation, info."""
        failed = trial.failure is not None
        phi_before = self._potential()
        self._steps += 1
        if not failed and trial.separated and (self._best_gamma is None
                                              or trial.gamma < self._best_gamma):
            self._best_gamma = trial.gamma
            self._best_u = trial.u.copy()
        phi = self._potential()
        left = self.budget - self._steps
        improvement = phi - phi_before
        cost = -self.trial_cost
        fail_charge = -self.trial_cost * left if failed else 0.0
        reward = float(improvement + cost + fail_charge)
        terminated = failed
        truncated = (not failed) and left <= 0
        self._done = terminated or truncated
        self._last = trial
        obs = self._observation(trial)
        info: dict[str, Any] = {
            "gamma": trial.gamma, "amplitude": trial.amplitude, "omega": trial.omega,
            "separated": bool(trial.separated and not failed),
            "best_gamma": self._best_gamma if self._best_gamma is not None else math.inf,
            "model": trial.model, "trials_left": left, "action_clipped": trial.clipped,
            "potential": phi, "reward_improvement": improvement, "reward_trial_cost": cost,
            "reward_failure": fail_charge,
        }
        if not failed:
            info["margin"] = trial.margin
            info["response"] = trial.response
            info["converged"] = trial.converged
        if self._best_u is not None:
            lw = self._log_omega
            info["best_omega"] = math.exp(lw[0] + 0.5 * (self._best_u[1] + 1.0)
                                          * (lw[1] - lw[0]))
        if self.timing:
            info["wall_time"] = trial.wall_time
        if failed:
            info["failure"] = trial.failure
        return obs, reward, terminated, truncated, info

    def _observation(self, trial: _Trial | None) -> np.ndarray:
        obs = np.zeros(13, dtype=np.float64)
        if trial is not None:
            obs[0:2] = trial.u
            obs[2] = trial.gamma
            if trial.failure is None:
                obs[3] = 1.0 if trial.separated else 0.0
                obs[4] = math.asinh(trial.margin)
                obs[5] = math.log10(trial.response) if trial.response > 0 else -np.inf
        if self._best_u is None:
            obs[6], obs[7] = NONE_FOUND, 0.0
        else:
            obs[6:8] = self._best_u
        obs[8] = (self.budget - self._steps) / self.budget
        obs[9:13] = self._descriptors
        obs = np.nan_to_num(obs, nan=0.0, posinf=MARGIN_CLIP, neginf=-MARGIN_CLIP)
        space = self.observation_space
        return np.clip(obs.astype(np.float32), space.low, space.high)

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass "
                            "render_mode='rgb_array' or 'human' to the constructor")
            return None
        if self.render_mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(8, 5), dpi=80)
            canvas = FigureCanvasAgg(fig)
            self._draw(fig)
            canvas.draw()
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()
        import matplotlib.pyplot as plt

        if self._window is None or not plt.fignum_exists(self._window.number):
            self._window = plt.figure("shakenv BeadColumn", figsize=(8, 5), dpi=80)
        self._window.clf()
        self._draw(self._window)
        with warnings.catch_warnings():  # non-interactive backends warn on pause
            warnings.simplefilter("ignore", UserWarning)
            plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def _draw(self, fig) -> None:
        """Draw the last trial into a matplotlib figure."""
        trial = self._last
        ax_w, ax_x = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
        col = self._active_column
        if trial is None or trial.failure is not None:
            msg = "no trial yet" if trial is None else f"trial failed:\n{trial.failure}"
            ax_w.text(0.5, 0.5, msg[:300], ha="center", va="center", wrap=True,
                      transform=ax_w.transAxes)
            ax_w.set_title(f"{col.describe()}", fontsize=9)
            return
        period = 2.0 * math.pi / trial.omega
        if trial.record is not None:
            t, w = trial.record
            source = "simulated"
        else:  # the discrete linear steady state (what the analytic models linearise)
            t = np.linspace(0.0, 2.0 * period, 2 * RECORD_PER_PERIOD + 1)
            with np.errstate(all="ignore"):
                wk = trial.amplitude * linear_response(col, trial.omega, full=True)
            w = np.real(wk[None, :] * np.exp(1j * trial.omega * t)[:, None])
            source = "discrete linear steady state"
        n = col.n_beads
        tp = (t - t[0]) / period
        amp = trial.amplitude
        shown = sorted({0, 1, n // 2, n}) if n > 1 else [0, 1]
        for k in shown:
            label = "table" if k == 0 else ("top bead" if k == n else f"bead {k}")
            ax_w.plot(tp, w[:, k] / amp, lw=1.2 if k == n else 0.8, label=label)
        ax_w.set_ylabel("displacement / A0")
        ax_w.legend(fontsize=7, loc="upper right")
        xi_top = col.static_compressions[-1]
        overlap = (xi_top + w[:, n - 1] - w[:, n]) / xi_top
        ax_x.plot(tp, overlap, color="k", lw=1.0)
        ax_x.axhline(0.0, color="grey", lw=0.6)
        ax_x.fill_between(tp, overlap.min(), overlap.max(), where=overlap < 0, color="red",
                          alpha=0.25, label="top contact open")
        ax_x.set_ylabel("top overlap / static")
        ax_x.set_xlabel("time (drive periods)")
        if np.any(overlap < 0):
            ax_x.legend(fontsize=7, loc="lower right")
        verdict = "separated" if trial.separated else "holds"
        ax_w.set_title(f"{trial.model} model ({source}): Gamma = {trial.gamma:.3g}, "
                       f"w0 = {trial.omega:.3g} rad/s: {verdict}, margin {trial.margin:.3g}\n"
                       f"{col.describe()}", fontsize=9)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_window"] = None  # a GUI figure does not travel
        return state
