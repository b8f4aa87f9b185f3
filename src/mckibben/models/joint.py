"""The antagonistic joint: two McKibben muscles on a pulley (double effect), its static model.

Two identical muscles pull on a pulley of radius ``R``; at the joint angle
``theta = theta_s`` (rad; 0 by default, or wherever the encoder's zero puts
it) both are pre-contracted by ``eps0``. Muscle 1 (the agonist) shortens
when ``theta`` grows::

    eps1 = eps0 + R (theta - theta_s) / l0,   eps2 = eps0 - R (theta - theta_s) / l0
    tau  = R [F(eps1, P1) - F(eps2, P2)] - G sin(theta - theta_g) - c theta'  (N m)
    G    = (m_link l_c + M l_M) g                                            (N m)

where ``theta_g`` is the angle at which the link hangs straight down (0 by
default: gravity's zero at the muscles' symmetric point).

with the Tondu-Lopez force ``F(eps, P) = pi r0^2 P [a (1 - k eps)^2 - b]``
(or the phenomenological Eq. (1), ``F = (P / P_max) F_max (1 - x / x_max)``),
never negative and 0 beyond the maximum contraction. Both are quadratic in
the contraction ``x = eps l0`` (m) per pascal::

    F(x, P) = P (c0 + c1 x + c2 x^2),   0 <= x < x_max

which is the form the compiled kernels read. A muscle may need a threshold
pressure ``P_th`` before it pulls (a real bladder must first be stretched
open): ``P`` above then reads ``max(P - P_th, 0)``. The stiffness
``S = -d tau / d theta = -R^2 [F_x(x1, P1) + F_x(x2, P2)] + G cos(theta - theta_g)``
has a closed form (:meth:`AntagonisticJoint.stiffness`); at ``P1 = P2 = P0``,
``theta = 0`` it is ``2 K2 P0 + G cos(theta_g)`` (``2 K2 P0 + G`` for ``theta_g = 0``) with ``K2 = 2 pi r0^2 a k (1 - k eps0) R^2 / l0``
(Tondu-Lopez). Co-contraction: ``P1 = P0 + dP``, ``P2 = P0 - dP``, each
clipped to ``[0, P_max]`` (:func:`mckibben.control.cocontraction.split`).

Pressures are gauge Pa, angles rad, torques N m.

References
----------
Tondu 2014, Section 4 (the antagonistic actuator as the paper's next step),
Eq. (1)-(2) and Section 3; Tondu & Lopez, IEEE Control Syst. Mag. 2000.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import validate_finite, validate_interval, validate_nonnegative, validate_positive
from ..errors import ParameterError
from .mckibben import BAR, TonduLopezMuscle
from .mechanics import STANDARD_GRAVITY
from .muscle import PhenomenologicalMuscle

__all__ = ["AntagonisticJoint", "muscle_coefficients"]


def muscle_coefficients(muscle, *, length: float | None = None, p_max: float = 5.0 * BAR):
    """``(c0, c1, c2, x_max)`` of ``F(x, P) = P (c0 + c1 x + c2 x^2)`` for ``0 <= x < x_max``.

    ``c0`` in N/Pa, ``c1`` in N/(Pa m), ``c2`` in N/(Pa m^2), ``x_max`` in m.
    A :class:`~mckibben.models.mckibben.TonduLopezMuscle` gives its
    geometry's coefficients; a
    :class:`~mckibben.models.muscle.PhenomenologicalMuscle` is read with the
    activation ``u = P / p_max`` (Pa), so ``c0 = F_max / p_max``,
    ``c1 = -F_max / (p_max x_max)``, ``c2 = 0`` (``length``, m, is then its
    rest length, needed to place the pre-contraction).

    References
    ----------
    Tondu 2014, Eq. (1) and Section 3 (Tondu-Lopez).
    """
    if isinstance(muscle, TonduLopezMuscle):
        s, a, b, k, l0 = muscle.section, muscle.a, muscle.b, muscle.k, muscle.length
        return s * (a - b), -2.0 * s * a * k / l0, s * a * k * k / l0**2, muscle.x_max
    if isinstance(muscle, PhenomenologicalMuscle):
        c0 = muscle.f_max / p_max
        return c0, -c0 / muscle.x_max, 0.0, muscle.x_max
    raise ParameterError(
        f"`muscle` must be a TonduLopezMuscle or a PhenomenologicalMuscle; got {type(muscle).__name__}"
    )


@dataclass(frozen=True)
class AntagonisticJoint:
    """Two identical McKibben muscles on a pulley driving a link: the static and rigid-body model.

    Parameters
    ----------
    muscle : TonduLopezMuscle or PhenomenologicalMuscle
        Both muscles (the same model and geometry).
    pulley_radius : float
        ``R``, m (> 0).
    pre_contraction : float
        ``eps0``, contraction ratio of both muscles at ``theta = 0``
        (dimensionless, in [0, eps_max)).
    inertia : float
        Moment of inertia of the link (and pulley) about the joint axis,
        kg m^2 (> 0); a load adds ``M l_M^2``.
    link_mass : float
        kg (>= 0).
    link_com : float
        Distance of the link's centre of mass from the axis, m (>= 0).
    viscous : float
        Joint viscous friction ``c``, N m s/rad (>= 0).
    load_mass : float
        A point mass ``M`` carried at ``load_arm``, kg (>= 0).
    load_arm : float or None
        Where the load hangs, m from the axis; None: at ``link_com``.
    stops : (float, float) or None
        Mechanical stops ``(theta_min, theta_max)``, rad; None: only the
        muscles' own limits (:attr:`theta_limits`).
    muscle_length : float or None
        Rest length ``l0`` of a phenomenological muscle, m (a Tondu-Lopez
        muscle carries its own).
    p_max : float
        Full-scale gauge pressure, Pa (the supply; the activation of a
        phenomenological muscle is ``P / p_max``).
    g : float
        m/s^2.
    gravity_zero : float
        ``theta_g``, the angle at which the link hangs straight down, rad
        (finite; 0: at the muscles' symmetric point).
    symmetric_angle : float
        ``theta_s``, the angle at which both muscles are at ``eps0``, rad
        (finite, inside the range of motion; 0 by default). It lets the
        joint's angles be those of its encoder.
    pressure_threshold : float
        ``P_th``, gauge pressure a muscle needs before it pulls, Pa (in
        [0, p_max); 0 by default).

    References
    ----------
    Tondu 2014, Section 4; Eq. (1) and Section 3 for the muscle force.
    """

    muscle: TonduLopezMuscle | PhenomenologicalMuscle
    pulley_radius: float
    pre_contraction: float
    inertia: float
    link_mass: float = 0.0
    link_com: float = 0.0
    viscous: float = 0.0
    load_mass: float = 0.0
    load_arm: float | None = None
    stops: tuple[float, float] | None = None
    muscle_length: float | None = None
    p_max: float = 5.0 * BAR
    g: float = STANDARD_GRAVITY
    gravity_zero: float = 0.0
    symmetric_angle: float = 0.0
    pressure_threshold: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "gravity_zero", validate_finite("gravity_zero", self.gravity_zero))
        set_(self, "symmetric_angle", validate_finite("symmetric_angle", self.symmetric_angle))
        set_(self, "pressure_threshold", validate_nonnegative("pressure_threshold", self.pressure_threshold, "Pa"))
        set_(self, "pulley_radius", validate_positive("pulley_radius", self.pulley_radius, "m"))
        set_(self, "inertia", validate_positive("inertia", self.inertia, "kg m^2"))
        set_(self, "link_mass", validate_nonnegative("link_mass", self.link_mass, "kg"))
        set_(self, "link_com", validate_nonnegative("link_com", self.link_com, "m"))
        set_(self, "viscous", validate_nonnegative("viscous", self.viscous, "N m s/rad"))
        set_(self, "load_mass", validate_nonnegative("load_mass", self.load_mass, "kg"))
        if self.load_arm is not None:
            set_(self, "load_arm", validate_nonnegative("load_arm", self.load_arm, "m"))
        set_(self, "p_max", validate_positive("p_max", self.p_max, "Pa"))
        if not self.pressure_threshold < self.p_max:
            raise ParameterError(
                f"`pressure_threshold` must be < p_max = {self.p_max:g} Pa; got {self.pressure_threshold:g}")
        set_(self, "g", validate_nonnegative("g", self.g, "m/s^2"))
        if isinstance(self.muscle, PhenomenologicalMuscle):
            if self.muscle_length is None:
                raise ParameterError(
                    "`muscle_length` must be given (m, > 0) for a PhenomenologicalMuscle: it places the "
                    "pre-contraction; got None"
                )
            set_(self, "muscle_length", validate_positive("muscle_length", self.muscle_length, "m"))
        elif isinstance(self.muscle, TonduLopezMuscle):
            set_(self, "muscle_length", self.muscle.length)
        else:
            raise ParameterError(
                f"`muscle` must be a TonduLopezMuscle or a PhenomenologicalMuscle; got {type(self.muscle).__name__}"
            )
        eps_max = self.x_max / self.muscle_length
        set_(self, "pre_contraction", validate_interval(
            "pre_contraction", self.pre_contraction, 0.0, eps_max, unit=f"(the muscle's maximum contraction "
            f"is {eps_max:.4g}; at 0 the antagonist could not lengthen)", open_lo=True, open_hi=True))
        if self.stops is not None:
            try:
                lo, hi = self.stops
            except (TypeError, ValueError):
                raise ParameterError(f"`stops` must be (theta_min, theta_max) rad; got {self.stops!r}") from None
            lo, hi = validate_finite("stops[0]", lo), validate_finite("stops[1]", hi)
            if not lo < hi:
                raise ParameterError(f"`stops` must be (theta_min, theta_max) with theta_min < theta_max rad; got {self.stops!r}")
            set_(self, "stops", (lo, hi))
        lo, hi = self.theta_range
        if not lo < self.symmetric_angle < hi:
            raise ParameterError(
                f"`stops` must keep the symmetric angle theta_s = {self.symmetric_angle:.4g} rad strictly inside the "
                f"range of motion; the range is [{lo:.4g}, {hi:.4g}] rad"
            )

    # -- geometry ------------------------------------------------------------------
    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """``(c0, c1, c2, x_max)`` of the muscle force (see :func:`muscle_coefficients`)."""
        return muscle_coefficients(self.muscle, length=self.muscle_length, p_max=self.p_max)

    @property
    def x_max(self) -> float:
        """Maximum contraction of each muscle (zero force), m."""
        return self.muscle.x_max

    @property
    def x0(self) -> float:
        """Contraction of both muscles at ``theta = 0``: ``eps0 l0``, m."""
        return self.pre_contraction * self.muscle_length

    @property
    def theta_limits(self) -> tuple[float, float]:
        """The muscles' own range, rad: neither may pass its maximum contraction or its rest length.

        ``theta - theta_s`` is at most ``min(x_max - x0, x0) / R`` either way
        (muscle 1 contracts to ``x_max`` or muscle 2 is stretched to its rest length).
        """
        reach = min(self.x_max - self.x0, self.x0) / self.pulley_radius
        return self.symmetric_angle - reach, self.symmetric_angle + reach

    @property
    def theta_range(self) -> tuple[float, float]:
        """The range of motion, rad: the muscles' limits, narrowed by the mechanical stops."""
        lo, hi = self.theta_limits
        if self.stops is not None:
            lo, hi = max(lo, self.stops[0]), min(hi, self.stops[1])
        return lo, hi

    @property
    def gravity_torque(self) -> float:
        """``G = (m_link l_c + M l_M) g``, N m: the torque of gravity with the link horizontal."""
        arm = self.link_com if self.load_arm is None else self.load_arm
        return (self.link_mass * self.link_com + self.load_mass * arm) * self.g

    @property
    def total_inertia(self) -> float:
        """``I + M l_M^2``, kg m^2."""
        arm = self.link_com if self.load_arm is None else self.load_arm
        return self.inertia + self.load_mass * arm**2

    @property
    def k2(self) -> float:
        """``K2 = -R^2 (c1 + 2 c2 x0)`` per pascal, N m/(rad Pa): half the muscles' stiffness per unit ``P0``.

        For the Tondu-Lopez muscle ``2 pi r0^2 a k (1 - k eps0) R^2 / l0``; the
        joint's stiffness at ``P1 = P2 = P0``, ``theta = theta_s`` is
        ``2 K2 (P0 - P_th) + G cos(theta_s - theta_g)`` (``2 K2 P0 + G`` by default).
        """
        c0, c1, c2, _ = self.coefficients
        return -self.pulley_radius**2 * (c1 + 2.0 * c2 * self.x0)

    def contractions(self, theta):
        """``(x1, x2)``: the muscles' contractions, m, at angle ``theta`` (rad)."""
        th = np.asarray(theta, dtype=float) - self.symmetric_angle
        return self.x0 + self.pulley_radius * th, self.x0 - self.pulley_radius * th

    # -- static model ---------------------------------------------------------------
    def _effective(self, pressure) -> np.ndarray:
        """``max(P - P_th, 0)``, Pa: the pressure that pulls."""
        return np.maximum(np.asarray(pressure, dtype=float) - self.pressure_threshold, 0.0)

    def muscle_force(self, x, pressure):
        """Force of one muscle, N, at contraction ``x`` (m) and gauge pressure (Pa): never negative."""
        c0, c1, c2, xm = self.coefficients
        x = np.asarray(x, dtype=float)
        p = self._effective(pressure)
        f = p * (c0 + c1 * x + c2 * x * x)
        return np.where(x >= xm, 0.0, np.maximum(f, 0.0))

    def pressure_gain(self, x, pressure):
        """``dF/dP``, N/Pa, of one muscle at contraction ``x`` (m) and gauge pressure (Pa); 0 where it does not pull."""
        c0, c1, c2, xm = self.coefficients
        x = np.asarray(x, dtype=float)
        poly = c0 + c1 * x + c2 * x * x
        pulls = (x < xm) & (poly > 0.0) & (np.asarray(pressure, dtype=float) > self.pressure_threshold)
        return np.where(pulls, poly, 0.0)

    def _force_slope(self, x, pressure):
        """``dF/dx``, N/m, at ``x`` (m), pressure (Pa); 0 where the force is clipped."""
        c0, c1, c2, xm = self.coefficients
        x = np.asarray(x, dtype=float)
        p = self._effective(pressure)
        f = p * (c0 + c1 * x + c2 * x * x)
        return np.where((x >= xm) | (f <= 0.0), 0.0, p * (c1 + 2.0 * c2 * x))

    def torque(self, theta, p1, p2, omega=0.0):
        """Net torque on the link, N m, at angle ``theta`` (rad), pressures ``p1``, ``p2`` (Pa), speed ``omega``
        (rad/s): the muscles' minus gravity and the viscous friction (sleeve friction aside)."""
        x1, x2 = self.contractions(theta)
        tau_m = self.pulley_radius * (self.muscle_force(x1, p1) - self.muscle_force(x2, p2))
        th = np.asarray(theta, dtype=float)
        return tau_m - self.gravity_torque * np.sin(th - self.gravity_zero) - self.viscous * np.asarray(omega, dtype=float)

    def stiffness(self, theta, p1, p2):
        """``S = -d tau / d theta``, N m/rad, in closed form (Tondu-Lopez or Eq. (1) muscles, gravity included)."""
        x1, x2 = self.contractions(theta)
        r2 = self.pulley_radius**2
        th = np.asarray(theta, dtype=float)
        return -r2 * (self._force_slope(x1, p1) + self._force_slope(x2, p2)) \
            + self.gravity_torque * np.cos(th - self.gravity_zero)

    def equilibrium(self, p1: float, p2: float) -> float:
        """The static angle ``theta_eq`` (rad) where ``tau = 0`` at pressures ``p1``, ``p2`` (Pa).

        The stable root (``S > 0``) nearest the symmetric angle inside
        :attr:`theta_range`; where the torque keeps one sign over the whole
        range the link rests on the stop it is pushed against.
        """
        from scipy.optimize import brentq

        p1 = validate_nonnegative("p1", p1, "Pa")
        p2 = validate_nonnegative("p2", p2, "Pa")
        lo, hi = self.theta_range
        grid = np.linspace(lo, hi, 401)
        tau = self.torque(grid, p1, p2)
        roots = []
        for i in np.flatnonzero(np.sign(tau[:-1]) * np.sign(tau[1:]) <= 0.0):
            if tau[i] > 0.0 and tau[i + 1] <= 0.0 or tau[i] >= 0.0 and tau[i + 1] < 0.0:
                a, b = grid[i], grid[i + 1]
                root = a if tau[i] == 0.0 else (b if tau[i + 1] == 0.0 else brentq(
                    lambda th: float(self.torque(th, p1, p2)), a, b, xtol=1e-13, rtol=1e-13))
                roots.append(root)
        if roots:
            return float(min(roots, key=lambda th: abs(th - self.symmetric_angle)))
        return float(hi if tau[0] > 0.0 else lo)

    def static_map(self, p1, p2) -> np.ndarray:
        """:meth:`equilibrium` over arrays of pressures (Pa, broadcast), rad."""
        p1, p2 = np.broadcast_arrays(np.asarray(p1, float), np.asarray(p2, float))
        return np.vectorize(self.equilibrium, otypes=[float])(p1, p2)
