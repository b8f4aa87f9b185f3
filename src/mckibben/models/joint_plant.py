"""The antagonistic joint as a plant of the engine: pressures, friction per muscle, stops, encoder.

States: angle ``x = theta`` (rad), its rate ``v = omega`` (rad/s), the two
muscle pressures ``p1``, ``p2`` (Pa) and, for the twin, the converters'
output pressures ``pc1``, ``pc2`` (Pa); ``mode`` and the sliding sign ``s``
as on every plant; the clock ``t`` (s, for a ``P0`` schedule); the friction
law's states per muscle. Input: the controller's command ``u`` in [0, 1],
split into ``(P1, P2)`` by :class:`~mckibben.control.cocontraction.CoContraction`.
Dynamics::

    I_tot omega' = R [F(x1, p1) - F(x2, p2)] - G sin(theta - theta_g) - c omega
                   - R F_ref [f(u1, R omega) - f(u2, -R omega)] + tau_ext

with ``f`` any registered friction law in its normalised form (Eq. (6) with
true stiction, viscous, LuGre, ...), each muscle's scaled by its own pressure
as in the paper (``u = max(p - P_th, 0) / (P_max - P_th)``, 1 at full
pressure: what the bladder does not spend on opening itself presses the
braid), ``F_ref = F(0, P_max)``. Stiction:
the link holds while the static torque stays within ``R F_ref (u1 + u2) r_s``.
Stops at the ends of :attr:`AntagonisticJoint.theta_range` are inelastic.

Two pressure models, as for the single muscle:

* ``pneumatics=None`` (the ideal joint): each pressure follows its command
  through a first-order lag ``lag`` (s): the paper's transmission lag;
* a :class:`~mckibben.models.pneumatics.PneumaticChain` (the twin): per
  muscle an I/P converter with its lag and an ISO 6358 orifice filling the
  muscle's varying volume (Tondu-Lopez geometry).

References
----------
Tondu 2014, Section 4; Eq. (6) (friction scaled by the pressure), Section 3.2 (the pneumatic chain).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import validate_nonnegative, validate_positive
from ..errors import ParameterError
from ..layout import Layout
from .base import Plant
from .friction import DAMPING_LAWS, friction_module
from .joint import AntagonisticJoint
from .mckibben import BAR, TonduLopezMuscle
from .pneumatics import R_AIR, RHO_ANR, PneumaticChain

__all__ = ["JointPlant", "JOINT_PARAMS", "JOINT_STATE", "MAX_SCHEDULE"]

MAX_SCHEDULE = 8
"""Breakpoints of the ``P0`` schedule held by the packed parameters (as ``control.cocontraction``)."""

JOINT_PARAMS = Layout(
    "r", "x0", "th_s", "p_th", "c0", "c1", "c2", "x_max", "inertia", "grav", "th_g", "visc", "th_lo", "th_hi", "p_max", "span",
    "f_ref", "tau_ext", "twin", "lag", "t_conv", "p_atm", "nrt", "n_poly", "c_rho", "b_crit", "r_lam",
    "v_dead", "v_muscle", "cos2a0", "l0", "resolution", "n_sched",
    *(f"sched_t{i}" for i in range(MAX_SCHEDULE)), *(f"sched_p{i}" for i in range(MAX_SCHEDULE)),
    units=("m", "m", "rad", "Pa", "N/Pa", "N/(Pa m)", "N/(Pa m^2)", "m", "kg m^2", "N m", "rad", "N m s/rad", "rad", "rad", "Pa",
           "Pa", "N", "N m", "", "s", "s", "Pa", "J/kg", "", "kg/(s Pa)", "", "", "m^3", "m^3", "", "m", "rad",
           "", *("s",) * MAX_SCHEDULE, *("Pa",) * MAX_SCHEDULE),
)
"""Parameters of the compiled joint (SI): pulley, pre-contraction, the symmetric angle ``th_s`` and the
pressure threshold ``p_th``, the muscle force coefficients ``F = max(P - p_th, 0) (c0 + c1 x + c2 x^2)``, inertia, gravity torque ``G`` and the angle ``th_g`` where the link hangs down, viscous friction, the range of motion, the
co-contraction (``p_max``, ``span``, the ``P0`` schedule), the friction scale ``F_ref``, the external torque
``tau_ext`` (set per output step by the engine), the pressure model (``twin`` 0: a lag ``lag``; 1: the
pneumatic chain) and the encoder resolution. The friction law's own parameters follow (prefix ``friction_``)."""
JOINT_STATE = Layout(
    "x", "v", "p1", "p2", "pc1", "pc2", "mode", "s", "t",
    units=("rad", "rad/s", "Pa", "Pa", "Pa", "Pa", "", "", "s"),
)
"""State of the compiled joint: angle, rate, muscle and converter pressures, mode, sliding sign, clock; the
friction law's states follow for muscle 1 (prefix ``friction1_``) and muscle 2 (``friction2_``)."""

_LAYOUTS: dict[str, tuple[Layout, Layout]] = {}


def schedule_points(schedule) -> tuple[tuple[float, float], ...]:
    """A ``P0`` schedule as ``((t_s, p0_Pa), ...)`` floats; refuses what is not a sequence of number pairs."""
    try:
        items = list(schedule)
    except TypeError:
        raise ParameterError(f"`schedule` must be a sequence of (t_s, p0_Pa) pairs; got {schedule!r}") from None
    out = []
    for i, item in enumerate(items):
        try:
            t, p = item
            out.append((float(t), float(p)))
        except (TypeError, ValueError):
            raise ParameterError(f"`schedule[{i}]` must be a (t_s, p0_Pa) pair of numbers; got {item!r}") from None
    return tuple(out)


@dataclass(frozen=True)
class JointPlant(Plant):
    """The antagonistic joint with its pressure supply, friction and encoder: a plant for every engine.

    Parameters
    ----------
    joint : AntagonisticJoint
        Geometry, inertia, gravity, viscous friction, stops.
    p0 : float
        Co-contraction pressure ``P0``, Pa (gauge).
    friction : a registered friction law or None
        Sleeve friction of each muscle, in the law's SI form with forces
        given at ``P = P_max`` (the law is built for the force scale
        :attr:`f_ref`); None: no sleeve friction.
    lag : float
        Ideal joint: pressure lag ``T``, s (>= 0; 0: the pressures follow
        the commands at once). Ignored by the twin.
    pneumatics : PneumaticChain or None
        The twin's chain (one per muscle, identical); None: the ideal joint.
    span : float or None
        ``dP`` at command 1, Pa; None: ``p_max``.
    schedule : tuple of (t_s, p0_Pa) or None
        ``P0`` over time (replaces ``p0``).
    encoder_counts : int
        Counts per joint revolution (0: exact angle).
    period : float or None
        The controller period, s, that a continuous controller takes here
        (the twin's default is 0.01 s; the ideal joint has none: give it).
    name : str
        A label (the preset's name).

    References
    ----------
    Tondu 2014, Section 4 and Eq. (6).
    """

    joint: AntagonisticJoint
    p0: float
    friction: object = None
    lag: float = 0.05
    pneumatics: PneumaticChain | None = None
    span: float | None = None
    schedule: tuple | None = None
    encoder_counts: int = 0
    period: float | None = None
    name: str = ""

    KERNELS: ClassVar[str] = "mckibben.sim._joint"
    EXTERNAL_FORCE: ClassVar[bool] = True
    PRESSURE_COMMANDS: ClassVar[int] = 2
    PARAMS: ClassVar[Layout] = JOINT_PARAMS
    STATE: ClassVar[Layout] = JOINT_STATE
    POSITION_UNIT: ClassVar[str] = "rad"
    EQUILIBRIUM_START: ClassVar[bool] = True
    SAMPLES_AT_DT: ClassVar[bool] = True
    """A controller without a period runs sampled at the output step on the ideal joint (no exact continuous
    kernel of its own)."""

    def __post_init__(self) -> None:
        if not isinstance(self.joint, AntagonisticJoint):
            raise ParameterError(f"`joint` must be an AntagonisticJoint; got {type(self.joint).__name__}")
        if self.friction is not None and not isinstance(self.friction, DAMPING_LAWS):
            names = ", ".join(c.__name__ for c in DAMPING_LAWS)
            raise ParameterError(f"`friction` must be None or one of {names}; got {type(self.friction).__name__}")
        if self.pneumatics is not None:
            if not isinstance(self.pneumatics, PneumaticChain):
                raise ParameterError(f"`pneumatics` must be a PneumaticChain or None; got {type(self.pneumatics).__name__}")
            if not isinstance(self.joint.muscle, TonduLopezMuscle):
                raise ParameterError("`pneumatics` needs the muscles' volume: the joint's muscle must be a TonduLopezMuscle")
            if abs(self.pneumatics.converter.p_max - self.joint.p_max) > 1e-6 * self.joint.p_max:
                raise ParameterError(
                    f"`pneumatics.converter.p_max` ({self.pneumatics.converter.p_max:g} Pa) must equal the joint's "
                    f"p_max ({self.joint.p_max:g} Pa)"
                )
        object.__setattr__(self, "lag", validate_nonnegative("lag", self.lag, "s"))
        if isinstance(self.encoder_counts, bool) or not isinstance(self.encoder_counts, (int, np.integer)) \
                or self.encoder_counts < 0:
            raise ParameterError(f"`encoder_counts` must be a whole number >= 0; got {self.encoder_counts!r}")
        if self.period is not None:
            object.__setattr__(self, "period", validate_positive("period", self.period, "s"))
        object.__setattr__(self, "_cc", self._make_cocontraction())

    # -- co-contraction ---------------------------------------------------------------
    def _make_cocontraction(self):
        # models may not import control (ARCHITECTURE.md): the same validation, here by hand.
        p_max = self.joint.p_max
        p0 = validate_nonnegative("p0", self.p0, "Pa")
        if p0 > p_max:
            raise ParameterError(f"`p0` must lie in [0, {p_max:g}] Pa (p_max); got {p0:g}")
        span = p_max if self.span is None else validate_positive("span", self.span, "Pa")
        pts = ((0.0, p0),) if self.schedule is None else schedule_points(self.schedule)
        if not 1 <= len(pts) <= MAX_SCHEDULE:
            raise ParameterError(f"`schedule` must have 1 to {MAX_SCHEDULE} (t, P0) points; got {len(pts)}")
        ts = [validate_nonnegative(f"schedule[{i}].t", t, "s") for i, (t, _) in enumerate(pts)]
        if any(b <= a for a, b in zip(ts, ts[1:])):
            raise ParameterError(f"`schedule` times must increase strictly; got {ts}")
        for i, (_, p) in enumerate(pts):
            v = validate_nonnegative(f"schedule[{i}].p0", p, "Pa")
            if v > p_max:
                raise ParameterError(f"`schedule[{i}].p0` must lie in [0, {p_max:g}] Pa; got {v:g}")
        return span, pts

    @property
    def p_max(self) -> float:
        """Full-scale pressure, Pa."""
        return self.joint.p_max

    @property
    def dp_span(self) -> float:
        """``dP`` at command 1 (and ``-dP`` at 0), Pa."""
        return self._cc[0]

    @property
    def p0_schedule(self) -> tuple[tuple[float, float], ...]:
        """``((t_s, P0_Pa), ...)``: one point for a constant ``P0``."""
        return self._cc[1]

    def p0_at(self, t) -> np.ndarray:
        """``P0`` at time(s) ``t`` (s), Pa (piecewise linear, held beyond the ends)."""
        pts = self.p0_schedule
        t = np.asarray(t, dtype=float)
        if len(pts) == 1:
            return np.full(t.shape, pts[0][1])
        return np.interp(t, [a for a, _ in pts], [b for _, b in pts])

    def pressures(self, u, t: float = 0.0) -> tuple[float, float]:
        """``(P1, P2)``, Pa, commanded by ``u`` (dimensionless) at time ``t`` (s)."""
        p0 = float(self.p0_at(t))
        if not math.isfinite(u):
            return 0.0, 0.0
        dp = self.dp_span * (2.0 * float(u) - 1.0)
        pm = self.p_max
        return min(max(p0 + dp, 0.0), pm), min(max(p0 - dp, 0.0), pm)

    def command_for(self, dp: float) -> float:
        """The command ``u`` for a pressure difference ``dP`` (Pa), clipped to [0, 1]."""
        return min(max(0.5 + 0.5 * float(dp) / self.dp_span, 0.0), 1.0)

    def controller_gain(self, k_joint: float) -> float:
        """A controller gain, 1/(rad s), for a joint integral gain ``k_I`` in Pa/(rad s): ``k_I / (2 span)``."""
        return float(k_joint) / (2.0 * self.dp_span)

    def joint_gain(self, k_controller: float) -> float:
        """The joint gain ``k_I``, Pa/(rad s), of a controller gain in 1/(rad s)."""
        return 2.0 * self.dp_span * float(k_controller)

    # -- the plant protocol -------------------------------------------------------------
    @property
    def x_max(self) -> float:
        """Upper end of the range of motion, rad (the engine's name for the largest position)."""
        return self.joint.theta_range[1]

    @property
    def x_min(self) -> float:
        """Lower end of the range of motion, rad."""
        return self.joint.theta_range[0]

    @property
    def rest_position(self) -> float:
        """The equilibrium with both muscles at ``P0(0)`` (command 1/2), rad."""
        p0 = float(self.p0_at(0.0))
        return self.joint.equilibrium(p0, p0)

    @property
    def f_ref(self) -> float:
        """Friction force scale: one muscle's force at rest length and ``P_max``, ``c0 (P_max - P_th)``, N."""
        return self.joint.coefficients[0] * (self.p_max - self.joint.pressure_threshold)

    @property
    def twin(self) -> bool:
        """True with the pneumatic chain (the twin), False for the ideal lag."""
        return self.pneumatics is not None

    @property
    def default_period(self) -> float | None:
        """The controller period a continuous controller takes, s (the twin: 0.01 s unless set)."""
        if self.period is not None:
            return self.period
        return 0.01 if self.twin else None

    def with_load(self, load_mass: float) -> "JointPlant":
        """The same joint with another load at the link, kg."""
        return dataclasses.replace(self, joint=dataclasses.replace(self.joint, load_mass=load_mass))

    def _law(self):
        return None if self.friction is None else friction_module(self.friction.name)

    def layouts(self) -> tuple[Layout, Layout]:
        """``(params, state)`` with the friction law's slots (``friction_``; states ``friction1_``, ``friction2_``)."""
        key = "none" if self.friction is None else self.friction.name
        cached = _LAYOUTS.get(key)
        if cached is None:
            law = friction_module(key)
            cached = (JOINT_PARAMS.concat(law.PARAMS, "friction_"),
                      JOINT_STATE.concat(law.STATE, "friction1_").concat(law.STATE, "friction2_"))
            _LAYOUTS[key] = cached
        return cached

    def kernel_bindings(self) -> dict[str, str]:
        """The friction law's compiled pieces (the "none" law without friction)."""
        m = friction_module("none" if self.friction is None else self.friction.name).__name__
        return {
            "friction_force": f"{m}:force",
            "friction_static": f"{m}:static_ratio",
            "friction_state_rate": f"{m}:state_rate",
            "FRICTION_STICTION": f"{m}:STICTION",
            "FRICTION_NSTATE": f"{m}:NSTATE",
        }

    def pack(self) -> np.ndarray:
        """The parameter array (layout ``layouts()[0]``), SI; a new array each call."""
        cached = self.__dict__.get("_packed")
        if cached is None:
            cached = self._pack()
            object.__setattr__(self, "_packed", cached)
        return cached.copy()

    def _pack(self) -> np.ndarray:
        j = self.joint
        c0, c1, c2, xm = j.coefficients
        lo, hi = j.theta_range
        pts = self.p0_schedule
        sched = {f"sched_t{i}": (pts[i][0] if i < len(pts) else 0.0) for i in range(MAX_SCHEDULE)}
        sched.update({f"sched_p{i}": (pts[i][1] if i < len(pts) else 0.0) for i in range(MAX_SCHEDULE)})
        pn = self.pneumatics or PneumaticChain()
        m = j.muscle
        tl = isinstance(m, TonduLopezMuscle)
        head = JOINT_PARAMS.pack(
            r=j.pulley_radius, x0=j.x0, th_s=j.symmetric_angle, p_th=j.pressure_threshold, c0=c0, c1=c1, c2=c2, x_max=xm, inertia=j.total_inertia,
            grav=j.gravity_torque, th_g=j.gravity_zero, visc=j.viscous, th_lo=lo, th_hi=hi, p_max=self.p_max, span=self.dp_span,
            f_ref=self.f_ref, tau_ext=0.0, twin=1.0 if self.twin else 0.0, lag=self.lag,
            t_conv=pn.converter.time_constant, p_atm=pn.p_atm,
            nrt=pn.polytropic_index * R_AIR * pn.temperature, n_poly=pn.polytropic_index,
            c_rho=pn.orifice.sonic_conductance * RHO_ANR, b_crit=pn.orifice.critical_ratio,
            r_lam=pn.orifice.laminar_ratio, v_dead=pn.dead_volume,
            v_muscle=(m.section * m.length * m.b) if tl else 0.0,
            cos2a0=(math.cos(m.alpha0) ** 2) if tl else 0.0, l0=j.muscle_length,
            resolution=self.resolution, n_sched=float(len(pts)), **sched,
        )
        law = self.friction
        tail = np.zeros(0) if law is None else law.pack(self.f_ref)
        return np.concatenate((head, tail))

    def chamber_volumes(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Volumes of the two muscles' chambers, m^3, at angle ``x`` (rad): those the twin's kernel integrates.

        ``V_i = V_dead + V(x_i / l0)`` with each muscle's contraction from
        :meth:`AntagonisticJoint.contractions` (m) and
        :meth:`TonduLopezMuscle.volume`; the chain's dead volume (the ideal
        joint, which has no chain, takes a default
        :class:`PneumaticChain`'s, as its packed parameters do).

        Raises
        ------
        ParameterError
            The joint's muscles are phenomenological: they have no volume.

        References
        ----------
        Tondu 2014, Sections 3 and 4 (the muscle's volume, the joint).
        """
        m = self.joint.muscle
        if not isinstance(m, TonduLopezMuscle):
            raise ParameterError(
                f"the joint's muscles ({type(m).__name__}) have no volume: it needs TonduLopezMuscle muscles"
            )
        dead = (self.pneumatics or PneumaticChain()).dead_volume
        x1, x2 = self.joint.contractions(np.asarray(x, dtype=float))
        return dead + m.volume(x1 / m.length), dead + m.volume(x2 / m.length)

    def air_mass(self, x, p1, p2) -> tuple[np.ndarray, np.ndarray]:
        """Mass of the air in each muscle's chamber, kg, at angle ``x`` (rad) and gauges ``p1``, ``p2`` (Pa).

        ``m_i = (p_i + p_atm) V_i / (R T)`` with :meth:`chamber_volumes`,
        ``R`` = :data:`~mckibben.models.pneumatics.R_AIR` and the chain's
        ``temperature`` (K) and ``p_atm`` (Pa) (a default chain's on the ideal
        joint): the mass at the chain's temperature (see
        :meth:`mckibben.models.rig.TwinPlant.air_mass`). Arrays broadcast;
        NaN gives NaN.

        Raises
        ------
        ParameterError
            The joint's muscles are phenomenological: they have no volume.

        References
        ----------
        Tondu 2014, Sections 3 and 4; the ideal gas law.
        """
        pn = self.pneumatics or PneumaticChain()
        v1, v2 = self.chamber_volumes(x)
        scale = 1.0 / (R_AIR * pn.temperature)
        return ((np.asarray(p1, dtype=float) + pn.p_atm) * v1 * scale,
                (np.asarray(p2, dtype=float) + pn.p_atm) * v2 * scale)

    @property
    def resolution(self) -> float:
        """Angle quantum of the encoder, rad (0: exact)."""
        return 0.0 if self.encoder_counts == 0 else 2.0 * math.pi / self.encoder_counts

    def initial_state(self, x0: float = 0.0) -> np.ndarray:
        """State at rest at angle ``x0`` (rad) with both pressures at ``P0(0)`` (as the equilibrium start sets
        them; the engine overrides them with :meth:`equilibrium_start`), friction states 0."""
        st = np.zeros(self.layouts()[1].size)
        p0 = float(self.p0_at(0.0))
        for name, val in (("x", x0), ("p1", p0), ("p2", p0), ("pc1", p0), ("pc2", p0)):
            st[JOINT_STATE.index(name)] = val
        return st

    def equilibrium_start(self, theta: float) -> tuple[np.ndarray, float]:
        """``(state, u)``: at rest at ``theta`` (rad) with the pressures (and command ``u``) that hold it there.

        Solves ``tau(theta, P0 + dP, P0 - dP) = 0`` for ``dP`` (friction
        aside); a ``theta`` no pressure difference can hold is refused.
        """
        from scipy.optimize import brentq

        from .._validate import validate_interval

        j = self.joint
        theta = validate_interval("x0", theta, *j.theta_range, unit="rad (the range of motion)")
        p0 = float(self.p0_at(0.0))
        lo_dp, hi_dp = -self.dp_span, self.dp_span

        def tau(dp):
            p1, p2 = self.pressures(self.command_for(dp))
            return float(j.torque(theta, p1, p2))

        a, b = tau(lo_dp), tau(hi_dp)
        if a > 0.0 or b < 0.0:
            raise ParameterError(
                f"`x0` = {theta:g} rad cannot be held at rest with P0 = {p0 / BAR:g} bar: the torque stays "
                f"{'positive' if a > 0 else 'negative'} over the whole command range"
            )
        dp = brentq(tau, lo_dp, hi_dp, xtol=1e-9, rtol=1e-12)
        u = self.command_for(dp)
        p1, p2 = self.pressures(u)
        st = self.initial_state(theta)
        for name, val in (("p1", p1), ("p2", p2), ("pc1", p1), ("pc2", p2)):
            st[JOINT_STATE.index(name)] = val
        return st, u

    def fastest_rate(self) -> float:
        """A bound on the joint's fastest rate, 1/s (sets the RK4 substeps)."""
        j = self.joint
        c0, c1, c2, xm = j.coefficients
        r2 = j.pulley_radius**2
        inertia = j.total_inertia
        stiff = 2.0 * r2 * self.p_max * (abs(c1) + 2.0 * abs(c2) * xm) + j.gravity_torque
        rate = math.sqrt(stiff / inertia) + j.viscous / inertia
        if self.friction is not None:
            g_lin = self.f_ref * r2 / inertia
            rate += 2.0 * self.friction.fastest_rate(g_lin, xm, self.f_ref)  # two muscles, each at u <= 1
        if self.twin:
            pn, m = self.pneumatics, j.muscle
            orf = pn.orifice
            b, rl = orf.critical_ratio, orf.laminar_ratio
            phi_l = math.sqrt(1.0 - ((rl - b) / (1.0 - b)) ** 2)
            v_min = pn.dead_volume + float(m.volume(0.0))
            dq = orf.sonic_conductance * RHO_ANR * phi_l / (1.0 - rl)
            rate += pn.polytropic_index * R_AIR * pn.temperature * dq / v_min
            rate += 1.0 / pn.converter.time_constant
        elif self.lag > 0.0:
            rate += 1.0 / self.lag
        return rate

    def substeps(self, dt: float, extra_rate: float = 0.0) -> int:
        """RK4 substeps per output step ``dt`` (s): a step of at most 0.5 / :meth:`fastest_rate`."""
        return max(1, int(math.ceil(dt * (self.fastest_rate() + extra_rate) / 0.5)))

    def state_columns(self) -> dict[str, tuple[str, float]]:
        """Recorded states beyond x, v, mode: the muscle pressures (and the converters' for the twin), bar."""
        cols = {"p1_bar": ("p1", BAR), "p2_bar": ("p2", BAR)}
        if self.twin:
            cols.update({"pc1_bar": ("pc1", BAR), "pc2_bar": ("pc2", BAR)})
        return cols

    def command_scale(self) -> float:
        """Physical value of the command u = 1: the pressure difference ``span``, Pa (``P0 + span`` on muscle 1)."""
        return self.dp_span
