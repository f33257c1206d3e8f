"""The ``shakenv`` command line: top-level parser; each layer registers its subcommands."""

from __future__ import annotations

import argparse
import sys

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from analysis import cli as analysis_cli

    parser = argparse.ArgumentParser(
        prog="shakenv",
        description="Onset of fluidization in a vertically shaken column of Hertzian beads: "
        "theory, simulation, critical drives, figures, benchmarks, RL agents.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    analysis_cli.add_commands(sub)
    _add_demo(sub)
    _add_train(sub)
    _add_evaluate(sub)
    return parser


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="the main job: theory, critical drives, figures, agents",
                       description="Print the theory table and the critical-drive table for "
                       "the paper's scene, write the figures, and run a short agent "
                       "leaderboard.")
    p.add_argument("--out", default="out", help="output folder (default out)")
    p.add_argument("--no-agents", action="store_true", help="skip the agents' leaderboard")

    def run(args) -> int:
        from pathlib import Path

        from analysis.cli import check_output_dir
        from analysis.figures import write_figures
        from analysis.report import critical_table, theory_table
        from shakenv import Column

        check_output_dir(args.out)
        col = Column.paper()
        print("## Continuum theory, paper's scene\n")
        print(theory_table(col))
        print("\n## Critical Froude number: theory against the nonlinear simulation\n")
        print(critical_table(col))
        out = Path(args.out)
        print(f"\n## Figures (in {out / 'figures'})\n")
        for path in write_figures(out / "figures"):
            print(path)
        if not args.no_agents:
            try:
                from agents.leaderboard import demo_leaderboard
            except ImportError:  # the agents layer is optional in a minimal install
                return 0
            print("\n## Agents: short leaderboard\n")
            print(demo_leaderboard(out))
        return 0

    p.set_defaults(func=run)


def _count(lo: int, hi: int):
    """An argparse type: an integer in [lo, hi] (counts that would otherwise run unbounded)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {value}")
        return value

    parse.__name__ = "int"
    return parse


def _json_dict(text: str) -> dict:
    import json

    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not valid JSON ({e}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def _add_train(sub) -> None:
    p = sub.add_parser(
        "train", help="train a stable-baselines3 agent (PPO, SAC) on shakenv/BeadColumn-v0",
        description="Train PPO or SAC with the hyperparameters of agents/hyperparams/"
        "<algo>.yml (rl-baselines3-zoo format) on the batched env (model 'auto' and columns "
        "drawn from the default ColumnDistribution unless --env-kwargs says otherwise). "
        "Writes model.zip, vecnormalize.pkl, checkpoints/, best/, eval/ and "
        "train_config.json into --out.")
    p.add_argument("--algo", required=True, choices=["ppo", "sac"], help="algorithm")
    p.add_argument("--timesteps", type=_count(1, 10**10), default=None,
                   help="total env timesteps (trials), counting resumed runs (default: the "
                   "YAML's n_timesteps)")
    p.add_argument("--env-kwargs", type=_json_dict, default=None,
                   help='BeadColumnEnv arguments as JSON over the defaults {"model": "auto", '
                   '"column_distribution": true}, e.g. \'{"model": "auto", "budget": 32}\'')
    p.add_argument("--out", required=True, help="output folder of the model and logs")
    p.add_argument("--resume", action="store_true",
                   help="continue from the latest checkpoint (or final model) in --out")
    p.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in --out/tb")
    p.add_argument("--seed", type=_count(0, 2**32 - 1), default=0, help="seed (default 0)")
    p.add_argument("--n-envs", type=_count(1, 4096), default=None,
                   help="sub-envs of the batched env (default: the YAML's n_envs)")
    p.add_argument("--hyperparams", default=None,
                   help="YAML file (default agents/hyperparams/<algo>.yml)")
    p.add_argument("--eval-freq", type=_count(0, 10**10), default=2000,
                   help="evaluate on the validation columns every this many timesteps "
                   "(0: never; default 2000)")
    p.add_argument("--eval-columns", type=_count(1, 1000), default=4,
                   help="validation columns of the evaluation callback (default 4)")
    p.add_argument("--checkpoint-freq", type=_count(0, 10**10), default=5000,
                   help="checkpoint every this many timesteps (0: never; default 5000)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop after this many wall-clock minutes of learning (a budget on a "
                   "shared machine; the model is saved; --resume continues)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", type=_count(0, 2), default=0, help="stable-baselines3 verbosity")

    def run(args) -> int:
        from agents.sb3_agents import train
        from analysis.cli import check_output_dir

        check_output_dir(args.out)
        res = train(args.algo, out_dir=args.out, timesteps=args.timesteps,
                    env_kwargs=args.env_kwargs, seed=args.seed, n_envs=args.n_envs,
                    resume=args.resume, tensorboard=args.tensorboard,
                    hyperparams=args.hyperparams, eval_freq=args.eval_freq,
                    eval_columns=args.eval_columns, checkpoint_freq=args.checkpoint_freq,
                    progress=not args.no_progress, max_minutes=args.max_minutes,
                    verbose=args.verbose)
        print(f"{args.algo}: {res.num_timesteps} timesteps in {res.out_dir} "
              f"({res.wall_time:.1f} s this run, {res.steps_per_second:.1f} env steps/s)"
              + (f"; resumed from {res.resumed_from}" if res.resumed_from else ""))
        print(f"model: {res.model_path}")
        if res.vecnormalize_path:
            print(f"VecNormalize statistics: {res.vecnormalize_path}")
        return 0

    p.set_defaults(func=run)


def _add_evaluate(sub) -> None:
    p = sub.add_parser(
        "evaluate", help="leaderboard of agents scored against the theory and the simulation",
        description="Run agents (baselines by name, or saved stable-baselines3 models by "
        "path) on the paper's column and/or held-out randomized columns, score each "
        "episode's best separating Gamma against the simulated minimum of Gamma_c(w0) and "
        "the theory's min R^-1, print a markdown leaderboard and write it, the episodes "
        "(JSON) and a figure of the trials into --out.")
    p.add_argument("--agent", nargs="+", action="extend", required=True,
                   help="random, scan, scripted, or a path to a saved model (folder or .zip), "
                   "optionally NAME=PATH; several allowed")
    p.add_argument("--episodes", type=_count(1, 100_000), default=4,
                   help="episodes per agent and column (default 4; seeds --seed, --seed+1, ...)")
    p.add_argument("--columns", nargs="+", action="extend", choices=["paper", "randomized"],
                   help="column sets (default paper)")
    p.add_argument("--n-columns", type=_count(1, 10_000), default=5,
                   help="held-out randomized columns (default 5)")
    p.add_argument("--column-seed", type=_count(0, 2**32 - 1), default=None,
                   help="seed of the held-out columns (default agents.evaluate."
                   "TEST_COLUMN_SEED = 20000, disjoint from training and validation)")
    p.add_argument("--seed", type=_count(0, 2**32 - 1), default=0,
                   help="first episode seed (default 0)")
    p.add_argument("--budget", type=_count(1, 10**6), default=None,
                   help="trials per episode (default 32)")
    p.add_argument("--env-kwargs", type=_json_dict, default=None,
                   help='BeadColumnEnv arguments as JSON (default {"model": "auto"})')
    p.add_argument("--out", default="out/evaluate", help="output folder (default out/evaluate)")
    p.add_argument("--cache-dir", default="out/cache",
                   help="cache of simulated minima (default out/cache)")
    p.add_argument("--grid-dense", type=_count(0, 10_000), default=None,
                   help="frequencies of the simulated minimum's dense window (default 24)")
    p.add_argument("--grid-coarse", type=_count(0, 10_000), default=None,
                   help="frequencies across the whole range (default 10)")
    p.add_argument("--grid-second", type=_count(0, 10_000), default=None,
                   help="frequencies around the second resonance (default 8)")
    p.add_argument("--no-refine", action="store_true",
                   help="no bounded refinement of the simulated minimum")
    p.add_argument("--panels", type=_count(0, 100), default=3,
                   help="randomized columns drawn in the figure (default 3)")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")

    def run(args) -> int:
        from dataclasses import replace

        from agents.evaluate import TEST_COLUMN_SEED, evaluate_agents, write_outputs
        from analysis.cli import check_output_dir
        from analysis.score import MinimumGrid

        check_output_dir(args.out)
        check_output_dir(args.cache_dir, "--cache-dir")
        grid = MinimumGrid()
        for field, value in (("n_dense", args.grid_dense), ("n_coarse", args.grid_coarse),
                             ("n_second", args.grid_second)):
            if value is not None:
                grid = replace(grid, **{field: value})
        if args.no_refine:
            grid = replace(grid, refine=False)
        ev = evaluate_agents(args.agent, column_sets=tuple(args.columns or ["paper"]),
                             episodes=args.episodes, n_columns=args.n_columns,
                             column_seed=(TEST_COLUMN_SEED if args.column_seed is None
                                          else args.column_seed),
                             seed=args.seed, budget=args.budget, env_kwargs=args.env_kwargs,
                             cache_dir=args.cache_dir, grid=grid,
                             progress=not args.no_progress)
        paths = write_outputs(ev, args.out, figure=not args.no_figure, panels=args.panels)
        print(ev.markdown())
        print()
        for path in paths:
            print(path)
        return 0

    p.set_defaults(func=run)


def _user_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that mean a user mistake (not a bug): reported in one line.

    ValueError (bad values, also ParameterTypeError and JSON decoding), OSError (missing
    files, output paths under a regular file or without permission), ImportError (an
    optional dependency not installed), YAML syntax errors and SQLite errors on a store.
    A TypeError or anything else is a bug and keeps its traceback.
    """
    import sqlite3

    errors: list[type[BaseException]] = [ValueError, OSError, ImportError, sqlite3.Error]
    try:
        import yaml

        errors.append(yaml.YAMLError)
    except ImportError:
        pass
    return tuple(errors)


def _one_line(exc: BaseException) -> str:
    """The exception's message on one line (YAML errors span several)."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.strerror}: {exc.filename}"
        if exc.filename2 is not None:
            text += f" -> {exc.filename2}"
    else:
        text = str(exc) or type(exc).__name__
    if isinstance(exc, ImportError) and not str(exc):
        text = f"missing module {exc.name}"
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        rc = args.func(args)
    except _user_errors() as exc:  # bad user input: one clear line, no traceback
        _error_line(args.command, _one_line(exc))
        return 2
    except KeyboardInterrupt:
        _error_line(args.command, "interrupted")
        return 130
    return int(rc or 0)


def _error_line(command: str, text: str) -> None:
    """Close any progress bar first, so that the message starts a line of its own."""
    from analysis.progress import close_all

    close_all()
    sys.stdout.flush()
    print(f"shakenv {command}: error: {text}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
