"""The bead column: one frozen parameter object, everything else derived.

All quantities are SI. Forces are per unit bead mass (m/s²): the bead density
cancels from the equations of motion (physics.md section 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Column", "check_finite", "check_positive"]


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise ValueError naming ``name`` if not a finite real."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def check_positive(name: str, value: float, *, allow_zero: bool = False, unit: str = "") -> float:
    """Return ``float(value)``; raise ValueError naming ``name`` unless finite and > 0 (>= 0)."""
    x = check_finite(name, value)
    bound = ">= 0" if allow_zero else "> 0"
    if x < 0 or (x == 0 and not allow_zero):
        u = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be finite and {bound}{u}, got {value!r}")
    return x


@dataclass(frozen=True)
class Column:
    """A vertical column of N identical viscoelastic (Hertzian) beads on a shaken table.

    Bead 0 is glued to the table; beads 1..N move under the contact forces and
    gravity. The radius follows from ``length = 2 N r``.

    Parameters
    ----------
    n_beads : int
        Number of moving beads N (>= 1). The paper does not state it; 60 gives r = 5 mm.
    length : float
        Height of the column L in m (> 0).
    kappa : float
        Elastic constant kappa = 2 Y / (pi rho (1 - nu²)) in m²/s² (> 0).
    beta : float
        Dissipative constant beta in m²/s (>= 0; 0 is the elastic column).
    gravity : float
        Gravitational acceleration g in m/s² (> 0).

    Examples
    --------
    >>> col = Column.paper()
    >>> round(col.radius, 6)
    0.005
    """

    n_beads: int = 60
    length: float = 0.6
    kappa: float = 2.8e4
    beta: float = 127.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        n = self.n_beads
        if isinstance(n, bool) or not isinstance(n, int | np.integer):
            if isinstance(n, float) and math.isfinite(n) and n == int(n):
                n = int(n)
            else:
                raise ValueError(f"n_beads must be an integer >= 1, got {self.n_beads!r}")
        if n < 1:
            raise ValueError(f"n_beads must be an integer >= 1, got {self.n_beads!r}")
        object.__setattr__(self, "n_beads", int(n))
        object.__setattr__(self, "length", check_positive("length", self.length, unit="m"))
        object.__setattr__(self, "kappa", check_positive("kappa", self.kappa, unit="m²/s²"))
        object.__setattr__(
            self, "beta", check_positive("beta", self.beta, allow_zero=True, unit="m²/s")
        )
        object.__setattr__(self, "gravity", check_positive("gravity", self.gravity, unit="m/s²"))
        # Derived quantities must be finite too (e.g. kappa=1e300 with a tiny radius overflows).
        if not self.radius**2.5 > 0.0:
            raise ValueError(f"length / n_beads = {self.length!r} / {self.n_beads} gives a bead "
                             "radius too small for a float (radius^2.5 underflows)")
        for name in ("hertz_constant", "damping_constant"):
            v = getattr(self, name)
            if not math.isfinite(v) or (name == "hertz_constant" and v <= 0):
                raise ValueError(
                    f"the column's {name} = {v!r} is not finite: kappa, beta and length "
                    "are out of the range a float can represent"
                )
        if not np.all(np.isfinite(self.static_compressions)) or self.static_compressions[-1] <= 0:
            raise ValueError(
                "the column's static compressions underflow or overflow: choose kappa, "
                "length and n_beads closer to physical values"
            )

    # ----------------------------------------------------------------- constructors
    @classmethod
    def paper(cls, n_beads: int = 60) -> Column:
        """The paper's scene: kappa = 2.8e4 m²/s² (rubber), L = 0.6 m, beta = 127 m²/s."""
        return cls(n_beads=n_beads, length=0.6, kappa=2.8e4, beta=127.0, gravity=9.81)

    @classmethod
    def from_material(
        cls,
        young_modulus: float,
        poisson_ratio: float,
        density: float,
        length: float,
        n_beads: int = 60,
        dissipation_time: float = 0.0,
        gravity: float = 9.81,
    ) -> Column:
        """Build a column from material properties.

        Parameters
        ----------
        young_modulus : float
            Young modulus Y in Pa (> 0).
        poisson_ratio : float
            Poisson ratio nu, in (-1, 0.5].
        density : float
            Bead density rho in kg/m³ (> 0).
        length : float
            Column height L in m.
        n_beads : int
            Number of moving beads.
        dissipation_time : float
            The dissipative material time A in s (>= 0); beta = (3/2) A kappa.
        gravity : float
            g in m/s².

        Notes
        -----
        kappa = 2 Y / (pi rho (1 - nu²)) (physics.md section 1; the paper's text misprints it).
        """
        y = check_positive("young_modulus", young_modulus, unit="Pa")
        nu = check_finite("poisson_ratio", poisson_ratio)
        if not -1.0 < nu <= 0.5:
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5], got {poisson_ratio!r}")
        rho = check_positive("density", density, unit="kg/m³")
        a = check_positive("dissipation_time", dissipation_time, allow_zero=True, unit="s")
        kappa = 2.0 * y / (math.pi * rho * (1.0 - nu * nu))
        return cls(n_beads=n_beads, length=length, kappa=kappa, beta=1.5 * a * kappa,
                   gravity=gravity)

    # ----------------------------------------------------------------- derived
    @property
    def radius(self) -> float:
        """Bead radius r = L / (2 N) in m."""
        return self.length / (2.0 * self.n_beads)

    @property
    def hertz_constant(self) -> float:
        """Per-mass Hertz constant c = kappa / (4 sqrt(2) r^{5/2}) in m^{-1/2} s^{-2}."""
        return self.kappa / (4.0 * math.sqrt(2.0) * self.radius**2.5)

    @property
    def damping_constant(self) -> float:
        """Per-mass damping constant d = beta / (4 sqrt(2) r^{5/2}) in m^{-1/2} s^{-1}."""
        return self.beta / (4.0 * math.sqrt(2.0) * self.radius**2.5)

    @cached_property
    def static_compressions(self) -> np.ndarray:
        """Static overlaps Xi_k = ((N - k) g / c)^{2/3} in m, shape (N,), bottom contact first.

        Contact k (between beads k and k+1) carries the weight of N - k beads.
        """
        loads = self.static_loads
        xi = (loads / self.hertz_constant) ** (2.0 / 3.0)
        xi.setflags(write=False)
        return xi

    @cached_property
    def static_loads(self) -> np.ndarray:
        """Static contact forces per unit mass (N - k) g in m/s², shape (N,), bottom first."""
        loads = self.gravity * np.arange(self.n_beads, 0, -1, dtype=np.float64)
        loads.setflags(write=False)
        return loads

    @property
    def length_scale(self) -> float:
        """The continuum theory's length ell = (kappa L^5 / g)^{1/6} in m."""
        return (self.kappa * self.length**5 / self.gravity) ** (1.0 / 6.0)

    @property
    def time_scale(self) -> float:
        """T = (L^5 / (g kappa²))^{1/3} in s²: R^{-1} = 1 - (2/5) T w² + ... (physics.md 3)."""
        return (self.length**5 / (self.gravity * self.kappa**2)) ** (1.0 / 3.0)

    @property
    def linear_stiffnesses(self) -> np.ndarray:
        """Per-mass contact stiffness s_k = (3/2) c Xi_k^{1/2} about the static state, 1/s²."""
        return 1.5 * self.hertz_constant * np.sqrt(self.static_compressions)

    @property
    def linear_dampings(self) -> np.ndarray:
        """Per-mass contact damping rate d_k = d Xi_k^{1/2} about the static state, 1/s."""
        return self.damping_constant * np.sqrt(self.static_compressions)

    def replace(self, **changes: float) -> Column:
        """A copy with some fields changed (validated again)."""
        from dataclasses import replace

        return replace(self, **changes)

    def describe(self) -> str:
        """One line with the column's parameters."""
        return (f"N={self.n_beads}, L={self.length:g} m, kappa={self.kappa:g} m²/s², "
                f"beta={self.beta:g} m²/s, g={self.gravity:g} m/s²")
