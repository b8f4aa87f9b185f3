"""Physical models: muscle, damping laws, rig mechanics, the assembled plant."""

from .friction import CoulombFriction, NoDamping, TextileFriction, ViscousDamping
from .mechanics import STANDARD_GRAVITY, Load
from .muscle import PhenomenologicalMuscle
from .plant import FRICTION_NAMES, MusclePlant

__all__ = [
    "PhenomenologicalMuscle",
    "Load",
    "STANDARD_GRAVITY",
    "NoDamping",
    "ViscousDamping",
    "TextileFriction",
    "CoulombFriction",
    "MusclePlant",
    "FRICTION_NAMES",
]
