"""The paper's test rig (Section 3.2, Fig. 5a) as a plant: the digital twin.

A Tondu-Lopez muscle fed by the pneumatic chain lifts a load hung on a
chain over a pulley; the pulley carries the encoder. States: contraction
``x`` (m), its rate ``v`` (m/s), muscle gauge pressure ``p`` (Pa) and the
converter's output pressure ``p_c`` (Pa). Input: the converter's set
pressure, 0..p_max (from a current of 2..20 mA). Dynamics::

    (M + m_eff) a = F_TL(p, x / l0) - K_el x - F_sleeve(p, v) - M g
    F_sleeve = (p / p_ref) sgn(v) [(F_s - F_k) exp(-|v| / v_k) + F_k]      (Eq. (6), u read as p/p_ref)

with ``m_eff = m + J / r_p^2`` (the muscle's mobile mass plus the pulley's
inertia), stiction at ``v = 0`` (holding up to ``(p/p_ref) F_s``), a rest
stop at ``x = 0`` and a hard stop, and the pressure dynamics of
:class:`~mckibben.models.pneumatics.PneumaticChain`. The controller sees
the position quantised to the encoder's resolution.

References
----------
Tondu 2014, Section 3, Eq. (6), Fig. 5.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import validate_interval, validate_nonnegative, validate_positive
from ..errors import ParameterError
from ..layout import Layout
from .base import Plant
from .mckibben import BAR, TonduLopezMuscle
from .mechanics import STANDARD_GRAVITY
from .pneumatics import R_AIR, RHO_ANR, PneumaticChain

__all__ = ["SleeveFriction", "RigMechanics", "TwinPlant"]


@dataclass(frozen=True)
class SleeveFriction:
    """Friction inside the braided sleeve: Eq. (6) scaled by the pressure.

    Parameters
    ----------
    f_s : float
        Static friction at ``p_ref_bar``, N (>= 0).
    f_k : float
        Limit kinetic friction at ``p_ref_bar``, N (>= 0).
    v_k : float
        Speed constant, m/s (> 0).
    p_ref_bar : float
        Pressure at which ``f_s``, ``f_k`` are given, bar (5: full scale).

    References
    ----------
    Tondu 2014, Eq. (6) and Section 3.1.
    """

    f_s: float
    f_k: float
    v_k: float
    p_ref_bar: float = 5.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "f_s", validate_nonnegative("f_s", self.f_s, "N"))
        object.__setattr__(self, "f_k", validate_nonnegative("f_k", self.f_k, "N"))
        object.__setattr__(self, "v_k", validate_positive("v_k", self.v_k, "m/s"))
        object.__setattr__(self, "p_ref_bar", validate_positive("p_ref_bar", self.p_ref_bar, "bar"))

    @property
    def kinetic_static_ratio(self) -> float:
        """``F_k / F_s`` (about 3.7 measured on the rayon sleeve, Section 3.1)."""
        return self.f_k / self.f_s if self.f_s > 0 else math.inf

    def force(self, pressure, v):
        """Kinetic friction, N, at gauge pressure (Pa) and speed (m/s); 0 at ``v == 0``."""
        scale = np.maximum(np.asarray(pressure, dtype=float), 0.0) / (self.p_ref_bar * BAR)
        v = np.asarray(v, dtype=float)
        return scale * np.sign(v) * ((self.f_s - self.f_k) * np.exp(-np.abs(v) / self.v_k) + self.f_k)

    def static_limit(self, pressure):
        """Largest net force held at rest, N: ``(p / p_ref) F_s``."""
        return np.maximum(np.asarray(pressure, dtype=float), 0.0) / (self.p_ref_bar * BAR) * self.f_s


@dataclass(frozen=True)
class RigMechanics:
    """Chain, pulley, encoder, stops and controller clock of the rig.

    Parameters
    ----------
    mobile_mass : float
        Moving mass of the muscle's free end and the chain, kg.
    pulley_radius : float
        m.
    pulley_inertia : float
        Pulley (and encoder shaft) inertia, kg m^2.
    encoder_counts : int
        Counts per pulley revolution (0: no quantisation).
    hard_stop : float or None
        Contraction at the hard stop, m; None for the muscle's maximum contraction.
    period : float
        Controller sampling period, s.
    g : float
        m/s^2.
    """

    mobile_mass: float = 0.1
    pulley_radius: float = 0.02
    pulley_inertia: float = 2.0e-5
    encoder_counts: int = 20_000
    hard_stop: float | None = None
    period: float = 0.01
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        object.__setattr__(self, "mobile_mass", validate_nonnegative("mobile_mass", self.mobile_mass, "kg"))
        object.__setattr__(self, "pulley_radius", validate_positive("pulley_radius", self.pulley_radius, "m"))
        object.__setattr__(
            self, "pulley_inertia", validate_nonnegative("pulley_inertia", self.pulley_inertia, "kg m^2")
        )
        if isinstance(self.encoder_counts, bool) or not isinstance(self.encoder_counts, (int, np.integer)):
            raise ParameterError(f"`encoder_counts` must be a whole number >= 0; got {self.encoder_counts!r}")
        if self.encoder_counts < 0:
            raise ParameterError(f"`encoder_counts` must be >= 0; got {self.encoder_counts}")
        if self.hard_stop is not None:
            object.__setattr__(self, "hard_stop", validate_positive("hard_stop", self.hard_stop, "m"))
        object.__setattr__(self, "period", validate_positive("period", self.period, "s"))
        object.__setattr__(self, "g", validate_positive("g", self.g, "m/s^2"))

    @property
    def effective_mass(self) -> float:
        """``m + J / r_p^2``, kg."""
        return self.mobile_mass + self.pulley_inertia / self.pulley_radius**2

    @property
    def resolution(self) -> float:
        """Position quantum ``2 pi r_p / counts``, m (0 without quantisation)."""
        if self.encoder_counts == 0:
            return 0.0
        return 2.0 * math.pi * self.pulley_radius / self.encoder_counts


@dataclass(frozen=True)
class TwinPlant(Plant):
    """The physical muscle on the rig, lifting ``load_mass``.

    Parameters
    ----------
    muscle : TonduLopezMuscle
    friction : SleeveFriction
    pneumatics : PneumaticChain
    mechanics : RigMechanics
    load_mass : float
        Load ``M`` hung on the chain, kg (the paper uses 0.2 to 15 kg).
    bladder_stiffness : float
        Elastic return force of the rubber bladder per metre of contraction,
        N/m (>= 0): ``F = F_TL - K_el x``. The Tondu-Lopez model neglects
        it; a real tube needs a pressure to be stretched open, which is what
        makes light loads need more than a few hundredths of a bar.
    name : str
        A label (the preset's name).
    """

    muscle: TonduLopezMuscle
    friction: SleeveFriction
    pneumatics: PneumaticChain
    mechanics: RigMechanics
    load_mass: float
    bladder_stiffness: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "bladder_stiffness", validate_nonnegative("bladder_stiffness", self.bladder_stiffness, "N/m")
        )
        for attr, cls in (
            ("muscle", TonduLopezMuscle),
            ("friction", SleeveFriction),
            ("pneumatics", PneumaticChain),
            ("mechanics", RigMechanics),
        ):
            if not isinstance(getattr(self, attr), cls):
                raise ParameterError(
                    f"`{attr}` must be a {cls.__name__}; got {type(getattr(self, attr)).__name__}"
                )
        object.__setattr__(
            self, "load_mass", validate_interval("load_mass", self.load_mass, 0.0, 500.0, unit="kg")
        )
        if self.load_mass + self.mechanics.effective_mass <= 0.0:
            raise ParameterError("`load_mass` + the rig's effective mass must be > 0 kg; got 0")
        hs = self.mechanics.hard_stop
        if hs is not None and hs > self.muscle.x_max:
            raise ParameterError(
                f"`mechanics.hard_stop` must be <= the muscle's maximum contraction "
                f"{self.muscle.x_max:g} m; got {hs:g}"
            )

    def with_load(self, load_mass: float) -> "TwinPlant":
        """The same rig with another load, kg."""
        return dataclasses.replace(self, load_mass=load_mass)

    @property
    def x_max(self) -> float:
        """Largest reachable contraction: the hard stop, m."""
        hs = self.mechanics.hard_stop
        return self.muscle.x_max if hs is None else hs

    @property
    def p_max(self) -> float:
        """Full-scale pressure, Pa (gauge)."""
        return self.pneumatics.converter.p_max

    @property
    def total_mass(self) -> float:
        """``M + m_eff``, kg."""
        return self.load_mass + self.mechanics.effective_mass

    @property
    def weight(self) -> float:
        """``M g``, N."""
        return self.load_mass * self.mechanics.g

    def holding_pressure(self, x: float) -> float:
        """Gauge pressure, Pa, whose static force balances the load at ``x`` (m), friction aside."""
        unit = float(self.muscle.force_at(BAR, x)) / BAR
        if unit <= 0.0:
            return math.inf
        return (self.weight + self.bladder_stiffness * x) / unit

    def chamber_volume(self, x) -> np.ndarray:
        """Volume of the muscle's chamber, m^3, at contraction ``x`` (m): the one the twin's kernel integrates.

        ``V = V_dead + V(x / l0)``: the ideal cylinder of
        :meth:`TonduLopezMuscle.volume` plus ``pneumatics.dead_volume``.

        References
        ----------
        Tondu 2014, Section 3 (the muscle's volume).
        """
        return self.pneumatics.dead_volume + self.muscle.volume(np.asarray(x, dtype=float) / self.muscle.length)

    def air_mass(self, x, p) -> np.ndarray:
        """Mass of the air in the chamber, kg, at contraction ``x`` (m) and gauge pressure ``p`` (Pa).

        ``m = (p + p_atm) V / (R T)`` with :meth:`chamber_volume`, ``R`` =
        :data:`~mckibben.models.pneumatics.R_AIR` and the chain's
        ``temperature`` (K) and ``p_atm`` (Pa): the mass at the chain's
        temperature. With a polytropic index ``n`` above 1 the kernel's air
        warms as it is compressed and cools as it expands, so this differs
        from the mass that flowed in (a blocked fill from ``p_a`` to ``p_b``
        lets in ``V (p_b - p_a) / (n R T)``). Arrays broadcast; NaN gives NaN.

        References
        ----------
        Tondu 2014, Section 3 (the muscle's volume); the ideal gas law.
        """
        pn = self.pneumatics
        return (np.asarray(p, dtype=float) + pn.p_atm) * self.chamber_volume(x) / (R_AIR * pn.temperature)

    def pack(self) -> np.ndarray:
        """The parameter array of the compiled twin (layout :data:`TWIN_PARAMS`, SI units).

        A new array each call (a copy of one computed once per plant: the
        plant is frozen, and ``simulate`` packs it on every call).
        """
        cached = self.__dict__.get("_packed")
        if cached is None:
            cached = self._pack()
            object.__setattr__(self, "_packed", cached)
        return cached.copy()

    def _pack(self) -> np.ndarray:
        m, fr, pn, me = self.muscle, self.friction, self.pneumatics, self.mechanics
        p_ref = fr.p_ref_bar * BAR
        orf = pn.orifice
        return TWIN_PARAMS.pack(
            length=m.length,
            section=m.section,
            tl_a=m.a,
            tl_b=m.b,
            tl_k=m.k,
            mass=self.total_mass,
            weight=self.weight,
            load=self.weight,
            rs=fr.f_s / p_ref,
            rk=fr.f_k / p_ref,
            vk=fr.v_k,
            x_hi=self.x_max,
            p_atm=pn.p_atm,
            nrt=pn.polytropic_index * R_AIR * pn.temperature,
            n_poly=pn.polytropic_index,
            c_rho=orf.sonic_conductance * RHO_ANR,
            b_crit=orf.critical_ratio,
            r_lam=orf.laminar_ratio,
            v_dead=pn.dead_volume,
            v_muscle=m.section * m.length * m.b,
            cos2a0=math.cos(m.alpha0) ** 2,
            t_conv=pn.converter.time_constant,
            resolution=me.resolution,
            p_max=self.p_max,
            eps_max=m.eps_max,
            k_bladder=self.bladder_stiffness,
        )


    EXTERNAL_FORCE: ClassVar[bool] = True
    KERNELS: ClassVar[str] = "mckibben.sim._twin"
    """The compiled pieces of this plant (``advance``, ``measure``, ``start``), named for the engine."""

    def kernel_bindings(self) -> dict[str, str]:
        """Plug-ins of the twin's kernels: none (its sleeve friction is built in)."""
        return {}

    def initial_state(self, x0: float = 0.0) -> np.ndarray:
        """Plant state at rest at ``x0`` (m), vented (layout :data:`TWIN_STATE`); the kernel's ``start`` sets the mode."""
        return TWIN_STATE.pack(x=x0, v=0.0, p=0.0, pc=0.0, mode=0.0, s=0.0)

    def substeps(self, dt: float, extra_rate: float = 0.0) -> int:
        """RK4 substeps per output step ``dt`` (s), from :meth:`fastest_rate` (the controller's rate is not used:
        the twin's controller is always sampled)."""
        return max(1, int(math.ceil(dt * self.fastest_rate() / 0.5)))

    @property
    def default_period(self) -> float:
        """The rig's controller period, s: a continuous controller is sampled at it."""
        return self.mechanics.period

    def command_scale(self) -> float:
        """Physical value of the command u = 1: the converter's full scale, Pa."""
        return self.p_max

    def state_columns(self) -> dict[str, tuple[str, float]]:
        """Recorded plant states beyond x, v and mode: column name -> (state name, divisor to the column unit)."""
        return {"p_muscle_bar": ("p", BAR), "p_converter_bar": ("pc", BAR)}

    def fastest_rate(self) -> float:
        """A bound on the field's fastest rate, 1/s (sets the RK4 substeps)."""
        m, fr, pn = self.muscle, self.friction, self.pneumatics
        mass = self.total_mass
        stiff = m.section * self.p_max * 2.0 * m.a * m.k / m.length + self.bladder_stiffness
        scale = self.p_max / (fr.p_ref_bar * BAR)
        slope = scale * abs(fr.f_k - fr.f_s) / fr.v_k
        orf = pn.orifice
        b, rl = orf.critical_ratio, orf.laminar_ratio
        phi_l = math.sqrt(1.0 - ((rl - b) / (1.0 - b)) ** 2)
        v_min = pn.dead_volume + float(m.volume(0.0))
        dq = orf.sonic_conductance * RHO_ANR * phi_l / (1.0 - rl)
        pneu = pn.polytropic_index * R_AIR * pn.temperature * dq / v_min
        return math.sqrt(stiff / mass) + slope / mass + pneu + 1.0 / pn.converter.time_constant


TWIN_PARAMS = Layout(
    "length", "section", "tl_a", "tl_b", "tl_k", "mass", "weight", "load", "rs", "rk", "vk", "x_hi",
    "p_atm", "nrt", "n_poly", "c_rho", "b_crit", "r_lam", "v_dead", "v_muscle", "cos2a0", "t_conv",
    "resolution", "p_max", "eps_max", "k_bladder",
    units=("m", "m^2", "", "", "", "kg", "N", "N", "N/Pa", "N/Pa", "m/s", "m", "Pa", "J/kg", "", "kg/(s Pa)",
           "", "", "m^3", "m^3", "", "s", "m", "Pa", "", "N/m"),
)
"""Parameters of the compiled twin: the muscle (Tondu-Lopez), the moving mass and its weight, ``load`` (the
weight minus an external force, set per output step by the engine), the sleeve friction per pascal, the
stroke, the pneumatic chain (ISO 6358 orifice, volumes, converter lag) and the encoder."""
TWIN_STATE = Layout("x", "v", "p", "pc", "mode", "s", units=("m", "m/s", "Pa", "Pa", "", ""))
"""State of the compiled twin: contraction, speed, muscle and converter gauge pressures, mode, sliding sign."""
TwinPlant.PARAMS = TWIN_PARAMS
TwinPlant.STATE = TWIN_STATE
