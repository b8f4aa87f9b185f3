"""The sensor chain of a simulated loop: noise and resolution of the position reading, loop dead time.

A :class:`Sensor` describes what stands between the plant and a sampled
controller in the engine's one driver (:func:`mckibben.sim.simulate`,
:func:`mckibben.sim.simulate_batch`): at each sampling instant the
controller reads the position with Gaussian noise (a counter-based draw, a
pure function of the sensor's ``seed`` and the output step, so a run is
reproducible and independent of the other runs of a batch), rounded to the
sensor's resolution; the command it computes reaches the plant ``delay``
seconds later (a dead time of whole output steps). All zeros is the ideal
loop of Tondu 2014, Eq. (7).

References
----------
Tondu 2014, Eq. (7) (the loop); Section 3.2 (the rig's encoder).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import validate_finite, validate_nonnegative, validate_positive
from ..errors import ParameterError
from ..layout import Layout

__all__ = ["Sensor", "SENSOR"]

SENSOR = Layout("noise", "quantum", "delay_steps", "key", units=("m", "m", "", ""))
"""A packed sensor (:meth:`Sensor.pack`): noise standard deviation (m, rad on a joint), resolution (m, rad;
0: none), dead time in output steps, and the key of the counter-based noise (an integer below 2**53)."""
S_NOISE, S_QUANTUM, S_DELAY_STEPS, S_KEY = SENSOR.indices

_MAX_SEED = 2**53
_DELAY_TOL = 1e-9


@dataclass(frozen=True)
class Sensor:
    """The sensor chain of a sampled loop: noisy, quantised position reading and a dead time.

    Parameters
    ----------
    noise : float
        Standard deviation of the Gaussian noise on the position reading, m
        (rad on a joint), >= 0. Drawn at each sampling instant ``k`` (output
        step) as ``noise * gaussian(seed, k)``.
    quantum : float
        Resolution of the reading, m (rad), >= 0: the noisy reading is
        rounded to the nearest multiple (``quantum * floor(x / quantum + 0.5)``);
        0: none. On a twin it comes on top of the plant's own encoder.
    delay : float
        Dead time from the controller's command to the plant, s, >= 0; a
        whole number of output steps ``dt`` (checked by :meth:`pack`).
        Before ``t = delay`` the plant gets the first command (the loop is
        taken to have held the start before t = 0).
    seed : int
        Key of the counter-based noise, an integer in [0, 2**53): the same
        seed gives the same draws.

    References
    ----------
    Tondu 2014, Eq. (7).
    """

    noise: float = 0.0
    quantum: float = 0.0
    delay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", validate_nonnegative("noise", self.noise, "m"))
        object.__setattr__(self, "quantum", validate_nonnegative("quantum", self.quantum, "m"))
        object.__setattr__(self, "delay", validate_nonnegative("delay", self.delay, "s"))
        seed = self.seed
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < _MAX_SEED:
            raise ParameterError(f"`seed` must be an integer in [0, 2**53); got {seed!r}")
        object.__setattr__(self, "seed", int(seed))

    @property
    def idle(self) -> bool:
        """True if the sensor changes nothing (no noise, no resolution, no dead time)."""
        return self.noise == 0.0 and self.quantum == 0.0 and self.delay == 0.0

    def delay_steps(self, dt: float) -> int:
        """The dead time in output steps of ``dt`` (s); refuses a delay that is not a whole number of them."""
        dt = validate_positive("dt", dt, "s")
        ratio = self.delay / dt
        steps = int(round(ratio))
        if abs(ratio - steps) > _DELAY_TOL * max(1.0, ratio):
            raise ParameterError(
                f"`delay` must be a whole number of output steps dt = {dt:g} s; got {self.delay:g} s"
            )
        return steps

    def pack(self, dt: float) -> np.ndarray:
        """The sensor as a float array of layout :data:`SENSOR` for output steps of ``dt`` (s)."""
        validate_finite("dt", dt)
        return SENSOR.pack(noise=self.noise, quantum=self.quantum, delay_steps=float(self.delay_steps(dt)),
                           key=float(self.seed))


def pack_sensor(sensor, dt: float, name: str = "sensor") -> np.ndarray:
    """``sensor.pack(dt)``, or zeros (the ideal loop) for None; refuses anything else, naming ``name``."""
    if sensor is None:
        return np.zeros(SENSOR.size)
    if not isinstance(sensor, Sensor):
        raise ParameterError(f"`{name}` must be a mckibben.sim.Sensor or None; got {type(sensor).__name__}")
    return sensor.pack(dt)
