"""Modbus TCP backend (pymodbus client) for a rig described by a :class:`RegisterMap`.

Each cycle costs one read (encoder, pressure, heartbeat in one block) and
two writes (analog output, watchdog feed). Raw outputs are clamped to the
converter's current range here, below the bar clamp of :class:`Rig`.
"""

from __future__ import annotations

import logging
import time

from .base import Reading, Rig, RigError
from .regmap import RegisterMap

__all__ = ["ModbusRig"]

logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


class ModbusRig(Rig):
    """A rig on a Modbus TCP coupler.

    Parameters
    ----------
    regmap : RegisterMap
        Addresses, scalings, host and port.
    configure_watchdog : bool
        Write the map's watchdog timeout on open and feed it (the device
        then vents by itself if this process stops feeding it). False for a
        side connection (status, fault injection) that must not keep the
        muscle alive; it does not vent on close either.
    """

    def __init__(self, regmap: RegisterMap, *, configure_watchdog: bool = True) -> None:
        super().__init__()
        self.map = regmap
        self.p_max_bar = regmap.p_max_bar
        self.stroke_m = tuple(regmap.stroke_m)
        self._configure_wd = configure_watchdog
        self.vent_on_close = configure_watchdog  # a side connection must not touch the output
        self._client = None
        self._feed = 0
        addrs = [regmap.encoder_address, regmap.encoder_address + 1]
        if regmap.pressure_address is not None:
            addrs += [regmap.pressure_address, regmap.pressure_address + 1]
        if regmap.heartbeat_address is not None:
            addrs.append(regmap.heartbeat_address)
        self._block = (min(addrs), max(addrs) - min(addrs) + 1)
        self.raw_max = regmap.raw_for_pressure(regmap.p_max_bar)

    def __repr__(self) -> str:
        return f"ModbusRig(modbus://{self.map.host}:{self.map.port})"

    def _call(self, what: str, fn, *args, **kw):
        try:
            r = fn(*args, device_id=self.map.device_id, **kw)
        except Exception as exc:  # pymodbus raises several exception types
            raise RigError(f"{self!r}: {what} failed: {exc}") from None
        if r.isError():
            raise RigError(f"{self!r}: {what} failed: {r}")
        return r

    def _open(self) -> None:
        from pymodbus.client import ModbusTcpClient

        m = self.map
        self._client = ModbusTcpClient(m.host, port=m.port, timeout=m.timeout_s, retries=0, reconnect_delay=0)
        if not self._client.connect():
            self._client.close()
            raise RigError(f"{self!r}: cannot connect")
        if self._configure_wd:
            self._call("watchdog setup", self._client.write_register, m.wd_timeout_address, int(m.wd_timeout_ms))
            self.feed()

    def _close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def _read(self) -> Reading:
        start, count = self._block
        r = self._call("read", self._client.read_input_registers, start, count=count)
        t = time.monotonic()
        regs = r.registers
        m = self.map
        enc = RegisterMap.unpack_i32(regs[m.encoder_address - start: m.encoder_address - start + 2])
        p = None
        if m.pressure_address is not None:
            p = RegisterMap.unpack_f32(regs[m.pressure_address - start: m.pressure_address - start + 2])
        seq = None if m.heartbeat_address is None else int(regs[m.heartbeat_address - start])
        return Reading(t=t, position_m=enc / m.counts_per_metre, pressure_bar=p, sequence=seq)

    def _write(self, pressure_bar: float) -> None:
        raw = min(max(self.map.raw_for_pressure(pressure_bar), 0), self.raw_max)
        self._call("write", self._client.write_register, self.map.ao_address, raw)

    def feed(self) -> None:
        """Write a new value to the watchdog's feed register (not on a side connection)."""
        if self._client is None:
            raise RigError(f"{self!r} is not open")
        if not self._configure_wd:
            return
        self._feed = (self._feed + 1) & 0xFFFF
        self._call("watchdog feed", self._client.write_register, self.map.wd_feed_address, self._feed)

    def commanded_bar(self) -> float | None:
        """The analog output register read back, bar."""
        if self._client is None:
            raise RigError(f"{self!r} is not open")
        ao = self._call("output read", self._client.read_holding_registers, self.map.ao_address, count=1)
        return self.map.pressure_for_raw(ao.registers[0])

    def status(self) -> dict:
        """Position, pressure and watchdog state, read once."""
        r = self.read()
        wd = self._call("watchdog status", self._client.read_input_registers, self.map.wd_status_address, count=1)
        ao = self._call("output read", self._client.read_holding_registers, self.map.ao_address, count=1)
        return {
            "position_m": r.position_m,
            "pressure_bar": r.pressure_bar,
            "output_bar": self.map.pressure_for_raw(ao.registers[0]),
            "watchdog_ok": bool(wd.registers[0]),
            "sequence": r.sequence,
        }

    def inject(self, code: int, param: int = 0) -> None:
        """Fault injection on the simulated rig server (registers 32-33; no effect on hardware maps)."""
        self._call("fault injection", self._client.write_registers, 32, [int(code) & 0xFFFF, int(param) & 0xFFFF])
