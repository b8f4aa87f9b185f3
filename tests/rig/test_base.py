"""The Rig interface, its conformance check, and the in-process simulated rig."""

import pytest

import mckibben as mk
from mckibben.models.presets import load_preset
from mckibben.rig import Reading, Rig, RigError, SimulatedRig, check_rig


def test_simulated_rig_passes_check_rig():
    check_rig(SimulatedRig(load_preset("rayon").plant(5.0)))


def test_read_before_open_is_an_error():
    rig = SimulatedRig(load_preset("metal").plant(1.0))
    with pytest.raises(RigError, match="SimulatedRig is not open: call open"):
        rig.read()


class _NoClamp(Rig):
    """A broken backend: forgets to clamp (its write bypasses the base class)."""

    def _open(self):
        pass

    def _close(self):
        pass

    def _read(self):
        return Reading(t=0.0, position_m=0.01)

    def _write(self, p):
        pass

    def write(self, p):  # deliberately wrong: checks the state but does not clamp
        if not self.is_open:
            raise RigError("not open")
        return float(p)


def test_check_rig_catches_a_broken_backend():
    with pytest.raises(AssertionError, match="must clamp"):
        check_rig(_NoClamp())


def test_simulated_rig_follows_the_twin():
    """Held at 3 bar for 2 s of a fake clock, the in-process rig ends where simulate() does."""
    clock = [0.0]
    pre = load_preset("rayon")
    rig = SimulatedRig(pre.plant(5.0), clock=lambda: clock[0], quantise=False)
    with rig:
        rig.write(3.0)
        for _ in range(200):
            clock[0] += 0.01
            r = rig.read()
    # At 3 bar the muscle lifts 5 kg to near where the static balance puts it.
    plant = pre.plant(5.0)
    assert plant.holding_pressure(r.position_m) == pytest.approx(3.0 * mk.models.BAR, rel=0.15)
    assert r.pressure_bar == pytest.approx(3.0, abs=0.05)


def test_importing_the_rig_layer_leaves_logging_alone():
    import subprocess
    import sys

    code = ("import logging, sys; import mckibben.rig.server, mckibben.rig.modbus, mckibben.rig; "
            "print('pymodbus' in sys.modules, logging.getLogger('pymodbus').level, len(logging.getLogger().handlers))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "0", "0"]
