"""The table drive z_0(t) = A0 cos(omega t)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from shakenv.column import check_positive, show

__all__ = ["Drive"]


@dataclass(frozen=True)
class Drive:
    """Sinusoidal table motion z_0(t) = amplitude cos(omega t).

    Parameters
    ----------
    amplitude : float
        A0 in m (finite, >= 0).
    omega : float
        Angular frequency w0 in rad/s (finite, > 0). The table's peak acceleration
        A0 w0² (m/s²) and the period 2 pi / w0 (s) must be finite floats too.
    """

    amplitude: float
    omega: float

    def __post_init__(self) -> None:
        amp = check_positive("amplitude", self.amplitude, allow_zero=True, unit="m")
        om = check_positive("omega", self.omega, unit="rad/s")
        if not math.isfinite(2.0 * math.pi / om):
            raise ValueError(f"omega = {show(self.omega)} rad/s is too small: the period "
                             "2 pi / omega is not a finite float")
        if not math.isfinite(om * om):
            raise ValueError(f"omega = {show(self.omega)} rad/s is too large: omega² is not a "
                             "finite float")
        if not math.isfinite(amp * om * om):
            raise ValueError(f"amplitude = {show(self.amplitude)} m at omega = "
                             f"{show(self.omega)} rad/s: the peak table acceleration "
                             "A0 omega² overflows")
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "omega", om)

    def froude(self, gravity: float = 9.81) -> float:
        """The Froude number Gamma = A0 omega² / g (dimensionless)."""
        g = check_positive("gravity", gravity, unit="m/s²")
        return self.amplitude * self.omega * self.omega / g

    @classmethod
    def from_froude(cls, gamma: float, omega: float, gravity: float = 9.81) -> Drive:
        """The drive with Froude number ``gamma`` (>= 0) at ``omega`` (rad/s).

        Raises ValueError (naming omega) when A0 = gamma g / omega² is not a finite float.
        """
        gamma = check_positive("gamma", gamma, allow_zero=True)
        omega = check_positive("omega", omega, unit="rad/s")
        g = check_positive("gravity", gravity, unit="m/s²")
        w2 = omega * omega
        amp = gamma * g / w2 if w2 > 0.0 else math.inf
        if not math.isfinite(amp) or (gamma > 0.0 and not amp > 0.0):
            raise ValueError(f"omega = {show(omega)} rad/s is out of range for gamma = "
                             f"{show(gamma)}: the amplitude gamma g / omega² is not a positive "
                             "finite float")
        return cls(amplitude=amp, omega=omega)

    @property
    def period(self) -> float:
        """2 pi / omega in s."""
        return 2.0 * math.pi / self.omega
