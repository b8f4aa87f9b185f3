"""The single Gymnasium environments: :class:`MuscleLiftEnv` and :class:`AntagonisticJointEnv`.

Each is one row of the engine the vector environments run
(:class:`~mckibben.envs._core.Batch`), so a single environment and row ``i``
of a vector environment seeded alike give the same episode to round-off
(to the bit, in fact: the same code on the same numbers).

References
----------
Tondu 2014, Eq. (1)-(6) (the plants); Section 3.2 (the rig).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import ParameterError
from . import render as _render
from ._core import Batch
from .tasks import JointTask, MuscleTask

__all__ = ["MuscleLiftEnv", "AntagonisticJointEnv", "spaces_of"]

RENDER_MODES = ["rgb_array", "human"]
COMMON_DOC = """
    period : float
        Control period, s (default 0.01: the rig's 100 Hz); the plant takes its own RK4 substeps inside.
    episode_s : float
        Episode length, s: the episode is truncated after ``round(episode_s / period)`` steps.
    target_hold_s : float
        Each target is held this long, s; a new one follows.
    targets : sequence of float or None
        Fixed targets, one per hold (m, or rad; cycled to the episode's end), instead of random ones.
    target_range : (float, float) or None
        Random targets are uniform in this range (m, or rad); None: a default part of the range of motion.
    tracking_weight, effort_weight : float
        Reward per step ``-(tracking_weight |x_ref - x| / scale + effort_weight mean((P_cmd / P_max)^2))``
        (dimensionless; ``scale``: the stroke, m, or 1 rad), ``x`` the true position at the end of the step.
    termination_penalty : float
        Subtracted from the reward of a step that ends the episode on a stop or a fault.
    max_rate_bar_per_s : float
        Rate limit of each pressure command, bar/s (the rig loop's default, 20 bar/s).
    load_kg : float or (float, float)
        The load, kg, or a range drawn uniformly at every reset (domain randomisation).
    friction_scale : float or (float, float)
        Factor on the friction law's forces, or a range drawn at every reset.
    geometry_spread : float
        Relative spread (0 to 0.5) of the muscle's geometry (radius and braid angle, or ``F_max`` and
        ``x_max``), drawn uniformly in ``[1 - s, 1 + s]`` at every reset.
    noise_position : float
        Standard deviation of the position sensor's noise, m (rad on the joint), added to the encoder.
    noise_pressure_pa : float
        Standard deviation of the pressure sensors' noise, Pa.
    latency_steps : int or (int, int)
        Delay of the pressure commands, control periods, or a range drawn at every reset.
    render_mode : {None, "rgb_array", "human"}
"""


def spaces_of(task) -> tuple[spaces.Box, spaces.Box]:
    """The observation and the action space of a task (float32 boxes)."""
    obs = spaces.Box(task.obs_low.astype(np.float32), task.obs_high.astype(np.float32), dtype=np.float32)
    act = spaces.Box(task.action_low.astype(np.float32), task.action_high.astype(np.float32), dtype=np.float32)
    return obs, act


class _Single(gym.Env):
    """One row of a :class:`Batch` as a Gymnasium environment."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 25}

    def __init__(self, task, render_mode=None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ParameterError(f"`render_mode` must be None or one of {', '.join(RENDER_MODES)}; got {render_mode!r}")
        self._display = render_mode == "human" and _render.has_display()
        self.task = task
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / task.period)))  # real time in "human"
        self._batch = Batch(task, 1)
        self.observation_space, self.action_space = spaces_of(task)
        self._canvas = _render.Canvas()
        self._window = None
        self._started = False

    def reset(self, *, seed=None, options=None):
        """Start an episode (``seed``: a fresh generator; None: go on with the current one)."""
        super().reset(seed=seed)
        self._batch.reset_rows([0], [self.np_random])
        self._started = True
        if self.render_mode == "human":
            self.render()
        return self._batch.observations()[0], {}

    def step(self, action):
        """One control period under ``action`` (the action space's units, bar); returns the Gymnasium 5-tuple."""
        if not self._started:
            raise ParameterError("`step` needs an episode: call `reset` first")
        obs, reward, term, trunc, info = self._batch.step(np.asarray(action, dtype=np.float64).reshape(1, -1))
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), bool(term[0]), bool(trunc[0]), {k: v[0].item() for k, v in info.items()}

    def render(self):
        """The state as an RGB array (``"rgb_array"``), or shown in a window (``"human"``)."""
        if self.render_mode is None or (self.render_mode == "human" and not self._display):
            return None
        frame = self._frame(0)
        if self.render_mode == "human":
            if self._display:
                self._window = self._window or _render.HumanWindow()
                self._window.show(frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self):
        """Close the ``"human"`` window, if one was opened."""
        if self._window is not None:
            self._window.close()
            self._window = None

    def _frame(self, i: int) -> np.ndarray:
        raise NotImplementedError


def muscle_frame(batch, canvas, i: int) -> np.ndarray:
    """Row ``i`` of a muscle batch drawn."""
    t = batch.task
    return _render.draw_muscle(canvas, x=float(batch.vp.state("x")[i]), x_ref=float(batch.reference()[i]),
                               x_max=t.position_range[1], p=float(batch.p_meas[i, 0]), p_max=t.p_max)


def joint_frame(batch, canvas, i: int) -> np.ndarray:
    """Row ``i`` of a joint batch drawn."""
    return _render.draw_joint(canvas, theta=float(batch.vp.state("x")[i]), theta_ref=float(batch.reference()[i]),
                              p1=float(batch.p_meas[i, 0]), p2=float(batch.p_meas[i, 1]), p_max=batch.task.p_max)


class MuscleLiftEnv(_Single):
    __doc__ = """``mckibben/MuscleLift-v0``: one McKibben muscle lifting a load to moving targets.

    Action: the pressure command in bar (``action="pressure"``, a Box
    ``[0, P_max]``), or its increment on the last command (``"increment"``,
    a Box ``[-max_increment_bar, max_increment_bar]``); either is clipped to
    its box, then rate-limited and clamped to ``[0, P_max]`` as the rig loop
    does. A non-finite action is a fault: the muscle is vented and the
    episode terminates. Observation (float32, SI, clipped to its box):
    ``x`` contraction (m), ``v`` its estimate from two encoder readings (m/s,
    within +-2 m/s), ``p`` the measured muscle pressure (Pa; the twin's
    chamber, the phenomenological plant's applied pressure), ``x_ref`` the
    target (m), ``p_cmd`` the last pressure command (Pa);
    ``observation="position"`` leaves ``p`` out (what a controller on the
    rig sees: a policy trained so runs as ``--controller policy``). An
    episode starts at rest, vented, at the rest stop; it terminates when the
    load reaches the upper stop or on a fault (a non-finite state or action),
    and is truncated at ``episode_s``.

    Parameters
    ----------
    plant : {"twin", "phenomenological"}
        The rig twin of a preset (Tondu-Lopez muscle, pneumatic chain,
        sleeve friction, encoder) or the phenomenological plant of Section 2.2.
    preset : str
        The twin's preset (``rayon``, the default, ``plastic``, ``metal``), or ``file``: a muscle
        file (TOML); twin only.
    friction : str
        The phenomenological plant's friction law (``FRICTION_NAMES``; default ``textile``).
    p_max_bar : float
        The phenomenological plant's full-scale pressure, bar (activation ``u = P / P_max``; default 5).
        An argument of the other plant is refused.
    action : {"pressure", "increment"}
    max_increment_bar : float
        Bound of an increment action, bar.
    observation : {"full", "position"}
    """ + COMMON_DOC + """
    References
    ----------
    Tondu 2014, Eq. (1)-(6), Section 3.2.
    """

    def __init__(self, *, render_mode=None, **kwargs) -> None:
        super().__init__(MuscleTask(**kwargs), render_mode)

    def _frame(self, i: int) -> np.ndarray:
        return muscle_frame(self._batch, self._canvas, i)


class AntagonisticJointEnv(_Single):
    __doc__ = """``mckibben/AntagonisticJoint-v0``: the antagonistic joint driven to moving target angles.

    Action: ``action="pressures"``: (P1, P2) in bar, each in ``[0, P_max]``;
    ``"cocontraction"``: (dP, P0) in bar, ``P1 = P0 + dP``, ``P2 = P0 - dP``;
    then rate-limited and clamped per muscle as the rig loop does; a
    non-finite action vents both and terminates. Observation (float32, SI):
    ``x`` the angle (rad), ``v`` its estimate from two encoder readings
    (rad/s), ``p1``, ``p2`` the measured pressures (Pa; left out with
    ``observation="position"``), ``x_ref`` the target (rad), ``p1_cmd``,
    ``p2_cmd`` the last commands (Pa). An episode starts at rest at the
    equal-pressure equilibrium (both at ``P0``); it terminates at either
    stop or on a fault, and is truncated at ``episode_s``.

    Parameters
    ----------
    preset : str
        A joint preset (``laas-elbow``, ``rayon-joint``), or ``file``: a joint file (TOML).
    p0_bar : float or None
        The start's co-contraction pressure, bar (None: the file's).
    pressure : {"lag", "twin"} or None
        The pressure model (None: the file's).
    action : {"pressures", "cocontraction"}
    observation : {"full", "position"}
    """ + COMMON_DOC + """
    References
    ----------
    Tondu 2014, Section 4 and Eq. (6).
    """

    def __init__(self, *, render_mode=None, **kwargs) -> None:
        super().__init__(JointTask(**kwargs), render_mode)

    def _frame(self, i: int) -> np.ndarray:
        return joint_frame(self._batch, self._canvas, i)
