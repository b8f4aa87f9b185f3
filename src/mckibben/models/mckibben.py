"""The physical McKibben muscle: static force and volume from its braid geometry.

Tondu-Lopez static model, for the contraction ratio ``eps = (l0 - l) / l0``::

    F(P, eps) = pi r0^2 P [a (1 - k eps)^2 - b],  a = 3 / tan^2(alpha0),  b = 1 / sin^2(alpha0)

with ``k >= 1`` an empirical end-effect correction (``k = 1``: the ideal
cylinder). The force is never negative; it vanishes at the maximum
contraction ``eps_max = (1 - sqrt(b / a)) / k``. A braid angle
``alpha0 >= arctan(sqrt(2))`` (54.7 deg) gives ``a <= b``: no contraction force.

The ideal-cylinder volume, with an inextensible thread (``l = B cos(alpha)``,
``2 pi n r = B sin(alpha)``)::

    V(eps) = pi r0^2 l0 [(1 - eps) - (1 - eps)^3 cos^2(alpha0)] / sin^2(alpha0)

and for ``k = 1`` the force is the virtual-work one, ``F = -P dV/dl``.

Chou and Hannaford write the same ideal model with the current braid angle
``theta``, thread length ``B`` and turns ``n``:
``F = P B^2 (3 cos^2(theta) - 1) / (4 pi n^2)``.

Pressures are gauge pressures in Pa; lengths in m; forces in N.

References
----------
Tondu 2014, Section 3 and Table 1; Tondu & Lopez, IEEE Control Syst. Mag. 2000;
Chou & Hannaford, IEEE Trans. Robot. Autom. 1996.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import validate_finite, validate_interval, validate_positive
from ..errors import ParameterError

__all__ = ["TonduLopezMuscle", "ChouHannafordMuscle", "MAGIC_ANGLE_DEG", "BAR"]

BAR = 1.0e5
"""One bar in Pa."""

MAGIC_ANGLE_DEG = math.degrees(math.atan(math.sqrt(2.0)))
"""Braid angle (54.74 deg) at which an ideal McKibben muscle produces no force."""


@dataclass(frozen=True)
class TonduLopezMuscle:
    """A McKibben muscle described by its rest geometry (Tondu-Lopez model).

    Parameters
    ----------
    length : float
        Initial active length ``l0`` (without the end fittings), m.
    radius : float
        Initial radius ``r0``, m.
    braid_angle_deg : float
        Initial braid angle ``alpha0``, degrees, in (0, 54.74).
    k : float
        End-effect correction, >= 1 (1 = ideal cylinder).

    References
    ----------
    Tondu 2014, Section 3, Table 1.
    """

    length: float
    radius: float
    braid_angle_deg: float
    k: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", validate_positive("length", self.length, "m"))
        object.__setattr__(self, "radius", validate_positive("radius", self.radius, "m"))
        object.__setattr__(
            self,
            "braid_angle_deg",
            validate_interval(
                "braid_angle_deg", self.braid_angle_deg, 0.0, MAGIC_ANGLE_DEG,
                unit="deg (the upper end is the 54.7 deg angle of zero force)",
                open_lo=True, open_hi=True,
            ),
        )
        k = validate_finite("k", self.k)
        if k < 1.0:
            raise ParameterError(f"`k` (end-effect correction) must be >= 1; got {k:g}")
        object.__setattr__(self, "k", k)

    # -- geometry --------------------------------------------------------------
    @property
    def alpha0(self) -> float:
        """Initial braid angle, rad."""
        return math.radians(self.braid_angle_deg)

    @property
    def a(self) -> float:
        """``3 / tan^2(alpha0)`` (dimensionless)."""
        return 3.0 / math.tan(self.alpha0) ** 2

    @property
    def b(self) -> float:
        """``1 / sin^2(alpha0)`` (dimensionless)."""
        return 1.0 / math.sin(self.alpha0) ** 2

    @property
    def section(self) -> float:
        """``pi r0^2``, m^2."""
        return math.pi * self.radius**2

    @property
    def eps_max(self) -> float:
        """Maximum contraction ratio ``(1 - sqrt(b/a)) / k`` (zero force), dimensionless."""
        return (1.0 - math.sqrt(self.b / self.a)) / self.k

    @property
    def x_max(self) -> float:
        """Maximum contraction length ``eps_max * l0``, m."""
        return self.eps_max * self.length

    # -- static force ------------------------------------------------------------
    def force(self, pressure, eps):
        """Static force, N, at gauge pressure ``pressure`` (Pa, >= 0) and contraction ratio ``eps``.

        Zero (never negative) for ``eps >= eps_max``; arrays broadcast.
        """
        p = np.maximum(np.asarray(pressure, dtype=float), 0.0)
        e = np.asarray(eps, dtype=float)
        f = self.section * p * (self.a * (1.0 - self.k * e) ** 2 - self.b)
        return np.where(e >= self.eps_max, 0.0, np.maximum(f, 0.0))

    def force_at(self, pressure, x):
        """Static force, N, at contraction ``x`` (m) rather than a ratio."""
        return self.force(pressure, np.asarray(x, dtype=float) / self.length)

    def f_max(self, pressure: float) -> float:
        """Isometric force at rest length, ``pi r0^2 P (a - b)``, N, for a gauge pressure in Pa."""
        return float(self.force(validate_positive("pressure", pressure, "Pa"), 0.0))

    # -- volume --------------------------------------------------------------------
    def volume(self, eps):
        """Ideal-cylinder internal volume, m^3, at contraction ratio ``eps`` (the k correction is on force only)."""
        e = 1.0 - np.asarray(eps, dtype=float)
        c2 = math.cos(self.alpha0) ** 2
        return self.section * self.length * (e - e**3 * c2) * self.b

    def volume_slope(self, eps):
        """``dV/d eps``, m^3 (so ``dV/dl = -volume_slope / l0``)."""
        e = 1.0 - np.asarray(eps, dtype=float)
        c2 = math.cos(self.alpha0) ** 2
        return self.section * self.length * (3.0 * e**2 * c2 - 1.0) * self.b

    def rest_volume(self) -> float:
        """``pi r0^2 l0``, m^3."""
        return self.section * self.length


@dataclass(frozen=True)
class ChouHannafordMuscle:
    """The ideal McKibben muscle in Chou and Hannaford's variables.

    Parameters
    ----------
    thread_length : float
        Length ``B`` of one braid thread, m.
    turns : float
        Number ``n`` of turns of a thread around the muscle.
    length : float
        Initial active length ``l0``, m (with ``B`` it fixes the initial angle).

    References
    ----------
    Chou & Hannaford 1996, Eq. (4)-(6).
    """

    thread_length: float
    turns: float
    length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "thread_length", validate_positive("thread_length", self.thread_length, "m"))
        object.__setattr__(self, "turns", validate_positive("turns", self.turns))
        object.__setattr__(self, "length", validate_positive("length", self.length, "m"))
        if self.length >= self.thread_length:
            raise ParameterError(
                f"`length` must be < thread_length = {self.thread_length:g} m; got {self.length:g}"
            )

    @classmethod
    def from_geometry(cls, length: float, radius: float, braid_angle_deg: float) -> "ChouHannafordMuscle":
        """Thread length and turns from the rest geometry (``l0``, ``r0`` in m, ``alpha0`` in deg)."""
        ref = TonduLopezMuscle(length, radius, braid_angle_deg)
        b_len = ref.length / math.cos(ref.alpha0)
        n = b_len * math.sin(ref.alpha0) / (2.0 * math.pi * ref.radius)
        return cls(thread_length=b_len, turns=n, length=ref.length)

    def angle(self, eps):
        """Current braid angle ``theta``, rad, at contraction ratio ``eps``."""
        return np.arccos(np.clip((1.0 - np.asarray(eps, dtype=float)) * self.length / self.thread_length, -1, 1))

    def force(self, pressure, eps):
        """``P B^2 (3 cos^2(theta) - 1) / (4 pi n^2)``, N, never negative; pressure in Pa."""
        p = np.maximum(np.asarray(pressure, dtype=float), 0.0)
        th = self.angle(eps)
        f = p * self.thread_length**2 * (3.0 * np.cos(th) ** 2 - 1.0) / (4.0 * math.pi * self.turns**2)
        return np.maximum(f, 0.0)
