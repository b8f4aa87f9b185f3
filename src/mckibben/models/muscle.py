"""The phenomenological artificial muscle of Tondu 2014, Section 2.1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import validate_positive

__all__ = ["PhenomenologicalMuscle"]


@dataclass(frozen=True)
class PhenomenologicalMuscle:
    """Hogan-style linear tension-length muscle, Eq. (1).

    ``F_stat = u * F_max * (1 - x / x_max)`` for ``0 <= u <= 1``; the force
    is never negative, so it is 0 for ``x >= x_max``.

    Parameters
    ----------
    f_max : float
        Maximum isometric force ``F_max`` at zero contraction and ``u = 1``, N.
    x_max : float
        Contraction length at which the force vanishes, m.

    References
    ----------
    Tondu 2014, Eq. (1)-(2).
    """

    f_max: float
    x_max: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "f_max", validate_positive("f_max", self.f_max, "N"))
        object.__setattr__(self, "x_max", validate_positive("x_max", self.x_max, "m"))

    def activation_shape(self, x):
        """``max(0, 1 - x/x_max)``, dimensionless; ``x`` in m (scalar or array)."""
        return np.maximum(0.0, 1.0 - np.asarray(x, dtype=float) / self.x_max)

    def force(self, u, x):
        """Static force Eq. (1), N, for activation ``u`` (clipped to [0, 1]) and contraction ``x`` (m)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        return u * self.f_max * self.activation_shape(x)
