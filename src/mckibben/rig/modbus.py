"""Modbus backends (pymodbus clients, TCP or RTU over a serial line) for rigs described by a register map.

:class:`ModbusRig` drives one muscle (:class:`RegisterMap`),
:class:`ModbusJointRig` an antagonistic joint (:class:`JointRegisterMap`:
two pressure outputs, one angle input). The map's ``transport`` picks the
client: ``"tcp"`` (``host``, ``port``) or ``"rtu"`` (``serial_port`` at
``baudrate`` baud, 8N1).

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

from .base import JointReading, JointRig, Reading, Rig, RigError
from .regmap import JointRegisterMap, RegisterMap

__all__ = ["ModbusRig", "ModbusJointRig"]

# What the Modbus exception codes mean on the simulated rig server (see rig/server.py).
_EXCEPTION_MEANING = {
    1: "illegal function",
    2: "register not writable (read-only or absent)",
    3: "value out of range",
    4: "device failure",
    6: "refused: another client holds the command lease",
}


def _client(m: RegisterMap):
    """The pymodbus client of a map's transport (not yet connected)."""
    if m.transport == "rtu":
        from pymodbus.client import ModbusSerialClient
        from pymodbus.framer import FramerType

        return ModbusSerialClient(m.serial_port, framer=FramerType.RTU, baudrate=m.baudrate, timeout=m.timeout_s,
                                  retries=0, reconnect_delay=0)
    from pymodbus.client import ModbusTcpClient

    return ModbusTcpClient(m.host, port=m.port, timeout=m.timeout_s, retries=0, reconnect_delay=0)


class _ModbusLink:
    """What every Modbus backend shares: connection, command lease, watchdog check and feed, status, faults.

    A mixin for :class:`ModbusRig` and :class:`ModbusJointRig`: ``self.map``
    is the register map, ``self._configure_wd`` says whether this
    connection commands the rig.
    """

    map: RegisterMap

    def _link_init(self, regmap: RegisterMap, configure_watchdog: bool) -> None:
        self.map = regmap
        self.p_max_bar = regmap.p_max_bar
        self.watchdog_s = regmap.wd_timeout_ms / 1000.0
        self._configure_wd = configure_watchdog
        self.vent_on_close = configure_watchdog  # a side connection must not touch the output
        self._client = None
        self._feed = 0
        self._claimed = False
        self.raw_max = regmap.raw_for_pressure(regmap.p_max_bar)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.map.where})"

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
        m = self.map
        self._client = _client(m)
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
            self._check_device()
            self.feed()
        except RigError:
            self._close()
            raise

    def _check_device(self) -> None:
        """Further checks of a commanding connection at open (none here)."""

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

    def _block_of(self, addrs: list[int], outputs: tuple[int, ...]) -> tuple[tuple[int, int], bool]:
        """``((start, count), outputs_in_block)``: one read covering ``addrs`` and, when near, the outputs."""
        near = max(addrs + list(outputs)) - min(addrs + list(outputs)) < 125  # Modbus reads at most 125
        if near:
            addrs = addrs + list(outputs)
        return (min(addrs), max(addrs) - min(addrs) + 1), near

    def feed(self) -> None:
        """Write a new value to the watchdog's feed register (not on a side connection)."""
        if self._client is None:
            raise RigError(f"{self!r} is not open")
        if not self._configure_wd:
            return
        self._feed = (self._feed + 1) & 0xFFFF
        self._call("watchdog feed", self._client.write_register, self.map.wd_feed_address, self._feed)

    def _status(self, r, out: dict) -> dict:
        """``out`` with the watchdog and (where the device has one) lease state, read once."""
        m = self.map
        wd = self._call("watchdog status", self._client.read_input_registers, m.wd_status_address, count=1)
        ms = self._call("watchdog read", self._client.read_holding_registers, m.wd_timeout_address, count=1)
        out.update(watchdog_ok=bool(wd.registers[0]), watchdog_timeout_ms=int(ms.registers[0]), sequence=r.sequence)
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


class ModbusRig(_ModbusLink, Rig):
    """A rig on a Modbus coupler (TCP or RTU, as its map says).

    Parameters
    ----------
    regmap : RegisterMap
        Addresses, scalings, transport (host and port, or serial line).
    configure_watchdog : bool
        Command the rig: claim the command lease on open (where the map
        has one), check that the device watchdog is armed, and feed it
        every cycle (the device then vents by itself if this process stops
        feeding it). False for a side connection (status, fault injection)
        that must not keep the muscle alive; it does not vent on close either.
    """

    def __init__(self, regmap: RegisterMap, *, configure_watchdog: bool = True) -> None:
        Rig.__init__(self)
        if isinstance(regmap, JointRegisterMap):
            from ..errors import ParameterError

            raise ParameterError("`regmap` is a joint map (two outputs): drive it with ModbusJointRig "
                                 "(`mckibben run --plant joint`)")
        self._link_init(regmap, configure_watchdog)
        self.stroke_m = tuple(regmap.stroke_m)
        addrs = [regmap.encoder_address, regmap.encoder_address + 1]
        if regmap.pressure_address is not None:
            addrs += [regmap.pressure_address, regmap.pressure_address + 1]
        if regmap.heartbeat_address is not None:
            addrs.append(regmap.heartbeat_address)
        # Read the output back in the same block when it is near.
        self._block, self._ao_in_block = self._block_of(addrs, (regmap.ao_address,))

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

    def commanded_bar(self) -> float | None:
        """The analog output register read back, bar."""
        if self._client is None:
            raise RigError(f"{self!r} is not open")
        ao = self._call("output read", self._client.read_holding_registers, self.map.ao_address, count=1)
        return self.map.pressure_for_raw(ao.registers[0])

    def status(self) -> dict:
        """Position, pressure, output, watchdog and (where the device has one) lease state, read once."""
        r = self.read()
        return self._status(r, {"position_m": r.position_m, "pressure_bar": r.pressure_bar,
                                "output_bar": r.command_bar})


class ModbusJointRig(_ModbusLink, JointRig):
    """An antagonistic joint rig on a Modbus coupler: two pressure outputs, the angle (rad) on the encoder.

    Each cycle costs one read (both outputs, encoder, both pressures and
    the heartbeat in one block) and three writes (two outputs, watchdog
    feed). A commanding connection checks at open that the device's safe
    state (its ``[safe_state]`` registers) is the one asked for here, and
    refuses to run otherwise: the safe state is the device's configuration,
    not a command, so this client cannot set it.

    Parameters
    ----------
    regmap : JointRegisterMap
    configure_watchdog : bool
        As for :class:`ModbusRig` (False: a side connection).
    safe_state : {"vent", "hold-p0"}
        Written on close, and expected of the device.
    p0_bar : float
        P0 of ``"hold-p0"``, bar.
    """

    def __init__(self, regmap: JointRegisterMap, *, configure_watchdog: bool = True, safe_state: str = "vent",
                 p0_bar: float = 0.0) -> None:
        JointRig.__init__(self)
        if not isinstance(regmap, JointRegisterMap):
            from ..errors import ParameterError

            raise ParameterError("`regmap` must be a joint map (two outputs: [analog_output_2]); "
                                 f"got a {type(regmap).__name__}")
        self._link_init(regmap, configure_watchdog)
        self.angle_range_rad = tuple(regmap.angle_range_rad)
        self._set_safe_state(safe_state, p0_bar)
        m = regmap
        addrs = [m.encoder_address, m.encoder_address + 1, m.safe_address, m.safe_address + 1]
        for a in (m.pressure_address, m.pressure2_address):
            if a is not None:
                addrs += [a, a + 1]
        if m.heartbeat_address is not None:
            addrs.append(m.heartbeat_address)
        self._block, self._ao_in_block = self._block_of(addrs, (m.ao_address, m.ao2_address))

    def _check_device(self) -> None:
        m = self.map
        r = self._call("safe state read", self._client.read_input_registers, m.safe_address, count=2)
        got = tuple(m.pressure_for_raw(v) for v in r.registers)
        want = self.safe_outputs()
        if any(abs(a - b) > 1e-3 * m.p_max_bar for a, b in zip(got, want)):
            raise RigError(
                f"{self!r}: the device's safe state holds ({got[0]:.3f}, {got[1]:.3f}) bar but this run's safe "
                f"state {self.safe_state!r} is ({want[0]:.3f}, {want[1]:.3f}) bar; configure the device with the "
                f"same (e.g. `mckibben rig serve-sim --plant joint --safe-state {self.safe_state} --p0 BAR`)")

    def _read(self) -> JointReading:
        start, count = self._block
        r = self._call("read", self._client.read_input_registers, start, count=count)
        t = time.monotonic()
        regs, m = r.registers, self.map

        def f32(a):
            return None if a is None else RegisterMap.unpack_f32(regs[a - start: a - start + 2])

        enc = RegisterMap.unpack_i32(regs[m.encoder_address - start: m.encoder_address - start + 2])
        seq = None if m.heartbeat_address is None else int(regs[m.heartbeat_address - start])
        if self._ao_in_block:
            held = (m.pressure_for_raw(regs[m.ao_address - start]), m.pressure_for_raw(regs[m.ao2_address - start]))
        else:
            held = self.commanded_bar()
        return JointReading(t=t, angle_rad=enc / m.counts_per_rad, p1_bar=f32(m.pressure_address),
                            p2_bar=f32(m.pressure2_address), sequence=seq, command_bar=held)

    def _write(self, p1_bar: float, p2_bar: float) -> None:
        m = self.map
        for what, addr, p in (("write muscle 1", m.ao_address, p1_bar), ("write muscle 2", m.ao2_address, p2_bar)):
            raw = min(max(m.raw_for_pressure(p), 0), self.raw_max)
            self._call(what, self._client.write_register, addr, raw)

    def commanded_bar(self) -> tuple[float, float] | None:
        """Both analog output registers read back, bar."""
        if self._client is None:
            raise RigError(f"{self!r} is not open")
        m = self.map
        out = []
        for a in (m.ao_address, m.ao2_address):
            r = self._call("output read", self._client.read_holding_registers, a, count=1)
            out.append(m.pressure_for_raw(r.registers[0]))
        return out[0], out[1]

    def status(self) -> dict:
        """Angle, pressures, outputs, safe state, watchdog and lease state, read once."""
        r = self.read()
        m = self.map
        safe = self._call("safe state read", self._client.read_input_registers, m.safe_address, count=2)
        return self._status(r, {"angle_rad": r.angle_rad, "p1_bar": r.p1_bar, "p2_bar": r.p2_bar,
                                "output1_bar": None if r.command_bar is None else r.command_bar[0],
                                "output2_bar": None if r.command_bar is None else r.command_bar[1],
                                "safe_state_bar": [m.pressure_for_raw(v) for v in safe.registers]})
