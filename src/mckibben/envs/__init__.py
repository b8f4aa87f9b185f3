"""Gymnasium environments of the muscle and the joint, on the compiled engine (extra ``envs``).

Importing this package registers ``mckibben/MuscleLift-v0`` and
``mckibben/AntagonisticJoint-v0`` with Gymnasium, each with a native vector
entry point; ``gymnasium.make("mckibben.envs:mckibben/MuscleLift-v0")``
imports it for you (Gymnasium 1.x removed the plugin entry points that
once let a package register itself on ``import gymnasium``)::

    import gymnasium as gym
    env = gym.make("mckibben.envs:mckibben/MuscleLift-v0", load_kg=(2.0, 8.0))
    envs = gym.make_vec("mckibben.envs:mckibben/MuscleLift-v0", num_envs=1024,
                        vectorization_mode="vector_entry_point")

``import mckibben`` does not import this package (nor gymnasium).

References
----------
Tondu 2014, Eq. (1)-(6); Section 3.2 (the rig) and Section 4 (the joint).
"""

from __future__ import annotations

from ..errors import OptionalDependencyError

try:
    import gymnasium as _gym
except ImportError:  # pragma: no cover - the extra is installed in the tests
    raise OptionalDependencyError(
        "the learning environments need gymnasium: `pip install 'mckibben[envs]'`") from None

from .single import AntagonisticJointEnv, MuscleLiftEnv
from .vector import AntagonisticJointVectorEnv, MuscleLiftVectorEnv

__all__ = ["MuscleLiftEnv", "AntagonisticJointEnv", "MuscleLiftVectorEnv", "AntagonisticJointVectorEnv",
           "ENV_IDS", "register_envs"]

ENV_IDS = ("mckibben/MuscleLift-v0", "mckibben/AntagonisticJoint-v0")
"""The registered environment ids."""


def register_envs() -> None:
    """Register both environments (and their vector entry points) with Gymnasium; a second call does nothing."""
    for env_id, single, vector in (
        (ENV_IDS[0], "mckibben.envs.single:MuscleLiftEnv", "mckibben.envs.vector:MuscleLiftVectorEnv"),
        (ENV_IDS[1], "mckibben.envs.single:AntagonisticJointEnv", "mckibben.envs.vector:AntagonisticJointVectorEnv"),
    ):
        if env_id not in _gym.registry:
            _gym.register(id=env_id, entry_point=single, vector_entry_point=vector)


register_envs()
