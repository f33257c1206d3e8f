"""``shakenv learning-curve``: training runs' validation curves as a table and a figure."""

from __future__ import annotations

from shakenv_cli.common import check_output_dir, count


def _named(spec: str) -> tuple[str, str]:
    name, sep, path = spec.partition("=")
    return (name, path) if sep else (spec.rstrip("/").split("/")[-1], spec)


def register(sub) -> None:
    p = sub.add_parser(
        "learning-curve", help="validation curves of training runs (table and figure)",
        description="For each `shakenv train` folder: trials against the median and mean "
        "best separating Gamma / minimum on its validation columns. Default: the "
        "training's own evaluations (SB3's EvalCallback, eval/evaluations.npz; a "
        "linear-model training env, scored against the linear minimum; instant). "
        "--exact: every checkpoint played deterministically in the default exact env "
        "(model 'curve') and scored against the periodic model's simulated minima (slow: "
        "the validation columns' onset curves and minima are computed, the minima cached).")
    p.add_argument("run", nargs="+", help="training folder, optionally NAME=FOLDER (a NAME "
                   "given twice joins the folders' curves: a run resumed after a copy)")
    p.add_argument("--exact", action="store_true",
                   help="play the checkpoints in the exact env (see above)")
    p.add_argument("--every", type=count(1, 10**6), default=1,
                   help="with --exact: every this many checkpoints (and the last)")
    p.add_argument("--out", default="out/learning_curve.png",
                   help="figure path (default out/learning_curve.png)")
    p.add_argument("--cache-dir", default="out/cache",
                   help="with --exact: cache of simulated minima (default out/cache)")

    def run(args) -> int:
        from pathlib import Path

        from agents.learning_curve import eval_callback_curve, plot_curves, validation_curve

        out = Path(args.out)
        check_output_dir(out.parent)
        curves = {}
        for spec in args.run:
            name, path = _named(spec)
            if not (Path(path) / "train_config.json").is_file():
                raise ValueError(f"{path}: not a `shakenv train` folder (no "
                                 "train_config.json)")
            rows = (validation_curve(path, cache_dir=args.cache_dir, env_kwargs={},
                                     every=args.every) if args.exact
                    else eval_callback_curve(path))
            # a name given twice joins its runs (a resumed run restarts its evaluations)
            merged = {r["timesteps"]: r for r in [*curves.get(name, []), *rows]}
            curves[name] = [merged[t] for t in sorted(merged)]
        print("| run | trials | median | mean |")
        print("|---|---:|---:|---:|")
        for name, rows in curves.items():
            for r in rows:
                print(f"| {name} | {r['timesteps']:,} | {r['median']:.3f} | {r['mean']:.3f} |")
        title = ("Validation columns (seed 10000), budget 32, exact env (curve model)"
                 if args.exact else "Validation columns (seed 10000), budget 32, training "
                 "env's own evaluations (linear model)")
        print(plot_curves(curves, out, title=title,
                          ylabel="best separating Gamma / minimum"))
        return 0

    p.set_defaults(func=run)
