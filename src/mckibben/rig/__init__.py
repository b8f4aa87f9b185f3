"""Run the controller on a rig: hardware interface, real-time loop, safety, logs, Modbus TCP.

Backends: :class:`SimulatedRig` (the twin in this process) and
:class:`ModbusRig` (a Modbus coupler over TCP or RTU, or the simulated rig
server ``mckibben rig serve-sim``). Every backend passes :func:`check_rig`.
The antagonistic joint has its own: :class:`SimulatedJointRig` and
:class:`ModbusJointRig` (two pressure outputs, one angle input; they pass
:func:`check_joint_rig`), with a safe state (:data:`SAFE_STATES`).
"""

from .base import SAFE_STATES, JointReading, JointRig, Reading, Rig, RigError, check_joint_rig, check_rig
from .log import LogError, LogWriter, RunLog, convert_log, read_log
from .loop import FAULTS, RunResult, SafetyLimits, StopFlag, run
from .modbus import ModbusJointRig, ModbusRig
from .regmap import JointRegisterMap, RegisterMap, load_register_map, parse_rig_url
from .simulated import JointStepper, SimulatedJointRig, SimulatedRig, TwinStepper, joint_plant

__all__ = [
    "Reading",
    "Rig",
    "RigError",
    "check_rig",
    "SimulatedRig",
    "TwinStepper",
    "ModbusRig",
    "RegisterMap",
    "load_register_map",
    "parse_rig_url",
    "SafetyLimits",
    "StopFlag",
    "RunResult",
    "run",
    "FAULTS",
    "LogWriter",
    "RunLog",
    "read_log",
    "convert_log",
    "LogError",
    "open_rig",
    "JointReading",
    "JointRig",
    "check_joint_rig",
    "SAFE_STATES",
    "SimulatedJointRig",
    "JointStepper",
    "joint_plant",
    "ModbusJointRig",
    "JointRegisterMap",
]


def open_rig(spec: str, *, load_kg: float = 1.0) -> Rig:
    """A rig from a spec: ``sim:PRESET`` (in process), ``modbus://HOST:PORT`` or a rig TOML file."""
    from ..errors import ParameterError

    if spec.startswith("sim:"):
        from ..models.presets import load_preset

        return SimulatedRig(load_preset(spec[4:] or "rayon").plant(load_kg))
    if not spec:
        raise ParameterError("`rig` must be sim:PRESET, modbus://HOST:PORT or a rig TOML file; got ''")
    return ModbusRig(parse_rig_url(spec))
