"""Damping and friction laws of the muscle, interchangeable in every engine.

Each law is a frozen dataclass in SI units. ``force(u, v)`` is the kinetic
(sliding) force opposing motion for ``v != 0``; at ``v == 0`` laws with
stiction are set-valued and hold any net force up to ``static_limit(u)``.

The engines do not call these methods in their inner loops: they read the
law's numbers through ``kernel_coefficients(f_max)`` (forces divided by
``F_max``) so that the compiled kernels stay plain functions of floats.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Union

import numpy as np

from .._validate import validate_nonnegative, validate_positive

__all__ = [
    "NoDamping",
    "ViscousDamping",
    "TextileFriction",
    "CoulombFriction",
    "DampingLaw",
    "LAW_NONE",
    "LAW_VISCOUS",
    "LAW_TEXTILE",
    "LAW_COULOMB",
]

LAW_NONE = 0
LAW_VISCOUS = 1
LAW_TEXTILE = 2
LAW_COULOMB = 3


@dataclass(frozen=True)
class NoDamping:
    """No damping at all (0 N). The closed loop then has no dissipation and is unstable."""

    name: ClassVar[str] = "none"
    has_stiction: ClassVar[bool] = False

    def force(self, u, v):
        """Friction force, N: always 0."""
        return np.zeros(np.broadcast(np.asarray(u), np.asarray(v)).shape)

    def static_limit(self, u):
        """Largest net force held at zero speed, N: 0."""
        return np.zeros(np.shape(u))

    def kernel_coefficients(self, f_max: float) -> tuple[int, float, float, float, float]:
        """``(law, c_v [s/m], r_s, r_k, v_k [m/s])`` normalised by ``f_max``."""
        return (LAW_NONE, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class ViscousDamping:
    """Linear viscous damping ``F_damp = f_v * v``, Eq. (5).

    Parameters
    ----------
    f_v : float
        Viscous coefficient, N s/m (>= 0).

    References
    ----------
    Tondu 2014, Eq. (5).
    """

    f_v: float
    name: ClassVar[str] = "viscous"
    has_stiction: ClassVar[bool] = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "f_v", validate_nonnegative("f_v", self.f_v, "N s/m"))

    @classmethod
    def from_ratio(cls, viscous_ratio: float, f_max: float) -> "ViscousDamping":
        """Build from ``f_v / F_max`` (s/m) and ``F_max`` (N)."""
        r = validate_nonnegative("viscous_ratio", viscous_ratio, "s/m")
        return cls(f_v=r * validate_positive("f_max", f_max, "N"))

    def force(self, u, v):
        """Damping force, N, for speed ``v`` (m/s); independent of ``u``."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        return self.f_v * v

    def static_limit(self, u):
        """Largest net force held at zero speed, N: 0 (no stiction)."""
        return np.zeros(np.shape(u))

    def kernel_coefficients(self, f_max: float) -> tuple[int, float, float, float, float]:
        """``(law, c_v [s/m], r_s, r_k, v_k [m/s])`` normalised by ``f_max``."""
        return (LAW_VISCOUS, self.f_v / f_max, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class TextileFriction:
    """Static-kinetic textile friction of Eq. (6), with true stiction.

    ``F = u * sgn(v) * [(F_s - F_k) * exp(-|v| / v_k) + F_k]`` for ``v != 0``;
    at ``v == 0`` the friction holds any net force up to ``u * F_s``.
    With ``F_k > F_s`` (the textile case) the kinetic friction grows with speed.

    Parameters
    ----------
    f_s : float
        Static friction force at ``u = 1``, N (>= 0).
    f_k : float
        Limit kinetic friction force at ``u = 1``, N (>= 0).
    v_k : float
        Speed constant, m/s (> 0).

    References
    ----------
    Tondu 2014, Eq. (6), Fig. 1c.
    """

    f_s: float
    f_k: float
    v_k: float
    name: ClassVar[str] = "textile"
    has_stiction: ClassVar[bool] = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "f_s", validate_nonnegative("f_s", self.f_s, "N"))
        object.__setattr__(self, "f_k", validate_nonnegative("f_k", self.f_k, "N"))
        object.__setattr__(self, "v_k", validate_positive("v_k", self.v_k, "m/s"))

    @classmethod
    def from_ratios(
        cls, fs_ratio: float, fk_ratio: float, v_k: float, f_max: float
    ) -> "TextileFriction":
        """Build from ``F_s/F_max``, ``F_k/F_max`` (dimensionless), ``v_k`` (m/s), ``F_max`` (N)."""
        fs = validate_nonnegative("fs_ratio", fs_ratio)
        fk = validate_nonnegative("fk_ratio", fk_ratio)
        fm = validate_positive("f_max", f_max, "N")
        return cls(f_s=fs * fm, f_k=fk * fm, v_k=v_k)

    def force(self, u, v):
        """Kinetic friction force, N, for activation ``u`` and speed ``v`` (m/s); 0 at ``v == 0``."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        mag = (self.f_s - self.f_k) * np.exp(-np.abs(v) / self.v_k) + self.f_k
        return u * np.sign(v) * mag

    def static_limit(self, u):
        """Largest net force held at zero speed, N: ``u * F_s``."""
        return np.asarray(u, float) * self.f_s

    def kernel_coefficients(self, f_max: float) -> tuple[int, float, float, float, float]:
        """``(law, c_v [s/m], r_s, r_k, v_k [m/s])`` normalised by ``f_max``."""
        return (LAW_TEXTILE, 0.0, self.f_s / f_max, self.f_k / f_max, self.v_k)


@dataclass(frozen=True)
class CoulombFriction:
    """Plain Coulomb friction ``u * F_c * sgn(v)``, static = kinetic = ``u * F_c``.

    Scaled by the activation like Eq. (6) (it is Eq. (6) with ``F_k = F_s``),
    so that it compares with the textile law at equal static friction.

    Parameters
    ----------
    f_c : float
        Friction force at ``u = 1``, N (>= 0).
    """

    f_c: float
    name: ClassVar[str] = "coulomb"
    has_stiction: ClassVar[bool] = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "f_c", validate_nonnegative("f_c", self.f_c, "N"))

    @classmethod
    def from_ratio(cls, fc_ratio: float, f_max: float) -> "CoulombFriction":
        """Build from ``F_c/F_max`` (dimensionless) and ``F_max`` (N)."""
        r = validate_nonnegative("fc_ratio", fc_ratio)
        return cls(f_c=r * validate_positive("f_max", f_max, "N"))

    def force(self, u, v):
        """Kinetic friction force, N; 0 at ``v == 0``."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        return u * np.sign(v) * self.f_c

    def static_limit(self, u):
        """Largest net force held at zero speed, N: ``u * F_c``."""
        return np.asarray(u, float) * self.f_c

    def kernel_coefficients(self, f_max: float) -> tuple[int, float, float, float, float]:
        """``(law, c_v [s/m], r_s, r_k, v_k [m/s])`` normalised by ``f_max``."""
        return (LAW_COULOMB, 0.0, self.f_c / f_max, self.f_c / f_max, 1.0)


DampingLaw = Union[NoDamping, ViscousDamping, TextileFriction, CoulombFriction]
DAMPING_LAWS = (NoDamping, ViscousDamping, TextileFriction, CoulombFriction)
