"""Gymnasium environment: search for the fluidization onset of a shaken bead column.

``BeadColumnEnv`` is registered as ``shakenv/BeadColumn-v0`` (by ``import shakenv``) with a
batched vector entry point (``shakenv.env.vector.BeadColumnVectorEnv``)::

    import gymnasium as gym
    import shakenv  # noqa: F401  (registers the id)

    env = gym.make("shakenv/BeadColumn-v0")                      # model "curve"
    envs = gym.make_vec("shakenv/BeadColumn-v0", num_envs=8)     # one shared curve cache

The physics is not copied here: every trial is answered through the model interface
(``shakenv.models.get_model``: ``Model.evaluate`` gives an ``Answer``), by default the
periodic model's cached onset curve (``shakenv.models.curve.CurveModel``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shakenv.column import (
    Column,
    ParameterTypeError,
    check_bool,
    check_instance,
    check_int,
    check_positive,
    show,
)
from shakenv.drive import Drive
from shakenv.env.distribution import ColumnDistribution, _pair
from shakenv.models import ALIASES, Answer, Model, get_model, model_names
from shakenv.models.linear import linear_response
from shakenv.models.timedomain import SIM_OPTIONS, TimeDomainModel
from shakenv.models.timedomain.simulate import check_options, simulate

__all__ = ["BeadColumnEnv", "DEFAULT_SIM_OPTIONS", "MODELS", "OBS_NAMES", "Trial"]

#: The model names the env takes (any ``shakenv.models`` name; a ``Model`` class or
#: instance works too).
MODELS = model_names()
#: Options of the time-domain model (``shakenv.simulate``) unless ``sim_options``
#: overrides them; "criterion" selects the separation criterion for every model.
DEFAULT_SIM_OPTIONS: dict[str, Any] = {"criterion": "force"}
_SIM_OPTION_KEYS = frozenset(SIM_OPTIONS) | {"criterion"}
#: Allowed span of ``gamma_range`` and ``omega_range`` (rad/s): the observation is float32
#: and the return telescopes to ln(Gmax / best Gamma), so absurd ranges (1e-300, 1e300)
#: would overflow the bounds and pay rewards of hundreds in one step.
GAMMA_LIMITS = (1e-6, 1e3)
OMEGA_LIMITS = (1e-3, 1e6)
MAX_BUDGET = 1_000_000  # trials per episode
#: Default drive box. Gamma floor 0.002: below the smallest continuum minimum
#: min_w R^{-1} of 10^4 draws of the default ColumnDistribution (0.0055) by a factor 2.7,
#: more than the measured Gamma_c / Gamma_lin >= 0.62 at the sharpest default resonance.
#: w0 from 20 rad/s: every one of those minima lies at 34..327 rad/s, and below ~w_1 / 6
#: (20 rad/s on the paper's column) Gamma_c -> 1 carries nothing to search for while the
#: periodic orbit needs ~2 w_1 / w0 harmonics (its onset costs seconds to minutes there).
DEFAULT_GAMMA_RANGE = (0.002, 3.0)
DEFAULT_OMEGA_RANGE = (20.0, 500.0)

OBS_NAMES = (
    "action_gamma", "action_omega", "gamma", "separated", "margin", "log10_response",
    "best_gamma", "best_omega", "budget_left", "hold_gamma", "hold_omega",
    "log_n_beads", "log_beta", "log_length", "log_kappa",
)
N_OBS = len(OBS_NAMES)
MARGIN_CLIP = 10.0  # |asinh(margin)| bound in the observation
LOG_RESPONSE_CLIP = 3.0  # |log10 |A_N/A0|| bound in the observation
NONE_FOUND = 2.0  # obs["best_gamma"] before any separating trial (above every real value)
NONE_HELD = -2.0  # obs["hold_gamma"] before any holding trial (below every real value)
RECORD_PER_PERIOD = 64  # samples per drive period recorded for rendering


@dataclass
class Trial:
    """One drive trial of one env, from the action to the answer.

    Built by ``BeadColumnEnv.prepare_trial`` (no episode state changes), answered by
    ``answer_trial`` (or by a caller that batches, e.g. the vector env, through
    ``accept_answer`` / ``refuse``), booked by ``finish_trial``. SI units.
    """

    column: Column
    u: np.ndarray  # the clipped action, float64 (2,)
    clipped: bool
    gamma: float
    omega: float  # rad/s
    amplitude: float  # m
    answer: Answer | None = None
    failure: str | None = None
    record: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @property
    def drive(self) -> Drive:
        return Drive(self.amplitude, self.omega)

    @property
    def answered(self) -> bool:
        return self.answer is not None or self.failure is not None

    @property
    def separated(self) -> bool:
        return bool(self.answer is not None and self.answer.separated)

    @property
    def margin(self) -> float:
        return self.answer.margin if self.answer is not None else math.nan

    @property
    def model(self) -> str:
        return self.answer.model if self.answer is not None else ""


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


check_actions = _check_action  # the public name (the vector env checks batches with it)


def build_model(model, model_options: dict | None, sim_options: dict) -> Model:
    """The env's model from a name, class or instance; ``sim_options`` (without the
    criterion) configure the time-domain model wherever it takes part."""
    opts = dict(model_options or {})
    sim = {k: v for k, v in sim_options.items() if k != "criterion"}
    if isinstance(model, Model):
        if opts:
            raise ValueError("model_options cannot be passed with a model instance")
        return model
    name = model if isinstance(model, str) else getattr(model, "name", None)
    name = ALIASES.get(name, name)
    if sim and name == "timedomain":
        opts = {**sim, **opts}
    elif sim and name == "curve":
        opts.setdefault("fallback_options", sim)
    elif sim and name == "auto":
        per = dict(opts.get("model_options") or {})
        per.setdefault("timedomain", sim)
        opts["model_options"] = per
    try:
        return get_model(model, **opts)
    except ValueError as e:
        raise ValueError(f"model: {e}") from None


class BeadColumnEnv(gym.Env):
    """
    ## Description

    A vertical column of N viscoelastic Hertzian beads stands on a table shaken as
    A0 cos(w0 t) (Pöschel, Schwager, Salueña, "Onset of fluidization in vertically shaken
    granular material"). Above a critical Froude number Gamma_c(w0) (Gamma = A0 w0² / g),
    which dips far below 1 near the column's resonances, the top bead separates. An
    episode is one search on a budget: each step the agent picks a drive (Gamma, w0) and
    learns whether the top bead separated (force criterion by default: the unclamped top
    contact force reaches 0), by how much (a signed margin) and the response. The goal is
    to find separation at the smallest Gamma within the budget.

    Every answer comes from the model interface (``shakenv.models``): by default the
    periodic model's onset curve, cached per column and interpolated (model "curve",
    ``shakenv.models.curve.CurveModel``: the periodic model's verdict, answered from the
    interpolant where its error band decides, from the onset at this w0 where it does not,
    by the time domain where the periodic model cannot answer). `info["model"]` names the
    model that answered: "curve", "periodic" or "timedomain".

    ## Action Space

    `Box(-1, 1, (2,), float32)`, mapped on a log scale onto the drive ranges:

    | Num | Action                | Min | Max | Physical value                         |
    |-----|-----------------------|-----|-----|----------------------------------------|
    | 0   | log Froude number     | -1  | 1   | Gamma = Gmin (Gmax / Gmin)^((a0 + 1)/2) |
    | 1   | log angular frequency | -1  | 1   | w0 = wmin (wmax / wmin)^((a1 + 1)/2)    |

    Defaults: Gmin, Gmax = 0.002, 3 (`gamma_range`); wmin, wmax = 20, 500 rad/s
    (`omega_range`). The floor 0.002 lies below the minimum of Gamma_c(w0) of every column
    the default `ColumnDistribution` draws (the smallest continuum minimum in 10^4 draws is
    0.0055), and 20..500 rad/s contains all their minima (34..327 rad/s). The amplitude
    follows as A0 = Gamma g / w0². An action outside [-1, 1] is clipped and flagged
    (`info["action_clipped"]`); an action containing NaN raises ValueError, one of another
    shape than (2,) or not of real numbers (bool, complex) too (it is not cast).

    ## Observation Space

    `Box(low, high, (15,), float32)`, all bounds finite (`OBS_NAMES` lists the names):

    | Num | Observation                                                        | Min | Max  |
    |-----|--------------------------------------------------------------------|-----|------|
    | 0   | action[0] of the drive just tried (clipped; normalised log Gamma)  | -1  | 1    |
    | 1   | action[1] of the drive just tried (normalised log w0)              | -1  | 1    |
    | 2   | Gamma of the drive just tried                                      | 0   | Gmax |
    | 3   | the top bead separated (1) or not (0)                              | 0   | 1    |
    | 4   | signed margin, asinh(margin) clipped (> 0 holds, < 0 separated)    | -10 | 10   |
    | 5   | log10 of the response \\|A_N / A0\\| at that w0, clipped            | -3  | 3    |
    | 6   | memory: lowest separating Gamma so far (normalised log); 2 if none | -1  | 2    |
    | 7   | memory: normalised log w0 of that drive; 0 if none                 | -1  | 1    |
    | 8   | budget left, trials left / budget                                  | 0   | 1    |
    | 9   | memory: highest holding Gamma so far (normalised log); -2 if none  | -2  | 1    |
    | 10  | memory: normalised log w0 of that drive; 0 if none                 | -1  | 1    |
    | 11  | column descriptor: normalised log N                                | -1  | 1    |
    | 12  | column descriptor: normalised log beta                             | -1  | 1    |
    | 13  | column descriptor: normalised log L                                | -1  | 1    |
    | 14  | column descriptor: normalised log kappa                            | -1  | 1    |

    Entries 6-10 are the episode's memory: the tightest bracket of the onset found so far
    (every drive above entry 6 at its w0 separates, every drive below entry 9 at its w0
    holds), so a feed-forward policy can run a search. The margin (`Answer.margin` of the
    answering model) depends on who answered (`info["model"]`, `info["margin_kind"]`):
    * "curve" answers ("onset"): 1 - Gamma / Gamma_c(w0) with the periodic model's onset
      Gamma_c, the same form as the linear model's 1 - Gamma |W_N|;
    * "periodic" answers (the curve model's fallback where its band does not decide, or
      `model="periodic"`): the orbit's top force minimum over g ("exact"), or beyond the
      orbit's existence that margin continued from the onset ("extrapolated");
    * "timedomain" answers: the minimum over the judged periods of the top contact force
      over g, continued by the opening gap.
    All agree in sign and in 0 at onset, not in size away from it (the paper's column,
    Gamma = 0.482 at 223.6 rad/s: 0.625 from the curve, 0.572 from the orbit), so a policy
    sees entry 4 change scale where the answering model changes. asinh keeps small margins linear
    and compresses deep openings. The response is the answering model's |A_N/A0| where it
    has one, else the discrete linear model's |W_N(w0)|. The descriptors (11-14) map the
    column's parameters linearly in log onto [-1, 1] by the ranges of
    `column_distribution` (the default `ColumnDistribution()` ranges when the column is
    fixed; clipped). Entries 0-5 are 0 before the first trial and after a failed one (3-5).

    ## Rewards

    With the potential phi(b) = ln(Gmax / b) of the best (smallest) separating Gamma b found
    so far, and phi = 0 while none has been found, the reward of a trial is

    *r_t = [phi(b_t) - phi(b_(t-1))] - c - c (budget - t) [failure only]*

    with the per-trial cost c = `trial_cost` (default 0.01). The return telescopes to

    *G = ln(Gmax / b_final) - c budget* (and -c budget if nothing separated),

    largest when separation is found at the smallest Gamma, finite and bounded:
    -c budget <= G <= ln(Gmax / Gmin) - c budget (default -0.32 .. 7.0). A failed trial
    ends the episode and is charged the cost of the trials left, so ending an episode by
    failure never pays. `info` carries each term: `reward_improvement`,
    `reward_trial_cost`, `reward_failure`, and the potential `potential`.

    ## Starting State

    The column is `column` (default `Column.paper()`), or a fresh draw from
    `column_distribution` each episode (with the env's `np_random`), or the column passed as
    `reset(options={"column": Column(...)})` for that episode only (no draw then). Nothing
    has been tried: budget left 1, no bracket. `reset`'s info holds the column's parameters
    (n_beads, length, kappa, beta, gravity).

    ## Episode End

    * Truncation: after `budget` trials (default 32), `truncated=True`,
      `terminated=False` (the env is its own time limit; it is registered without
      `max_episode_steps`, so pass `budget=` rather than `max_episode_steps=`). Stepping
      a finished episode without `reset` raises RuntimeError.
    * Termination: only on failure: a model that refuses the drive (a `ValueError`, e.g.
      a simulation over its `max_bead_steps` budget or a beta beyond the simulator's
      validity range), an unstable simulation or an answer without a finite margin.
      `terminated=True`, `info["failure"]` says why, the observation stays finite.

    ## Arguments

    * `render_mode`: None (default), "rgb_array" (an (H, W, 3) uint8 image of the last
      trial: displacement of the table, bead 1, bead N/2 and the top bead against time
      over the judged periods of a time-domain run of that drive, in units of A0, and the
      top overlap, shaded where the top contact is open) or "human" (a matplotlib window).
      The drive is simulated for the picture only when a render mode is set.
    * `column`: a fixed `Column` (default `Column.paper()`).
    * `column_distribution`: a `ColumnDistribution` (or a dict of its fields, or True for
      the defaults) to draw a column per episode. Not together with `column`.
    * `model`: a name of `shakenv.models.MODELS` ("curve", default; "periodic",
      "timedomain" or its old name "nonlinear", "linear", "continuum", "auto"), a `Model`
      class or an instance (share one "curve" instance between envs to share its caches).
    * `model_options`: options of that model (checked by it; unknown ones are refused).
    * `budget`: trials per episode (default 32).
    * `gamma_range`: (Gmin, Gmax) of Gamma (default (0.002, 3.0)), within `GAMMA_LIMITS` =
      [1e-6, 1e3] (float32 observations, bounded rewards).
    * `omega_range`: (wmin, wmax) of w0 in rad/s (default (20.0, 500.0)), within
      `OMEGA_LIMITS` = [1e-3, 1e6] rad/s.
    * `trial_cost`: c >= 0 (default 0.01).
    * `sim_options`: "criterion" ("force", default, or "geometric": then only the
      time-domain model answers it) and options of the function `shakenv.simulate`
      (periods, method, dt, start, transient, max_bead_steps, margin_tol) for wherever the
      time domain answers.
    * `timing`: add the model's wall time as `info["wall_time"]` (default False: infos are
      then reproducible, as Gymnasium's `check_env` requires).
    * `auto_band`: deprecated and ignored ("auto" is now `shakenv.models.AutoModel`, the
      same rule as everywhere else); passing it warns.

    `info` of a step: gamma, amplitude (m), omega (rad/s), separated, margin (raw,
    unclipped), margin_kind, margin_error (the answer's error bound on the margin),
    response (|A_N/A0|; the linear |W_N| where the model has none), converged, model,
    best_gamma (inf while none), best_omega (rad/s, absent while none), hold_gamma (0 while
    none), hold_omega (absent while none), trials_left, action_clipped, the reward terms,
    with `timing` wall_time (s), and on failure `failure` (a message) in place of margin
    and response. No value is NaN.

    ## Version History

    * v0: the drive box, the observation (15 entries with the episode's bracket), the
      default model ("curve") and `timing=False` changed in place (issue 12).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, *, column: Column | None = None,
                 column_distribution: ColumnDistribution | dict | bool | None = None,
                 model: str | type[Model] | Model = "curve",
                 model_options: dict | None = None, budget: int = 32,
                 gamma_range: tuple[float, float] = DEFAULT_GAMMA_RANGE,
                 omega_range: tuple[float, float] = DEFAULT_OMEGA_RANGE,
                 trial_cost: float = 0.01, sim_options: dict | None = None,
                 timing: bool = False, auto_band: tuple[float, float] | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        if column is not None and column_distribution is not None:
            raise ValueError("pass either column= (a fixed column) or column_distribution= "
                             "(a column drawn per episode), not both")
        if column is not None:
            check_instance("column", column, Column)
        if column_distribution is True:
            column_distribution = ColumnDistribution()
        elif isinstance(column_distribution, dict):
            column_distribution = ColumnDistribution(**column_distribution)
        elif column_distribution is not None and not isinstance(column_distribution,
                                                                 ColumnDistribution):
            raise ValueError("column_distribution must be a ColumnDistribution, a dict of its "
                             f"fields or True, got {column_distribution!r}")
        if auto_band is not None:
            warnings.warn("auto_band is ignored: model='auto' is shakenv.models.AutoModel",
                          DeprecationWarning, stacklevel=2)
        self.column = column if column is not None else Column.paper()
        self.column_distribution = column_distribution
        self._reference = column_distribution or ColumnDistribution()
        self.budget = check_int("budget", budget, minimum=1, maximum=MAX_BUDGET,
                                what="trials per episode")
        self.gamma_range = _pair("gamma_range", gamma_range, limits=GAMMA_LIMITS)
        self.omega_range = _pair("omega_range", omega_range, limits=OMEGA_LIMITS,
                                 unit="rad/s")
        self.trial_cost = check_positive("trial_cost", trial_cost, allow_zero=True)
        self.sim_options = self._check_sim_options(sim_options)
        self.criterion = self.sim_options["criterion"]
        self.answer_model = build_model(model, model_options, self.sim_options)
        if self.criterion not in self.answer_model.criteria:
            raise ValueError(f"model: the {self.answer_model.name!r} model answers the "
                             f"{' and '.join(self.answer_model.criteria)} criterion only, not "
                             f"sim_options['criterion'] = {self.criterion!r}; use "
                             "model='timedomain'")
        #: the model's name (``answer_model`` is the instance)
        self.model = self.answer_model.name
        self.timing = check_bool("timing", timing)

        self._log_gamma = (math.log(self.gamma_range[0]), math.log(self.gamma_range[1]))
        self._log_omega = (math.log(self.omega_range[0]), math.log(self.omega_range[1]))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low = np.array([-1, -1, 0, 0, -MARGIN_CLIP, -LOG_RESPONSE_CLIP, -1, -1, 0,
                        NONE_HELD, -1, -1, -1, -1, -1], dtype=np.float32)
        high = np.array([1, 1, self.gamma_range[1], 1, MARGIN_CLIP, LOG_RESPONSE_CLIP,
                         NONE_FOUND, 1, 1, 1, 1, 1, 1, 1, 1], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

        self._active_column = self.column
        self._descriptors = self._reference.descriptors(self.column)
        self._reset_memory()
        self._window = None  # matplotlib figure of render_mode="human"

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _check_sim_options(sim_options: dict | None) -> dict:
        """The defaults updated with ``sim_options``, every value checked now (names,
        types, ranges: ``shakenv.models.timedomain.simulate.check_options``), not at the
        first step."""
        opts = dict(DEFAULT_SIM_OPTIONS)
        opts.update(check_options(sim_options, where="sim_options",
                                  allowed=tuple(sorted(_SIM_OPTION_KEYS))))
        return opts

    def _reset_memory(self) -> None:
        self._steps = 0
        self._best_gamma: float | None = None
        self._best_u: np.ndarray | None = None
        self._hold_gamma: float | None = None
        self._hold_u: np.ndarray | None = None
        self._last: Trial | None = None
        self._done = False

    @property
    def active_column(self) -> Column:
        """The column of the current episode."""
        return self._active_column

    @property
    def best_gamma(self) -> float | None:
        """The smallest separating Gamma found in this episode (None while none)."""
        return self._best_gamma

    @property
    def hold_gamma(self) -> float | None:
        """The largest holding Gamma tried in this episode (None while none)."""
        return self._hold_gamma

    @property
    def last_trial(self) -> Trial | None:
        """The last booked trial (None before the first)."""
        return self._last

    def drive_of(self, u) -> tuple[float, float]:
        """(Gamma, w0 in rad/s) of a clipped normalised action."""
        lg, lw = self._log_gamma, self._log_omega
        return (math.exp(lg[0] + 0.5 * (u[0] + 1.0) * (lg[1] - lg[0])),
                math.exp(lw[0] + 0.5 * (u[1] + 1.0) * (lw[1] - lw[0])))

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict (allowed key: 'column') or None, got "
                             f"{type(options).__name__}")
        options = dict(options or {})
        unknown = set(options) - {"column"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: 'column'")
        col = options.get("column")
        if col is not None:
            check_instance("options['column']", col, Column)
        elif self.column_distribution is not None:
            col = self.column_distribution.sample(self.np_random)
        else:
            col = self.column
        self._active_column = col
        self._descriptors = self._reference.descriptors(col)
        self._reset_memory()
        obs = self._observation(None)
        info = {"n_beads": col.n_beads, "length": col.length, "kappa": col.kappa,
                "beta": col.beta, "gravity": col.gravity, "best_gamma": math.inf,
                "trials_left": self.budget}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        trial = self.prepare_trial(action)
        self.answer_trial(trial)
        out = self.finish_trial(trial)
        if self.render_mode == "human":
            self.render()
        return out

    # ------------------------------------------------------------------ step, in parts
    def prepare_trial(self, action) -> Trial:
        """Validate and map the action into a ``Trial``; changes no episode state (the
        vector env prepares all sub-envs before answering them as a batch)."""
        if self._done:
            raise RuntimeError("the episode is over (terminated or truncated); call reset()")
        a = _check_action(action)
        if np.isnan(a).any():
            raise ValueError(f"action contains NaN: {a.tolist()}; an action is "
                             "(normalised log Gamma, normalised log omega) in [-1, 1]^2")
        clipped = bool(np.any((a < -1.0) | (a > 1.0)))
        u = np.clip(a, -1.0, 1.0)
        col = self._active_column
        gamma, omega = self.drive_of(u)
        return Trial(column=col, u=u, clipped=clipped, gamma=gamma, omega=omega,
                     amplitude=gamma * col.gravity / omega**2)

    def batches_in_time_domain(self) -> bool:
        """True if this env's trials may be answered by ``shakenv.simulate_batch`` (the
        time-domain model, no render mode): the vector env batches those."""
        return isinstance(self.answer_model, TimeDomainModel) and self.render_mode is None

    def answer_trial(self, trial: Trial) -> None:
        """Answer ``trial`` by the env's model (a refusal becomes the trial's failure)."""
        try:
            with warnings.catch_warnings():  # the env reports instability itself
                warnings.simplefilter("ignore", RuntimeWarning)
                ans = self.answer_model.evaluate(trial.column, trial.drive, self.criterion)
        except ValueError as e:
            self.refuse(trial, e)
            return
        self.accept_answer(trial, ans)

    @staticmethod
    def refuse(trial: Trial, err: Exception) -> None:
        """Mark ``trial`` failed: its model refused the drive."""
        trial.failure = f"model refused the drive: {err}"

    def accept_answer(self, trial: Trial, ans: Answer) -> None:
        """Fill ``trial`` from a model's answer (or mark it failed)."""
        if not ans.stable:
            trial.failure = f"simulation unstable: {ans.message}"
            return
        if not math.isfinite(ans.margin):
            trial.failure = f"the {ans.model} model gave no finite margin: {ans.message}"
            return
        trial.answer = ans
        if self.render_mode is not None:
            self._record(trial)

    def _record(self, trial: Trial) -> None:
        """A time-domain run of the drive, for the picture only."""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                opts = {k: v for k, v in self.sim_options.items() if k != "criterion"}
                res = simulate(trial.column, trial.drive, record=RECORD_PER_PERIOD,
                               criterion=self.criterion, **opts)
        except ValueError:
            return
        if res.t is not None and res.w is not None and len(res.t):
            # keep the judged periods only (the record also covers the transient)
            keep = res.t >= res.t[-1] - res.periods * 2.0 * math.pi / trial.omega * (1 + 1e-9)
            trial.record = (res.t[keep].copy(), res.w[keep].copy())

    def _potential(self) -> float:
        if self._best_gamma is None:
            return 0.0
        return math.log(self.gamma_range[1] / self._best_gamma)

    def _response(self, trial: Trial) -> float:
        ans = trial.answer
        if ans is not None and ans.response is not None and math.isfinite(abs(ans.response)):
            return float(abs(ans.response))
        with np.errstate(all="ignore"):
            r = float(abs(complex(linear_response(trial.column, trial.omega))))
        return r if math.isfinite(r) else 0.0

    def finish_trial(self, trial: Trial):
        """Book an answered trial: memory, reward, observation, info (the step's 5-tuple)."""
        if not trial.answered:
            raise RuntimeError("finish_trial() of a trial that was not answered")
        failed = trial.failure is not None
        phi_before = self._potential()
        self._steps += 1
        if not failed:
            if trial.separated:
                if self._best_gamma is None or trial.gamma < self._best_gamma:
                    self._best_gamma, self._best_u = trial.gamma, trial.u.copy()
            elif self._hold_gamma is None or trial.gamma > self._hold_gamma:
                self._hold_gamma, self._hold_u = trial.gamma, trial.u.copy()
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
        response = None if failed else self._response(trial)
        obs = self._observation(trial, response)
        info: dict[str, Any] = {
            "gamma": trial.gamma, "amplitude": trial.amplitude, "omega": trial.omega,
            "separated": bool(trial.separated and not failed),
            "best_gamma": self._best_gamma if self._best_gamma is not None else math.inf,
            "hold_gamma": self._hold_gamma if self._hold_gamma is not None else 0.0,
            "model": trial.model if not failed else self.model,
            "trials_left": left, "action_clipped": trial.clipped,
            "potential": phi, "reward_improvement": improvement, "reward_trial_cost": cost,
            "reward_failure": fail_charge,
        }
        if not failed:
            ans = trial.answer
            info["margin"] = float(ans.margin)
            info["margin_kind"] = ans.margin_kind
            err = float(ans.error_bound)
            info["margin_error"] = err if math.isfinite(err) else float(MARGIN_CLIP)
            info["response"] = response
            info["converged"] = bool(ans.converged)
        if self._best_u is not None:
            info["best_omega"] = self.drive_of(self._best_u)[1]
        if self._hold_u is not None:
            info["hold_omega"] = self.drive_of(self._hold_u)[1]
        if self.timing:
            info["wall_time"] = trial.answer.wall_time if trial.answer is not None else 0.0
        if failed:
            info["failure"] = trial.failure
        return obs, reward, terminated, truncated, info

    def _observation(self, trial: Trial | None, response: float | None = None) -> np.ndarray:
        obs = np.zeros(N_OBS, dtype=np.float64)
        if trial is not None:
            obs[0:2] = trial.u
            obs[2] = trial.gamma
            if trial.failure is None:
                obs[3] = 1.0 if trial.separated else 0.0
                obs[4] = math.asinh(trial.margin)
                obs[5] = math.log10(response) if response else -np.inf
        if self._best_u is None:
            obs[6], obs[7] = NONE_FOUND, 0.0
        else:
            obs[6:8] = self._best_u
        obs[8] = (self.budget - self._steps) / self.budget
        if self._hold_u is None:
            obs[9], obs[10] = NONE_HELD, 0.0
        else:
            obs[9:11] = self._hold_u
        obs[11:15] = self._descriptors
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
        ax_w.set_title(f"{trial.model} model answered; picture: {source}: "
                       f"Gamma = {trial.gamma:.3g}, "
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
