"""The short agents' leaderboard of ``make demo`` (``shakenv demo``): minutes, not hours.

``demo_leaderboard(out_dir)`` plays the three baselines (random, scan, scripted) for two
episodes each on the paper's column (the env's default model, budget 32), the shipped
policy (``agents/pretrained``, if stable-baselines3 is installed), plus every trained model
found at ``out_dir/models/<algo>/model.zip`` (``shakenv train --algo ppo --out
out/models/ppo`` puts it there; nothing is trained on the spot, to keep the demo short),
scores them against the simulated minimum of Gamma_c (computed once, ~20 s, then cached
in ``out_dir/cache``) and the theory's min R^{-1}, writes the leaderboard, the episodes and
the figure into ``out_dir/agents`` and returns the markdown.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["demo_leaderboard", "trained_models"]

DEMO_EPISODES = 2
DEMO_BASELINES = ("random", "scan", "scripted")


def trained_models(out_dir: str | Path) -> list[Path]:
    """Folders ``out_dir/models/<algo>`` that hold a ``model.zip``, sorted."""
    root = Path(out_dir) / "models"
    return sorted(p.parent for p in root.glob("*/model.zip")) if root.is_dir() else []


def demo_leaderboard(out_dir: str | Path = "out", *, episodes: int = DEMO_EPISODES,
                     progress: bool = False) -> str:
    """Run the short leaderboard and return it as markdown (see the module docstring)."""
    from agents.evaluate import evaluate_agents, write_outputs

    out = Path(out_dir)
    agents: list[str] = list(DEMO_BASELINES)
    models = trained_models(out)
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:  # the rl extra is not installed: baselines only
        models = []
    agents += [f"{p.name}={p}" for p in models]  # named by their folder: ppo, sac, ...
    from agents.evaluate import PRETRAINED_DIR

    if models is not None and (PRETRAINED_DIR / "model.zip").is_file():
        try:
            import stable_baselines3  # noqa: F401, F811

            agents.append("pretrained")
        except ImportError:
            pass
    ev = evaluate_agents(agents, column_sets=("paper",), episodes=episodes,
                         cache_dir=out / "cache", progress=progress)
    paths = write_outputs(ev, out / "agents")
    note = ("" if models else "\n\nNo trained model under "
            f"{out / 'models'}: train one with `shakenv train --algo ppo --out "
            f"{out / 'models' / 'ppo'}` to add it here.")
    return ev.markdown() + note + "\n\nWritten: " + ", ".join(str(p) for p in paths)
