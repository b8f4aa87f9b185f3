"""mckibben: closed-loop single-integral control of McKibben artificial muscles.

Implements and extends B. Tondu, "Robust and Accurate Closed-Loop Control of
McKibben Artificial Muscle Contraction with a Linear Single Integral Action",
Actuators 2014. SI units throughout.
"""

from ._lazy import lazy_attributes

from .errors import MckibbenError, ParameterError, ProtocolError, SimulationError

_LAZY = {
    "analysis": ".", "control": ".", "experiments": ".", "models": ".", "rig": ".", "sim": ".", "layout": ".",
    "ArrayReference": ".control", "CallableReference": ".control", "IntegralController": ".control",
    "PressureController": ".control", "Sinusoid": ".control", "Step": ".control", "StepSequence": ".control",
    "PIController": ".control", "PIDController": ".control", "SlidingModeController": ".control",
    "check_controller": ".control", "check_plant": ".sim", "LuGreFriction": ".models",
    "Linearisation": ".analysis", "ki_max_linear": ".analysis", "ki_max_simulated": ".analysis",
    "linearise": ".analysis",
    "CoulombFriction": ".models", "Load": ".models", "MusclePlant": ".models", "NoDamping": ".models",
    "PhenomenologicalMuscle": ".models", "TextileFriction": ".models", "TonduLopezMuscle": ".models",
    "TwinPlant": ".models", "ViscousDamping": ".models", "load_preset": ".models",
    "AntagonisticJoint": ".models", "JointPlant": ".models", "load_joint_preset": ".models",
    "load_joint_file": ".models", "CoContraction": ".control",
    "SimulationResult": ".sim", "SimulationWarning": ".sim", "simulate": ".sim", "simulate_batch": ".sim",
    "Sensor": ".sim",
}
"""Public names imported on first use, each as ``from WHERE import NAME`` (``"."``: a subpackage), so that
``import mckibben`` (and the command line's ``--help``) does not load numba, scipy and the engine."""

__version__ = "0.1.0"

__all__ = [
    "PhenomenologicalMuscle",
    "Load",
    "MusclePlant",
    "NoDamping",
    "ViscousDamping",
    "TextileFriction",
    "CoulombFriction",
    "IntegralController",
    "PIController",
    "PIDController",
    "SlidingModeController",
    "check_controller",
    "check_plant",
    "LuGreFriction",
    "ProtocolError",
    "PressureController",
    "TonduLopezMuscle",
    "TwinPlant",
    "load_preset",
    "AntagonisticJoint",
    "JointPlant",
    "load_joint_preset",
    "load_joint_file",
    "CoContraction",
    "Step",
    "StepSequence",
    "Sinusoid",
    "ArrayReference",
    "CallableReference",
    "simulate",
    "simulate_batch",
    "Sensor",
    "linearise",
    "Linearisation",
    "ki_max_linear",
    "ki_max_simulated",
    "SimulationResult",
    "SimulationWarning",
    "MckibbenError",
    "ParameterError",
    "SimulationError",
    "__version__",
    "analysis",
    "control",
    "experiments",
    "models",
    "rig",
    "sim",
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__, globals())
