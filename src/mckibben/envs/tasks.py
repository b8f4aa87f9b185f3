"""What an environment simulates: the plant, its randomisation, the action, the observation, the reward.

A task is built once from the environment's arguments (all validated here,
in SI except where named: pressures of actions in bar) and then serves every
episode of every row of a :class:`~mckibben.envs._core.Batch`:
:class:`MuscleTask` (one muscle lifting a load: the rig twin or the
phenomenological plant) and :class:`JointTask` (the antagonistic joint).

References
----------
Tondu 2014, Eq. (1)-(6) (the plants); Section 3.2 (the rig's pressure range and period).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._validate import validate_choice, validate_interval, validate_nonnegative, validate_positive
from ..errors import ParameterError
from ..models import BAR, Load, MusclePlant, load_joint_preset, load_preset
from ..models.presets import load_file
from ..models.friction import scale_forces
from ..models.joint_presets import load_joint_file

__all__ = ["MuscleTask", "JointTask", "RowDraw", "span"]

MAX_SPEED = {"m": 2.0, "rad": 30.0}
"""Bound of the velocity observation (the rig loop's plausible-speed limits), m/s or rad/s."""
MAX_RATE_BAR_PER_S = 20.0
"""The rig loop's default rate limit of a pressure command, bar/s."""


COMMON_DEFAULTS = dict(
    period=0.01, episode_s=10.0, target_hold_s=2.0, tracking_weight=1.0, effort_weight=0.01,
    termination_penalty=100.0, max_rate_bar_per_s=MAX_RATE_BAR_PER_S, friction_scale=1.0, geometry_spread=0.0,
    noise_position=0.0, noise_pressure_pa=0.0, latency_steps=0,
)
"""Defaults of the arguments both environments take (see :class:`~mckibben.envs.MuscleLiftEnv`)."""


@dataclass(frozen=True)
class RowDraw:
    """One episode's randomised row: its plant, latency (periods) and sensor noise (m or rad; Pa)."""

    plant: object
    latency: int
    noise_position: float
    noise_pressure: float


def span(name: str, value, lo: float, hi: float, unit: str) -> tuple[float, float]:
    """A fixed value or a ``(low, high)`` range, each in [lo, hi]: returns ``(low, high)``."""
    if isinstance(value, (tuple, list)) and len(value) == 2:
        a = validate_interval(f"{name}[0]", value[0], lo, hi, unit=unit)
        b = validate_interval(f"{name}[1]", value[1], lo, hi, unit=unit)
        if a > b:
            raise ParameterError(f"`{name}` must be (low, high) with low <= high; got {value!r}")
        return a, b
    if isinstance(value, (tuple, list)):
        raise ParameterError(f"`{name}` must be a number or a (low, high) pair; got {value!r}")
    v = validate_interval(name, value, lo, hi, unit=unit)
    return v, v


def _scaled_law(law, factor: float):
    """A friction law with its forces (fields ``f_*``, N) scaled by ``factor``."""
    try:
        return scale_forces(law, factor)
    except ParameterError as exc:
        raise ParameterError(str(exc).replace("`factor`", "`friction_scale`", 1)) from None


def _spread(obj, names, factors):
    """``obj`` with each field in ``names`` multiplied by its factor (``factors``: one per name)."""
    if all(f == 1.0 for f in factors):
        return obj
    return dataclasses.replace(obj, **{n: getattr(obj, n) * f for n, f in zip(names, factors)})


class _Task:
    """What both tasks share: timing, reward, randomisation ranges (validated)."""

    n_pressures = 1
    lower_stop_ends = False
    stop_tolerance = 1e-9

    def _common(self, *, load_kg, unit, **kwargs):
        unknown = sorted(set(kwargs) - set(COMMON_DEFAULTS))
        if unknown:
            allowed = ", ".join(sorted(set(COMMON_DEFAULTS) | set(self._OWN)))
            raise ParameterError(f"`{unknown[0]}` is not an argument of this environment; allowed: {allowed}")
        self._settings(load_kg=load_kg, unit=unit, **{**COMMON_DEFAULTS, **kwargs})

    def _settings(self, *, period, episode_s, target_hold_s, tracking_weight, effort_weight, termination_penalty,
                  max_rate_bar_per_s, load_kg, friction_scale, geometry_spread, noise_position, noise_pressure_pa,
                  latency_steps, unit):
        self.period = validate_interval("period", period, 1e-4, 1.0, unit="s")
        self.max_steps = max(1, int(round(validate_positive("episode_s", episode_s, "s") / self.period)))
        self.hold_steps = max(1, int(round(validate_positive("target_hold_s", target_hold_s, "s") / self.period)))
        self.n_targets = int(math.ceil(self.max_steps / self.hold_steps))
        self.tracking_weight = validate_nonnegative("tracking_weight", tracking_weight)
        self.effort_weight = validate_nonnegative("effort_weight", effort_weight)
        self.termination_penalty = validate_nonnegative("termination_penalty", termination_penalty)
        self.max_rate = BAR * validate_positive("max_rate_bar_per_s", max_rate_bar_per_s, "bar/s")
        self.load_span = span("load_kg", load_kg, 0.0, 500.0, "kg")
        self.friction_span = span("friction_scale", friction_scale, 0.0, 100.0, "")
        self.geometry_spread = validate_interval("geometry_spread", geometry_spread, 0.0, 0.5, unit="(relative)")
        self.noise_position = validate_nonnegative("noise_position", noise_position, unit)
        self.noise_pressure = validate_nonnegative("noise_pressure_pa", noise_pressure_pa, "Pa")
        lat = span("latency_steps", latency_steps, 0, 100, "control periods")
        if any(v != int(v) for v in lat):
            raise ParameterError(f"`latency_steps` must be whole numbers of periods; got {latency_steps!r}")
        self.latency_span = (int(lat[0]), int(lat[1]))
        self.max_latency = self.latency_span[1]

    def draw_targets(self, rng) -> np.ndarray:
        """The episode's targets, one per hold (m or rad): the fixed ones, or uniform in the target range."""
        draws = rng.uniform(self.target_range[0], self.target_range[1], self.n_targets)
        if self.fixed_targets is not None:
            return self.fixed_targets.copy()
        return draws

    def draw_row(self, rng) -> RowDraw:
        """One episode's plant and sensors, drawn in a fixed order: load, friction scale, two geometry factors,
        latency (the same numbers are drawn whether or not they vary, so the stream never depends on it)."""
        load = rng.uniform(*self.load_span)
        scale = rng.uniform(*self.friction_span)
        geometry = tuple(1.0 + self.geometry_spread * rng.uniform(-1.0, 1.0) for _ in range(2))
        lat = int(rng.integers(self.latency_span[0], self.latency_span[1] + 1))
        plant = self.nominal if not self.randomised else self.variant(load, scale, geometry)
        return RowDraw(plant, lat, self.noise_position, self.noise_pressure)

    @property
    def randomised(self) -> bool:
        """True if a row's plant differs from episode to episode (a load, friction or geometry range)."""
        return (self.load_span[0] != self.load_span[1] or self.friction_span[0] != self.friction_span[1]
                or self.geometry_spread > 0.0)

    def _targets(self, targets, target_range, default, unit):
        lo, hi = self.position_range
        if target_range is None:
            target_range = (lo + default[0] * (hi - lo), lo + default[1] * (hi - lo))
        self.target_range = span("target_range", tuple(target_range), lo, hi, f"{unit} (the range of motion)")
        self.fixed_targets = None
        if targets is not None:
            t = np.atleast_1d(np.asarray(targets, dtype=np.float64))
            if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or t.min() < lo or t.max() > hi:
                raise ParameterError(
                    f"`targets` must be finite positions in [{lo:g}, {hi:g}] {unit}; got {targets!r}")
            self.fixed_targets = np.resize(t, self.n_targets) if t.size < self.n_targets else t[: self.n_targets]

    def _bounds(self, unit: str, pressure_cols: list[str]):
        lo, hi = self.position_range
        hi += self.geometry_spread * (hi - lo)  # a row's geometry may widen its range of motion by as much
        margin = 0.005 if unit == "m" else 0.05
        bounds = {"x": (lo - margin, hi + margin), "v": (-MAX_SPEED[unit], MAX_SPEED[unit]), "x_ref": (lo, hi)}
        for name in pressure_cols:
            bounds[name] = (-BAR, self.p_max + BAR)
            bounds[name + "_cmd"] = (0.0, self.p_max)
        self.obs_low = np.array([bounds[n][0] for n in self.obs_names], dtype=np.float64)
        self.obs_high = np.array([bounds[n][1] for n in self.obs_names], dtype=np.float64)


class MuscleTask(_Task):
    """One muscle lifting a load: the rig twin (``plant="twin"``) or the phenomenological plant.

    See :class:`~mckibben.envs.MuscleLiftEnv` for the arguments.
    """

    pressure_names = ["p"]
    _OWN = ("plant", "preset", "file", "load_kg", "friction", "p_max_bar", "action", "max_increment_bar",
            "observation", "targets", "target_range")

    def __init__(self, *, plant="twin", preset=None, file=None, load_kg=None, friction=None,
                 p_max_bar=None, action="pressure", max_increment_bar=0.2, observation="full",
                 targets=None, target_range=None, **common) -> None:
        self.kind = validate_choice("plant", plant, ("twin", "phenomenological"))
        own = {"twin": ("preset", "file"), "phenomenological": ("friction", "p_max_bar")}[self.kind]
        given = {"preset": preset, "file": file, "friction": friction, "p_max_bar": p_max_bar}
        for name, value in given.items():
            if value is not None and name not in own:
                raise ParameterError(f"`{name}` does not apply to plant={self.kind!r} (its arguments: "
                                     f"{', '.join(own)}); got {value!r}")
        preset = "rayon" if preset is None else preset
        friction = "textile" if friction is None else friction
        p_max_bar = 5.0 if p_max_bar is None else p_max_bar
        self.action = validate_choice("action", action, ("pressure", "increment"))
        self.observation = validate_choice("observation", observation, ("full", "position"))
        self.max_increment = BAR * validate_positive("max_increment_bar", max_increment_bar, "bar")
        if self.kind == "twin":
            self.preset = load_file(file) if file is not None else load_preset(preset)
            self.p_max = self.preset.pneumatics.converter.p_max_bar * BAR
            load_kg = 5.0 if load_kg is None else load_kg
        else:
            self.p_max = BAR * validate_positive("p_max_bar", p_max_bar, "bar")
            self.phen = MusclePlant.from_ratios(friction=friction)
            load_kg = self.phen.load.mass if load_kg is None else load_kg
        self._common(load_kg=load_kg, unit="m", **common)
        self.nominal = self.variant(self.load_span[0], self.friction_span[0], (1.0, 1.0))
        self.p_scale = self.p_max  # the plant's u = 1: the converter's full scale, or P_max of the activation
        names = self.nominal.layouts()[1].names
        self.pressure_slots = (names.index("p"),) if "p" in names else (-1,)  # -1: the applied command
        self.rest_position = 0.0
        self.position_range = (0.0, float(self.nominal.x_max))
        self.position_scale = self.position_range[1]
        self._targets(targets, target_range, (0.1, 0.6), "m")
        self.obs_names = ["x", "v", "p", "x_ref", "p_cmd"] if self.observation == "full" else ["x", "v", "x_ref", "p_cmd"]
        self._bounds("m", self.pressure_names)
        self.action_dim = 1
        hi = self.max_increment / BAR if self.action == "increment" else self.p_max / BAR
        self.action_low = np.array([-hi if self.action == "increment" else 0.0])
        self.action_high = np.array([hi])

    def variant(self, load_kg: float, friction_scale: float, geometry: tuple[float, float]):
        """The plant with this load (kg), friction scale and geometry factors (radius and braid angle of the
        twin's muscle; ``F_max`` and ``x_max`` of the phenomenological one)."""
        if self.kind == "twin":
            pre = self.preset
            fr = pre.friction if friction_scale == 1.0 else dataclasses.replace(
                pre.friction, f_s=pre.friction.f_s * friction_scale, f_k=pre.friction.f_k * friction_scale)
            muscle = _spread(pre.muscle, ("radius", "braid_angle_deg"), geometry)
            return dataclasses.replace(pre.plant(load_kg), muscle=muscle, friction=fr)
        ph = self.phen
        muscle = _spread(ph.muscle, ("f_max", "x_max"), geometry)
        load = Load(mass=load_kg, mobile_mass=ph.load.mobile_mass, g=ph.load.g)
        return MusclePlant(muscle=muscle, load=load, damping=_scaled_law(ph.damping, friction_scale))

    def start(self, plant):
        """At rest at the rest stop, vented: (state, start pressure command [Pa])."""
        return plant.initial_state(0.0), np.zeros(1)

    def stops(self, plant):
        """The stops a run must not reach (m): the upper one ends an episode."""
        pp, names = plant.pack(), plant.layouts()[0]
        return 0.0, float(pp[names.index("x_hi" if self.kind == "twin" else "x_max")])

    def decode(self, actions, cmd):
        """Pressure commands (Pa) from the actions (bar: a pressure, or an increment on the last command)."""
        if self.action == "increment":
            return cmd + BAR * np.clip(actions, -self.max_increment / BAR, self.max_increment / BAR)
        return BAR * actions


class JointTask(_Task):
    """The antagonistic joint (see :class:`~mckibben.envs.AntagonisticJointEnv` for the arguments)."""

    n_pressures = 2
    lower_stop_ends = True
    pressure_names = ["p1", "p2"]
    _OWN = ("preset", "file", "p0_bar", "pressure", "load_kg", "action", "observation", "targets", "target_range")

    def __init__(self, *, preset="laas-elbow", file=None, p0_bar=None, pressure=None, load_kg=None,
                 action="pressures", observation="full", targets=None, target_range=None, **common) -> None:
        self.action = validate_choice("action", action, ("pressures", "cocontraction"))
        self.observation = validate_choice("observation", observation, ("full", "position"))
        self.preset = load_joint_file(file) if file is not None else load_joint_preset(preset)
        self._p0_bar, self._pressure = p0_bar, pressure
        base = self.preset.plant(p0_bar=p0_bar, pressure=pressure)
        self.p_max = base.p_max
        self._common(load_kg=base.joint.load_mass if load_kg is None else load_kg, unit="rad", **common)
        self.nominal = self.variant(self.load_span[0], self.friction_span[0], (1.0, 1.0))
        self.p_scale = 1.0  # (the joint takes its pressures as they are)
        names = self.nominal.layouts()[1].names
        self.pressure_slots = (names.index("p1"), names.index("p2"))
        self.rest_position = float(self.nominal.rest_position)
        self.position_range = tuple(float(v) for v in self.nominal.joint.theta_range)
        self.position_scale = 1.0
        self._targets(targets, target_range, (0.1, 0.45), "rad")
        self.obs_names = (["x", "v", "p1", "p2", "x_ref", "p1_cmd", "p2_cmd"] if self.observation == "full"
                          else ["x", "v", "x_ref", "p1_cmd", "p2_cmd"])
        self._bounds("rad", self.pressure_names)
        self.action_dim = 2
        pm = self.p_max / BAR
        self.action_low = np.array([0.0, 0.0] if self.action == "pressures" else [-pm, 0.0])
        self.action_high = np.array([pm, pm])

    def variant(self, load_kg: float, friction_scale: float, geometry: tuple[float, float]):
        """The joint with this load (kg), friction scale and geometry factors of its muscles (radius and braid
        angle of a Tondu-Lopez muscle; ``F_max`` and ``x_max`` of a phenomenological one)."""
        plant = self.preset.plant(p0_bar=self._p0_bar, load_kg=load_kg, pressure=self._pressure)
        joint = plant.joint
        names = ("radius", "braid_angle_deg") if hasattr(joint.muscle, "radius") else ("f_max", "x_max")
        joint = dataclasses.replace(joint, muscle=_spread(joint.muscle, names, geometry))
        return dataclasses.replace(plant, joint=joint, friction=_scaled_law(plant.friction, friction_scale))

    def start(self, plant):
        """At rest at the equal-pressure equilibrium, both muscles at ``P0``: (state, commands [Pa])."""
        state, u = plant.equilibrium_start(plant.rest_position)
        return state, np.array(plant.pressures(u), dtype=np.float64)

    def stops(self, plant):
        """The joint's stops, rad: reaching either ends an episode."""
        return tuple(float(v) for v in plant.joint.theta_range)

    def decode(self, actions, cmd):
        """Pressure commands (Pa): (P1, P2) in bar, or (dP, P0) in bar with P1 = P0 + dP, P2 = P0 - dP."""
        if self.action == "cocontraction":
            dp, p0 = actions[:, 0], actions[:, 1]
            return BAR * np.stack([p0 + dp, p0 - dp], axis=1)
        return BAR * actions
