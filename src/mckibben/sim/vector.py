"""Many copies of one plant, each with its own parameters and state, advanced in one compiled call.

:class:`VectorPlant` is the vector form of :class:`~mckibben.sim.PlantStepper`:
row ``i`` of its parameter and state arrays is one copy of the plant (a
copy may have its own load, friction or geometry, as long as it runs on the
same compiled pieces), and :meth:`VectorPlant.step` advances every row by
one interval under its own held command in one call of the plant's own
compiled ``advance`` (or, on the joint, ``advance_pressures``). Rows never
interact: a row's trajectory is the same whether it is stepped alone or
with 4095 others, on one thread or two. The learning environments
(:mod:`mckibben.envs`) run on it.

References
----------
Tondu 2014, Eq. (3)-(6).
"""

from __future__ import annotations

import numpy as np

from .._validate import validate_positive
from ..errors import ParameterError
from ._chain import CHAIN, MEASURED, NOISE, ROW_INTS, gaussian_many
from ._specialise import specialise
from .counters import COUNTERS
from .kernels import plant_kernels

__all__ = ["VectorPlant", "Chain", "PARALLEL_MIN_ROWS", "CHAIN", "MEASURED", "NOISE", "ROW_INTS", "normal_draws"]

PARALLEL_MIN_ROWS = 256
"""From this many rows on, :meth:`VectorPlant.step` shares the rows among numba's threads (below it, waking the threads costs more than it saves)."""

_TEMPLATES = {0: "mckibben.sim._vector", 2: "mckibben.sim._vector_pressures"}


def normal_draws(keys, counters, channel: int) -> np.ndarray:
    """Standard normal numbers, a pure function of each (uint64 key, step counter) pair and ``channel``.

    The chain's sensor noise (splitmix64 then Box-Muller): the same key,
    counter and channel give the same number whatever else is drawn with it.
    """
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    counters = np.ascontiguousarray(np.broadcast_to(counters, keys.shape), dtype=np.int64)
    out = np.empty(keys.shape[0])
    gaussian_many(keys, counters, int(channel), out)
    return out


class Chain:
    """The actuator and sensor chain of ``n`` rows: rate limit, clamp, delay, noisy sensors.

    Parameters
    ----------
    n : int
        Rows.
    n_commands : int
        Pressure commands per row (1, or 2 on the joint).
    max_latency : int
        Longest command delay a row may have, periods.
    dt : float
        The period, s.
    max_rate : float
        Rate limit of a command, Pa/s.
    p_max : float
        Clamp of a command, Pa.
    p_scale : float
        Pressure of the plant's command ``u = 1``, Pa (one-command plants).
    slots : tuple of int
        State slots of the measured pressures (-1: the applied command).

    Attributes
    ----------
    cmd : ndarray, shape (n, n_commands)
        Each row's last issued command, Pa.
    queue : ndarray, shape (n, max_latency + 1, n_commands)
        The ring of each row's past commands, Pa (the delay reads it ``latency`` slots back).
    ints : ndarray of int64, shape (n, 2)
        Layout :data:`ROW_INTS`: the step counter and the delay (periods).
    keys : ndarray of uint64, shape (n,)
        Each row's noise key.
    noise : ndarray, shape (n, 2)
        Layout :data:`NOISE`: standard deviations of the position (m, or rad) and pressure (Pa) noise.
    meas : ndarray, shape (n, 4)
        Layout :data:`MEASURED`: the readings.
    settings : ndarray
        Layout :data:`CHAIN`: the period, rate step, clamp, command scale and pressure slots.
    """

    def __init__(self, n: int, n_commands: int, max_latency: int, *, dt: float, max_rate: float, p_max: float,
                 p_scale: float, slots: tuple[int, ...]) -> None:
        self.cmd = np.zeros((n, n_commands))
        self.queue = np.zeros((n, int(max_latency) + 1, n_commands))
        self.ints = np.zeros((n, ROW_INTS.size), dtype=np.int64)
        self.keys = np.zeros(n, dtype=np.uint64)
        self.noise = np.zeros((n, NOISE.size))
        self.meas = np.zeros((n, MEASURED.size))
        slots = tuple(slots) + (-1,) * (2 - len(slots))
        self.settings = CHAIN.pack(dt=dt, rate_step=max_rate * dt, p_max=p_max, p_scale=p_scale,
                                   slot1=float(slots[0]), slot2=float(slots[1]))

    def reset_row(self, i: int, cmd0, *, latency: int, key: int, noise_position: float,
                  noise_pressure: float) -> None:
        """Row ``i`` at the start of an episode: every slot of its delay ring holds ``cmd0`` (Pa)."""
        self.cmd[i] = cmd0
        self.queue[i] = cmd0
        self.ints[i] = ROW_INTS.pack(k=0, latency=latency)
        self.keys[i] = np.uint64(key)
        self.noise[i] = NOISE.pack(position=noise_position, pressure=noise_pressure)


class VectorPlant:
    """``n`` copies of ``plant``, stepped together.

    Parameters
    ----------
    plant : Plant
        The nominal plant; every row starts as a copy of it, at rest at ``x0``.
    n : int
        Number of rows (>= 1).
    x0 : float
        Start position of every row, m (rad on a joint).

    Notes
    -----
    The command of a row is the plant's ``u`` in [0, 1] (one column), or,
    on a plant with ``PRESSURE_COMMANDS = 2`` (the joint), its two
    pressure commands in Pa (two columns; the joint's ``P0`` schedule
    and its clock ``t`` play no part then, and ``t`` stays where it was, as
    under the simulated joint rig's stepper). Each row takes RK4
    substeps of at most ``0.5 / fastest_rate()`` of its own plant (s).
    """

    def __init__(self, plant, n: int, *, x0: float = 0.0) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ParameterError(f"`n` must be a whole number >= 1; got {n!r}")
        self.plant = plant
        self.n = int(n)
        self.n_commands = plant.PRESSURE_COMMANDS or 1
        kern = plant_kernels(plant).__name__
        piece = "advance_pressures" if plant.PRESSURE_COMMANDS else "advance"
        if plant.PRESSURE_COMMANDS not in _TEMPLATES:
            raise ParameterError(f"`plant.PRESSURE_COMMANDS` must be one of 0, 2; got {plant.PRESSURE_COMMANDS!r}")
        self._kern_name = kern
        self._k = specialise(_TEMPLATES[plant.PRESSURE_COMMANDS],
                             {piece: f"{kern}:{piece}", "measure": f"{kern}:measure", "start": f"{kern}:start"})
        self.state_layout = plant.layouts()[1]
        self.pp = np.tile(plant.pack(), (self.n, 1))
        self.ps = np.tile(plant.initial_state(x0), (self.n, 1))
        self.hsub = np.full(self.n, 0.5 / plant.fastest_rate())
        self.cnt = np.zeros((self.n, COUNTERS.size), dtype=np.int64)
        self.ok = np.ones(self.n, dtype=bool)
        self.reading = np.zeros(self.n)
        self._fe = np.zeros(self.n)
        self.start(np.arange(self.n))

    def set_row(self, i: int, plant, state: np.ndarray | None = None, *, x0: float = 0.0) -> None:
        """Make row ``i`` a copy of ``plant`` (same compiled pieces), in ``state`` or at rest at ``x0``.

        Call :meth:`start` on the row afterwards to settle its mode.
        """
        self.check_plant(plant)
        self.set_packed(i, plant.pack(), plant.initial_state(x0) if state is None else state,
                        0.5 / plant.fastest_rate())

    def check_plant(self, plant) -> None:
        """Refuse a plant that does not run on the rows' compiled pieces."""
        if plant_kernels(plant).__name__ != self._kern_name or plant.pack().size != self.pp.shape[1]:
            raise ParameterError(
                f"`plant` must run on the same compiled pieces as the rows ({self._kern_name}); "
                f"got {type(plant).__name__} on {plant_kernels(plant).__name__}")

    def set_packed(self, i: int, pp: np.ndarray, state: np.ndarray, hsub: float) -> None:
        """Row ``i`` from packed arrays (a plant's ``pack()`` and a state), with RK4 substeps of at most ``hsub`` s."""
        self.pp[i] = pp
        self.ps[i] = state
        self.hsub[i] = hsub
        self.cnt[i] = 0
        self.ok[i] = True

    def start(self, rows) -> None:
        """Settle the mode of ``rows`` (indices) at rest and read their sensors (the driver's ``start``)."""
        self._k.start_rows(self.pp, self.ps, np.asarray(rows, dtype=np.int64), self.reading)

    def step(self, commands, dt: float, *, active=None, external=None) -> np.ndarray:
        """Advance the ``active`` rows (default all) by ``dt`` s under their held ``commands``.

        ``commands``: shape ``(n,)`` (``u`` in [0, 1]) or ``(n, 2)`` (pressures, Pa, on the joint).
        ``external``: an external force per row, N (a torque, N m, on the
        joint; ignored by plants without ``EXTERNAL_FORCE``). Returns the
        rows' ``ok`` flags (False once a row's state is not finite; it is
        not stepped again until :meth:`set_row`); the sensor readings are in
        :attr:`reading` (m, or rad).
        """
        dt = validate_positive("dt", dt, "s")
        act = self.ok.copy() if active is None else np.asarray(active, dtype=bool)
        fe = self._fe if external is None else np.asarray(external, dtype=np.float64)
        fn = self._k.step_parallel if self.n >= PARALLEL_MIN_ROWS else self._k.step_serial
        cmd = np.ascontiguousarray(commands, dtype=np.float64)
        if self.n_commands == 1:
            fn(self.pp, self.ps, cmd.reshape(self.n), fe, dt, self.hsub, act, self.ok, self.reading, self.cnt)
        else:
            if external is not None:
                self.pp[:, self.plant.layouts()[0].index("tau_ext")] = fe
            fn(self.pp, self.ps, cmd.reshape(self.n, 2), dt, self.hsub, act, self.ok, self.reading, self.cnt)
        return self.ok

    def step_chain(self, chain: Chain, cmd_in, bad, active) -> None:
        """One period of the ``active`` rows through ``chain``: the commands ``cmd_in`` (Pa, shape
        ``(n, n_commands)``) rate-limited, clamped and delayed (all 0 where ``bad``: vented), the plant
        advanced by the chain's period (rows whose state went non-finite are not advanced), the sensors
        read into ``chain.meas``."""
        fn = self._k.chain_parallel if self.n >= PARALLEL_MIN_ROWS else self._k.chain_serial
        fn(self.pp, self.ps, self.hsub, self.cnt, self.ok, np.asarray(active, dtype=bool),
           np.asarray(bad, dtype=bool), np.ascontiguousarray(cmd_in, dtype=np.float64), chain.cmd, chain.queue,
           chain.ints, chain.keys, chain.noise, chain.meas, chain.settings)

    def sense(self, chain: Chain, rows) -> None:
        """Read the sensors of ``rows`` into ``chain.meas`` at their step counter (both positions alike)."""
        self._k.sense_rows(self.pp, self.ps, np.asarray(rows, dtype=np.int64), chain.cmd, chain.ints, chain.keys,
                           chain.noise, chain.meas, chain.settings)

    def state(self, name: str) -> np.ndarray:
        """One state of every row by its layout name (a view; e.g. ``"x"`` m, ``"p"`` Pa on the twin)."""
        return self.ps[:, self.state_layout.index(name)]
