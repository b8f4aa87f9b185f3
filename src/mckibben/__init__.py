"""mckibben: closed-loop single-integral control of McKibben artificial muscles.

Implements and extends B. Tondu, "Robust and Accurate Closed-Loop Control of
McKibben Artificial Muscle Contraction with a Linear Single Integral Action",
Actuators 2014. SI units throughout.
"""

from . import analysis, control, experiments, models, rig, sim
from .control import (
    ArrayReference,
    CallableReference,
    IntegralController,
    PressureController,
    Sinusoid,
    Step,
    StepSequence,
)
from .analysis import Linearisation, ki_max_linear, ki_max_simulated, linearise
from .errors import MckibbenError, ParameterError, SimulationError
from .models import (
    CoulombFriction,
    Load,
    MusclePlant,
    NoDamping,
    PhenomenologicalMuscle,
    TextileFriction,
    TonduLopezMuscle,
    TwinPlant,
    ViscousDamping,
    load_preset,
)
from .sim import SimulationResult, SimulationWarning, simulate, simulate_batch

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
    "PressureController",
    "TonduLopezMuscle",
    "TwinPlant",
    "load_preset",
    "Step",
    "StepSequence",
    "Sinusoid",
    "ArrayReference",
    "CallableReference",
    "simulate",
    "simulate_batch",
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
