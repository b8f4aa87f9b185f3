"""Physical models: muscle, damping laws, rig mechanics, the assembled plants (the muscle, its rig twin, the
antagonistic joint)."""

from . import joint, joint_plant, joint_presets
from .friction import CoulombFriction, LuGreFriction, NoDamping, TextileFriction, ViscousDamping
from .joint import AntagonisticJoint
from .joint_plant import JointPlant
from .joint_presets import JOINT_PRESET_NAMES, JointPreset, load_joint_file, load_joint_preset
from .mechanics import STANDARD_GRAVITY, Load
from .muscle import PhenomenologicalMuscle
from .mckibben import BAR, MAGIC_ANGLE_DEG, ChouHannafordMuscle, TonduLopezMuscle
from .plant import FRICTION_NAMES, MusclePlant
from .pneumatics import IPConverter, Orifice, PneumaticChain
from .presets import PRESET_NAMES, PresetError, RigPreset, load_file, load_preset
from .rig import RigMechanics, SleeveFriction, TwinPlant

__all__ = [
    "PhenomenologicalMuscle",
    "Load",
    "STANDARD_GRAVITY",
    "NoDamping",
    "ViscousDamping",
    "TextileFriction",
    "CoulombFriction",
    "LuGreFriction",
    "MusclePlant",
    "FRICTION_NAMES",
    "TonduLopezMuscle",
    "ChouHannafordMuscle",
    "BAR",
    "MAGIC_ANGLE_DEG",
    "IPConverter",
    "Orifice",
    "PneumaticChain",
    "SleeveFriction",
    "RigMechanics",
    "TwinPlant",
    "RigPreset",
    "PresetError",
    "PRESET_NAMES",
    "load_preset",
    "load_file",
    "AntagonisticJoint",
    "JointPlant",
    "JointPreset",
    "JOINT_PRESET_NAMES",
    "load_joint_preset",
    "load_joint_file",
    "joint",
    "joint_plant",
    "joint_presets",
]
