"""Columns drawn per episode: ``ColumnDistribution``."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from shakenv.column import MAX_BEADS, Column, check_int, check_positive, show

__all__ = ["ColumnDistribution"]


def _pair(name: str, value, *, integer: bool = False, limits: tuple | None = None,
          unit: str = "") -> tuple:
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"{name} must be a (low, high) pair, got {show(value)}")
    lo, hi = value
    if integer:
        lo = check_int(f"{name}[0]", lo, minimum=1, maximum=MAX_BEADS)
        hi = check_int(f"{name}[1]", hi, minimum=1, maximum=MAX_BEADS)
    else:
        lo = check_positive(f"{name}[0]", lo, unit=unit)
        hi = check_positive(f"{name}[1]", hi, unit=unit)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got ({show(lo)}, {show(hi)})")
    if limits is not None and not (limits[0] <= lo and hi <= limits[1]):
        u = f" {unit}" if unit else ""
        raise ValueError(f"{name} must lie within [{limits[0]:g}, {limits[1]:g}]{u}, got "
                         f"({show(lo)}, {show(hi)})")
    return lo, hi


@dataclass(frozen=True)
class ColumnDistribution:
    """Columns drawn per episode: each parameter log-uniform in its (low, high) range.

    Parameters
    ----------
    n_beads : (int, int)
        Range of N; drawn log-uniform and rounded to the nearest integer. Default 20..100
        (the simulator's cost grows about like N², so keep it small for training).
    length : (float, float)
        Range of L in m. Default 0.3..1.2.
    kappa : (float, float)
        Range of kappa in m²/s². Default 1e4..1e5 (rubber-like; the paper's 2.8e4 inside).
    beta : (float, float)
        Range of beta in m²/s. Default 10..1000 (the paper's Figs. 3-4 span).
    gravity : float
        g in m/s², fixed. Default 9.81.
    pool : int or None
        None (default): every draw is fresh. An integer K: ``sample`` picks one of K
        columns drawn once from these ranges with ``numpy.random.default_rng(pool_seed)``
        (a finite training set: a model's per-column caches, e.g. the "curve" model's
        onset curves, then serve every episode). ``continuous()`` is the same
        distribution without the pool (for held-out columns).
    pool_seed : int
        Seed of the pool (default 0).

    With these defaults the first resonance w_1 ~ kappa^{1/3} g^{1/6} L^{-5/6} lies between
    about 50 and 330 rad/s, inside the env's default drive range 20..500 rad/s.
    A degenerate range (low == high) fixes that parameter. Draws use the generator passed
    to ``sample`` (the env's ``np_random``), four uniforms in the order N, L, kappa, beta.
    """

    n_beads: tuple[int, int] = (20, 100)
    length: tuple[float, float] = (0.3, 1.2)
    kappa: tuple[float, float] = (1e4, 1e5)
    beta: tuple[float, float] = (10.0, 1000.0)
    gravity: float = 9.81
    pool: int | None = None
    pool_seed: int = 0

    def __post_init__(self) -> None:
        if self.pool is not None:
            object.__setattr__(self, "pool", check_int("pool", self.pool, minimum=1,
                                                       maximum=1_000_000))
        object.__setattr__(self, "pool_seed", check_int("pool_seed", self.pool_seed,
                                                        minimum=0, maximum=2**63 - 1))
        object.__setattr__(self, "n_beads", _pair("n_beads", self.n_beads, integer=True))
        for name, unit in (("length", "m"), ("kappa", "m²/s²"), ("beta", "m²/s")):
            object.__setattr__(self, name, _pair(name, getattr(self, name), unit=unit))
        object.__setattr__(self, "gravity", check_positive("gravity", self.gravity,
                                                           unit="m/s²"))
        # every draw must be a valid Column: the static overlap depends on g L / kappa
        # (worst at long, soft columns and at short, stiff ones), the rest on N and L
        for n in self.n_beads:
            for length, kappa in ((self.length[1], self.kappa[0]),
                                  (self.length[0], self.kappa[1])):
                try:
                    Column(n_beads=n, length=length, kappa=kappa, beta=self.beta[1],
                           gravity=self.gravity)
                except ValueError as exc:
                    raise ValueError(f"column_distribution: the corner n_beads={n}, "
                                     f"length={length:g}, kappa={kappa:g} of the ranges is not "
                                     f"a valid column: {exc}") from None

    def continuous(self) -> ColumnDistribution:
        """The same ranges without the pool."""
        return replace(self, pool=None)

    def pool_columns(self) -> list[Column]:
        """The pool's columns (an empty list without a pool)."""
        if self.pool is None:
            return []
        cached = self.__dict__.get("_pool_columns")
        if cached is None:
            rng = np.random.default_rng(self.pool_seed)
            cont = self.continuous()
            cached = [cont.sample(rng) for _ in range(self.pool)]
            object.__setattr__(self, "_pool_columns", cached)
        return list(cached)

    def sample(self, rng: np.random.Generator) -> Column:
        """One column, drawn with ``rng`` (from the pool if there is one)."""
        if self.pool is not None:
            cols = self.__dict__.get("_pool_columns") or self.pool_columns()
            return cols[int(rng.integers(len(cols)))]
        u = rng.random(4)
        def logu(pair, x):
            lo, hi = pair
            return math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo)))
        n = int(round(logu(self.n_beads, u[0])))
        n = min(max(n, self.n_beads[0]), self.n_beads[1])
        return Column(n_beads=n, length=logu(self.length, u[1]), kappa=logu(self.kappa, u[2]),
                      beta=logu(self.beta, u[3]), gravity=self.gravity)

    def descriptors(self, column: Column) -> np.ndarray:
        """(log N, log beta, log L, log kappa) mapped to [-1, 1] by these ranges (clipped).

        A degenerate range gives 0; beta = 0 gives -1.
        """
        out = np.zeros(4, dtype=np.float32)
        items = ((column.n_beads, self.n_beads), (column.beta, self.beta),
                 (column.length, self.length), (column.kappa, self.kappa))
        for i, (x, (lo, hi)) in enumerate(items):
            if hi > lo:
                z = -1.0 if x <= 0 else (2.0 * (math.log(x) - math.log(lo))
                                         / (math.log(hi) - math.log(lo)) - 1.0)
                out[i] = min(max(z, -1.0), 1.0)
        return out
