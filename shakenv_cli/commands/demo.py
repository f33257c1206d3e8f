"""``shakenv demo``: the main job (theory, critical drives, figures, agents)."""

from __future__ import annotations

from shakenv_cli.common import (
    check_output_dir,
)


def register(sub) -> None:
    p = sub.add_parser("demo", help="the main job: theory, critical drives, figures, agents",
                       description="Print the theory table and the critical-drive table for "
                       "the paper's scene, write the figures, and run a short agent "
                       "leaderboard.")
    p.add_argument("--out", default="out", help="output folder (default out)")
    p.add_argument("--no-agents", action="store_true", help="skip the agents' leaderboard")

    def run(args) -> int:
        from pathlib import Path

        from shakenv import Column
        from tooling.figures import write_figures
        from tooling.report import critical_table, theory_table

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
