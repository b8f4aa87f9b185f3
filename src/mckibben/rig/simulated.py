"""The twin as a rig: stepped in real time (or on a given clock), in process.

:class:`TwinStepper` advances the twin's compiled plant by arbitrary time
increments under a held converter command; :class:`SimulatedRig` wraps it
behind the :class:`~mckibben.rig.base.Rig` interface, advancing to the
current time on every read, and the Modbus server serves the same stepper.

For the antagonistic joint, :class:`JointStepper` advances a
:class:`~mckibben.models.joint_plant.JointPlant` under two held pressure
commands (Pa) with its compiled ``advance_pressures`` piece (the one the
engine's ``advance`` calls after splitting its command), and
:class:`SimulatedJointRig` puts it behind :class:`~mckibben.rig.base.JointRig`.
:func:`joint_plant` builds the joint of a preset.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Callable

import numpy as np

from ..errors import ParameterError
from ..models.joint_plant import JOINT_PARAMS, JOINT_STATE, JointPlant
from ..models.joint_presets import JOINT_PRESET_NAMES, load_joint_preset
from ..models.mckibben import BAR
from ..models.rig import TwinPlant
from ..sim.counters import COUNTERS
from ..sim.kernels import plant_kernels
from ..sim.stepper import PlantStepper
from .base import JointReading, JointRig, Reading, Rig, RigError
from .regmap import RegisterMap

__all__ = ["TwinStepper", "SimulatedRig", "JointStepper", "SimulatedJointRig", "joint_plant", "JOINT_PRESETS"]

JOINT_PRESETS = JOINT_PRESET_NAMES
"""Joint presets the simulated joint rigs serve: every shipped one."""
_TAU_EXT = JOINT_PARAMS.index("tau_ext")
_S_T = JOINT_STATE.index("t")
_S_X = JOINT_STATE.index("x")
_VENTED = ("p1", "p2", "pc1", "pc2")


class TwinStepper(PlantStepper):
    """Steps a :class:`~mckibben.models.rig.TwinPlant` by wall-clock increments.

    The converter set pressure (Pa) is held between calls to :meth:`command`
    (the engine's :class:`~mckibben.sim.stepper.PlantStepper` with the
    command in pascals).
    """

    def __init__(self, plant: TwinPlant) -> None:
        super().__init__(plant)
        self._p_max = plant.p_max

    def command(self, pressure_pa: float) -> None:
        """Set the converter's set pressure, Pa (clamped to [0, p_max])."""
        super().command(min(max(float(pressure_pa), 0.0), self._p_max) / self._p_max)

    @property
    def pcmd(self) -> float:
        """The converter's held set pressure, Pa."""
        return self.u * self._p_max

    @property
    def pressure(self) -> float:
        """Muscle gauge pressure, Pa."""
        return self.state("p")


class SimulatedRig(Rig):
    """The twin behind the Rig interface, in this process.

    It behaves as the served rig does towards its one client: a watchdog,
    armed by the first :meth:`feed`, vents the converter when it is not fed
    for :attr:`watchdog_s` (0.3 s, the preset map's); each reading carries
    the command the converter holds (``command_bar``).

    Parameters
    ----------
    plant : TwinPlant
    clock : callable, optional
        Returns the time in s (default ``time.monotonic``); the twin is
        advanced to it on every read.
    quantise : bool
        Report the position in encoder counts of the plant's rig.
    """

    def __init__(self, plant: TwinPlant, *, clock: Callable[[], float] = time.monotonic, quantise: bool = True) -> None:
        super().__init__()
        self.plant = plant
        self.p_max_bar = plant.p_max / BAR
        self.stroke_m = (0.0, plant.x_max)
        self._clock = clock
        self._quantum = plant.mechanics.resolution if quantise else 0.0
        self._lock = threading.Lock()
        self.stepper: TwinStepper | None = None
        self._t_last = 0.0
        self._seq = 0
        self.watchdog_s = RegisterMap.wd_timeout_ms / 1000.0  # the preset map's watchdog, s
        self._fed: float | None = None

    def _open(self) -> None:
        self.stepper = TwinStepper(self.plant)
        self._t_last = self._clock()
        self._fed = None

    def _close(self) -> None:
        pass

    def _sync(self) -> float:
        now = self._clock()
        with self._lock:
            trip = None if self._fed is None else self._fed + self.watchdog_s
            if trip is not None and trip < now:
                self.stepper.advance(max(0.0, trip - self._t_last))  # held up to the trip, vented after it
                self.stepper.command(0.0)
                self._t_last = max(self._t_last, trip)
                self._fed = None
            self.stepper.advance(max(0.0, now - self._t_last))
            self._t_last = now
        return now

    def feed(self) -> None:
        """Feed (and arm) the emulated watchdog."""
        if not self.is_open:
            raise RigError("SimulatedRig is not open: call open() (or use `with`) before feed()")
        self._sync()
        self._fed = self._clock()

    def _read(self) -> Reading:
        now = self._sync()
        x = self.stepper.position
        if self._quantum > 0:
            x = self._quantum * math.floor(x / self._quantum + 0.5)
        self._seq += 1
        return Reading(t=now, position_m=x, pressure_bar=self.stepper.pressure / BAR, sequence=self._seq,
                       command_bar=self.stepper.pcmd / BAR)

    def _write(self, pressure_bar: float) -> None:
        self._sync()
        self.stepper.command(pressure_bar * BAR)


def joint_plant(preset: str = "laas-elbow", *, p0_bar: float | None = None, load_kg: float = 0.0) -> JointPlant:
    """The twin of a shipped joint preset (two pneumatic chains), co-contraction ``p0_bar`` (bar), ``load_kg`` (kg).

    The one place the rig layer builds its joint: the shipped preset
    itself, ``mckibben.models.joint_presets.load_joint_preset(preset)
    .plant(p0_bar, load_kg, pressure="twin")``, so that what the simulated
    rigs serve under a preset's name is that preset (its geometry, gravity,
    stops, threshold, friction and pneumatic chain; for ``laas-elbow`` the
    logs' own angles and recorded pressures).

    Parameters
    ----------
    preset : str
        One of :data:`JOINT_PRESETS`.
    p0_bar : float or None
        Co-contraction pressure ``P0``, bar gauge (None: the preset's).
    load_kg : float
        A load at the preset's load arm, kg (>= 0).

    References
    ----------
    Tondu 2014, Section 4; the preset files (``models/presets/joints/NAME.toml``) cite their sources.
    """
    if preset not in JOINT_PRESETS:
        raise ParameterError(f"`preset` must be one of {', '.join(JOINT_PRESETS)} for a joint; got {preset!r}")
    return load_joint_preset(preset).plant(p0_bar=p0_bar, load_kg=load_kg, pressure="twin")


class JointStepper:
    """Steps a :class:`~mckibben.models.joint_plant.JointPlant` under two held pressure commands (Pa).

    It starts at rest at ``theta0`` (rad) with both muscles vented: by
    default where a joint rig is before its first command, at its vented
    rest (:meth:`~mckibben.models.joint.AntagonisticJoint.equilibrium` at
    0 bar: hanging at ``theta_g``, or on the stop gravity pushes it onto).

    Parameters
    ----------
    plant : JointPlant
    theta0 : float or None
        Start angle, rad (None: the vented rest).
    max_step : float
        Longest single call of the compiled piece, s.

    References
    ----------
    Tondu 2014, Section 4.
    """

    def __init__(self, plant: JointPlant, *, theta0: float | None = None, max_step: float = 0.01) -> None:
        if not isinstance(plant, JointPlant):
            raise ParameterError(f"`plant` must be a JointPlant; got {type(plant).__name__}")
        self.plant = plant
        if theta0 is None:
            theta0 = plant.joint.equilibrium(0.0, 0.0)
        self._kern = plant_kernels(plant)
        self.layout = plant.layouts()[1]
        self.pp = plant.pack()
        self.ps = plant.initial_state(theta0)
        for name in _VENTED:
            self.ps[self.layout.index(name)] = 0.0
        self._kern.start(self.pp, self.ps)
        self.cnt = np.zeros(COUNTERS.size, dtype=np.int64)
        self.hsub = 0.5 / plant.fastest_rate()
        self.max_step = float(max_step)
        self._p_max = plant.p_max
        self.p_cmd = (0.0, 0.0)
        self.diverged = False

    def command(self, p1_pa: float, p2_pa: float) -> None:
        """Hold the converters' set pressures, Pa (each clamped to [0, p_max])."""
        self.p_cmd = tuple(min(max(float(p), 0.0), self._p_max) for p in (p1_pa, p2_pa))

    def set_external_torque(self, torque_nm: float) -> None:
        """An external torque on the link, N m (positive raising the angle)."""
        self.pp[_TAU_EXT] = float(torque_nm)

    def advance(self, dt: float) -> None:
        """Advance by ``dt`` s (in calls of at most ``max_step``)."""
        m1, m2 = self.p_cmd
        while dt > 1e-12 and not self.diverged:
            h = min(dt, self.max_step)
            ok = self._kern.advance_pressures(self.pp, self.ps, m1, m2, h, min(self.hsub, h), self.cnt)
            self.ps[_S_T] += h
            self.diverged = not ok
            dt -= h

    def state(self, name: str) -> float:
        """One state by its layout name (``"x"`` in rad, ``"p1"``, ``"p2"`` in Pa, ...)."""
        return float(self.ps[self.layout.index(name)])

    @property
    def t(self) -> float:
        """Time stepped so far, s."""
        return float(self.ps[_S_T])

    @property
    def angle(self) -> float:
        """Joint angle, rad."""
        return float(self.ps[_S_X])

    @property
    def pressures(self) -> tuple[float, float]:
        """Muscle gauge pressures, Pa."""
        return self.state("p1"), self.state("p2")


class SimulatedJointRig(JointRig):
    """The joint twin behind the JointRig interface, in this process.

    As :class:`SimulatedRig`: a watchdog armed by the first :meth:`feed`
    (0.3 s) puts both outputs in the safe state when it is not fed; each
    reading carries the two outputs held.

    Parameters
    ----------
    plant : JointPlant
    clock : callable, optional
        Returns the time in s (default ``time.monotonic``).
    quantise : bool
        Report the angle in counts of the joint map's encoder (20000 counts/rev).
    safe_state : {"vent", "hold-p0"}
        The safe state (see :data:`~mckibben.rig.base.SAFE_STATES`).
    p0_bar : float or None
        P0 held by ``"hold-p0"``, bar (None: the plant's P0 at t = 0).
    """

    def __init__(self, plant: JointPlant, *, clock: Callable[[], float] = time.monotonic, quantise: bool = True,
                 safe_state: str = "vent", p0_bar: float | None = None) -> None:
        super().__init__()
        if not isinstance(plant, JointPlant):
            raise ParameterError(f"`plant` must be a JointPlant; got {type(plant).__name__}")
        self.plant = plant
        self.p_max_bar = plant.p_max / BAR
        self.angle_range_rad = tuple(plant.joint.theta_range)
        self._set_safe_state(safe_state, float(plant.p0_at(0.0)) / BAR if p0_bar is None else p0_bar)
        self._clock = clock
        self._quantum = 2.0 * math.pi / 20000 if quantise else 0.0
        self._lock = threading.Lock()
        self.stepper: JointStepper | None = None
        self._t_last = 0.0
        self._seq = 0
        self.watchdog_s = RegisterMap.wd_timeout_ms / 1000.0
        self._fed: float | None = None

    def _open(self) -> None:
        self.stepper = JointStepper(self.plant)
        self._t_last = self._clock()
        self._fed = None

    def _close(self) -> None:
        pass

    def _sync(self) -> float:
        now = self._clock()
        with self._lock:
            trip = None if self._fed is None else self._fed + self.watchdog_s
            if trip is not None and trip < now:
                self.stepper.advance(max(0.0, trip - self._t_last))
                self.stepper.command(*(p * BAR for p in self.safe_outputs()))
                self._t_last = max(self._t_last, trip)
                self._fed = None
            self.stepper.advance(max(0.0, now - self._t_last))
            self._t_last = now
        return now

    def feed(self) -> None:
        """Feed (and arm) the emulated watchdog."""
        self._require_open("feed")
        self._sync()
        self._fed = self._clock()

    def _read(self) -> JointReading:
        now = self._sync()
        th = self.stepper.angle
        if self._quantum > 0:
            th = self._quantum * math.floor(th / self._quantum + 0.5)
        self._seq += 1
        p1, p2 = self.stepper.pressures
        c1, c2 = self.stepper.p_cmd
        return JointReading(t=now, angle_rad=th, p1_bar=p1 / BAR, p2_bar=p2 / BAR, sequence=self._seq,
                            command_bar=(c1 / BAR, c2 / BAR))

    def _write(self, p1_bar: float, p2_bar: float) -> None:
        self._sync()
        self.stepper.command(p1_bar * BAR, p2_bar * BAR)
