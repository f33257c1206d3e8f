"""``shakenv evaluate``: score agents on held-out columns (the leaderboard)."""

from __future__ import annotations

from pathlib import Path

from shakenv_cli.common import (
    check_output_dir,
    count,
    json_dict,
)


def register(sub) -> None:
    p = sub.add_parser(
        "evaluate", help="leaderboard of agents scored against the theory and the simulation",
        description="Run agents (baselines by name, or saved stable-baselines3 models by "
        "path) on the paper's column and/or held-out randomized columns, score each "
        "episode's best separating Gamma against the simulated minimum of Gamma_c(w0) and "
        "the theory's min R^-1, print a markdown leaderboard and write it, the episodes "
        "(JSON) and a figure of the trials into --out.")
    p.add_argument("--agent", nargs="+", action="extend", required=True,
                   help="random, scan, scripted, bayesopt, pretrained (the shipped policy), "
                   "or a path to a saved model (folder or .zip), optionally NAME=PATH; "
                   "several allowed")
    p.add_argument("--episodes", type=count(1, 100_000), default=4,
                   help="episodes per agent and column (default 4; seeds --seed, --seed+1, ...)")
    p.add_argument("--columns", nargs="+", action="extend", choices=["paper", "randomized"],
                   help="column sets (default paper)")
    p.add_argument("--n-columns", type=count(1, 10_000), default=5,
                   help="held-out randomized columns (default 5)")
    p.add_argument("--column-seed", type=count(0, 2**32 - 1), default=None,
                   help="seed of the held-out columns (default agents.evaluate."
                   "TEST_COLUMN_SEED = 20000, disjoint from training and validation)")
    p.add_argument("--seed", type=count(0, 2**32 - 1), default=0,
                   help="first episode seed (default 0)")
    p.add_argument("--budget", type=count(1, 10**6), default=None,
                   help="trials per episode (default 32)")
    p.add_argument("--env-kwargs", type=json_dict, default=None,
                   help="BeadColumnEnv arguments as JSON (default {}: the env's defaults, "
                   "model 'curve')")
    p.add_argument("--out", default="out/evaluate", help="output folder (default out/evaluate)")
    p.add_argument("--cache-dir", default="out/cache",
                   help="cache of simulated minima (default out/cache)")
    p.add_argument("--grid-dense", type=count(0, 10_000), default=None,
                   help="frequencies of the simulated minimum's dense window (default 24)")
    p.add_argument("--grid-coarse", type=count(0, 10_000), default=None,
                   help="frequencies across the whole range (default 10)")
    p.add_argument("--grid-second", type=count(0, 10_000), default=None,
                   help="frequencies around the second resonance (default 8)")
    p.add_argument("--no-refine", action="store_true",
                   help="no bounded refinement of the simulated minimum")
    p.add_argument("--panels", type=count(0, 100), default=3,
                   help="randomized columns drawn in the figure (default 3)")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--compare", nargs="+", action="extend", default=None, metavar="JSON",
                   help="episodes.json of earlier runs with the same settings: their "
                   "random, scan and bayesopt episodes join the per-column comparison "
                   "without being rerun")

    def run(args) -> int:
        from dataclasses import replace

        from agents.evaluate import TEST_COLUMN_SEED, evaluate_agents, write_outputs
        from agents.score import MinimumGrid

        check_output_dir(args.out)
        check_output_dir(args.cache_dir, "--cache-dir")
        grid = MinimumGrid()
        for field, value in (("n_dense", args.grid_dense), ("n_coarse", args.grid_coarse),
                             ("n_second", args.grid_second)):
            if value is not None:
                grid = replace(grid, **{field: value})
        if args.no_refine:
            grid = replace(grid, refine=False)
        for path in args.compare or []:
            if not Path(path).is_file():
                raise ValueError(f"--compare: no file {path}")
        ev = evaluate_agents(args.agent, column_sets=tuple(args.columns or ["paper"]),
                             episodes=args.episodes, n_columns=args.n_columns,
                             column_seed=(TEST_COLUMN_SEED if args.column_seed is None
                                          else args.column_seed),
                             seed=args.seed, budget=args.budget, env_kwargs=args.env_kwargs,
                             cache_dir=args.cache_dir, grid=grid,
                             progress=not args.no_progress)
        for path in args.compare or []:
            try:
                ev.add_reference(path)
            except (ValueError, KeyError) as e:
                raise ValueError(f"--compare {path}: {e}") from None
        paths = write_outputs(ev, args.out, figure=not args.no_figure, panels=args.panels)
        print(ev.markdown())
        print()
        for path in paths:
            print(path)
        return 0

    p.set_defaults(func=run)
