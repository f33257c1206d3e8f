"""stable-baselines3 agents (PPO, SAC; RecurrentPPO from sb3-contrib) for
``shakenv/BeadColumn-v0``: train, save, resume, load.

Nothing here implements an RL algorithm: stable-baselines3 does, configured with typed
keyword arguments read from rl-baselines3-zoo-style YAML files (``agents/hyperparams``)
and driven by its callbacks (checkpoints, evaluation on held-out columns, progress bar).

Training (``shakenv train``, or :func:`train`)::

    shakenv train --algo ppo --timesteps 20000 --out out/models/ppo

writes into ``--out``:

* ``model.zip`` and ``vecnormalize.pkl`` (the VecNormalize statistics, beside the model),
  ``replay_buffer.pkl`` for SAC,
* ``checkpoints/rl_model_<steps>_steps.zip`` with ``rl_model_vecnormalize_<steps>_steps.pkl``
  (and the replay buffer for SAC) every ``checkpoint_freq`` timesteps,
* ``best/best_model.zip`` + ``best/vecnormalize.pkl``: the best model by the evaluation
  callback, ``eval/evaluations.npz`` its history,
* ``train_config.json``: algorithm, hyperparameters, env kwargs, seeds, timesteps, wall
  time (summed over resumed runs), env steps/s,
* ``tb/`` with ``--tensorboard``.

``--resume`` loads the latest checkpoint (or the final model, whichever has more
timesteps) with its VecNormalize statistics (and replay buffer) and continues counting
timesteps (``reset_num_timesteps=False``) up to ``--timesteps`` in total.

The env: ``BeadColumnSB3VecEnv`` (all sub-envs' simulations in one batched numba call),
wrapped in ``VecMonitor`` and ``VecNormalize``. By default the model is the env's ("curve": the
periodic model's cached onset curve) and the column is drawn per
episode from the default ``ColumnDistribution``. Training sub-env i draws its columns
from the env's generator seeded with ``seed + i`` (on resume: ``seed + i + timesteps``).
The evaluation callback plays a fixed list of validation columns drawn with
``VALIDATION_COLUMN_SEED`` (10000), disjoint from the training streams and from the
leaderboard's test columns (``agents.evaluate.TEST_COLUMN_SEED``, 20000).

Priors (``--prior theory``, ``agents.prior``): the continuum theory's minimum drive,
appended to the observation as two actions (``PriorObservation``, a VecEnv wrapper, in
training and in the evaluation callback; ``SB3Agent`` appends the same when it plays);
with ``--residual s`` the policy's actions are offsets from it. Both are recorded in
``train_config.json`` and kept on resume.

``SB3Agent(path)`` makes a saved model an agent like the baselines
(``agent.run(env, seed=...)``), normalising observations with the saved statistics.

Modules: ``hyperparams`` (typed YAML), ``callbacks`` (module-level callbacks),
``training`` (``train``), ``policy`` (``SB3Agent``), ``prior`` (``PriorObservation``);
the env keyword arguments they share with the evaluation live in ``agents.env_kwargs``
(no RL library there).
"""

from agents.env_kwargs import (
    DEFAULT_ENV_KWARGS,
    VALIDATION_COLUMN_SEED,
    HeldOutColumns,
    build_env_kwargs,
    validation_columns,
)
from agents.sb3.hyperparams import (
    ALGOS,
    HYPERPARAMS_DIR,
    HyperParams,
    load_hyperparams,
    parse_policy_kwargs,
)
from agents.sb3.policy import SB3Agent
from agents.sb3.training import TrainResult, train

__all__ = ["ALGOS", "DEFAULT_ENV_KWARGS", "HYPERPARAMS_DIR", "HeldOutColumns", "HyperParams",
           "SB3Agent", "TrainResult", "VALIDATION_COLUMN_SEED", "build_env_kwargs",
           "load_hyperparams", "parse_policy_kwargs", "train", "validation_columns"]
