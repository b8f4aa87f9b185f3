"""Run the controller on a rig: hardware interface, real-time loop, safety, logs, Modbus TCP.

Backends: :class:`SimulatedRig` (the twin in this process) and
:class:`ModbusRig` (a Modbus TCP coupler, or the simulated rig server
``mckibben rig serve-sim``). Every backend passes :func:`check_rig`.
"""

from .base import Reading, Rig, RigError, check_rig
from .log import LogError, LogWriter, RunLog, convert_log, read_log
from .loop import FAULTS, RunResult, SafetyLimits, StopFlag, run
from .modbus import ModbusRig
from .regmap import RegisterMap, load_register_map, parse_rig_url
from .simulated import SimulatedRig, TwinStepper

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
