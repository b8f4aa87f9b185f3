"""The engine under every environment: ``n`` episodes advanced together, in numpy plus one compiled call.

A :class:`Batch` holds ``n`` rows, each one episode of one task (a
:class:`~mckibben.envs.tasks.Task`: the muscle or the joint). One
:meth:`Batch.step` turns the rows' actions into pressure commands (the
rig loop's clamp and rate limit), delays them by each row's latency, advances
every row's plant by one control period in one call of
:class:`~mckibben.sim.vector.VectorPlant`, reads the sensors (with each
row's noise), and returns observations, rewards and the end flags. Every row
draws its randomness from its own generator and from its own noise key, so
a row's episode is the same whether it runs alone (the single environment)
or among 4095 others (the vector environment).

References
----------
Tondu 2014, Section 3.2 (the rig: its sensors, its pressure range, its period).
"""

from __future__ import annotations

import numpy as np

from ..sim.vector import VectorPlant

__all__ = ["Batch", "gaussian"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on an array of uint64 (wraps modulo 2^64)."""
    z = z ^ (z >> np.uint64(30))
    z = z * _M1
    z = z ^ (z >> np.uint64(27))
    z = z * _M2
    return z ^ (z >> np.uint64(31))


def gaussian(keys: np.ndarray, counter: np.ndarray, channel: int) -> np.ndarray:
    """Standard normal numbers, one per row, a pure function of (row key, step counter, channel).

    Counter-based (splitmix64 then Box-Muller): the same key, step and
    channel give the same number whatever rows are drawn with it.
    """
    with np.errstate(over="ignore"):
        base = keys + (counter.astype(np.uint64) * np.uint64(8) + np.uint64(channel)) * _GOLDEN
        a = _mix(base)
        b = _mix(base ^ _M2)
    u1 = ((a >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0**-53
    u2 = (b >> np.uint64(11)).astype(np.float64) * 2.0**-53
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


class Batch:
    """``n`` rows of one task, each its own episode.

    Parameters
    ----------
    task : Task
        What the rows simulate (plant, action, observation, reward).
    n : int
        Number of rows.
    """

    def __init__(self, task, n: int) -> None:
        self.task = task
        self.n = int(n)
        na = task.n_pressures
        self.vp = VectorPlant(task.nominal, self.n, x0=task.rest_position)
        self.rng = [None] * self.n
        self.keys = np.zeros(self.n, dtype=np.uint64)
        self.k = np.zeros(self.n, dtype=np.int64)
        self.latency = np.zeros(self.n, dtype=np.int64)
        self.noise = np.zeros((self.n, 2))  # position (m or rad), pressure (Pa)
        self.lo = np.zeros(self.n)
        self.hi = np.zeros(self.n)
        self.cmd = np.zeros((self.n, na))  # last issued pressure commands, Pa
        self.queue = np.zeros((self.n, task.max_latency + 1, na))
        self.targets = np.zeros((self.n, task.n_targets))
        self.x_meas = np.zeros(self.n)
        self.x_prev = np.zeros(self.n)
        self.p_meas = np.zeros((self.n, na))
        self.done = np.zeros(self.n, dtype=bool)
        self._rows = np.arange(self.n)
        self._nominal = None  # the nominal row's arrays, built once (a plant without randomisation)

    # -- reset ----------------------------------------------------------------------
    def reset_rows(self, rows, rngs) -> None:
        """Start a new episode on ``rows``, drawing each from its generator in ``rngs`` (same order)."""
        rows = np.asarray(rows, dtype=np.int64)
        for i, rng in zip(rows, rngs):
            self.rng[i] = rng
            self._draw(int(i), rng)
        self.vp.start(rows)
        self.k[rows] = 0
        self.done[rows] = False
        self._sense(rows)
        self.x_prev[rows] = self.x_meas[rows]

    def _draw(self, i: int, rng) -> None:
        """Row ``i``'s episode: its targets, its plant (randomised), latency, noise and start state."""
        task = self.task
        self.targets[i] = task.draw_targets(rng)
        draw = task.draw_row(rng)
        row = self._nominal if draw.plant is task.nominal else None
        if row is None:
            row = self._row_of(draw.plant)
            if draw.plant is task.nominal:
                self._nominal = row
        pp, state, hsub, stops, cmd0 = row
        self.vp.set_packed(i, pp, state, hsub)
        self.latency[i] = draw.latency
        self.noise[i] = (draw.noise_position, draw.noise_pressure)
        self.keys[i] = np.uint64(int(rng.integers(0, 2**63)))
        self.lo[i], self.hi[i] = stops
        self.cmd[i] = cmd0
        self.queue[i] = cmd0

    def _row_of(self, plant):
        """A row's arrays for ``plant``: packed parameters, start state, substep (s), stops, start command (Pa)."""
        state, cmd0 = self.task.start(plant)
        self.vp.check_plant(plant)
        return plant.pack(), state, 0.5 / plant.fastest_rate(), self.task.stops(plant), cmd0

    # -- one control period -------------------------------------------------------
    def step(self, actions, rows=None):
        """Advance ``rows`` (default all) by one period under ``actions`` (shape ``(n, action_dim)``, the
        action space's units); returns ``(obs, reward, terminated, truncated, info)`` for all rows (rows
        not stepped keep their values)."""
        task = self.task
        active = np.zeros(self.n, dtype=bool)
        active[self._rows if rows is None else rows] = True
        actions = np.asarray(actions, dtype=np.float64).reshape(self.n, task.action_dim)
        bad = ~np.all(np.isfinite(actions), axis=1) & active
        issued = task.decode(np.clip(np.nan_to_num(actions), task.action_low, task.action_high), self.cmd)
        step_max = task.max_rate * task.period
        issued = np.clip(issued, self.cmd - step_max, self.cmd + step_max)
        issued = np.clip(issued, 0.0, task.p_max)
        issued[bad] = 0.0  # a non-finite action is a fault: vent, as the rig loop does
        self.cmd[active] = issued[active]
        slot = self.k % (task.max_latency + 1)
        self.queue[active, slot[active]] = issued[active]
        # the ring holds the start command in every slot not yet written this episode
        applied = self.queue[self._rows, (self.k - self.latency) % (task.max_latency + 1)]
        self.vp.step(task.plant_commands(applied), task.period, active=active & self.vp.ok)
        self.k[active] += 1
        step_rows = np.flatnonzero(active)
        self.x_prev[step_rows] = self.x_meas[step_rows]
        self._sense(step_rows, applied)
        return self._outcome(active, bad, issued)

    def _sense(self, rows, applied=None) -> None:
        """Sensor readings of ``rows`` after their last step: encoder plus noise, pressures plus noise."""
        if len(rows) == 0:
            return
        k = self.k[rows]
        keys = self.keys[rows]
        x = self.vp.reading[rows]
        p = self.task.pressures(self.vp, rows, None if applied is None else applied[rows], self.cmd[rows])
        sx, sp = self.noise[rows, 0], self.noise[rows, 1]
        if sx.any():  # (adding 0 * noise changes nothing: skipped when no row has noise)
            x = x + sx * gaussian(keys, k, 0)
        if sp.any():
            for j in range(p.shape[1]):
                p[:, j] += sp * gaussian(keys, k, 1 + j)
        self.x_meas[rows] = x
        self.p_meas[rows] = p

    def observations(self) -> np.ndarray:
        """The observation of every row (float32, clipped to the observation space)."""
        task = self.task
        v = (self.x_meas - self.x_prev) / task.period
        ref = self.reference()
        cols = {"x": self.x_meas, "v": v, "x_ref": ref}
        for j, name in enumerate(task.pressure_names):
            cols[name] = self.p_meas[:, j]
            cols[name + "_cmd"] = self.cmd[:, j]
        obs = np.stack([cols[name] for name in task.obs_names], axis=1)
        return np.clip(obs, task.obs_low, task.obs_high).astype(np.float32)

    def reference(self) -> np.ndarray:
        """The target of every row at its current step (m, or rad)."""
        idx = np.minimum(self.k // self.task.hold_steps, self.task.n_targets - 1)
        return self.targets[self._rows, idx]

    def _outcome(self, active, bad, issued):
        task = self.task
        x = self.vp.state("x")
        # reward of the step just taken: error at its end, effort of its command
        ref_prev = self.targets[self._rows, np.minimum((self.k - 1) // task.hold_steps, task.n_targets - 1)]
        err = np.abs(ref_prev - x)
        effort = np.mean((issued / task.p_max) ** 2, axis=1)
        reward = -(task.tracking_weight * err / task.position_scale + task.effort_weight * effort)
        stop = (x <= self.lo + task.stop_tolerance) & task.lower_stop_ends | (x >= self.hi - task.stop_tolerance)
        fault = bad | ~self.vp.ok
        terminated = active & (stop | fault)
        reward = np.where(terminated, reward - task.termination_penalty, reward)
        reward = np.where(np.isfinite(reward), reward, -task.termination_penalty)
        truncated = active & ~terminated & (self.k >= task.max_steps)
        info = {"x_true": np.where(np.isfinite(x), x, 0.0), "abs_error": np.where(np.isfinite(err), err, 0.0),
                "stop": active & stop, "fault": active & fault}
        return self.observations(), np.where(active, reward, 0.0), terminated, truncated, info
