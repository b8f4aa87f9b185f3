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

from ..sim.vector import MEASURED, ROW_INTS, Chain, VectorPlant, normal_draws

__all__ = ["Batch", "gaussian"]

_X, _X_PREV, _P1 = MEASURED.index("x"), MEASURED.index("x_prev"), MEASURED.index("p1")
_K = ROW_INTS.index("k")

def gaussian(keys: np.ndarray, counter: np.ndarray, channel: int) -> np.ndarray:
    """Standard normal numbers, one per row, a pure function of (row key, step counter, channel).

    The sensors' noise (:func:`mckibben.sim.vector.normal_draws`): the same
    key, step and channel give the same number whatever rows are drawn with it.
    """
    return normal_draws(keys, counter, channel)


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
        self.chain = Chain(self.n, na, task.max_latency, dt=task.period, max_rate=task.max_rate,
                           p_max=task.p_max, p_scale=task.p_scale, slots=task.pressure_slots)
        self.lo = np.zeros(self.n)
        self.hi = np.zeros(self.n)
        self.targets = np.zeros((self.n, task.n_targets))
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
        self.vp.sense(self.chain, rows)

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
        self.targets[i] = np.clip(self.targets[i], *stops)  # within this row's own range of motion
        self.vp.set_packed(i, pp, state, hsub)
        self.chain.reset_row(i, cmd0, latency=draw.latency, key=int(rng.integers(0, 2**63)),
                             noise_position=draw.noise_position, noise_pressure=draw.noise_pressure)
        self.lo[i], self.hi[i] = stops

    def _row_of(self, plant):
        """A row's arrays for ``plant``: packed parameters, start state, substep (s), stops, start command (Pa)."""
        state, cmd0 = self.task.start(plant)
        self.vp.check_plant(plant)
        return plant.pack(), state, 0.5 / plant.fastest_rate(), self.task.stops(plant), cmd0

    # -- the chain's state, by name ---------------------------------------------------
    @property
    def cmd(self) -> np.ndarray:
        """Each row's last issued pressure commands, Pa."""
        return self.chain.cmd

    @property
    def k(self) -> np.ndarray:
        """Each row's step counter."""
        return self.chain.ints[:, _K]

    @property
    def x_meas(self) -> np.ndarray:
        """Each row's position reading, m (or rad)."""
        return self.chain.meas[:, _X]

    @property
    def p_meas(self) -> np.ndarray:
        """Each row's pressure readings, Pa."""
        return self.chain.meas[:, _P1:_P1 + self.task.n_pressures]

    # -- one control period -------------------------------------------------------
    def step(self, actions, rows=None):
        """Advance ``rows`` (default all) by one period under ``actions`` (shape ``(n, action_dim)``, the
        action space's units); returns ``(obs, reward, terminated, truncated, info)`` for all rows (rows
        not stepped keep their values)."""
        task = self.task
        active = np.zeros(self.n, dtype=bool)
        active[self._rows if rows is None else rows] = True
        actions = np.asarray(actions, dtype=np.float64).reshape(self.n, task.action_dim)
        bad = ~np.all(np.isfinite(actions), axis=1) & active  # a fault: vented, as the rig loop does
        wanted = task.decode(np.clip(np.nan_to_num(actions), task.action_low, task.action_high), self.cmd)
        self.vp.step_chain(self.chain, wanted, bad, active)
        return self._outcome(active, bad)

    def observations(self) -> np.ndarray:
        """The observation of every row (float32, clipped to the observation space)."""
        task = self.task
        meas = self.chain.meas
        v = (meas[:, _X] - meas[:, _X_PREV]) / task.period
        ref = self.reference()
        cols = {"x": self.x_meas, "v": v, "x_ref": ref}
        for j, name in enumerate(task.pressure_names):
            cols[name] = self.p_meas[:, j]
            cols[name + "_cmd"] = self.cmd[:, j]
        obs = np.stack([cols[name] for name in task.obs_names], axis=1)
        # a row whose plant state went non-finite (a fault: it terminates) still observes finite numbers
        obs = np.nan_to_num(obs, nan=0.0, posinf=np.inf, neginf=-np.inf)
        return np.clip(obs, task.obs_low, task.obs_high).astype(np.float32)

    def reference(self) -> np.ndarray:
        """The target of every row at its current step (m, or rad)."""
        idx = np.minimum(self.k // self.task.hold_steps, self.task.n_targets - 1)
        return self.targets[self._rows, idx]

    def _outcome(self, active, bad):
        task = self.task
        x = self.vp.state("x")
        # reward of the step just taken: error at its end, effort of its command
        ref_prev = self.targets[self._rows, np.minimum((self.k - 1) // task.hold_steps, task.n_targets - 1)]
        err = np.abs(ref_prev - x)
        effort = np.mean((self.cmd / task.p_max) ** 2, axis=1)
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
