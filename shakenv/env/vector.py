"""Vector versions of ``shakenv/BeadColumn-v0`` that run the simulations as one batch.

* ``BeadColumnVectorEnv``: a ``gymnasium.vector.VectorEnv`` (the registered
  ``vector_entry_point``: ``gymnasium.make_vec("shakenv/BeadColumn-v0", num_envs=8)``).
* ``BeadColumnSB3VecEnv``: the same for stable-baselines3, a subclass of its ``VecEnv``
  (built on first access, so that ``shakenv`` imports without stable-baselines3); or call
  ``make_sb3_vec_env(num_envs, **env_kwargs)``.

Each sub-environment is a ``BeadColumnEnv`` with its own state and ``np_random``, all
sharing one model instance (so a "curve" model's per-column caches serve every sub-env);
a step maps and checks every action through the single env's public trial API
(``prepare_trial``, ``answer_trial`` / ``accept_answer``, ``finish_trial``), answers the
trials on the spot, except those of the time-domain model, which run as one
``shakenv.simulate_batch`` call (the numba ``prange`` kernel, all cores). The per-env
logic (observation, reward, failure handling) is the single env's, so sub-env i
reproduces a ``BeadColumnEnv`` reset with ``seed + i``. A refusal (``ValueError``) is
caught per sub-env before the batch runs,
so one refused drive ends that sub-env's episode and nobody else's. Sub-envs with a render
mode simulate one by one (``simulate(record=...)``: the batch kernel does not record).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from shakenv.column import check_int
from shakenv.env.bead_column import BeadColumnEnv, Trial, check_actions
from shakenv.models.timedomain import TimeDomainModel
from shakenv.models.timedomain.simulate import plan_simulation, simulate_batch

# BeadColumnSB3VecEnv is built on first access (module __getattr__), so not listed here
__all__ = ["BeadColumnVectorEnv", "make_sb3_vec_env"]


def _answer_trials(envs: list[BeadColumnEnv], trials: list[Trial]) -> None:
    """Answer every trial; those of time-domain envs as ``simulate_batch`` batches."""
    groups: dict[tuple, list[tuple[BeadColumnEnv, Trial]]] = {}
    for env, trial in zip(envs, trials, strict=True):
        if not env.batches_in_time_domain():
            env.answer_trial(trial)
            continue
        opts = env.answer_model.sim_options()
        try:  # a refusal must end this sub-env's episode only
            plan_simulation(trial.column, trial.drive, criterion=env.criterion, **opts)
        except ValueError as e:
            env.refuse(trial, e)
            continue
        key = (env.criterion, tuple(sorted(opts.items())))
        groups.setdefault(key, []).append((env, trial))
    for (criterion, opts), items in groups.items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                results = simulate_batch([t.column for _, t in items],
                                         [t.drive for _, t in items],
                                         criterion=criterion, **dict(opts))
        except ValueError:  # should not happen after the plans passed; fall back
            for env, trial in items:
                env.answer_trial(trial)
            continue
        for (env, trial), res in zip(items, results, strict=True):
            env.accept_answer(trial, TimeDomainModel.answer_from_result(res, criterion))


def _step_envs(envs: list[BeadColumnEnv], actions) -> list[tuple]:
    """Step every env in ``envs`` with its row of ``actions``: (obs, r, term, trunc, info)."""
    trials = [env.prepare_trial(a) for env, a in zip(envs, actions, strict=True)]
    _answer_trials(envs, trials)
    return [env.finish_trial(t) for env, t in zip(envs, trials, strict=True)]


def _make_envs(num_envs: int, render_mode, env_kwargs: dict) -> list[BeadColumnEnv]:
    """The sub-envs, sharing one model instance (and so a curve model's caches)."""
    kw = dict(env_kwargs)
    first = BeadColumnEnv(render_mode=render_mode, **kw)
    kw.pop("model_options", None)
    kw["model"] = first.answer_model
    return [first] + [BeadColumnEnv(render_mode=render_mode, **kw)
                      for _ in range(num_envs - 1)]


def _check_actions(actions, num_envs: int) -> np.ndarray:
    return check_actions(actions, (num_envs, 2), "actions")


#: Most sub-environments of one vector env (each holds a column and its state).
MAX_NUM_ENVS = 4096


def _check_num_envs(num_envs) -> int:
    return check_int("num_envs", num_envs, minimum=1, maximum=MAX_NUM_ENVS)


class BeadColumnVectorEnv(VectorEnv):
    """``num_envs`` copies of ``BeadColumnEnv`` stepped as one simulation batch.

    Parameters
    ----------
    num_envs : int
        Number of sub-environments.
    autoreset_mode : gymnasium.vector.AutoresetMode or str
        ``NEXT_STEP`` (default, Gymnasium's own default): a sub-env that ended is reset by
        the next ``step``, whose action for it is ignored (reward 0, not done).
        ``SAME_STEP``: reset within the step that ended it; its last observation and info
        are in ``info["final_obs"]`` and ``info["final_info"]``. ``DISABLED``: reset
        yourself (``reset(options={"reset_mask": mask})``). ``metadata["autoreset_mode"]``
        says which.
    render_mode : None or "rgb_array"
        ``render()`` returns a tuple of one image per sub-env.
    **env_kwargs
        Passed to every ``BeadColumnEnv`` (column, column_distribution, model, model_options,
        budget, gamma_range, omega_range, trial_cost, sim_options, timing).

    ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list gives one seed per sub-env);
    ``options`` go to every sub-env, except ``"reset_mask"`` (a bool array of shape
    (num_envs,)) which resets only the masked ones. Infos are Gymnasium's dict of arrays
    with ``_key`` masks.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, *,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None, **env_kwargs: Any) -> None:
        self.num_envs = _check_num_envs(num_envs)
        if isinstance(autoreset_mode, str):
            try:
                autoreset_mode = AutoresetMode(autoreset_mode)
            except ValueError:
                try:
                    autoreset_mode = AutoresetMode[autoreset_mode.upper()]
                except KeyError:
                    allowed = ", ".join(repr(m.value) for m in AutoresetMode)
                    raise ValueError(f"autoreset_mode must be one of {allowed} (or an "
                                     f"AutoresetMode), got {autoreset_mode!r}") from None
        if not isinstance(autoreset_mode, AutoresetMode):
            raise ValueError(f"autoreset_mode must be an AutoresetMode, got {autoreset_mode!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.envs = _make_envs(self.num_envs, render_mode, env_kwargs)
        self.metadata = {**type(self).metadata, "autoreset_mode": autoreset_mode}
        self.autoreset_mode = autoreset_mode
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs = np.zeros((self.num_envs,) + self.single_observation_space.shape,
                             dtype=np.float32)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            def one(x):
                return x is None or (isinstance(x, int | np.integer)
                                     and not isinstance(x, bool) and x >= 0)
            seeds = (list(seed) if isinstance(seed, Iterable)
                     and not isinstance(seed, str | bytes) else None)
            if seeds is None or not all(one(x) for x in seeds):
                raise ValueError(f"seed must be None, an integer >= 0, or a list of "
                                 f"num_envs = {self.num_envs} of them (or None), got "
                                 f"{seed!r}")
            if len(seeds) != self.num_envs:
                raise ValueError(f"a list of seeds must have num_envs = {self.num_envs} "
                                 f"entries, got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},) with at least one True")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            self._obs[i], info = self.envs[i].reset(seed=seeds[i], options=options or None)
            self._autoreset[i] = False
            infos = self._add_info(infos, info, int(i))
        return self._obs.copy(), infos

    def step(self, actions):
        actions = _check_actions(actions, self.num_envs)
        n = self.num_envs
        rewards = np.zeros(n, dtype=np.float64)
        terms = np.zeros(n, dtype=bool)
        truncs = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            stepping = [i for i in range(n) if not self._autoreset[i]]
            for i in range(n):
                if self._autoreset[i]:
                    self._obs[i], info = self.envs[i].reset()
                    infos = self._add_info(infos, info, i)
        else:
            stepping = list(range(n))
        results = _step_envs([self.envs[i] for i in stepping], actions[stepping])
        for i, (obs, rew, term, trunc, info) in zip(stepping, results, strict=True):
            rewards[i], terms[i], truncs[i] = rew, term, trunc
            if self.autoreset_mode == AutoresetMode.SAME_STEP and (term or trunc):
                infos = self._add_info(infos, {"final_obs": obs, "final_info": info}, i)
                obs, info = self.envs[i].reset()
            self._obs[i] = obs
            infos = self._add_info(infos, info, i)
        self._autoreset = terms | truncs
        return self._obs.copy(), rewards, terms, truncs, infos

    def render(self):
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()


# ------------------------------------------------------------------ stable-baselines3
def _build_sb3_class():
    from stable_baselines3.common.vec_env import VecEnv

    class BeadColumnSB3VecEnv(VecEnv):
        """``num_envs`` copies of ``BeadColumnEnv`` as a stable-baselines3 ``VecEnv``.

        Simulations run as one ``shakenv.simulate_batch`` per step. SB3 semantics: a
        sub-env that ends is reset at once; ``infos[i]["terminal_observation"]`` holds its
        last observation and ``infos[i]["TimeLimit.truncated"]`` is True when the budget
        (not a failure) ended it. Seeds and options set with ``seed()`` /
        ``set_options()`` apply at the next ``reset()``.

        Parameters
        ----------
        num_envs : int
        render_mode : None or "rgb_array"
        **env_kwargs
            Passed to every ``BeadColumnEnv``.
        """

        def __init__(self, num_envs: int = 1, render_mode: str | None = None,
                     **env_kwargs: Any) -> None:
            num_envs = _check_num_envs(num_envs)
            if render_mode not in (None, "rgb_array"):
                raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
            self.envs = _make_envs(num_envs, render_mode, env_kwargs)
            super().__init__(num_envs, self.envs[0].observation_space,
                             self.envs[0].action_space)
            self._actions: np.ndarray | None = None

        def reset(self):
            obs = []
            for i, env in enumerate(self.envs):
                extra = {"options": self._options[i]} if self._options[i] else {}
                o, self.reset_infos[i] = env.reset(seed=self._seeds[i], **extra)
                obs.append(o)
            self._reset_seeds()
            self._reset_options()
            return np.stack(obs)

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = _check_actions(actions, self.num_envs)

        def step_wait(self):
            if self._actions is None:
                raise RuntimeError("step_wait() without step_async()")
            results = _step_envs(self.envs, self._actions)
            self._actions = None
            obs_out, rews, dones, infos = [], [], [], []
            for i, (obs, rew, term, trunc, info) in enumerate(results):
                done = term or trunc
                info["TimeLimit.truncated"] = trunc and not term
                if done:
                    info["terminal_observation"] = obs
                    obs, self.reset_infos[i] = self.envs[i].reset()
                obs_out.append(obs)
                rews.append(rew)
                dones.append(done)
                infos.append(info)
            return (np.stack(obs_out), np.asarray(rews, dtype=np.float32),
                    np.asarray(dones, dtype=bool), infos)

        def close(self) -> None:
            for env in self.envs:
                env.close()

        def get_attr(self, attr_name: str, indices=None) -> list[Any]:
            return [getattr(self.envs[i], attr_name) for i in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
            for i in self._get_indices(indices):
                setattr(self.envs[i], attr_name, value)

        def env_method(self, method_name: str, *method_args, indices=None,
                       **method_kwargs) -> list[Any]:
            return [getattr(self.envs[i], method_name)(*method_args, **method_kwargs)
                    for i in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

        def get_images(self):
            return [env.render() for env in self.envs]

    BeadColumnSB3VecEnv.__module__ = __name__
    BeadColumnSB3VecEnv.__qualname__ = "BeadColumnSB3VecEnv"
    return BeadColumnSB3VecEnv


def __getattr__(name: str):
    if name == "BeadColumnSB3VecEnv":  # built on first use: stable-baselines3 is optional
        cls = _build_sb3_class()
        globals()[name] = cls
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_sb3_vec_env(num_envs: int = 1, **env_kwargs: Any):
    """A ``BeadColumnSB3VecEnv`` (needs stable-baselines3)."""
    cls = globals().get("BeadColumnSB3VecEnv") or __getattr__("BeadColumnSB3VecEnv")
    return cls(num_envs, **env_kwargs)
