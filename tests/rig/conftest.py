"""A simulated rig server in a real subprocess, on loopback."""

import dataclasses
import os
import subprocess
import sys
import time

import pytest

from mckibben.rig import ModbusJointRig, ModbusRig, load_register_map


class SimServer:
    def __init__(self, load_kg=5.0, preset="rayon", *, fault_injection=True, extra=(), rtu_port=None):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        transport = ["--transport", "rtu", "--port", rtu_port] if rtu_port else []
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mckibben.cli", "rig", "serve-sim", "--preset", preset,
             "--load-kg", str(load_kg), *extra, *transport] + (["--fault-injection"] if fault_injection else []),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        )
        line = self.proc.stdout.readline()
        if "listening on" not in line:
            self.proc.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()}")
        base = load_register_map(None, preset=self.MAP)
        if rtu_port:
            self.map = None  # the client opens the other end of the line: see with_port()
            self.base = base
            return
        self.host, port = line.strip().rsplit(" ", 1)[1].rsplit(":", 1)
        self.port = int(port)
        self.map = dataclasses.replace(base, host=self.host, port=self.port)
        self.url = f"modbus://{self.host}:{self.port}"

    MAP = "coupler"

    def with_port(self, serial_port):
        """Talk RTU to this server through ``serial_port``, the other end of its line."""
        self.map = dataclasses.replace(self.base, transport="rtu", serial_port=serial_port, baudrate=115200)
        return self

    def side(self):
        """A connection that does not feed the watchdog (status, faults)."""
        return ModbusRig(self.map, configure_watchdog=False)

    def status(self):
        with self.side() as r:
            return r.status()

    def inject(self, code, param=0):
        with self.side() as r:
            r.inject(code, param)

    def wait_output_zero(self, timeout):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            try:
                if self.status()["output_bar"] < 1e-3:
                    return time.monotonic() - t0
            except Exception:
                pass
            time.sleep(0.02)
        return None

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()


@pytest.fixture
def sim_server():
    s = SimServer()
    yield s
    s.stop()


@pytest.fixture
def plain_server():
    """A server started as in production: no fault injection."""
    s = SimServer(fault_injection=False)
    yield s
    s.stop()


def stiction_band(plant, p1, p2):
    """How far from ``theta_eq(p1, p2)`` (rad) the sleeves' stiction can hold the joint at rest (pressures in Pa).

    The static limit of the textile law per muscle is ``F_s P / p_max``
    (Tondu 2014, Eq. (6), scaled by pressure), so the link stays put while
    the static torque is below ``R F_s (P1 + P2) / p_max``: within that
    torque over the stiffness at the equilibrium.
    """
    j = plant.joint
    f_s = 0.0 if plant.friction is None else plant.friction.f_s
    theta_eq = j.equilibrium(p1, p2)
    return j.pulley_radius * f_s * (p1 + p2) / plant.p_max / float(j.stiffness(theta_eq, p1, p2))


class JointServer(SimServer):
    """``serve-sim --plant joint --preset PRESET`` in a subprocess (``safe_state``, ``p0`` in bar; None: the
    preset's P0, not passed)."""

    MAP = "joint"

    def __init__(self, *, safe_state="vent", p0=None, preset="laas-elbow", fault_injection=True, rtu_port=None):
        from mckibben.models.mckibben import BAR
        from mckibben.rig import joint_plant

        self.plant = joint_plant(preset, p0_bar=p0)
        self.safe_state = safe_state
        self.p0 = float(self.plant.p0_at(0.0)) / BAR if p0 is None else p0
        extra = ("--plant", "joint", "--safe-state", safe_state) + (() if p0 is None else ("--p0", str(p0)))
        super().__init__(0.0, preset, fault_injection=fault_injection, rtu_port=rtu_port, extra=extra)

    def side(self):
        return ModbusJointRig(self.map, configure_watchdog=False)

    def rig(self, **kw):
        """A commanding connection with this server's safe state."""
        kw.setdefault("safe_state", self.safe_state)
        kw.setdefault("p0_bar", self.p0)
        return ModbusJointRig(self.map, **kw)

    def outputs(self):
        st = self.status()
        return st["output1_bar"], st["output2_bar"]


@pytest.fixture
def joint_server():
    s = JointServer()
    yield s
    s.stop()


@pytest.fixture
def pty_pair():
    from .ptypair import PtyPair

    p = PtyPair()
    yield p
    p.close()
