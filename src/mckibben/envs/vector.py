"""Native vector environments: ``num_envs`` episodes stepped in one compiled call.

:class:`MuscleLiftVectorEnv` and :class:`AntagonisticJointVectorEnv` are
``gymnasium.vector.VectorEnv`` subclasses over one
:class:`~mckibben.envs._core.Batch`: every step advances all the rows'
plants in one call of the compiled vector kernel (numba's threads from 256 rows
on). Autoreset follows Gymnasium 1.x's default, ``AutoresetMode.NEXT_STEP``:
the step after a row terminated or was truncated resets that row (its
action is ignored, its reward is 0 and its flags False) and returns the new
episode's first observation. ``reset(seed=s)`` seeds row ``i`` with
``s + i``, as ``SyncVectorEnv`` does, so row ``i`` equals a single
environment reset with ``seed=s + i``, step for step.

References
----------
Tondu 2014, Eq. (1)-(6); Section 3.2.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import ParameterError
from . import render as _render
from ._core import Batch
from .single import RENDER_MODES, joint_frame, muscle_frame, spaces_of
from .tasks import JointTask, MuscleTask

__all__ = ["MuscleLiftVectorEnv", "AntagonisticJointVectorEnv", "MAX_ENVS"]

MAX_ENVS = 1 << 20
"""The largest ``num_envs`` accepted."""


class _Vector(VectorEnv):
    """``num_envs`` rows of one task as a Gymnasium vector environment."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 25, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, task, num_envs: int, render_mode=None) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= MAX_ENVS:
            raise ParameterError(f"`num_envs` must be a whole number in [1, {MAX_ENVS}]; got {num_envs!r}")
        if render_mode is not None and render_mode != "rgb_array":
            raise ParameterError(f"`render_mode` of a vector environment must be None or 'rgb_array'; got {render_mode!r}")
        self.task = task
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self._batch = Batch(task, self.num_envs)
        self.single_observation_space, self.single_action_space = spaces_of(task)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False
        self._canvas = _render.Canvas()

    def reset(self, *, seed=None, options=None):
        """Reset every row (or those of ``options["reset_mask"]``); ``seed``: None, an int, or one per row."""
        seeds = self._seeds(seed)
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ParameterError(
                    f"`options['reset_mask']` must be a bool array of shape ({self.num_envs},) with a True; got {mask!r}")
        rows = np.flatnonzero(mask)
        for i in rows:
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        self._batch.reset_rows(rows, [self._rngs[i] for i in rows])
        self._autoreset[rows] = False
        self._started = True
        return self._batch.observations(), {}

    def _seeds(self, seed) -> list:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        if isinstance(seed, (bool, float, str, bytes)) or not hasattr(seed, "__len__"):
            raise ParameterError(f"`seed` must be None, an int, or one seed per row; got {seed!r}")
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ParameterError(f"`seed` must be None, an int, or {self.num_envs} seeds; got {len(seeds)}")
        return seeds

    def step(self, actions):
        """One control period of every row (``actions``: shape ``(num_envs, action_dim)``, bar)."""
        if not self._started:
            raise ParameterError("`step` needs episodes: call `reset` first")
        again = np.flatnonzero(self._autoreset)
        stepped = np.flatnonzero(~self._autoreset)
        if again.size:
            self._batch.reset_rows(again, [self._rngs[i] for i in again])
        obs, reward, term, trunc, info = self._batch.step(actions, rows=stepped)
        if again.size:
            reward[again], term[again], trunc[again] = 0.0, False, False
        self._autoreset = term | trunc
        fresh = np.zeros(self.num_envs, dtype=bool)
        fresh[again] = True
        infos = {}
        for key, value in info.items():  # Gymnasium's vector info layout: a row just reset reports no step
            value[fresh] = 0
            infos[key] = value
            infos["_" + key] = ~fresh
        return obs, reward.astype(np.float64), term, trunc, infos

    def render(self):
        """One RGB frame per row (``render_mode="rgb_array"``; slow for many rows), or None."""
        if self.render_mode is None:
            return None
        return tuple(self._frame(i) for i in range(self.num_envs))

    def _frame(self, i: int) -> np.ndarray:
        raise NotImplementedError


class MuscleLiftVectorEnv(_Vector):
    """``num_envs`` copies of :class:`~mckibben.envs.MuscleLiftEnv` (same arguments), stepped in one call."""

    def __init__(self, num_envs: int = 1, *, render_mode=None, **kwargs) -> None:
        super().__init__(MuscleTask(**kwargs), num_envs, render_mode)

    def _frame(self, i: int) -> np.ndarray:
        return muscle_frame(self._batch, self._canvas, i)


class AntagonisticJointVectorEnv(_Vector):
    """``num_envs`` copies of :class:`~mckibben.envs.AntagonisticJointEnv` (same arguments), stepped in one call."""

    def __init__(self, num_envs: int = 1, *, render_mode=None, **kwargs) -> None:
        super().__init__(JointTask(**kwargs), num_envs, render_mode)

    def _frame(self, i: int) -> np.ndarray:
        return joint_frame(self._batch, self._canvas, i)
