"""A simulated rig server in a real subprocess, on loopback."""

import dataclasses
import os
import subprocess
import sys
import time

import pytest

from mckibben.rig import ModbusRig, load_register_map


class SimServer:
    def __init__(self, load_kg=5.0, preset="rayon", *, fault_injection=True, extra=()):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mckibben.cli", "rig", "serve-sim", "--preset", preset,
             "--load-kg", str(load_kg), *extra] + (["--fault-injection"] if fault_injection else []),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        )
        line = self.proc.stdout.readline()
        if "listening on" not in line:
            self.proc.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()}")
        self.host, port = line.strip().rsplit(" ", 1)[1].rsplit(":", 1)
        self.port = int(port)
        self.map = dataclasses.replace(load_register_map(None), host=self.host, port=self.port)
        self.url = f"modbus://{self.host}:{self.port}"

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
