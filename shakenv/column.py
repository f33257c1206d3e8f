"""The bead column: one frozen parameter object, everything else derived.

All quantities are SI. Forces are per unit bead mass (m/s²): the bead density
cancels from the equations of motion (docs/physics.md §1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Column", "ParameterTypeError", "check_finite", "check_int", "check_positive",
           "real_array", "show", "MAX_BEADS", "MAX_STATIC_OVERLAP", "MIN_STATIC_OVERLAP"]

#: Most beads a Column may have (its arrays are O(N); simulate refuses long runs anyway).
MAX_BEADS = 1_000_000
#: Largest static overlap of the bottom contact, as a fraction of the bead diameter 2 r.
#: Hertz's law is a small-deformation result: at Xi / (2 r) = 0.1 the contact radius
#: sqrt(r Xi / 2) is already ~0.3 r. The paper's column has 0.0035; kappa = 1 m²/s² (a
#: typo for 1e4?) would give 3.3 bead diameters.
MAX_STATIC_OVERLAP = 0.1
#: Smallest static overlap of the bottom contact over 2 r: below it the contact frequencies
#: (~ sqrt(N g / Xi)) and the stiffness matrix leave the range where double precision and
#: LAPACK work (kappa = 1e300 overflowed an eigenvalue solve). 1e-12 of a bead is far
#: below anything physical (10 fm for a 1 cm bead).
MIN_STATIC_OVERLAP = 1e-12


class ParameterTypeError(TypeError, ValueError):
    """A parameter of the wrong type (a bool or a string where a number belongs, ...).

    It is a TypeError, and also a ValueError so that callers that treat every bad argument
    as a ValueError (the command line, the env, sweeps) catch it too.
    """


def show(value) -> str:
    """A value for an error message: ``0.0`` for np.float64(0.0), ``3`` for np.int64(3)."""
    if isinstance(value, bool | np.bool_):
        return repr(bool(value))
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_number_like_but_not_real(value) -> bool:
    return isinstance(value, bool | np.bool_ | str | bytes | complex | np.complexfloating)


def _exp_text(log_x: float) -> str:
    """exp(log_x) as text (3 digits), also where it overflows a float."""
    if log_x < 700.0:
        return f"{math.exp(log_x):.3g}"
    e10 = log_x / math.log(10.0)
    return f"{10.0 ** (e10 % 1.0):.3g}e+{int(e10 // 1.0)}"


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)``; raise naming ``name`` unless a finite real number.

    One rule for real arguments everywhere: Python and numpy integers and floats (and
    0-d arrays of them) pass; bool, str and complex values raise ``ParameterTypeError``
    (a TypeError that is also a ValueError); NaN and inf raise ValueError.
    """
    if _is_number_like_but_not_real(value) or (
            isinstance(value, np.ndarray) and (value.ndim != 0 or value.dtype.kind not in "iuf")):
        raise ParameterTypeError(f"{name} must be a finite real number, got {show(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"{name} must be a finite real number, got {show(value)}"
                                 ) from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {show(value)}")
    return x


def real_array(name: str, value) -> np.ndarray:
    """``value`` as a float64 array; ``ParameterTypeError`` naming ``name`` unless it is a
    real number or an array of them (bool, str, complex and object arrays are refused)."""
    if _is_number_like_but_not_real(value):
        raise ParameterTypeError(f"{name} must be a real number or an array of real numbers, "
                                 f"got {show(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        raise ParameterTypeError(f"{name} must be a real number or an array of real numbers, "
                                 f"got {show(value)}")
    return raw.astype(np.float64, copy=False)


def check_positive(name: str, value: float, *, allow_zero: bool = False, unit: str = "") -> float:
    """Return ``float(value)``; raise naming ``name`` unless finite and > 0 (>= 0)."""
    x = check_finite(name, value)
    bound = ">= 0" if allow_zero else "> 0"
    if x < 0 or (x == 0 and not allow_zero):
        u = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be finite and {bound}{u}, got {show(value)}")
    return x


def check_instance(name: str, value, cls: type):
    """Return ``value`` if it is a ``cls`` (a shakenv class); raise ``ParameterTypeError``
    (a TypeError and a ValueError) naming ``name`` otherwise."""
    if not isinstance(value, cls):
        raise ParameterTypeError(f"{name} must be a shakenv.{cls.__name__}, got "
                                 f"{type(value).__name__}")
    return value


#: the smallest relative tolerance of an onset (the periodic model's floor: its truncation
#: estimate is not resolved below; a time-domain margin is not either)
MIN_RTOL = 1e-12


def check_rtol(rtol, name: str = "rtol") -> float:
    """``rtol`` as a float in [MIN_RTOL, 1); ValueError naming the range otherwise."""
    try:
        x = check_positive(name, rtol)
    except ValueError as err:
        raise ValueError(f"{name} must lie in [{MIN_RTOL:g}, 1), got {show(rtol)}") from err
    if not MIN_RTOL <= x < 1.0:
        raise ValueError(f"{name} must lie in [{MIN_RTOL:g}, 1), got {show(rtol)}")
    return x


def check_bool(name: str, value) -> bool:
    """Return ``bool(value)`` for True or False (numpy's too); raise naming ``name`` for
    anything else ("yes", 1, None: a flag is never guessed from a truthy value)."""
    if not isinstance(value, bool | np.bool_):
        raise ParameterTypeError(f"{name} must be True or False, got {show(value)}")
    return bool(value)


def check_int(name: str, value, *, minimum: int = 0, maximum: int | None = None,
              what: str = "") -> int:
    """Return ``int(value)`` for an integer in [minimum, maximum]; raise naming ``name``.

    One rule for integer arguments: Python and numpy integers pass, and so does an
    integral float (2.0, as a YAML or JSON file may write it); bool and str raise
    ``ParameterTypeError``, other values ValueError.
    """
    how = f" ({what})" if what else ""
    rng = f">= {minimum}" if maximum is None else f">= {minimum} and <= {maximum}"
    if _is_number_like_but_not_real(value):
        raise ParameterTypeError(f"{name} must be an integer {rng}{how}, got {show(value)}")
    if isinstance(value, int | np.integer):
        x = int(value)
    elif isinstance(value, float | np.floating) and math.isfinite(value) \
            and float(value).is_integer():
        x = int(value)
    else:
        raise ValueError(f"{name} must be an integer {rng}{how}, got {show(value)}")
    if x < minimum or (maximum is not None and x > maximum):
        raise ValueError(f"{name} must be an integer {rng}{how}, got {x}")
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
        n = check_int("n_beads", self.n_beads, minimum=1, maximum=MAX_BEADS,
                      what="moving beads")
        object.__setattr__(self, "n_beads", n)
        object.__setattr__(self, "length", check_positive("length", self.length, unit="m"))
        object.__setattr__(self, "kappa", check_positive("kappa", self.kappa, unit="m²/s²"))
        object.__setattr__(
            self, "beta", check_positive("beta", self.beta, allow_zero=True, unit="m²/s")
        )
        object.__setattr__(self, "gravity", check_positive("gravity", self.gravity, unit="m/s²"))
        # The bottom contact's static overlap over the bead diameter, in closed form (no
        # arrays before the checks): Xi_0 / (2 r) = (2 sqrt(2) g L / kappa)^{2/3} / 2,
        # independent of N. Computed in logs: g L / kappa may overflow.
        log_ratio = (math.log(2.0 * math.sqrt(2.0)) + math.log(self.gravity)
                     + math.log(self.length) - math.log(self.kappa))
        log_frac = (2.0 / 3.0) * log_ratio - math.log(2.0)
        frac = math.exp(min(log_frac, 700.0))
        if not MIN_STATIC_OVERLAP <= frac <= MAX_STATIC_OVERLAP:
            # kappa_bound: the kappa that puts the overlap on the violated bound
            bound = MAX_STATIC_OVERLAP if frac > MAX_STATIC_OVERLAP else MIN_STATIC_OVERLAP
            log_k = log_ratio - 1.5 * math.log(2.0 * bound) + math.log(self.kappa)
            side = (f"at most {MAX_STATIC_OVERLAP:g} (Hertz contacts are small deformations)"
                    if frac > MAX_STATIC_OVERLAP else
                    f"at least {MIN_STATIC_OVERLAP:g} (beyond double precision)")
            need = ">=" if frac > MAX_STATIC_OVERLAP else "<="
            raise ValueError(
                f"kappa = {show(self.kappa)} m²/s² with length = {show(self.length)} m and "
                f"gravity = {show(self.gravity)} m/s² gives a static overlap of the bottom "
                f"contact of {frac:.3g} bead diameters; it must be {side}, i.e. kappa "
                f"{need} {_exp_text(log_k)} m²/s² for this length and gravity")
        # The derived constants must be representable too (a radius whose 5/2 power
        # underflows, a Hertz constant that overflows).
        if not self.radius**2.5 > 0.0:
            raise ValueError(f"length / n_beads = {show(self.length)} / {self.n_beads} gives a "
                             "bead radius too small for a float (radius^2.5 underflows)")
        for name in ("hertz_constant", "damping_constant"):
            v = getattr(self, name)
            if not math.isfinite(v) or (name == "hertz_constant" and v <= 0):
                raise ValueError(
                    f"the column's {name} = {v!r} is not finite: kappa, beta and length "
                    "are out of the range a float can represent")
        xi_top = (self.gravity / self.hertz_constant) ** (2.0 / 3.0)
        if not (xi_top > 0.0 and math.isfinite(1.5 * self.hertz_constant * math.sqrt(
                (self.n_beads * self.gravity / self.hertz_constant) ** (2.0 / 3.0)))):
            raise ValueError("the column's static compressions underflow or overflow: choose "
                             "kappa, length and n_beads closer to physical values")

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
        kappa = 2 Y / (pi rho (1 - nu²)) (docs/physics.md §1; the paper's text misprints it).
        """
        y = check_positive("young_modulus", young_modulus, unit="Pa")
        nu = check_finite("poisson_ratio", poisson_ratio)
        if not -1.0 < nu <= 0.5:
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5], got {show(poisson_ratio)}")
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
        """T = (L^5 / (g kappa²))^{1/3} in s²: R^{-1} = 1 - (2/5) T w² + ...

        (docs/physics.md §2)."""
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
