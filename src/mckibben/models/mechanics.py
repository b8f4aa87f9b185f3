"""Rig mechanics of the phenomenological set-up: a load hung on the muscle."""

from __future__ import annotations

from dataclasses import dataclass

from .._validate import validate_nonnegative, validate_positive

__all__ = ["Load", "STANDARD_GRAVITY"]

STANDARD_GRAVITY = 9.81
"""Gravity used by the paper's simulations, m/s^2."""


@dataclass(frozen=True)
class Load:
    """A mass ``M`` lifted against gravity plus the muscle's own mobile mass ``m``.

    Parameters
    ----------
    mass : float
        Load mass ``M``, kg (>= 0).
    mobile_mass : float
        Mobile mass of the muscle ``m``, kg (>= 0). ``mass + mobile_mass`` must be > 0.
    g : float
        Gravitational acceleration, m/s^2.

    References
    ----------
    Tondu 2014, Eq. (3).
    """

    mass: float
    mobile_mass: float
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", validate_nonnegative("mass", self.mass, "kg"))
        object.__setattr__(
            self, "mobile_mass", validate_nonnegative("mobile_mass", self.mobile_mass, "kg")
        )
        object.__setattr__(self, "g", validate_positive("g", self.g, "m/s^2"))
        if self.mass + self.mobile_mass <= 0.0:
            from ..errors import ParameterError

            raise ParameterError(
                "`mass + mobile_mass` must be > 0 kg (the moving part needs inertia); "
                f"got {self.mass:g} + {self.mobile_mass:g}"
            )

    @property
    def weight(self) -> float:
        """Weight of the load ``M g``, N (the muscle's mobile mass moves but is not lifted, Eq. (3))."""
        return self.mass * self.g

    @property
    def total_mass(self) -> float:
        """Moving mass ``M + m``, kg."""
        return self.mass + self.mobile_mass
