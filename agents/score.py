"""Scoring a search for the minimal fluidizing drive against the theory and the simulation.

An agent's episode is a list of trials (Gamma, w0, separated). Its result is the smallest
separating Gamma it found, ``best_gamma``. Two references judge it:

* the theory's minimum ``min_w R^{-1}(w)`` (``analysis.theory.response_minimum``), and
* the simulated minimum ``min_w Gamma_c(w)`` of the nonlinear column, from a dense
  ``analysis.critical.critical_curve`` over w0 with the criterion the env uses (its
  default ``sim_options`` criterion is "force"), by default of the periodic model (its
  onsets are the force criterion's exact ones, continued in w0: seconds per column), the
  time-domain model available for the check (``model="timedomain"``), refined around the
  best grid point with a bounded scalar minimisation (:func:`simulated_minimum`, cached
  on disk per column, model, criterion and package version).

Both references are floored at the env's smallest drive ``Gmin`` (``gamma_range[0]``,
0.002 by default): an agent cannot ask for less, so a column whose minimum lies below the
floor is solved by any separation at ``Gmin`` (ratio 1). An episode that found no
separation is scored as ``best_gamma = Gmax`` (``gamma_range[1]``), the value at which
the env's reward potential ln(Gmax / b) is zero, i.e. exactly as the env values it; the
success rate says how often that happened.

The aggregation functions here are pure (numbers in, numbers out) and import no RL
library: ``analysis`` does not import ``agents``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from shakenv.column import Column, show
from shakenv.models import ALIASES

__all__ = ["EpisodeScore", "MinimumGrid", "SimulatedMinimum", "Summary", "aggregate_scores",
           "cache_key", "median_trials", "minimum_grid_omegas", "score_episode",
           "simulated_minimum", "summarize", "trials_to_within", "DEFAULT_CACHE_DIR",
           "WITHIN"]

DEFAULT_CACHE_DIR = Path("out") / "cache"
WITHIN = 0.05  # "within 5 % of the true minimum"
_CACHE_VERSION = 10  # bump when the way the minimum is computed changes (3: time-domain
# fallback where the periodic onset does not converge; 4: that search checks both bracket
# ends against its step and a jump of its margin against a slow ramp, and the periodic
# levels carry no rate from an unresolved level; 5: no level carries a rate, and a
# continued periodic onset is checked on the level below; 6: the Floquet check takes the
# wide Arnoldi where multipliers crowd, so stability verdicts near the margin may change;
# 7: above |mu| = 0.9 it refines its tangent steps; 8: the onset search follows a local
# minimum, reopens its bracket and scales an open start down, so onsets that failed (and
# went to the time domain) may now come from the periodic model; 9: a periodic level
# that closes on a fold no longer judges the others, and the time-domain search tightens
# its runs where the margin falls slowly, so fallback onsets may move; 10: the theory's
# response minimum, around which the grid is laid, is refined in two offset passes: its
# frequency moves by ~1e-7 rad/s on ordinary columns and more at beta <~ 1e-5 m²/s)
#: the periodic model's minimum skips grid frequencies below this times w_1
LOWEST_PERIODIC_RATIO = 0.25


# --------------------------------------------------------------------------- episodes
def trials_to_within(gammas: Sequence[float], separated: Sequence[bool], reference: float,
                     tol: float = WITHIN) -> int | None:
    """Trials used until a separating Gamma <= (1 + tol) ``reference`` was found.

    Parameters
    ----------
    gammas, separated : sequences of the same length
        Froude number and verdict of each trial, in order.
    reference : float
        The minimum to get within (dimensionless, > 0).
    tol : float
        Relative tolerance (default 0.05).

    Returns
    -------
    int or None
        The 1-based index of the first such trial; None if no trial qualifies.
    """
    if len(gammas) != len(separated):
        raise ValueError(f"gammas and separated differ in length: {len(gammas)} != "
                         f"{len(separated)}")
    bound = (1.0 + tol) * reference
    for i, (g, s) in enumerate(zip(gammas, separated, strict=True), start=1):
        if s and g <= bound:
            return i
    return None


@dataclass(frozen=True)
class EpisodeScore:
    """One episode against its column's references.

    Attributes
    ----------
    best_gamma : float
        Smallest separating Gamma found (``gamma_none`` if none, see ``score_episode``).
    success : bool
        Some trial separated.
    ratio_simulated : float
        ``best_gamma / max(simulated minimum, floor)`` (>= 1 up to the minimum's accuracy).
    ratio_theory : float
        ``best_gamma / max(theory minimum, floor)``.
    trials_to_within : int or None
        Trials until within ``WITHIN`` of the floored simulated minimum (None: never).
    n_trials : int
        Trials run.
    """

    best_gamma: float
    success: bool
    ratio_simulated: float
    ratio_theory: float
    trials_to_within: int | None
    n_trials: int


def score_episode(gammas: Sequence[float], separated: Sequence[bool], *,
                  simulated_min: float, theory_min: float, gamma_floor: float = 0.0,
                  gamma_none: float = 3.0, tol: float = WITHIN) -> EpisodeScore:
    """Score one episode from its trials.

    Parameters
    ----------
    gammas, separated : sequences
        Each trial's Froude number and whether the top bead separated.
    simulated_min, theory_min : float
        The column's minima of Gamma_c (simulated) and of R^{-1} (theory), > 0.
    gamma_floor : float
        The env's smallest reachable Gamma (``gamma_range[0]``); both minima are floored
        at it (an agent cannot do better than the floor).
    gamma_none : float
        Best Gamma charged to an episode without a separation (the env's ``Gmax``, where
        its reward potential is zero).
    tol : float
        Relative tolerance of ``trials_to_within``.
    """
    for name, v in (("simulated_min", simulated_min), ("theory_min", theory_min)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0, got {show(v)}")
    seps = [float(g) for g, s in zip(gammas, separated, strict=True) if s]
    success = bool(seps)
    best = min(seps) if success else float(gamma_none)
    ref_sim = max(simulated_min, gamma_floor)
    ref_th = max(theory_min, gamma_floor)
    return EpisodeScore(best_gamma=best, success=success, ratio_simulated=best / ref_sim,
                        ratio_theory=best / ref_th,
                        trials_to_within=trials_to_within(gammas, separated, ref_sim, tol),
                        n_trials=len(gammas))


@dataclass(frozen=True)
class Summary:
    """Mean, median and interquartile range (25th, 75th percentiles) of n values."""

    mean: float
    median: float
    q25: float
    q75: float
    n: int

    @property
    def iqr(self) -> float:
        return self.q75 - self.q25


def summarize(values: Iterable[float]) -> Summary:
    """``Summary`` of finite values (NaN for an empty input; inf values propagate)."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return Summary(math.nan, math.nan, math.nan, math.nan, 0)
    with np.errstate(invalid="ignore"):
        q25, med, q75 = np.percentile(x, [25, 50, 75], method="linear")
    return Summary(float(np.mean(x)), float(med), float(q25), float(q75), int(x.size))


def median_trials(counts: Iterable[int | None]) -> float:
    """Median of trials-to-within, counting "never" (None) as infinity."""
    x = np.array([math.inf if c is None else float(c) for c in counts], dtype=float)
    if x.size == 0:
        return math.nan
    x.sort()
    n = x.size
    # the median of a sorted list without interpolating across inf (inf - inf is NaN)
    if n % 2:
        return float(x[n // 2])
    a, b = x[n // 2 - 1], x[n // 2]
    return float(b) if math.isinf(b) else float(0.5 * (a + b))


def aggregate_scores(scores: Sequence[EpisodeScore]) -> dict[str, object]:
    """Aggregate episodes (over seeds and columns) into one leaderboard row's numbers.

    Returns a dict with ``episodes``, ``ratio_simulated`` and ``ratio_theory``
    (``Summary``), ``median_trials_to_within`` (float, inf if most never got there),
    ``within_rate`` (fraction that got within ``WITHIN``), ``success_rate`` and
    ``mean_trials``.
    """
    n = len(scores)
    return {
        "episodes": n,
        "ratio_simulated": summarize(s.ratio_simulated for s in scores),
        "ratio_theory": summarize(s.ratio_theory for s in scores),
        "median_trials_to_within": median_trials(s.trials_to_within for s in scores),
        "within_rate": (sum(s.trials_to_within is not None for s in scores) / n) if n else
        math.nan,
        "success_rate": (sum(s.success for s in scores) / n) if n else math.nan,
        "mean_trials": (sum(s.n_trials for s in scores) / n) if n else math.nan,
    }


# --------------------------------------------------------------------------- minimum
@dataclass(frozen=True)
class MinimumGrid:
    """Where the simulated Gamma_c(w) is evaluated to find its minimum.

    Attributes
    ----------
    n_dense : int
        Log-spaced frequencies in [w* / span, w* span] around the theory's minimum w*.
    n_second : int
        Log-spaced frequencies in [w_2 / 1.15, 1.15 w_2] around the second elastic
        resonance (its well can compete when the first is lifted by nonlinearity).
    n_coarse : int
        Log-spaced frequencies across the whole ``omega_range`` (other wells, sanity).
    span : float
        Half-width factor of the dense window (> 1).
    rtol : float
        ``critical_froude``'s bracket tolerance at each frequency.
    refine : bool
        Refine around the best grid point with ``scipy.optimize.minimize_scalar``
        (bounded, in log w between its grid neighbours, at most ``refine_evals``
        evaluations).
    refine_evals : int
    """

    n_dense: int = 24
    n_second: int = 8
    n_coarse: int = 10
    span: float = 1.5
    rtol: float = 1e-3
    refine: bool = True
    refine_evals: int = 10

    def __post_init__(self) -> None:
        for name in ("n_dense", "n_second", "n_coarse", "refine_evals"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {show(v)}")
        if self.n_dense + self.n_coarse < 1:
            raise ValueError("the grid needs at least one frequency (n_dense + n_coarse >= 1)")
        if not (math.isfinite(self.span) and self.span > 1):
            raise ValueError(f"span must be > 1, got {show(self.span)}")
        if not (0 < self.rtol < 1):
            raise ValueError(f"rtol must lie in (0, 1), got {show(self.rtol)}")


def minimum_grid_omegas(column: Column, omega_range: tuple[float, float],
                        grid: MinimumGrid) -> np.ndarray:
    """The sorted, unique frequencies (rad/s) of ``grid`` for ``column`` inside the range."""
    from analysis.theory import resonances, response_minimum

    lo, hi = omega_range
    w_star = min(max(response_minimum(column).omega, lo), hi)
    parts = []
    if grid.n_coarse:
        parts.append(np.geomspace(lo, hi, grid.n_coarse))
    if grid.n_dense:
        parts.append(np.geomspace(max(lo, w_star / grid.span), min(hi, w_star * grid.span),
                                  grid.n_dense))
    w2 = float(resonances(column, 2)[1])
    if grid.n_second and lo < w2 < hi:
        parts.append(np.geomspace(max(lo, w2 / 1.15), min(hi, w2 * 1.15), grid.n_second))
    om = np.unique(np.concatenate(parts))
    return om[(om >= lo) & (om <= hi)]


@dataclass(frozen=True)
class SimulatedMinimum:
    """The simulated minimum of Gamma_c(w) over a frequency range, with its curve.

    Attributes
    ----------
    omega, gamma : float
        Where the minimum is (rad/s) and its value (dimensionless).
    omegas, gammas : tuple of float
        The evaluated curve, sorted by omega (grid and refinement points).
    converged : tuple of bool
        Per point, ``CriticalResult.converged``.
    theory_omega, theory_gamma : float
        ``response_minimum(column)``.
    criterion : str
    model : str
        The model whose onsets these are ("periodic" or "timedomain"); see ``models``.
    models : tuple of str
        Per point, the model that answered: with ``model="periodic"`` the time domain
        where the periodic onset did not converge (``simulated_minimum``).
    n_simulations : int
        Simulations run (0 when read from the cache).
    wall_time : float
        Seconds to compute it (the original computation's when cached).
    key : str
        Cache key.
    cached : bool
        Read from the cache.
    """

    omega: float
    gamma: float
    omegas: tuple[float, ...]
    gammas: tuple[float, ...]
    converged: tuple[bool, ...]
    theory_omega: float
    theory_gamma: float
    criterion: str
    n_simulations: int = field(compare=False)
    wall_time: float = field(compare=False)
    key: str = field(compare=True)
    cached: bool = field(default=False, compare=False)
    model: str = "periodic"
    models: tuple[str, ...] = ()


def cache_key(column: Column, *, criterion: str, omega_range: tuple[float, float],
              grid: MinimumGrid, sim_options: dict | None = None,
              max_gamma: float | None = None, model: str = "periodic") -> str:
    """A hash of everything the simulated minimum depends on: the column, the model, the
    criterion, the range, the grid, the options and the package version (hex, 20
    characters)."""
    import shakenv

    payload = {
        "version": _CACHE_VERSION,
        "package": shakenv.__version__,
        "model": model,
        "column": {k: float(v) for k, v in asdict(column).items()},
        "criterion": criterion,
        "omega_range": [float(x) for x in omega_range],
        "grid": asdict(grid),
        "sim_options": {k: sim_options[k] for k in sorted(sim_options or {})},
        "max_gamma": max_gamma,
    }
    text = json.dumps(payload, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def simulated_minimum(column: Column, *, omega_range: tuple[float, float] = (5.0, 500.0),
                      criterion: str = "force", sim_options: dict | None = None,
                      grid: MinimumGrid | None = None, max_gamma: float = 6.0,
                      cache_dir: str | Path | None = DEFAULT_CACHE_DIR,
                      progress: bool = False, model: str = "periodic") -> SimulatedMinimum:
    """The minimum over w0 of the simulated critical Froude number Gamma_c(w0).

    Parameters
    ----------
    column : Column
    omega_range : (float, float)
        Frequencies searched, rad/s: the env's ``omega_range``.
    criterion : {"force", "geometric"}
        Separation criterion; use the env's (``env.sim_options["criterion"]``).
    sim_options : dict, optional
        Further ``shakenv.simulate`` options the env uses (``criterion`` removed).
    grid : MinimumGrid, optional
        Where to evaluate (default ``MinimumGrid()``: ~40 frequencies, refined).
    max_gamma : float
        ``critical_froude`` gives up above this Gamma at a frequency (default 6, twice the
        env's default Gmax: higher thresholds never matter for the minimum).
    cache_dir : path or None
        Folder of the JSON cache (one file per key, ``cache_key``); None disables it.
    progress : bool
        Progress bar over the frequencies.
    model : {"periodic", "timedomain"}
        Whose onsets: the periodic model's (default; force criterion only) or the time
        domain's (the check, and the geometric criterion). With "periodic", a frequency
        whose periodic onset does not converge is answered by the time domain (as the
        env's curve model falls back on it): on weakly damped columns the small-amplitude
        orbit branch can fold before its top force reaches zero (no closed-contact orbit
        up to the onset), and beyond the fold the column jumps to a large-amplitude
        motion and separates, below any onset on the branch. Left out, those frequencies
        made the minimum too high (a validation column, N = 23, beta = 12.6 m²/s: 3.7 %).
        Where the time domain does not converge either, the frequency counts as +inf
        (test column 3, N = 85, beta = 13 m²/s: the minimum stays 0.0214 at the edge of
        the failing band, 136.3 rad/s, while at 135.7 rad/s, off the grid, the time domain
        certifies 0.0182).

    Returns
    -------
    SimulatedMinimum
    """
    from scipy.optimize import minimize_scalar

    from analysis.critical import critical_curve, critical_froude
    from analysis.theory import response_minimum

    grid = grid or MinimumGrid()
    model = ALIASES.get(model, model)
    if model not in ("periodic", "timedomain"):
        raise ValueError(f"model must be 'periodic' or 'timedomain', got {model!r}")
    if model == "periodic" and criterion != "force":
        raise ValueError(f"model='periodic' answers the force criterion only, not "
                         f"criterion={criterion!r}; use model='timedomain'")
    opts = {k: v for k, v in (sim_options or {}).items() if k != "criterion"}
    if model == "periodic":
        opts = {}  # simulate's options do not concern the orbit
    omega_range = (float(omega_range[0]), float(omega_range[1]))
    key = cache_key(column, criterion=criterion, omega_range=omega_range, grid=grid,
                    sim_options=opts, max_gamma=max_gamma, model=model)
    path = Path(cache_dir) / f"simulated_minimum_{key}.json" if cache_dir is not None else None
    if path is not None and path.is_file():
        try:
            data = json.loads(path.read_text())
            return SimulatedMinimum(
                omega=data["omega"], gamma=data["gamma"], omegas=tuple(data["omegas"]),
                gammas=tuple(data["gammas"]), converged=tuple(data["converged"]),
                theory_omega=data["theory_omega"], theory_gamma=data["theory_gamma"],
                criterion=data["criterion"], n_simulations=0, wall_time=data["wall_time"],
                key=key, cached=True, model=data.get("model", model),
                models=tuple(data.get("models", ())))
        except (OSError, ValueError, KeyError, TypeError):
            pass  # a damaged cache entry is recomputed and overwritten
    t0 = time.perf_counter()
    theory = response_minimum(column)
    omegas = minimum_grid_omegas(column, omega_range, grid)
    if model == "periodic":
        # the orbit needs ~2 w_1 / w0 harmonics and its onset costs seconds to minutes
        # below ~w_1 / 4, where Gamma_c -> 1 lies far above the minimum near the
        # resonance (e.g. 0.89 at 49 rad/s against 0.13 at w_1 = 212 rad/s): the coarse
        # points there are left out (the time domain keeps them)
        from shakenv.models.linear import eigenfrequencies

        w1 = float(eigenfrequencies(column, "extremes")[0])
        keep = omegas >= LOWEST_PERIODIC_RATIO * w1
        omegas = omegas[keep] if keep.any() else omegas
    kw = {"criterion": criterion, "rtol": grid.rtol, "model": model,
          "max_gamma": max_gamma, "sim_options": opts or None}
    results = critical_curve(column, omegas, progress=progress, **kw)
    n_sims = 0

    def checked(r):
        """A periodic onset that did not converge, redone by the time domain."""
        nonlocal n_sims
        n_sims += r.n_simulations
        if r.converged or model != "periodic":
            return r
        t = critical_froude(column, float(r.omega), **{**kw, "model": "timedomain"})
        n_sims += t.n_simulations
        return t if t.converged else r

    points = {float(r.omega): checked(r) for r in results}

    def value(r) -> float:
        return r.gamma if r.converged else math.inf

    best_w = min(points, key=lambda w: value(points[w]))
    if grid.refine and grid.refine_evals > 0 and math.isfinite(value(points[best_w])):
        ws = sorted(points)
        i = ws.index(best_w)
        a, b = ws[max(i - 1, 0)], ws[min(i + 1, len(ws) - 1)]
        if b > a:
            def f(x: float) -> float:
                w = math.exp(x)
                r = checked(critical_froude(column, w, **kw))
                points[float(w)] = r
                return value(r)

            # a refine point that does not converge counts as +inf (never the minimum);
            # Brent's parabola through it is then NaN and it bisects instead: quietly
            with np.errstate(invalid="ignore"):
                minimize_scalar(f, bounds=(math.log(a), math.log(b)), method="bounded",
                                options={"maxiter": grid.refine_evals, "xatol": 2e-4})
    best_w = min(points, key=lambda w: value(points[w]))
    ws = sorted(points)
    out = SimulatedMinimum(
        omega=best_w, gamma=float(points[best_w].gamma), omegas=tuple(ws),
        gammas=tuple(float(points[w].gamma) for w in ws),
        converged=tuple(bool(points[w].converged) for w in ws),
        models=tuple(str(points[w].model) for w in ws),
        theory_omega=float(theory.omega), theory_gamma=float(theory.value),
        criterion=criterion, n_simulations=n_sims, wall_time=time.perf_counter() - t0,
        key=key, model=model)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {k: v for k, v in asdict(out).items() if k not in ("cached", "n_simulations")}
        data["column"] = asdict(column)
        data["n_simulations_computed"] = n_sims
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1))
        tmp.replace(path)  # atomic: concurrent readers never see half a file
    return out
