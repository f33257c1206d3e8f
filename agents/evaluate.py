"""Leaderboard: agents run on the paper's column and on held-out columns, scored.

``evaluate_agents`` plays every agent (a baseline by name, or a saved stable-baselines3
model by path) for ``episodes`` episodes on each column of each column set, scores each
episode with ``agents.score`` against the column's simulated minimum of Gamma_c(w0) and
the theory's min R^{-1}, and aggregates per agent and column set. ``Evaluation.markdown``
is the leaderboard; ``write_outputs`` writes it, the episodes (JSON) and the figure.

Column sets
-----------
* ``paper``: ``Column.paper()`` (N = 60, L = 0.6 m, kappa = 2.8e4 m²/s², beta = 127 m²/s).
* ``randomized``: ``n_columns`` held-out columns drawn from the default
  ``ColumnDistribution`` with ``numpy.random.default_rng(TEST_COLUMN_SEED)`` (20000). The
  training envs draw from the env's own generator seeded with the training seed (0..3 by
  default) and the training's evaluation callback from ``VALIDATION_COLUMN_SEED`` (10000):
  three separate streams, so no test column was seen in training or model selection.

Seeds: episode k (k = 0..episodes-1) on column j of a set runs ``agent.run(env,
seed=seed + k + 1000 j)``. Only the random agent (and a stochastic policy) use it: the
env draws nothing when it is handed a column, and scan, scripted and deterministic SB3
policies are deterministic.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.baselines import BASELINES, Agent, EpisodeRecord, make_baseline
from agents.score import (
    EpisodeScore,
    MinimumGrid,
    SimulatedMinimum,
    aggregate_scores,
    score_episode,
    simulated_minimum,
)
from shakenv.column import Column, show
from shakenv.env import BeadColumnEnv, ColumnDistribution

__all__ = ["COLUMN_SETS", "Evaluation", "PRETRAINED_DIR", "SEARCH_BASELINES",
           "TEST_COLUMN_SEED", "column_set", "evaluate_agents", "held_out_columns",
           "load_agent", "plot_trials", "write_outputs"]

TEST_COLUMN_SEED = 20_000
#: The baselines issue 12's "better than random, scan and BO on every column" names.
SEARCH_BASELINES = ("random", "scan", "bayesopt")
#: The policy shipped with the package (``--agent pretrained``; see its README.md).
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
COLUMN_SETS = ("paper", "randomized")
DEFAULT_EVAL_ENV_KWARGS: dict[str, Any] = {}


def held_out_columns(n: int, seed: int = TEST_COLUMN_SEED,
                     distribution: ColumnDistribution | None = None) -> list[Column]:
    """``n`` columns drawn from ``distribution`` (default ``ColumnDistribution()``) with
    ``numpy.random.default_rng(seed)``: a fixed list for a given seed."""
    if n < 1:
        raise ValueError(f"n_columns must be >= 1, got {show(n)}")
    dist = (distribution or ColumnDistribution()).continuous()
    rng = np.random.default_rng(seed)
    return [dist.sample(rng) for _ in range(n)]


def column_set(name: str, n_columns: int = 5, seed: int = TEST_COLUMN_SEED) -> list[Column]:
    """The columns of a set: "paper" (one column) or "randomized" (held out)."""
    if name == "paper":
        return [Column.paper()]
    if name == "randomized":
        return held_out_columns(n_columns, seed)
    raise ValueError(f"unknown column set {name!r}; choose from {list(COLUMN_SETS)}")


def load_agent(spec: str) -> Agent:
    """A baseline by name, "pretrained" (the policy shipped in ``agents/pretrained/``),
    else a saved stable-baselines3 model by path; ``NAME=PATH`` names the model on the
    leaderboard (default: its algorithm)."""
    if spec in BASELINES:
        return make_baseline(spec)
    if spec == "pretrained":
        if not (PRETRAINED_DIR / "model.zip").is_file():
            raise ValueError(f"--agent pretrained: no shipped policy at {PRETRAINED_DIR}")
        from agents.sb3.policy import SB3Agent

        return SB3Agent(PRETRAINED_DIR, name="pretrained")
    name, path = None, Path(spec)
    if not path.exists() and "=" in spec:
        name, rest = spec.split("=", 1)
        path = Path(rest)
    if not path.exists():
        raise ValueError(f"--agent {spec!r} is neither a baseline ({', '.join(BASELINES)}) "
                         "nor an existing model path (or NAME=PATH)")
    from agents.sb3.policy import SB3Agent

    return SB3Agent(path, name=name or None)


@dataclass
class Evaluation:
    """Everything an evaluation produced.

    Attributes
    ----------
    rows : list of dict
        One per (agent, column set): "agent", "columns", the ``aggregate_scores`` numbers,
        "wall_time" (mean seconds per episode).
    records : dict
        (agent name, set name) -> list of (column index, EpisodeRecord, EpisodeScore).
    minima : dict
        (set name, column index) -> SimulatedMinimum.
    columns : dict
        set name -> list of Column.
    settings : dict
        Budget, env kwargs, seeds, grid.
    reference : dict
        (agent name, set name) -> {column index: mean ratio}: agents of an earlier run
        of the same settings (``add_reference``), compared in ``wins`` but not rerun.
    """

    rows: list[dict[str, Any]]
    records: dict[tuple[str, str], list[tuple[int, EpisodeRecord, EpisodeScore]]]
    minima: dict[tuple[str, int], SimulatedMinimum]
    columns: dict[str, list[Column]]
    settings: dict[str, Any] = field(default_factory=dict)
    reference: dict[tuple[str, str], dict[int, float]] = field(default_factory=dict)

    #: settings two runs must share for their columns and episodes to be the same
    SAME_RUN_KEYS = ("budget", "env_kwargs", "seed", "column_seed", "episodes", "n_columns",
                     "criterion", "gamma_floor", "gamma_none", "omega_range", "grid")

    def add_reference(self, path: str | Path) -> list[str]:
        """Add the agents of an earlier run's ``episodes.json`` (same settings: the same
        columns, episode seeds and minima) for ``wins``; agents evaluated here keep their
        own episodes. Returns the agents added; raises ValueError on other settings."""
        data = json.loads(Path(path).read_text())
        theirs = data.get("settings", {})
        diff = [k for k in self.SAME_RUN_KEYS
                if json.dumps(theirs.get(k), sort_keys=True, default=str)
                != json.dumps(self.settings.get(k), sort_keys=True, default=str)]
        if diff:
            raise ValueError(f"{path} was evaluated with other settings ({', '.join(diff)}): "
                             "its columns or episodes are not these")
        per: dict[tuple[str, str], list[tuple[int, float]]] = {}
        for ep in data["episodes"]:
            key = (ep["agent"], ep["set"])
            if key not in self.records:
                per.setdefault(key, []).append((int(ep["column_index"]),
                                                float(ep["score"]["ratio_simulated"])))
        for key, pairs in per.items():
            self.reference[key] = _column_means(pairs)
        return sorted({a for a, _ in per})

    def markdown(self) -> str:
        """The leaderboard as a markdown table, with a line on the settings."""
        s = self.settings
        lines = [
            f"Budget {s.get('budget')} trials per episode; env {s.get('env_kwargs')}; "
            f"episode seeds from {s.get('seed')}; "
            + (f"held-out columns: seed {s.get('column_seed')}. "
               if s.get("column_seed") is not None else "no held-out columns. ")
            + f"Ratios: best separating Gamma / minimum (floored at "
            f"Gmin = {s.get('gamma_floor')}); a failed search counts as Gmax "
            f"= {s.get('gamma_none')}. IQR: [25th, 75th percentile]. Trials to 5 %: median over "
            "episodes of the trials used until within 5 % of the simulated minimum ("
            "never: most episodes never got there).",
            "",
            "| agent | columns | episodes | best / sim. min: mean | median | IQR "
            "| best / theory min: mean | median | IQR | median trials to 5 % | within 5 % "
            "| success | wall s / episode |",
            "|---|---|---:|---:|---:|---|---:|---:|---|---:|---:|---:|---:|",
        ]
        for r in self.rows:
            rs, rt = r["ratio_simulated"], r["ratio_theory"]
            mt = r["median_trials_to_within"]
            mts = "never" if math.isinf(mt) else f"{mt:g}"
            lines.append(
                f"| {r['agent']} | {r['columns']} | {r['episodes']} | {rs.mean:.3f} | "
                f"{rs.median:.3f} | [{rs.q25:.3f}, {rs.q75:.3f}] | {rt.mean:.3f} | "
                f"{rt.median:.3f} | [{rt.q25:.3f}, {rt.q75:.3f}] | {mts} | "
                f"{r['within_rate']:.0%} | {r['success_rate']:.0%} | {r['wall_time']:.2f} |")
        agent_names = list(dict.fromkeys(r["agent"] for r in self.rows))
        shown = [a for a in SEARCH_BASELINES
                 if a not in agent_names and any(k[0] == a for k in self.reference)]
        win_rows = []
        for a in agent_names:
            if a in SEARCH_BASELINES:
                continue
            for name in self.columns:
                w = self.wins(a, name)
                if w is not None:
                    win_rows.append(f"| {a} | {name} | {w[0]} / {w[1]} |")
        if win_rows:
            lines += ["", "Columns where an agent's best / sim. min is strictly below that of "
                      f"every one of {', '.join(SEARCH_BASELINES)} (mean over episodes"
                      + (f"; {', '.join(shown)} from an earlier run of the same settings"
                         if shown else "") + "):", "",
                      "| agent | columns | beats all of them on |", "|---|---|---:|",
                      *win_rows]
        lines += ["", "Columns (simulated minimum of Gamma_c over w0, force criterion, and "
                  "the theory's min R^-1):", "",
                  "| set | # | column | sim. min Gamma_c | at w0 (rad/s) | theory min R^-1 | "
                  "at w0 (rad/s) | sim. / theory |",
                  "|---|---:|---|---:|---:|---:|---:|---:|"]
        for (name, j), m in sorted(self.minima.items()):
            col = self.columns[name][j]
            lines.append(f"| {name} | {j} | {col.describe()} | {m.gamma:.4g} | {m.omega:.4g} | "
                         f"{m.theory_gamma:.4g} | {m.theory_omega:.4g} | "
                         f"{m.gamma / m.theory_gamma:.3f} |")
        return "\n".join(lines)

    def column_ratios(self, agent: str, set_name: str) -> dict[int, float]:
        """Column index -> the agent's mean best / simulated minimum over its episodes
        (from ``reference`` if it was not evaluated here)."""
        if (agent, set_name) not in self.records:
            return dict(self.reference.get((agent, set_name), {}))
        return _column_means((j, sc.ratio_simulated)
                             for j, _, sc in self.records[(agent, set_name)])

    def wins(self, agent: str, set_name: str,
             against: Sequence[str] = SEARCH_BASELINES) -> tuple[int, int] | None:
        """(columns where ``agent``'s best / minimum is strictly below that of every agent
        in ``against``, columns compared), or None if one of them was not evaluated on
        the set. Mean over episodes per column; a tie (e.g. both at the floor) is no win."""
        mine = self.column_ratios(agent, set_name)
        others = [self.column_ratios(a, set_name) for a in against]
        if not mine or any(not o for o in others):
            return None
        cols = sorted(set(mine).intersection(*others))
        won = sum(1 for j in cols if all(mine[j] < o[j] for o in others))
        return won, len(cols)

    def to_json(self) -> dict[str, Any]:
        def summ(x):
            return {"mean": x.mean, "median": x.median, "q25": x.q25, "q75": x.q75, "n": x.n}

        def fin(x):
            return x if isinstance(x, int | float) and math.isfinite(x) else None

        return {
            "settings": self.settings,
            "rows": [{**{k: v for k, v in r.items()
                         if k not in ("ratio_simulated", "ratio_theory")},
                      "median_trials_to_within": fin(r["median_trials_to_within"]),
                      "ratio_simulated": summ(r["ratio_simulated"]),
                      "ratio_theory": summ(r["ratio_theory"])} for r in self.rows],
            "minima": [{"set": n, "column": j, "gamma": m.gamma, "omega": m.omega,
                        "theory_gamma": m.theory_gamma, "theory_omega": m.theory_omega,
                        "key": m.key} for (n, j), m in sorted(self.minima.items())],
            "episodes": [{"agent": a, "set": n, "column_index": j, **rec.to_dict(),
                          "score": {"best_gamma": sc.best_gamma,
                                    "ratio_simulated": sc.ratio_simulated,
                                    "ratio_theory": sc.ratio_theory,
                                    "trials_to_within": sc.trials_to_within}}
                         for (a, n), items in self.records.items() for j, rec, sc in items],
        }


def _column_means(pairs) -> dict[int, float]:
    """Column index -> mean ratio, from (column index, ratio) pairs (one per episode)."""
    per: dict[int, list[float]] = {}
    for j, r in pairs:
        per.setdefault(j, []).append(r)
    return {j: float(np.mean(v)) for j, v in per.items()}


def _unique_names(agents: Sequence[Agent], specs: Sequence[str]) -> list[str]:
    names = [a.name for a in agents]
    out = []
    for name, spec in zip(names, specs, strict=True):
        out.append(name if names.count(name) == 1 else f"{name} ({spec})")
    return out


def evaluate_agents(agents: Sequence[str | Agent], *, column_sets: Sequence[str] = ("paper",),
                    episodes: int = 4, n_columns: int = 5,
                    column_seed: int = TEST_COLUMN_SEED, seed: int = 0,
                    budget: int | None = None, env_kwargs: dict[str, Any] | None = None,
                    cache_dir: str | Path | None = "out/cache",
                    grid: MinimumGrid | None = None, progress: bool = True) -> Evaluation:
    """Play and score ``agents`` on the column sets (see the module docstring).

    Parameters
    ----------
    agents : sequence of str or Agent
        "random", "scan", "scripted", a saved model's path, or Agent objects.
    column_sets : sequence of {"paper", "randomized"}
    episodes : int
        Episodes per agent and column.
    n_columns : int
        Held-out randomized columns.
    column_seed : int
        Seed of the held-out columns.
    seed : int
        First episode seed.
    budget : int, optional
        Trials per episode (default: the env's, 32).
    env_kwargs : dict, optional
        JSON-style ``BeadColumnEnv`` arguments (default ``{}``: the env's defaults, model
        "curve").
    cache_dir : path or None
        Cache of the simulated minima.
    grid : MinimumGrid, optional
        Grid of the simulated minima.
    progress : bool
        Progress bars.
    """
    from agents.env_kwargs import build_env_kwargs
    from analysis.progress import progress_bar

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {show(episodes)}")
    specs = [a if isinstance(a, str) else a.name for a in agents]
    objs = [load_agent(a) if isinstance(a, str) else a for a in agents]
    names = _unique_names(objs, specs)
    raw = dict(DEFAULT_EVAL_ENV_KWARGS if env_kwargs is None else env_kwargs)
    if budget is not None:
        raw["budget"] = int(budget)
    kw = build_env_kwargs(raw, defaults=False)
    kw.pop("column", None)  # columns come from the sets
    env = BeadColumnEnv(**kw)
    crit = env.sim_options.get("criterion", "geometric")
    columns = {name: column_set(name, n_columns, column_seed) for name in column_sets}
    minima: dict[tuple[str, int], SimulatedMinimum] = {}
    for name, cols in columns.items():
        for j, col in enumerate(progress_bar(cols, desc=f"simulated minima ({name})",
                                             enabled=progress)):
            minima[(name, j)] = simulated_minimum(
                col, omega_range=env.omega_range, criterion=crit, sim_options=env.sim_options,
                grid=grid, cache_dir=cache_dir, progress=False)
    rows, records = [], {}
    g_floor, g_none = env.gamma_range
    for agent, aname in zip(objs, names, strict=True):
        for name, cols in columns.items():
            items = []
            n_total = len(cols) * episodes
            bar = progress_bar(total=n_total, desc=f"{aname} on {name}", enabled=progress)
            t0 = time.perf_counter()
            for j, col in enumerate(cols):
                m = minima[(name, j)]
                for k in range(episodes):
                    rec = agent.run(env, seed=seed + k + 1000 * j, column=col)
                    sc = score_episode([t.gamma for t in rec.trials],
                                       [t.separated for t in rec.trials],
                                       simulated_min=m.gamma, theory_min=m.theory_gamma,
                                       gamma_floor=g_floor, gamma_none=g_none)
                    items.append((j, rec, sc))
                    bar.update(1)
            bar.close()
            wall = time.perf_counter() - t0
            agg = aggregate_scores([sc for _, _, sc in items])
            rows.append({"agent": aname, "columns": name if name == "paper"
                         else f"{name} ({len(cols)})", **agg,
                         "wall_time": wall / max(len(items), 1)})
            records[(aname, name)] = items
    settings = {"budget": env.budget, "env_kwargs": raw, "seed": seed,
                "column_seed": column_seed if "randomized" in column_sets else None,
                "episodes": episodes, "n_columns": n_columns, "criterion": crit,
                "gamma_floor": g_floor, "gamma_none": g_none,
                "omega_range": list(env.omega_range),
                "grid": asdict(grid or MinimumGrid()), "agents": specs}
    return Evaluation(rows=rows, records=records, minima=minima, columns=columns,
                      settings=settings)


# --------------------------------------------------------------------------- figure
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">")
#: the drive plane's frequency ticks (rad/s)
_TICKS_125 = [m * 10.0**e for e in range(-1, 5) for m in (1, 2, 5)]


def plot_trials(ev: Evaluation, path: str | Path, panels: int = 3):
    """Each agent's trials (first episode per column) in the (w0, Gamma) plane, log axes,
    over the theory's R^{-1}(w) and the simulated Gamma_c(w): filled markers separated,
    open ones held, a star each agent's best. One panel for the paper's column, up to
    ``panels`` for the randomized set. Returns the path."""
    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullFormatter

    from analysis.theory import inverse_response

    keys = [(n, j) for n in ev.columns for j in range(len(ev.columns[n]))
            if n == "paper" or j < panels]
    if not keys:
        raise ValueError("nothing to plot")
    ncols = min(len(keys), 2)
    nrows = math.ceil(len(keys) / ncols)
    fig = Figure(figsize=(6.2 * ncols, 4.4 * nrows + 0.9), dpi=120, layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    agents = list(dict.fromkeys(a for a, _ in ev.records))
    cmap = matplotlib.colormaps["tab10"]
    style = {a: (cmap(i % 10), _MARKERS[i % len(_MARKERS)]) for i, a in enumerate(agents)}
    w_lo, w_hi = ev.settings.get("omega_range", (5.0, 500.0))
    g_lo, g_hi = ev.settings.get("gamma_floor", 0.05), ev.settings.get("gamma_none", 3.0)
    for ax, (name, j) in zip(axes, keys, strict=False):
        col = ev.columns[name][j]
        m = ev.minima[(name, j)]
        ws = np.geomspace(w_lo, w_hi, 600)
        ax.plot(ws, inverse_response(col, ws), color="0.35", lw=1.3)
        ok = np.array(m.converged)
        ax.plot(np.array(m.omegas)[ok], np.array(m.gammas)[ok], "k.-", lw=0.9, ms=3)
        ax.axhline(g_lo, color="0.6", ls=":", lw=0.8)
        for a in agents:
            items = [rec for jj, rec, _ in ev.records.get((a, name), []) if jj == j]
            if not items:
                continue
            rec = items[0]
            c, mk = style[a]
            g = np.array([t.gamma for t in rec.trials])
            w = np.array([t.omega for t in rec.trials])
            s = np.array([t.separated for t in rec.trials], dtype=bool)
            ax.scatter(w[s], g[s], marker=mk, s=20, color=c, alpha=0.75)
            ax.scatter(w[~s], g[~s], marker=mk, s=20, facecolors="none", edgecolors=c,
                       alpha=0.75)
            if rec.success:
                ax.scatter([rec.best_omega], [rec.best_gamma], marker="*", s=170, color=c,
                           edgecolors="k", linewidths=0.6, zorder=5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        # 1-2-5 ticks in plain numbers: matplotlib's minor labels on a 20-500 rad/s log
        # axis (3x10^1, 4x10^1, ...) overlap at this width
        ax.xaxis.set_major_locator(FixedLocator(_TICKS_125))
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlim(w_lo, w_hi)
        ax.set_ylim(0.8 * g_lo, 1.25 * g_hi)
        ax.set_xlabel(r"drive frequency $\omega_0$ (rad/s)")
        ax.set_ylabel(r"Froude number $\Gamma = A_0 \omega_0^2 / g$")
        title = "paper's column" if name == "paper" else f"held-out column {j}"
        ax.set_title(f"{title}: {col.describe()}\nsimulated min {m.gamma:.3g} at "
                     f"{m.omega:.3g} rad/s, theory min {m.theory_gamma:.3g}", fontsize=8)
    for ax in axes[len(keys):]:
        ax.set_visible(False)
    handles = [Line2D([], [], color="0.35", lw=1.3, label=r"theory $R^{-1}(\omega)$"),
               Line2D([], [], color="k", marker=".", lw=0.9,
                      label=r"simulated $\Gamma_c(\omega)$ (force criterion)"),
               Line2D([], [], color="0.6", ls=":", lw=0.8, label=r"env's $\Gamma_{min}$")]
    handles += [Line2D([], [], color=style[a][0], marker=style[a][1], ls="none", label=a)
                for a in agents]
    handles += [Line2D([], [], color="0.3", marker="o", ls="none", label="separated"),
                Line2D([], [], color="0.3", marker="o", ls="none", markerfacecolor="none",
                       label="held"),
                Line2D([], [], color="0.3", marker="*", ms=11, ls="none",
                       markeredgecolor="k", label="best of the episode")]
    # 3 entries per panel column: 6 across one panel were cut off at both sides
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 3 * ncols),
               fontsize=8, frameon=False)
    fig.suptitle("Agents' trials (first episode per column) in the drive plane", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def write_outputs(ev: Evaluation, out_dir: str | Path, *, figure: bool = True,
                  panels: int = 3) -> list[Path]:
    """Write ``leaderboard.md``, ``episodes.json`` and ``agents_trials.png`` to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "leaderboard.md", out / "episodes.json"]
    paths[0].write_text(ev.markdown() + "\n")
    paths[1].write_text(json.dumps(ev.to_json(), indent=1, default=str))
    if figure:
        paths.append(plot_trials(ev, out / "agents_trials.png", panels=panels))
    return paths
