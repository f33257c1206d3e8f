"""``shakenv train``: train a stable-baselines3 agent on shakenv/BeadColumn-v0."""

from __future__ import annotations

from shakenv_cli.common import (
    check_output_dir,
    count,
    json_dict,
)


def register(sub) -> None:
    p = sub.add_parser(
        "train", help="train a stable-baselines3 agent (PPO, SAC, RecurrentPPO)",
        description="Train PPO or SAC with the hyperparameters of agents/hyperparams/"
        "<algo>.yml (rl-baselines3-zoo format) on the batched env (columns drawn from "
        "the default ColumnDistribution and the env's default model unless --env-kwargs "
        "says otherwise). "
        "Writes model.zip, vecnormalize.pkl, checkpoints/, best/, eval/ and "
        "train_config.json into --out.")
    p.add_argument("--algo", required=True, choices=["ppo", "sac", "rppo"],
                   help="algorithm (rppo: sb3-contrib RecurrentPPO)")
    p.add_argument("--timesteps", type=count(1, 10**10), default=None,
                   help="total env timesteps (trials), counting resumed runs (default: the "
                   "YAML's n_timesteps)")
    p.add_argument("--env-kwargs", type=json_dict, default=None,
                   help='BeadColumnEnv arguments as JSON over the defaults {'
                   '"column_distribution": true}, e.g. \'{"model": "auto", "budget": 32}\'')
    p.add_argument("--out", required=True, help="output folder of the model and logs")
    p.add_argument("--resume", action="store_true",
                   help="continue from the latest checkpoint (or final model) in --out")
    p.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in --out/tb")
    p.add_argument("--seed", type=count(0, 2**32 - 1), default=0, help="seed (default 0)")
    p.add_argument("--n-envs", type=count(1, 4096), default=None,
                   help="sub-envs of the batched env (default: the YAML's n_envs)")
    p.add_argument("--hyperparams", default=None,
                   help="YAML file (default agents/hyperparams/<algo>.yml)")
    p.add_argument("--eval-freq", type=count(0, 10**10), default=2000,
                   help="evaluate on the validation columns every this many timesteps "
                   "(0: never; default 2000)")
    p.add_argument("--eval-columns", type=count(1, 1000), default=4,
                   help="validation columns of the evaluation callback (default 4)")
    p.add_argument("--checkpoint-freq", type=count(0, 10**10), default=5000,
                   help="checkpoint every this many timesteps (0: never; default 5000)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop after this many wall-clock minutes of learning (a budget on a "
                   "shared machine; the model is saved; --resume continues)")
    p.add_argument("--learning-rate", type=float, default=None,
                   help="constant learning rate over the YAML's (and over a resumed "
                   "model's own, e.g. a smaller one to fine-tune on another env)")
    from agents.prior import PRIOR_NAMES

    p.add_argument("--prior", choices=list(PRIOR_NAMES), default=None,
                   help="append a prior to the observation (agents.prior; theory: the "
                   "continuum theory's minimum drive as an action); a resumed run keeps "
                   "its own")
    p.add_argument("--residual", type=float, default=None,
                   help="with --prior: the policy's actions are offsets from the prior, "
                   "scaled by this (action units, in (0, 2]; e.g. 0.25); a resumed run "
                   "keeps its own")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", type=count(0, 2), default=0, help="stable-baselines3 verbosity")

    def run(args) -> int:
        from agents.sb3.training import train

        check_output_dir(args.out)
        res = train(args.algo, out_dir=args.out, timesteps=args.timesteps,
                    env_kwargs=args.env_kwargs, seed=args.seed, n_envs=args.n_envs,
                    resume=args.resume, tensorboard=args.tensorboard,
                    hyperparams=args.hyperparams, eval_freq=args.eval_freq,
                    eval_columns=args.eval_columns, checkpoint_freq=args.checkpoint_freq,
                    progress=not args.no_progress, max_minutes=args.max_minutes,
                    learning_rate=args.learning_rate, prior=args.prior, residual=args.residual,
                    verbose=args.verbose)
        print(f"{args.algo}: {res.num_timesteps} timesteps in {res.out_dir} "
              f"({res.wall_time:.1f} s this run, {res.steps_per_second:.1f} env steps/s)"
              + (f"; resumed from {res.resumed_from}" if res.resumed_from else ""))
        print(f"model: {res.model_path}")
        if res.vecnormalize_path:
            print(f"VecNormalize statistics: {res.vecnormalize_path}")
        return 0

    p.set_defaults(func=run)
