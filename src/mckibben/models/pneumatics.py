"""The pneumatic chain of the rig: I/P converter, orifice, and the muscle chamber.

Model (documented choice):

* **I/P converter** (Samson, Section 3.2): a current of 2-20 mA maps
  linearly to a set pressure of 0-5 bar (gauge); the converter's output
  pressure follows the set pressure as a first-order lag of time constant
  ``time_constant``. A current at or below 2 mA (a zero or negative
  command) sets 0 bar: the muscle exhausts, the actuator is single effect.
* **Orifice** between the converter's output and the muscle, ISO 6358:
  mass flow ``q = C rho0 p_up phi(p_down / p_up)`` with sonic conductance
  ``C`` and critical pressure ratio ``b``; ``phi = 1`` when choked
  (ratio <= b), ``sqrt(1 - ((r - b)/(1 - b))^2)`` above, and linear to 0 over
  the last ``1 - laminar_ratio`` (ISO 6358-3's laminar correction, which
  also keeps the flow Lipschitz at equilibrium). Flow goes either way: the
  converter relieves the muscle when its output is below the muscle's.
* **Chamber**: polytropic, ``dp/dt = n (R T q - p_abs dV/dt) / V`` with the
  muscle's varying volume ``V(eps)`` plus a dead volume (tubing, fittings).

All pressures are gauge Pa unless named ``_abs`` or ``_bar``.

References
----------
Tondu 2014, Section 3.2 and Fig. 5b; ISO 6358-1:2013; Tondu & Lopez 2000.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import validate_interval, validate_positive
from ..errors import ParameterError
from .mckibben import BAR

__all__ = ["IPConverter", "Orifice", "PneumaticChain", "R_AIR", "RHO_ANR", "P_ATM"]

R_AIR = 287.05
"""Specific gas constant of air, J/(kg K)."""
RHO_ANR = 1.185
"""Air density at ISO 8778 reference conditions (20 C, 100 kPa), kg/m^3."""
P_ATM = 101_325.0
"""Atmospheric pressure, Pa."""


@dataclass(frozen=True)
class IPConverter:
    """Current-to-pressure converter: ``i_min..i_max`` mA -> ``0..p_max_bar`` bar, with a lag.

    Parameters
    ----------
    i_min_mA, i_max_mA : float
        Current range, mA (2 and 20 in the paper).
    p_max_bar : float
        Pressure at ``i_max_mA``, bar (5 in the paper).
    time_constant : float
        First-order lag of the output pressure, s (> 0).
    """

    i_min_mA: float = 2.0
    i_max_mA: float = 20.0
    p_max_bar: float = 5.0
    time_constant: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "i_min_mA", validate_interval("i_min_mA", self.i_min_mA, 0.0, 1e3, unit="mA"))
        object.__setattr__(self, "i_max_mA", validate_positive("i_max_mA", self.i_max_mA, "mA"))
        if self.i_max_mA <= self.i_min_mA:
            raise ParameterError(
                f"`i_max_mA` must be > i_min_mA = {self.i_min_mA:g} mA; got {self.i_max_mA:g}"
            )
        object.__setattr__(self, "p_max_bar", validate_positive("p_max_bar", self.p_max_bar, "bar"))
        object.__setattr__(self, "time_constant", validate_positive("time_constant", self.time_constant, "s"))

    @property
    def p_max(self) -> float:
        """Full-scale pressure, Pa (gauge)."""
        return self.p_max_bar * BAR

    def current_for_pressure(self, pressure):
        """Current, mA, that sets gauge ``pressure`` (Pa), clipped to the range."""
        frac = np.clip(np.asarray(pressure, dtype=float) / self.p_max, 0.0, 1.0)
        return self.i_min_mA + frac * (self.i_max_mA - self.i_min_mA)

    def pressure_for_current(self, current_mA):
        """Set pressure, Pa (gauge), for a current in mA; 0 at or below ``i_min_mA``."""
        frac = (np.asarray(current_mA, dtype=float) - self.i_min_mA) / (self.i_max_mA - self.i_min_mA)
        return np.clip(frac, 0.0, 1.0) * self.p_max


@dataclass(frozen=True)
class Orifice:
    """ISO 6358 flow restriction.

    Parameters
    ----------
    sonic_conductance : float
        ``C``, m^3/(s Pa) (ANR volume flow per upstream absolute pressure when choked).
    critical_ratio : float
        ``b``, in [0, 1).
    laminar_ratio : float
        Pressure ratio above which the flow is taken linear in ``1 - r``, in (b, 1).
    """

    sonic_conductance: float = 7.5e-10
    critical_ratio: float = 0.3
    laminar_ratio: float = 0.999

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "sonic_conductance", validate_positive("sonic_conductance", self.sonic_conductance, "m^3/(s Pa)")
        )
        object.__setattr__(
            self, "critical_ratio", validate_interval("critical_ratio", self.critical_ratio, 0.0, 1.0, open_hi=True)
        )
        object.__setattr__(
            self,
            "laminar_ratio",
            validate_interval("laminar_ratio", self.laminar_ratio, self.critical_ratio, 1.0, open_lo=True, open_hi=True),
        )

    def flow_function(self, ratio):
        """``phi(r)`` for a downstream/upstream absolute pressure ratio in [0, 1]."""
        r = np.clip(np.asarray(ratio, dtype=float), 0.0, 1.0)
        b, rl = self.critical_ratio, self.laminar_ratio
        sub = np.sqrt(np.maximum(0.0, 1.0 - ((np.minimum(r, rl) - b) / (1.0 - b)) ** 2))
        phi_l = math.sqrt(1.0 - ((rl - b) / (1.0 - b)) ** 2)
        return np.where(r <= b, 1.0, np.where(r < rl, sub, phi_l * (1.0 - r) / (1.0 - rl)))

    def mass_flow(self, p_up_abs, p_down_abs):
        """Mass flow, kg/s, from ``p_up_abs`` to ``p_down_abs`` (Pa absolute); negative if reversed."""
        up = np.asarray(p_up_abs, dtype=float)
        dn = np.asarray(p_down_abs, dtype=float)
        hi, lo = np.maximum(up, dn), np.minimum(up, dn)
        q = self.sonic_conductance * RHO_ANR * hi * self.flow_function(lo / hi)
        return np.where(up >= dn, q, -q)


@dataclass(frozen=True)
class PneumaticChain:
    """Converter, orifice and chamber thermodynamics feeding one muscle.

    Parameters
    ----------
    converter : IPConverter
    orifice : Orifice
    polytropic_index : float
        ``n`` in [1, 1.4] (1 isothermal, 1.4 adiabatic).
    temperature : float
        Air temperature, K.
    dead_volume : float
        Tubing and fitting volume added to the muscle's, m^3 (>= 0).
    p_atm : float
        Atmospheric pressure, Pa.
    """

    converter: IPConverter = IPConverter()
    orifice: Orifice = Orifice()
    polytropic_index: float = 1.2
    temperature: float = 293.15
    dead_volume: float = 5.0e-6
    p_atm: float = P_ATM

    def __post_init__(self) -> None:
        if not isinstance(self.converter, IPConverter):
            raise ParameterError(f"`converter` must be an IPConverter; got {type(self.converter).__name__}")
        if not isinstance(self.orifice, Orifice):
            raise ParameterError(f"`orifice` must be an Orifice; got {type(self.orifice).__name__}")
        object.__setattr__(
            self, "polytropic_index", validate_interval("polytropic_index", self.polytropic_index, 1.0, 1.4)
        )
        object.__setattr__(self, "temperature", validate_positive("temperature", self.temperature, "K"))
        object.__setattr__(
            self, "dead_volume", validate_interval("dead_volume", self.dead_volume, 0.0, 1.0, unit="m^3")
        )
        object.__setattr__(self, "p_atm", validate_positive("p_atm", self.p_atm, "Pa"))

    def pressure_rate(self, p, p_supply, volume, volume_rate):
        """``dp/dt``, Pa/s, of the chamber at gauge ``p`` fed from gauge ``p_supply``.

        ``volume`` (m^3) includes the dead volume; ``volume_rate`` in m^3/s.
        """
        q = self.orifice.mass_flow(p_supply + self.p_atm, p + self.p_atm)
        n = self.polytropic_index
        return n * (R_AIR * self.temperature * q - (p + self.p_atm) * volume_rate) / volume
