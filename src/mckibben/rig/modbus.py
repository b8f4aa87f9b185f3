"""Modbus TCP backend (pymodbus client) for a rig described by a :class:`RegisterMap`.

Each cycle costs one read (output, encoder, pressure, heartbeat in one
block, so the loop sees the output the device holds at no extra cost) and
two writes (analog output, watchdog feed). Raw outputs are clamped to the
converter's current range here, below the bar clamp of :class:`Rig`.

A commanding connection takes the server's command lease on open (where
the map has a ``[lease]`` table), checks that the device watchdog is armed
and no longer than the map says, and releases the lease after venting on
close. It never writes the watchdog timeout: that is the device's
configuration, not a command.

Single master on real hardware
------------------------------
A plain Modbus TCP coupler has no lease: any host that reaches its port can
write its outputs. Get the same guarantee from the coupler's own settings
where it has them -- an IP allow-list (accept connections from the
controller's address only), a limit of one connection, or a watchdog
bound to one connection -- and keep it on a network only the controller
reaches. Where the coupler has none of these, this backend cannot stop a
second writer; it only notices one, because the loop reads the output back
every cycle and stops with ``command_mismatch``.
"""

from __future__ import annotations

import os
import time

from .base import Reading, Rig, RigError
from .regmap import RegisterMap

__all__ = ["ModbusRig"]

# What the Modbus exception codes mean on the simulated rig server (see rig/server.py).
_EXCEPTION_MEANING = {
    1: "illegal function",
    2: "register not writable (read-only or absent)",
    3: "value out of range",
    4: "device failure",
    6: "refused: another client holds the command lease",
}


class ModbusRig(Rig):
    """A rig on a Modbus TCP coupler.

    Parameters
    ----------
    regmap : RegisterMap
        Addresses, scalings, host and port.
    configure_watchdog : bool
        Command the rig: claim the command lease on open (where the map
        has one), check that the device watchdog is armed, and feed it
        every cycle (the device then vents by itself if this process stops
        feeding it). False for a side connection (status, fault injection)
        that must not keep the muscle alive; it does not vent on close either.
    """

    def __init__(self, regmap: RegisterMap, *, configure_watchdog: bool = True) -> None:
        super().__init__()
        self.map = regmap
        self.p_max_bar = regmap.p_max_bar
        self.stroke_m = tuple(regmap.stroke_m)
        self.watchdog_s = regmap.wd_timeout_ms / 1000.0
        self._configure_wd = configure_watchdog
        self.vent_on_close = configure_watchdog  # a side connection must not touch the output
        self._client = None
        self._feed = 0
        self._claimed = False
        addrs = [regmap.encoder_address, regmap.encoder_address + 1]
        if regmap.pressure_address is not None:
            addrs += [regmap.pressure_address, regmap.pressure_address + 1]
        if regmap.heartbeat_address is not None:
            addrs.append(regmap.heartbeat_address)
        # Read the output back in the same block when it is near (Modbus reads at most 125 registers).
        self._ao_in_block = max(addrs + [regmap.ao_address]) - min(addrs + [regmap.ao_address]) < 125
        if self._ao_in_block:
            addrs.append(regmap.ao_address)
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
            code = getattr(r, "exception_code", None)
            raise RigError(f"{self!r}: {what} failed: {_EXCEPTION_MEANING.get(code, r)} (Modbus exception {code})")
        return r

    def _open(self) -> None:
        from pymodbus.client import ModbusTcpClient

        m = self.map
        self._client = ModbusTcpClient(m.host, port=m.port, timeout=m.timeout_s, retries=0, reconnect_delay=0)
        if not self._client.connect():
            self._client.close()
            raise RigError(f"{self!r}: cannot connect")
        if not self._configure_wd:
            return
        try:
            if m.lease_claim_address is not None:
                self._call("command lease claim", self._client.write_register, m.lease_claim_address,
                           (os.getpid() & 0xFFFF) or 1)
                self._claimed = True
            self._check_watchdog()
            self.feed()
        except RigError:
            self._close()
            raise

    def _check_watchdog(self) -> None:
        m = self.map
        r = self._call("watchdog read", self._client.read_holding_registers, m.wd_timeout_address, count=1)
        ms = r.registers[0]
        if ms == 0 or ms > m.wd_timeout_ms:
            raise RigError(
                f"{self!r}: the device watchdog must be armed with a timeout in [1, {m.wd_timeout_ms}] ms "
                f"(the map's timeout_ms); it reads {ms} ms. Configure it on the device, not from this client")

    def _close(self) -> None:
        if self._client is not None:
            if self._claimed:
                try:
                    self._call("command lease release", self._client.write_register, self.map.lease_claim_address, 0)
                except RigError:
                    pass  # the server releases the lease on disconnect anyway
                self._claimed = False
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
        held = m.pressure_for_raw(regs[m.ao_address - start]) if self._ao_in_block else self.commanded_bar()
        return Reading(t=t, position_m=enc / m.counts_per_metre, pressure_bar=p, sequence=seq, command_bar=held)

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
        """Position, pressure, output, watchdog and (where the device has one) lease state, read once."""
        r = self.read()
        m = self.map
        wd = self._call("watchdog status", self._client.read_input_registers, m.wd_status_address, count=1)
        ms = self._call("watchdog read", self._client.read_holding_registers, m.wd_timeout_address, count=1)
        out = {
            "position_m": r.position_m,
            "pressure_bar": r.pressure_bar,
            "output_bar": r.command_bar,  # read with the sample (or read back by _read)
            "watchdog_ok": bool(wd.registers[0]),
            "watchdog_timeout_ms": int(ms.registers[0]),
            "sequence": r.sequence,
        }
        if m.lease_status_address is not None:
            ls = self._call("lease status", self._client.read_input_registers, m.lease_status_address, count=5)
            held, not_owner, out_of_range, read_only, injection = ls.registers
            out.update(lease_held=bool(held), refused_not_owner=not_owner, refused_out_of_range=out_of_range,
                       refused_read_only=read_only, fault_injection=bool(injection))
        return out

    def inject(self, code: int, param: int = 0) -> None:
        """Fault injection on a simulated rig server started with ``--fault-injection`` (registers 32-33)."""
        from .server import FAULT_ADDRESS

        try:
            self._call("fault injection", self._client.write_registers, FAULT_ADDRESS,
                       [int(code) & 0xFFFF, int(param) & 0xFFFF])
        except RigError as exc:
            if "(Modbus exception 2)" in str(exc):
                raise RigError(f"{self!r}: fault injection is off on this server "
                               f"(start it with `mckibben rig serve-sim --fault-injection`)") from None
            raise
