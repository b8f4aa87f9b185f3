"""Stability of the antagonistic joint's integral loop: closed form, exact linearisation, simulation, map.

The joint (:class:`~mckibben.models.joint_plant.JointPlant`) under the single
integral action on the angle, ``dP = k_I int (theta_d - theta) dt`` with
``k_I`` in Pa/(rad s) (the controller's gain is
``plant.controller_gain(k_I)``, 1/(rad s)). Three levels, as for the muscle
(:mod:`mckibben.analysis.stability`, :mod:`mckibben.analysis.simbound`):

1. **The ideal joint in closed form.** Pressures following the commands
   through the lag ``T``, linearised at ``theta_eq`` with the holding
   ``dP``; states ``(theta, omega, d, z)``, ``d`` the lagged half-difference
   (``P1 = P0 + d``, ``P2 = P0 - d``)::

       I theta'' = -S theta - c omega + B d,   T d' = k_I z - d,   z' = theta_d - theta

   ``S`` the closed-form stiffness (:meth:`AntagonisticJoint.stiffness`),
   ``B = d tau / d(dP) = R [F_P(x1) + F_P(x2)]`` (``F_P = F / P``, m^2 times
   the pulley: N m/Pa), ``c`` the viscous joint friction plus the sleeves'
   slope at ``omega -> 0+``, ``R^2 F_ref [f'(u1) + f'(u2)]`` (``f'`` the
   law's ``damping_slope``, ``u_i = max(P_i - P_th, 0) / (P_max - P_th)``; ``2 R^2 F_ref f'(u_0)``
   for a law linear in ``u``). Characteristic polynomial
   ``I T s^4 + (I + c T) s^3 + (c + S T) s^2 + S s + B k_I``; Routh-Hurwitz
   gives ``k_I < S [(I + c T)(c + S T) - I T S] / ((I + c T)^2 B)``
   (``c S / (I B)`` at ``T = 0``): :func:`joint_characteristic`,
   :func:`ki_max_closed_form`.
2. **Exact linearisation** of the compiled pieces the simulator runs: the
   Jacobian of the joint kernel's sliding field ``rates`` (reached through
   :func:`mckibben.sim.kernels.plant_kernels`), with the twin's pneumatic
   chain (converter lags, orifices, varying volumes), under a zero-order
   hold over the controller's period, composed with the controller's
   compiled law; or the continuous loop of the integral law.
   :func:`linearise_joint`, :func:`ki_max_linear`.
3. **Simulation**: bisection on ``k_I`` with closed-loop runs of a small step
   (:func:`ki_max_simulated`, criterion :class:`GrowthCriterion`).

:func:`stability_map` tabulates the largest stable ``k_I`` over ``P0`` and the load.

Units: angles rad, pressures Pa (gauge), ``k_I`` Pa/(rad s), torques N m,
poles 1/s (z-plane eigenvalues for sampled control).

References
----------
Tondu 2014, Section 2.3 (the muscle's Routh-Hurwitz bound, Eq. (13)-(17)),
Section 4 (the antagonistic joint as the next step), Eq. (6), (7).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from .._validate import validate_interval, validate_positive
from ..control.base import Controller
from ..control.integral import IntegralController
from ..control.reference import Step
from ..errors import ParameterError, SimulationWarning
from ..layout import Layout
from ..models.joint_plant import JOINT_STATE, JointPlant
from ..sim.engine import simulate
from ..sim.kernels import plant_kernels
from .stability import SMOOTH_RTOL, _ridders

__all__ = [
    "RATES",
    "JointCharacteristic",
    "joint_characteristic",
    "ki_max_closed_form",
    "JointLinearisation",
    "loop_period",
    "linearise_joint",
    "ki_max_linear",
    "GrowthCriterion",
    "shrinks",
    "JointSimulatedBound",
    "ki_max_simulated",
    "JointStabilityMap",
    "stability_map",
]

RATES = Layout(
    "x", "v", "p1", "p2", "pc1", "pc2", "z1", "z2",
    units=("rad", "rad/s", "Pa", "Pa", "Pa", "Pa", "", ""),
)
"""The vector ``y`` of the joint kernel's ``rates(q, y, s, m1, m2, out)`` (and of ``out``): angle, rate,
muscle pressures, converter pressures, the friction law's state of each muscle."""
Y_X, Y_V, Y_P1, Y_P2, Y_PC1, Y_PC2, Y_Z1, Y_Z2 = RATES.indices
S_P1, S_P2 = JOINT_STATE.index("p1"), JOINT_STATE.index("p2")
BAR = 1e5
"""Pa per bar."""
_X = 0
"""Column of the angle in every linearisation: ``x`` leads the plant's dynamic states (:func:`_point`)."""


# ------------------------------------------------------------------ checks
def _check_plant(plant) -> JointPlant:
    if not isinstance(plant, JointPlant):
        raise ParameterError(f"`plant` must be a JointPlant; got {type(plant).__name__}")
    return plant


def _check_theta(plant: JointPlant, theta) -> float:
    lo, hi = plant.joint.theta_range
    return validate_interval("theta", theta, lo, hi, unit="rad (the range of motion)", open_lo=True, open_hi=True)


def _ideal_lag(plant: JointPlant) -> float:
    """``T``, s: the ideal joint's pressure lag; for the twin its converters' time constant (orifices neglected)."""
    return plant.pneumatics.converter.time_constant if plant.twin else plant.lag


def _unclipped(plant: JointPlant, p1: float, p2: float, theta: float) -> None:
    pm = plant.p_max
    if not (0.0 < p1 < pm and 0.0 < p2 < pm):
        raise ParameterError(
            f"`theta` = {theta:g} rad is held with a clipped pressure (P1 = {p1 / BAR:.4g}, P2 = {p2 / BAR:.4g} bar, "
            f"allowed (0, {pm / BAR:g}) bar): a saturated muscle has no linearisation; change P0 or theta"
        )


# ------------------------------------------------------------ level 1: closed form
@dataclass(frozen=True)
class JointCharacteristic:
    """The ideal joint's loop linearised at ``theta`` (closed form): the numbers of its quartic.

    Attributes
    ----------
    theta : float
        Equilibrium angle, rad.
    p1, p2 : float
        Holding pressures, Pa (static torque zero, friction aside).
    inertia : float
        ``I``, kg m^2 (load included).
    stiffness : float
        ``S = -d tau / d theta``, N m/rad (gravity included).
    torque_gain : float
        ``B = d tau / d(dP) = R [F_P(x1) + F_P(x2)]``, N m/Pa.
    viscous : float
        The joint's viscous friction, N m s/rad.
    sleeve_damping : float
        The sleeves' slope at ``omega -> 0+``, N m s/rad.
    lag : float
        ``T``, s (the twin: its converters' time constant).

    References
    ----------
    Tondu 2014, Section 2.3 (Eq. (13)-(17) for the muscle), Section 4.
    """

    theta: float
    p1: float
    p2: float
    inertia: float
    stiffness: float
    torque_gain: float
    viscous: float
    sleeve_damping: float
    lag: float

    @property
    def damping(self) -> float:
        """``c = viscous + sleeve_damping``, N m s/rad."""
        return self.viscous + self.sleeve_damping

    def coefficients(self, k_i: float) -> np.ndarray:
        """``[I T, I + c T, c + S T, S, B k_I]`` (highest power first; ``k_I`` in Pa/(rad s)).

        Units s^4 ... s^0: kg m^2 s, kg m^2, N m s/rad, N m/rad, N m/(rad s). With ``T = 0`` the
        leading coefficient is 0 (the cubic ``I s^3 + c s^2 + S s + B k_I``; ``numpy.roots`` drops it).
        """
        k_i = validate_positive("k_i", k_i, "Pa/(rad s)")
        i, c, s, t = self.inertia, self.damping, self.stiffness, self.lag
        return np.array([i * t, i + c * t, c + s * t, s, self.torque_gain * k_i])

    @property
    def ki_max(self) -> float:
        """The Routh-Hurwitz bound ``S [(I + c T)(c + S T) - I T S] / ((I + c T)^2 B)``, Pa/(rad s).

        0.0 where no positive gain is stable (``S <= 0`` or ``c <= 0``).
        """
        i, c, s, t = self.inertia, self.damping, self.stiffness, self.lag
        if s <= 0.0 or c <= 0.0 or self.torque_gain <= 0.0:
            return 0.0
        return s * ((i + c * t) * (c + s * t) - i * t * s) / ((i + c * t) ** 2 * self.torque_gain)


def _holding_pressures(plant: JointPlant, theta: float) -> tuple[float, float]:
    st, _ = plant.equilibrium_start(theta)
    p1, p2 = float(st[S_P1]), float(st[S_P2])
    _unclipped(plant, p1, p2, theta)
    return p1, p2


def _sleeve_damping(plant: JointPlant, p1: float, p2: float) -> float:
    """``R^2 F_ref [f'(u1) + f'(u2)]``, N m s/rad: the sleeves' slope at ``omega -> 0+`` (0 without friction),
    ``u = max(P - P_th, 0) / (P_max - P_th)`` as in the kernel."""
    law = plant.friction
    if law is None:
        return 0.0
    f_ref, pm, th = plant.f_ref, plant.p_max, plant.joint.pressure_threshold
    slope = law.damping_slope(max(p1 - th, 0.0) / (pm - th), f_ref) + law.damping_slope(max(p2 - th, 0.0) / (pm - th), f_ref)
    return plant.joint.pulley_radius**2 * f_ref * float(slope)


def joint_characteristic(plant: JointPlant, theta: float) -> JointCharacteristic:
    """The ideal joint's linearised loop at ``theta`` (rad) in closed form (see the module docstring).

    At the holding pressures of :meth:`JointPlant.equilibrium_start` (static
    torque zero, sleeve friction aside) with ``P0`` at t = 0. A twin is read
    as its ideal joint with its converters' time constant as the lag (the
    orifices and volumes neglected): use :func:`ki_max_linear` for its own bound.

    Raises
    ------
    ParameterError
        If ``theta`` is outside the range of motion, cannot be held, or is
        held with a clipped pressure.

    References
    ----------
    Tondu 2014, Section 2.3, Section 4.
    """
    plant = _check_plant(plant)
    theta = _check_theta(plant, theta)
    p1, p2 = _holding_pressures(plant, theta)
    j = plant.joint
    x1, x2 = j.contractions(theta)
    b = j.pulley_radius * float(j.pressure_gain(x1, p1) + j.pressure_gain(x2, p2))
    return JointCharacteristic(
        theta=theta, p1=p1, p2=p2, inertia=j.total_inertia, stiffness=float(j.stiffness(theta, p1, p2)),
        torque_gain=b, viscous=j.viscous, sleeve_damping=_sleeve_damping(plant, p1, p2), lag=_ideal_lag(plant),
    )


def ki_max_closed_form(plant: JointPlant, theta: float) -> float:
    """The ideal joint's Routh-Hurwitz bound on ``k_I`` at ``theta`` (rad), Pa/(rad s).

    ``S [(I + c T)(c + S T) - I T S] / ((I + c T)^2 B)``; 0.0 where no
    positive gain is stable. See :func:`joint_characteristic`.

    References
    ----------
    Tondu 2014, Section 2.3 (the muscle's Eq. (17), which this generalises), Section 4.
    """
    return joint_characteristic(plant, theta).ki_max


# ------------------------------------------------------ level 2: exact linearisation
@dataclass(frozen=True, eq=False)
class _Point:
    """The plant's pieces at ``theta``: kernel, parameters, equilibrium ``y``, command, steps, dynamic states."""

    plant: JointPlant
    kern: object
    q: np.ndarray
    theta: float
    u_d: float
    y: np.ndarray
    states: tuple[str, ...]
    steps: dict


def _check_stateless(plant: JointPlant) -> None:
    extra = plant.layouts()[1].names[JOINT_STATE.size:]
    if extra:
        raise ParameterError(
            f"`plant.friction` {plant.friction.name!r} cannot be linearised: its internal states "
            f"({', '.join(extra)}) have no rate at rest; use a memoryless law"
        )


def _y_at(plant: JointPlant, theta: float, u: float) -> tuple[np.ndarray, float, float]:
    """``(y, m1, m2)``: at rest at ``theta`` with the pressures (and converters) settled on the command ``u``."""
    m1, m2 = plant.pressures(u)
    y = np.zeros(RATES.size)
    y[Y_X], y[Y_P1], y[Y_P2], y[Y_PC1], y[Y_PC2] = theta, m1, m2, m1, m2
    return y, m1, m2


def _accel(kern, q, plant: JointPlant, theta: float, u: float) -> float:
    """The slip field's ``omega'`` (rad/s^2) at rest at ``theta`` under ``u``, sliding sign +1 (``omega -> 0+``)."""
    y, m1, m2 = _y_at(plant, theta, u)
    out = np.zeros(RATES.size)
    kern.rates(q, y, 1.0, m1, m2, out)
    return float(out[Y_V])


def _point(plant: JointPlant, theta: float) -> _Point:
    plant = _check_plant(plant)
    theta = _check_theta(plant, theta)
    _check_stateless(plant)
    kern, q = plant_kernels(plant), plant.pack()
    a0, a1 = _accel(kern, q, plant, theta, 0.0), _accel(kern, q, plant, theta, 1.0)
    if not (a0 < 0.0 < a1):
        raise ParameterError(
            f"`theta` = {theta:g} rad cannot be held with P0 = {float(plant.p0_at(0.0)) / BAR:g} bar on the slip "
            f"branch: the acceleration keeps one sign over the command range ({a0:.4g}, {a1:.4g} rad/s^2)"
        )
    u_d = float(brentq(lambda u: _accel(kern, q, plant, theta, u), 0.0, 1.0, xtol=1e-15, rtol=1e-15))
    y, p1, p2 = _y_at(plant, theta, u_d)
    _unclipped(plant, p1, p2, theta)
    if plant.twin:
        states = ("x", "v", "p1", "p2", "pc1", "pc2")
    else:
        states = ("x", "v", "p1", "p2") if plant.lag > 0.0 else ("x", "v")
    return _Point(plant, kern, q, theta, u_d, y, states, _steps(plant, theta, p1, p2))


def _steps(plant: JointPlant, theta: float, p1: float, p2: float) -> dict:
    """First finite-difference steps by unit: rad, rad/s, Pa, and the command (dimensionless)."""
    lo, hi = plant.joint.theta_range
    room = min(p1, plant.p_max - p1, p2, plant.p_max - p2)
    h_p = 0.25 * room
    if plant.twin:  # stay inside the orifices' laminar band, where the flow is linear in the pressures
        pn = plant.pneumatics
        h_p = min(h_p, 0.25 * (1.0 - pn.orifice.laminar_ratio) * (min(p1, p2) + pn.p_atm))
    v_k = getattr(plant.friction, "v_k", None)
    h_v = 0.1 if v_k is None else 0.1 * v_k / plant.joint.pulley_radius
    return {"rad": 0.25 * min(0.04, theta - lo, hi - theta), "rad/s": h_v, "Pa": h_p,
            "u": 0.25 * room / (2.0 * plant.dp_span)}


def _field(pt: _Point, vec: np.ndarray, u: float) -> np.ndarray:
    """The rates of ``pt.states`` at their values ``vec`` under the command ``u`` (slip branch, sign +1)."""
    y = pt.y.copy()
    for i, name in enumerate(pt.states):
        y[RATES.index(name)] = vec[i]
    m1, m2 = pt.plant.pressures(u)
    if "p1" not in pt.states:  # the ideal joint without lag: the pressures are the commands
        y[Y_P1], y[Y_P2] = m1, m2
    out = np.zeros(RATES.size)
    pt.kern.rates(pt.q, y, 1.0, m1, m2, out)
    return out[[RATES.index(n) for n in pt.states]]


def _derivative(fun, h: float, what: str, *, central: bool = True) -> np.ndarray:
    """``d fun / de`` at 0 (a vector) by Ridders' extrapolation; refused where it is no derivative."""
    d, err = _ridders(lambda e: np.array([fun(float(e[0]))]), np.array([h]), central=central)
    d, err = d[0], float(err[0])
    if not np.all(np.isfinite(d)):
        raise ParameterError(f"the joint's loop cannot be linearised along {what}: the differences overflow")
    if math.isfinite(err) and err > SMOOTH_RTOL * max(float(np.max(np.abs(d))), 1e-300):
        raise ParameterError(
            f"the joint's loop cannot be linearised: it is not differentiable along {what} down to a step of "
            f"{h / 64:.3g} (a kink, a saturation or a boundary layer narrower than the perturbation)"
        )
    return d


def _plant_jacobian(pt: _Point) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b_u)``: the plant's field linearised in its dynamic states and in the command ``u``."""
    base = pt.y[[RATES.index(n) for n in pt.states]]
    n = len(pt.states)
    cols = []
    for j, name in enumerate(pt.states):
        unit = RATES.units[RATES.index(name)]
        e_j = np.eye(n)[j]
        cols.append(_derivative(lambda e: _field(pt, base + e * e_j, pt.u_d), pt.steps[unit], f"{name} ({unit})",
                                central=name != "v"))
    b_u = _derivative(lambda e: _field(pt, base, pt.u_d + e), pt.steps["u"], "the command u")
    return np.column_stack(cols), b_u


def _integral_controller(plant: JointPlant, controller, k_i: float):
    """The controller with the joint gain ``k_i`` (Pa/(rad s)) as its ``k_i`` (1/(rad s)); default: the
    integral law without a lag of its own."""
    k_c = plant.controller_gain(k_i)
    if controller is None:
        return IntegralController(k_i=k_c, lag=0.0)
    if not isinstance(controller, Controller) or not hasattr(controller, "k_i"):
        raise ParameterError(
            "`controller` must be a controller of mckibben.control with an integral gain k_i; "
            f"got {type(controller).__name__}"
        )
    return controller.with_gain(k_c, "k_i")


def _continuous(a: np.ndarray, b_u: np.ndarray, ctl) -> tuple[np.ndarray, tuple[str, ...]]:
    """The continuous integral loop: plant, ``z' = theta_d - theta``, ``u = k z`` (lagged by ``T_c`` if set)."""
    if not isinstance(ctl, IntegralController):
        raise ParameterError(
            f"`controller` {ctl.name!r} has no continuous-time linearisation on the joint; give it a period (s)"
        )
    lagged = ctl.lag > 0.0 and ctl.lag_on == "control"  # a lag on the reference is a pre-filter: no loop pole
    n = a.shape[0]
    m = n + (2 if lagged else 1)
    out = np.zeros((m, m))
    out[:n, :n] = a
    out[n, _X] = -1.0
    if lagged:
        out[:n, n + 1] = b_u
        out[n + 1, n] = ctl.k_i / ctl.lag
        out[n + 1, n + 1] = -1.0 / ctl.lag
        return out, ("z", "w")
    out[:n, n] = b_u * ctl.k_i
    return out, ("z",)


def _hold(a: np.ndarray, b_u: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold over ``period`` (s): ``(Phi, Gamma)`` from the matrix exponential."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = a, b_u
    e = expm(aug * period)
    return e[:n, :n], e[:n, n]


def _law_map(pt: _Point, ctl) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """``(L, G, slots)``: the law's ``[u, cs']`` differentiated in its dynamic slots (columns) and in the
    measurement (last column), at its fixed point ``x = x_ref = theta``."""
    law, cp, per = ctl.law, ctl.pack(), float(ctl.period)
    cs_d = np.asarray(ctl.equilibrium_state(pt.theta, pt.u_d), dtype=float)
    dyn = set(ctl.dynamic_states())
    slots = tuple(i for i, n in enumerate(ctl.STATE.names) if n in dyn)
    scales = ctl.perturbation_scales(pt.theta, pt.u_d, dx=pt.steps["rad"], dv=pt.steps["rad/s"])

    def out(cs, x):
        cs = cs.copy()
        u = law(cp, cs, pt.theta, x, per)
        return np.concatenate(([u], cs[list(slots)]))

    first = out(cs_d, pt.theta)
    if abs(first[0] - pt.u_d) > 1e-9 or np.any(np.abs(first[1:] - cs_d[list(slots)]) > 1e-6 * scales[list(slots)]):
        raise ParameterError(
            f"`controller.equilibrium_state` is not a fixed point of its law at theta = {pt.theta:g} rad"
        )
    cols = [_derivative(lambda e, j=j: out(cs_d + e * np.eye(cs_d.size)[j], pt.theta), scales[j], ctl.STATE.names[j])
            for j in slots]
    cols.append(_derivative(lambda e: out(cs_d, pt.theta + e), pt.steps["rad"], "the measurement theta (rad)"))
    d = np.column_stack(cols)
    return d[0], d[1:], slots


def _sampled(pt: _Point, hold, ctl) -> tuple[np.ndarray, tuple[str, ...]]:
    """The loop over one period: state ``(plant at sample k, law's dynamic slots after sample k - 1)``."""
    phi, gam = hold
    lu, lc, slots = _law_map(pt, ctl)
    n, s = phi.shape[0], len(slots)
    a = np.zeros((n + s, n + s))
    a[:n, :n] = phi
    a[:n, _X] += gam * lu[-1]
    a[:n, n:] = np.outer(gam, lu[:-1])
    a[n:, _X] = lc[:, -1]
    a[n:, n:] = lc[:, :-1]
    return a, tuple(ctl.STATE.names[j] for j in slots)


@dataclass(frozen=True, eq=False)
class JointLinearisation:
    """The joint's closed loop linearised at ``theta``: ``xi' = A xi`` (continuous) or ``xi_(k+1) = A xi_k``.

    Attributes
    ----------
    a : ndarray, shape (n, n)
        State matrix (1/s entries), or the transition matrix over one period (sampled).
    states : tuple of str
        ``x`` (rad), ``v`` (rad/s), the muscle pressures ``p1``, ``p2`` (Pa; none on the ideal joint
        without lag), the converters' ``pc1``, ``pc2`` (Pa, the twin), then the controller's dynamic
        states (the integral ``z``, rad s; its lag ``w``).
    theta : float
        Equilibrium angle, rad.
    u_d : float
        Equilibrium command (dimensionless).
    k_i : float
        The joint gain, Pa/(rad s).
    period : float or None
        Sampling period, s; None for continuous control.
    """

    a: np.ndarray
    states: tuple[str, ...]
    theta: float
    u_d: float
    k_i: float
    period: float | None = None

    @property
    def sampled(self) -> bool:
        """True for a sampled (zero-order hold) linearisation."""
        return self.period is not None

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of ``a``: s-plane poles (1/s), or z-plane eigenvalues when sampled."""
        return np.linalg.eigvals(self.a)

    @property
    def margin(self) -> float:
        """``-max Re(s)`` (1/s), or ``1 - max |z|`` when sampled; > 0 is stable."""
        p = self.poles
        return float(1.0 - np.max(np.abs(p))) if self.sampled else float(-np.max(p.real))

    @property
    def stable(self) -> bool:
        """True if every pole lies strictly inside the stability region."""
        return self.margin > 0.0

    def characteristic_polynomial(self) -> np.ndarray:
        """Coefficients of ``det(s I - A)`` (or ``det(z I - A)``), highest power first."""
        return np.real(np.poly(self.a))


class _Loop:
    """The plant's pieces at one angle (equilibrium, Jacobian, holds by period), shared by every gain."""

    def __init__(self, plant: JointPlant, theta: float) -> None:
        self.pt = _point(plant, theta)
        self.a, self.b_u = _plant_jacobian(self.pt)
        self.holds: dict = {}

    def linearise(self, ctl, k_i: float) -> JointLinearisation:
        pt = self.pt
        if ctl.period is None:
            a, extra = _continuous(self.a, self.b_u, ctl)
        else:
            per = float(ctl.period)
            if per not in self.holds:
                self.holds[per] = _hold(self.a, self.b_u, per)
            a, extra = _sampled(pt, self.holds[per], ctl)
            extra = tuple(f"{ctl.name}_{n}" if n in ("x", "v") else n for n in extra)
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"`k_i` = {k_i:g} Pa/(rad s) is too large to linearise the joint's loop")
        return JointLinearisation(a=a, states=pt.states + extra, theta=pt.theta, u_d=pt.u_d, k_i=k_i,
                                  period=ctl.period)


def _with_period(plant: JointPlant, ctl, period):
    """The controller sampled at ``period`` (s) if given, else its own, else the plant's default (twin)."""
    if period is not None:
        return dataclasses.replace(ctl, period=validate_positive("period", period, "s"))
    if ctl.period is None and plant.default_period is not None:
        return dataclasses.replace(ctl, period=plant.default_period)
    return ctl


def loop_period(plant: JointPlant, *, controller=None, period: float | None = None) -> float | None:
    """The sampling period (s) the linearisation uses: ``period``, else the controller's, else the plant's
    default (the twin's 0.01 s); None: the continuous loop (the ideal joint)."""
    plant = _check_plant(plant)
    return _with_period(plant, _integral_controller(plant, controller, 1.0), period).period


def linearise_joint(plant: JointPlant, theta: float, *, k_i: float, controller=None,
                    period: float | None = None) -> JointLinearisation:
    """Exact linearisation of the joint's closed loop at ``theta`` (rad) with the joint gain ``k_i``.

    The plant: the Jacobian, by extrapolated finite differences, of the
    joint kernel's sliding field (``rates``, sliding sign +1: the slip
    branch ``omega -> 0+`` of the stiction laws) in its dynamic states (angle,
    rate, the muscle pressures with a lag, the converters' on the twin) and
    in the command, at the equilibrium that field holds (sleeve friction
    included). The controller: ``controller`` (any law of
    :mod:`mckibben.control` with a ``k_i``; default the integral law
    without a lag of its own, ``IntegralController(lag=0)``) with ``k_i``
    set to ``plant.controller_gain(k_i)``.

    *Sampled* (``period``, else the controller's, else the plant's default:
    the twin's 0.01 s): the plant under a zero-order hold (matrix
    exponential) composed with the law's one-sample map (its compiled
    ``law``, differentiated at its fixed point). *Continuous* (none of
    them): the integral law's ``z' = theta_d - theta``, ``u = k z``.

    Parameters
    ----------
    plant : JointPlant
    theta : float
        Equilibrium angle, rad, inside the range of motion.
    k_i : float
        Joint integral gain ``k_I``, Pa/(rad s) (> 0).
    controller : Controller, optional
    period : float, optional
        Sampling period, s.

    Returns
    -------
    JointLinearisation

    Raises
    ------
    ParameterError
        If ``theta`` cannot be held, is held with a clipped pressure, the
        friction law has internal states, or the loop is not differentiable there.

    References
    ----------
    Tondu 2014, Section 2.3 (what this replaces for the muscle), Eq. (7).
    """
    k_i = validate_positive("k_i", k_i, "Pa/(rad s)")
    plant = _check_plant(plant)
    ctl = _with_period(plant, _integral_controller(plant, controller, k_i), period)
    return _Loop(plant, theta).linearise(ctl, k_i)


def ki_max_linear(plant: JointPlant, theta: float, *, controller=None, period: float | None = None,
                  ki_start: float | None = None, ki_stop: float | None = None) -> float:
    """Largest joint gain ``k_I`` (Pa/(rad s)) for which :func:`linearise_joint`'s loop is stable.

    A geometric scan (ratio 2) from ``ki_start`` (default: the closed form
    over 8, or 1e3 Pa/(rad s) where that is 0) brackets the first loss of
    stability, then Brent's method finds the root of the stability margin
    (spectral abscissa, or spectral radius minus 1 when sampled). As the
    period goes to 0 on the ideal joint the bound tends to
    :func:`ki_max_closed_form`.

    Returns
    -------
    float
        The bound, Pa/(rad s); 0.0 if no gain down to ``ki_start / 2^40`` is
        stable; ``inf`` if none up to ``ki_stop`` (default ``ki_start * 2^40``) is unstable.

    References
    ----------
    Tondu 2014, Section 2.3, Eq. (7).
    """
    plant = _check_plant(plant)
    loop = _Loop(plant, theta)
    base = _with_period(plant, _integral_controller(plant, controller, 1.0), period)

    def margin(k):
        return loop.linearise(base.with_gain(plant.controller_gain(k), "k_i"), k).margin

    start = _start_gain(plant, theta, ki_start)
    stop = start * 2.0**40 if ki_stop is None else validate_positive("ki_stop", ki_stop, "Pa/(rad s)")
    k = start
    for _ in range(40):
        if margin(k) > 0.0:
            break
        k *= 0.5
    else:
        return 0.0
    while k < stop:
        k_hi = min(2.0 * k, stop)
        if margin(k_hi) <= 0.0:
            return float(brentq(margin, k, k_hi, xtol=1e-12 * k_hi, rtol=1e-12, maxiter=200))
        k = k_hi
    return math.inf


def _start_gain(plant: JointPlant, theta: float, ki_start) -> float:
    if ki_start is not None:
        return validate_positive("ki_start", ki_start, "Pa/(rad s)")
    closed = ki_max_closed_form(plant, theta)
    return closed / 8.0 if 0.0 < closed < math.inf else 1e3


# ------------------------------------------------------------- level 3: simulation
@dataclass(frozen=True)
class GrowthCriterion:
    """When a simulated small step of the joint counts as stable: its motion shrinks.

    The run starts at rest at ``theta - step`` and is asked for ``theta``;
    with ``e = theta(t) - theta``, the peak-to-peak of ``e`` over the last
    third of the horizon must be smaller than over the middle third (or
    below ``floor`` times the step: settled to rounding, or stuck). A
    diverged run, a tripped event guard or a stop contact is unstable. Near
    the bound the slowest oscillation decays or grows by ``exp(sigma t_end / 3)``
    between the windows, so the criterion follows the sign of ``sigma``.

    Parameters
    ----------
    step : float
        Size of the step, rad (> 0). Small, so that the loop stays near its
        linearisation: on the twin the orifices are linear only within
        ``1 - laminar_ratio`` (0.1 %) of the pressure, and a 0.01 rad step
        already swings the pressures far enough to lower the bound (it grows
        at 0.95 times the linear bound where a 0.001 rad step shrinks).
    t_end : float
        Horizon, s (> 0).
    dt : float
        Output step, s (> 0); a controller without a period is sampled at it.
    floor : float
        Relative size of a motion counted as none (> 0).
    """

    step: float = 0.001
    t_end: float = 6.0
    dt: float = 1e-3
    floor: float = 1e-9

    def __post_init__(self) -> None:
        for name, unit in (("step", "rad"), ("t_end", "s"), ("dt", "s"), ("floor", "")):
            object.__setattr__(self, name, validate_positive(name, getattr(self, name), unit))
        if self.dt * 30 > self.t_end:
            raise ParameterError(f"`dt` must leave at least 10 samples in each third of t_end = {self.t_end:g} s; "
                                 f"got {self.dt:g} s")


@dataclass(frozen=True)
class JointSimulatedBound:
    """Result of :func:`ki_max_simulated`.

    Attributes
    ----------
    ki_max : float
        Largest joint gain found stable, Pa/(rad s) (0.0 if none).
    ki_fail : float or None
        Smallest gain above it found unstable, Pa/(rad s) (None if none).
    runs : tuple of (float, bool, str)
        ``(k_I in Pa/(rad s), stable, why)`` of every run, in order.
    linear_bound : float
        :func:`ki_max_linear` of the same loop (same period), Pa/(rad s).
    criterion : GrowthCriterion
    """

    ki_max: float
    ki_fail: float | None
    runs: tuple
    linear_bound: float
    criterion: GrowthCriterion


def shrinks(result, theta: float, criterion: GrowthCriterion) -> tuple[bool, str]:
    """Apply ``criterion`` to a run towards ``theta`` (rad): ``(stable, why)``."""
    if result.diverged:
        return False, f"diverged at t = {result.diverged_at:g} s"
    c = result.counters
    if c["event_storms"] or c["hard_stop_contacts"] or c["rest_landings"]:
        return False, "event guard or a stop reached"
    e = result.x - theta
    t = result.t
    third = t[-1] / 3.0
    mid, last = e[(t >= third) & (t < 2.0 * third)], e[t >= 2.0 * third]
    a, b = float(np.ptp(mid)), float(np.ptp(last))
    if b <= criterion.floor * criterion.step:
        return True, f"settled: motion {b:.3g} rad over the last third"
    if b < a:
        return True, f"shrinking: {b:.3g} < {a:.3g} rad (last third against middle third)"
    return False, f"growing: {b:.3g} >= {a:.3g} rad (last third against middle third)"


def ki_max_simulated(plant: JointPlant, theta: float, *, controller=None, criterion: GrowthCriterion | None = None,
                     rtol: float = 1e-3, ki_guess: float | None = None, max_doublings: int = 12) -> JointSimulatedBound:
    """Largest joint gain ``k_I`` (Pa/(rad s)) whose simulated small step around ``theta`` (rad) shrinks.

    From ``ki_guess`` (default: :func:`ki_max_linear` of the same loop, at
    the controller's period or else the criterion's ``dt``, which is the
    period the engine samples it at) the gain is doubled or halved until
    the outcome flips, then bisected to ``rtol`` relative. ``controller``
    as in :func:`linearise_joint`.

    References
    ----------
    Tondu 2014, Section 2.3.
    """
    plant = _check_plant(plant)
    theta = _check_theta(plant, theta)
    crit = criterion or GrowthCriterion()
    rtol = validate_interval("rtol", rtol, 0.0, 1.0, open_lo=True, open_hi=True)
    x0 = _check_theta(plant, theta - crit.step)
    base = _integral_controller(plant, controller, 1.0)
    base = base if base.period is not None else dataclasses.replace(base, period=crit.dt)
    lin = ki_max_linear(plant, theta, controller=base)
    guess = validate_positive("ki_guess", ki_guess, "Pa/(rad s)") if ki_guess is not None else (
        lin if 0.0 < lin < math.inf else 1e5)
    runs: list = []

    def trial(k: float) -> bool:
        ctl = base.with_gain(plant.controller_gain(k), "k_i")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SimulationWarning)
            res = simulate(plant, ctl, Step(theta), t_end=crit.t_end, dt=crit.dt, x0=x0)
        ok, why = shrinks(res, theta, crit)
        runs.append((k, ok, why))
        return ok

    lo, hi = _bracket(trial, guess, max_doublings)
    if lo is not None and hi is not None:
        while hi - lo > rtol * lo:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if trial(mid) else (lo, mid)
    return JointSimulatedBound(0.0 if lo is None else lo, hi, tuple(runs), lin, crit)


def _bracket(trial, guess: float, max_doublings: int):
    """``(lo, hi)``: a stable and an unstable gain by doubling or halving from ``guess``; None where not found."""
    if trial(guess):
        lo, k = guess, guess
        for _ in range(max_doublings):
            k *= 2.0
            if not trial(k):
                return lo, k
            lo = k
        return lo, None
    hi, k = guess, guess
    for _ in range(max_doublings):
        k *= 0.5
        if trial(k):
            return k, hi
        hi = k
    return None, hi


# ------------------------------------------------------------------ the map
@dataclass(frozen=True)
class JointStabilityMap:
    """The largest stable ``k_I`` over the co-contraction pressure and the load, at one angle.

    Attributes
    ----------
    theta : float
        rad.
    p0 : ndarray, shape (n,)
        Co-contraction pressures, Pa.
    loads : ndarray, shape (m,)
        Loads at the link, kg.
    closed_form, linear : ndarray, shape (n, m)
        :func:`ki_max_closed_form` and :func:`ki_max_linear`, Pa/(rad s); NaN where ``theta`` cannot be held.
    period : float or None
        The period of the linear bound, s (None: continuous).
    """

    theta: float
    p0: np.ndarray
    loads: np.ndarray
    closed_form: np.ndarray
    linear: np.ndarray
    period: float | None

    def rows(self) -> list[dict]:
        """One dict per (P0, load): ``p0_bar``, ``load_kg``, both bounds in bar/(rad s) (None for NaN)."""
        out = []
        for i, p0 in enumerate(self.p0):
            for j, load in enumerate(self.loads):
                cf, li = self.closed_form[i, j], self.linear[i, j]
                out.append({"p0_bar": float(p0) / BAR, "load_kg": float(load),
                            "ki_max_closed_form_bar_per_rad_s": None if math.isnan(cf) else float(cf) / BAR,
                            "ki_max_linear_bar_per_rad_s": None if math.isnan(li) else float(li) / BAR})
        return out


def stability_map(plant: JointPlant, p0_values, loads, theta: float, *, controller=None,
                  period: float | None = None) -> JointStabilityMap:
    """:func:`ki_max_closed_form` and :func:`ki_max_linear` at ``theta`` (rad) over ``P0`` (Pa) and loads (kg).

    Each point is ``plant`` with ``P0`` constant at that value (a schedule
    is dropped) and that load at the link
    (:meth:`JointPlant.with_load`); ``controller`` and ``period`` as in
    :func:`linearise_joint`. A point where ``theta`` cannot be held (or is
    held with a clipped pressure) is NaN.

    References
    ----------
    Tondu 2014, Section 2.3, Section 4.
    """
    plant = _check_plant(plant)
    theta = _check_theta(plant, theta)  # a bad angle is refused here, not swallowed as a map of NaN
    p0s = np.atleast_1d(np.asarray(p0_values, dtype=float))
    ms = np.atleast_1d(np.asarray(loads, dtype=float))
    if p0s.ndim != 1 or ms.ndim != 1 or p0s.size == 0 or ms.size == 0:
        raise ParameterError(
            f"`p0_values` and `loads` must be non-empty 1-D sequences; got shapes {p0s.shape}, {ms.shape}"
        )
    closed = np.full((p0s.size, ms.size), math.nan)
    linear = np.full_like(closed, math.nan)
    for i, p0 in enumerate(p0s):
        for j, load in enumerate(ms):
            pt = dataclasses.replace(plant, p0=float(p0), schedule=None).with_load(float(load))
            try:
                closed[i, j] = ki_max_closed_form(pt, theta)
                linear[i, j] = ki_max_linear(pt, theta, controller=controller, period=period)
            except ParameterError:
                continue
    return JointStabilityMap(theta=float(theta), p0=p0s, loads=ms, closed_form=closed, linear=linear,
                             period=loop_period(plant, controller=controller, period=period))
