"""The table drive z_0(t) = A0 cos(omega t)."""

from __future__ import annotations

from dataclasses import dataclass

from shakenv.column import check_positive

__all__ = ["Drive"]


@dataclass(frozen=True)
class Drive:
    """Sinusoidal table motion z_0(t) = amplitude cos(omega t).

    Parameters
    ----------
    amplitude : float
        A0 in m (finite, >= 0).
    omega : float
        Angular frequency w0 in rad/s (finite, > 0).
    """

    amplitude: float
    omega: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude",
                           check_positive("amplitude", self.amplitude, allow_zero=True, unit="m"))
        object.__setattr__(self, "omega", check_positive("omega", self.omega, unit="rad/s"))

    def froude(self, gravity: float = 9.81) -> float:
        """The Froude number Gamma = A0 omega² / g (dimensionless)."""
        g = check_positive("gravity", gravity, unit="m/s²")
        return self.amplitude * self.omega**2 / g

    @classmethod
    def from_froude(cls, gamma: float, omega: float, gravity: float = 9.81) -> Drive:
        """The drive with Froude number ``gamma`` (>= 0) at ``omega`` (rad/s)."""
        gamma = check_positive("gamma", gamma, allow_zero=True)
        omega = check_positive("omega", omega, unit="rad/s")
        g = check_positive("gravity", gravity, unit="m/s²")
        return cls(amplitude=gamma * g / omega**2, omega=omega)

    @property
    def period(self) -> float:
        """2 pi / omega in s."""
        import math

        return 2.0 * math.pi / self.omega
