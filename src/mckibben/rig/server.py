"""A simulated rig that speaks Modbus (TCP, or RTU over a serial line): the twin in real time behind the map.

``mckibben rig serve-sim --preset rayon --load-kg 5`` runs it. It binds
127.0.0.1 (port 0 by default: it prints the port it got) and refuses any
other address unless told explicitly (``allow_remote``; the CLI then warns).
With a map whose ``transport`` is ``"rtu"`` it answers Modbus RTU on the
map's ``serial_port`` instead (``--transport rtu --port /dev/ttyX --baud
115200``): a serial line has one master, so the lease is held by that line.

:class:`SimJointServer` serves an antagonistic joint
(``serve-sim --plant joint --preset laas-elbow``) on a
:class:`~mckibben.rig.regmap.JointRegisterMap`: two pressure outputs, the
angle on the encoder, advanced in real time by
:class:`~mckibben.rig.simulated.JointStepper`. Its *safe state*, fixed at
start (``--safe-state vent|hold-p0``, ``--p0 BAR``), is what both outputs
go to when the watchdog trips, the master goes or releases its lease:
both vented (the joint falls limp under gravity), or both at ``P0``. It is
published read-only in the map's ``[safe_state]`` registers, so that a
client can check it agrees with its own; no client can change it or
switch the watchdog off.

Modbus has no authentication, so the server defends the rig by design:

* **One master.** Command registers (the analog output and the watchdog
  feed) accept writes only from the connection that holds the *lease*. A
  client takes the lease by writing a nonzero token to the claim register
  while no lease is live; every watchdog feed renews it; writing 0 releases
  it (and vents). It is lost when the owner disconnects or stops feeding
  for the watchdog timeout: the output then goes to 0 and the watchdog
  status reads 0 until a client claims again (explicit recovery). A write
  from any other connection is refused with exception 6 (device busy).
* **Configuration is not a command.** The watchdog timeout (1 to
  :data:`~mckibben.rig.regmap.WD_MAX_MS` ms), the pressure limit and the
  register map are fixed when the server starts; their registers are
  read-only (exception 2, illegal address, on a write).
* **Out of range is refused, not clamped.** An output above the raw value
  of ``p_max_bar`` is refused with exception 3 (illegal value).
* **Fault injection is opt-in.** Registers 32 (fault code) and 33
  (parameter) exist only when the server is started with
  ``fault_injection=True`` (``--fault-injection``); the lease status says so.

Every refusal is counted in the lease status block (``[lease]
status_address``, five registers): lease held (0/1), refused writes from
non-owners, refused out-of-range values, refused writes to read-only
registers, fault injection enabled (0/1).

=====  ===========  ===================================================
code   name         effect
=====  ===========  ===================================================
0      none         clear faults
1      jump         add ``param`` counts to the encoder (a slip)
2      garbage      random encoder values on every read
3      nan          the pressure register reads NaN
4      freeze       encoder and heartbeat stop updating
5      drop         close every connection and stop listening for ``param`` ms
6      delay        answer every request ``param`` ms late
7      override     set the output to raw ``param``, bypassing the lease (a
                    second writer on a coupler that has no lease)
=====  ===========  ===================================================
"""

from __future__ import annotations

import asyncio
import contextvars
import random
import time

from ..errors import ParameterError
from ..models.joint_plant import JointPlant
from ..models.mckibben import BAR
from ..models.rig import TwinPlant
from .base import SAFE_STATES, RigError
from .regmap import JointRegisterMap, RegisterMap
from .simulated import JointStepper, TwinStepper

__all__ = ["SimRigServer", "SimJointServer", "FAULT_CODES", "LOOPBACK", "FAULT_ADDRESS"]

FAULT_CODES = {"none": 0, "jump": 1, "garbage": 2, "nan": 3, "freeze": 4, "drop": 5, "delay": 6, "override": 7}
LOOPBACK = ("127.0.0.1", "::1", "localhost")
#: First of the two fault-injection registers (code, parameter).
FAULT_ADDRESS = 32
_NREG = 64
# The Modbus exception answering each kind of refused write (pymodbus ExcCodes names).
_REFUSAL = {"read_only": "ILLEGAL_ADDRESS", "out_of_range": "ILLEGAL_VALUE", "not_owner": "DEVICE_BUSY"}
# The connection (request handler) whose request is being served.
_CONNECTION: contextvars.ContextVar = contextvars.ContextVar("mckibben_connection", default=None)


def _server_class(owner: "SimRigServer"):
    """A Modbus TCP (or serial) server whose handlers tell ``owner`` which connection asks and when one goes."""
    from pymodbus.server import ModbusSerialServer, ModbusTcpServer
    from pymodbus.server.requesthandler import ServerRequestHandler

    base = ModbusSerialServer if owner.map.transport == "rtu" else ModbusTcpServer

    class _Handler(ServerRequestHandler):
        async def handle_request(self):
            _CONNECTION.set(self)  # this request runs in its own task: the value stays with it
            await super().handle_request()

        def callback_disconnected(self, exc):
            super().callback_disconnected(exc)
            owner._disconnected(self)

    class _Server(base):
        def callback_new_connection(self):
            return _Handler(self, self.trace_packet, self.trace_pdu, self.trace_connect)

    return _Server


class SimRigServer:
    """The twin served on a register map, with a single-master lease.

    Parameters
    ----------
    plant : TwinPlant
    regmap : RegisterMap
        Needs a ``[lease]`` table; its watchdog timeout (ms) and ``p_max_bar``
        are fixed for the server's lifetime.
    host, port : str, int
        Where to listen (port 0: any free port).
    allow_remote : bool
        Needed to bind anything but loopback.
    fault_injection : bool
        Expose the fault-injection registers (tests only).
    tick_s : float
        Period of the real-time twin stepping, s.
    """

    def __init__(self, plant: TwinPlant, regmap: RegisterMap, *, host: str = "127.0.0.1", port: int = 0,
                 allow_remote: bool = False, fault_injection: bool = False, tick_s: float = 0.001) -> None:
        if host not in LOOPBACK and not allow_remote:
            raise ParameterError(
                f"`host` must be a loopback address unless allow_remote is set; got {host!r}"
            )
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ParameterError(f"`port` must be a whole number in [0, 65535] (0: any free port); got {port!r}")
        _check_layout(regmap)
        self.plant = plant
        self.map = regmap
        self.host, self.port = host, port
        self.tick_s = tick_s
        self.fault_injection = bool(fault_injection)
        self.stepper = self._make_stepper()
        self.regs = [0] * _NREG
        self.regs[regmap.wd_timeout_address] = regmap.wd_timeout_ms
        self.raw_max = regmap.raw_for_pressure(regmap.p_max_bar)
        self.fault, self.param = 0, 0
        self.enc_offset = 0
        self.wd_timeout = regmap.wd_timeout_ms / 1000.0
        self.last_feed = time.monotonic()
        self.tripped = False
        self.owner = None
        self.refused = {"not_owner": 0, "out_of_range": 0, "read_only": 0}
        self.seq = 0
        self._frozen: tuple[int, int] | None = None
        self._server = None
        self.listening: list[str] = []
        self._outputs = self._output_addresses()
        self._safe_raw = self._safe_raws()
        writable = {*self._outputs, regmap.wd_feed_address, regmap.lease_claim_address}
        if self.fault_injection:
            writable |= {FAULT_ADDRESS, FAULT_ADDRESS + 1}
        self._writable = frozenset(writable)

    # -- what a joint server overrides ------------------------------------------------
    def _make_stepper(self):
        return TwinStepper(self.plant)

    def _output_addresses(self) -> tuple[int, ...]:
        return (self.map.ao_address,)

    def _safe_raws(self) -> tuple[int, ...]:
        """The raw outputs of the device's safe state (vent: 0)."""
        return (0,)

    def _counts(self) -> int:
        return int(round(self.stepper.position * self.map.counts_per_metre))

    def _image_pressures(self, nan: bool) -> None:
        m = self.map
        if m.pressure_address is not None:
            p_bar = float("nan") if nan else self.stepper.pressure / BAR
            self.regs[m.pressure_address:m.pressure_address + 2] = RegisterMap.pack_f32(p_bar)

    def _command_stepper(self, raws: tuple[int, ...]) -> None:
        self.stepper.command(self.map.pressure_for_raw(raws[0]) * BAR)

    def remote_warning(self) -> str | None:
        """A warning naming the interfaces listened on, when they are not loopback only (else None)."""
        if self.map.transport == "rtu" or self.host in LOOPBACK:
            return None
        return (f"listening on {', '.join(self.listening)}, reachable from other hosts; Modbus has no "
                f"authentication: anyone who reaches this port can read the rig and claim its command lease. "
                f"Prefer loopback and an SSH tunnel (ssh -L 5020:127.0.0.1:PORT righost)")

    # -- register image ---------------------------------------------------------
    def _image(self) -> None:
        m = self.map
        counts = self._counts() + self.enc_offset
        seq = self.seq
        if self.fault == FAULT_CODES["freeze"]:
            if self._frozen is None:
                self._frozen = (counts, seq)
            counts, seq = self._frozen
        else:
            self._frozen = None
        if self.fault == FAULT_CODES["garbage"]:
            counts = random.randint(-(1 << 31), (1 << 31) - 1)
        a = m.encoder_address
        self.regs[a:a + 2] = RegisterMap.pack_i32(counts)
        self._image_pressures(self.fault == FAULT_CODES["nan"])
        if m.heartbeat_address is not None:
            self.regs[m.heartbeat_address] = seq & 0xFFFF
        self.regs[m.wd_status_address] = 0 if self.tripped else 1
        s = m.lease_status_address
        self.regs[s:s + 5] = [int(self.owner is not None), *(min(v, 0xFFFF) for v in self.refused.values()),
                              int(self.fault_injection)]

    async def _action(self, function_code, start_address, address, count, current_registers, set_values):
        touches_faults = set_values is not None and address <= FAULT_ADDRESS + 1 and address + count > FAULT_ADDRESS
        if self.fault == FAULT_CODES["delay"] and self.param > 0 and not touches_faults:
            await asyncio.sleep(self.param / 1000.0)
        if set_values is not None:
            values = [int(v) for v in set_values]
            refusal = self._refusal(_CONNECTION.get(), address, values)
            if refusal is not None:
                return refusal
            self._apply(_CONNECTION.get(), address, values)
            return None
        self._image()
        for i in range(len(current_registers)):
            a = start_address + i
            if 0 <= a < _NREG:
                current_registers[i] = self.regs[a]
        return None

    def _refusal(self, conn, address: int, values: list[int]):
        """The exception code refusing this write (counted), or None; nothing is written on a refusal."""
        m = self.map
        for i, v in enumerate(values):
            a = address + i
            if a not in self._writable:
                why = "read_only"
            elif (a in self._outputs or a == m.wd_feed_address) and (self.owner is None or conn is not self.owner):
                why = "not_owner"
            elif a == m.lease_claim_address and self.owner is not None and conn is not self.owner:
                why = "not_owner"
            elif a in self._outputs and v > self.raw_max:
                why = "out_of_range"
            elif a == FAULT_ADDRESS and v not in FAULT_CODES.values():
                why = "out_of_range"
            else:
                continue
            from pymodbus.constants import ExcCodes  # pymodbus passes a refusal on only as an ExcCodes member

            self.refused[why] += 1
            return ExcCodes[_REFUSAL[why]]
        return None

    def _apply(self, conn, address: int, values: list[int]) -> None:
        m = self.map
        for i, v in enumerate(values):
            a = address + i
            self.regs[a] = v
            if a == m.lease_claim_address:
                if v:
                    self.owner, self.last_feed, self.tripped = conn, time.monotonic(), False
                else:
                    self._release(tripped=False)
            elif a == m.wd_feed_address:
                self.last_feed = time.monotonic()
        if address <= FAULT_ADDRESS + 1 and address + len(values) > FAULT_ADDRESS:
            self._set_fault(self.regs[FAULT_ADDRESS], self.regs[FAULT_ADDRESS + 1])  # once per request
        self._apply_output()

    def _release(self, *, tripped: bool) -> None:
        """End the lease and go to the safe state (vent); ``tripped`` marks the watchdog status as failed."""
        self.owner = None
        self.tripped = self.tripped or tripped
        for a, raw in zip(self._outputs, self._safe_raw):
            self.regs[a] = raw
        self._apply_output()

    def _disconnected(self, conn) -> None:
        if conn is self.owner:
            self._release(tripped=True)  # the master went away without releasing: vent now

    def _set_fault(self, code: int, param: int) -> None:
        self.fault, self.param = code, param
        if code == FAULT_CODES["jump"]:
            self.enc_offset += param if param < 32768 else param - 65536
        if code == FAULT_CODES["drop"]:
            asyncio.get_running_loop().create_task(self._drop(param / 1000.0 if param else 1.0))
        if code == FAULT_CODES["override"]:
            self.regs[self.map.ao_address] = min(param, self.raw_max)

    def _apply_output(self) -> None:
        raws = self._safe_raw if self.tripped else tuple(self.regs[a] for a in self._outputs)
        self._command_stepper(raws)

    async def _drop(self, seconds: float) -> None:
        if self._server is not None:
            await self._server.shutdown()
            self._server = None
        await asyncio.sleep(seconds)
        self.fault = 0
        await self._listen()

    # -- real time ------------------------------------------------------------------
    async def _tick(self) -> None:
        last = time.monotonic()
        grace_until = 0.0
        while True:
            await asyncio.sleep(self.tick_s)
            now = time.monotonic()
            if now - last > 0.05:
                # This process was not scheduled (a loaded host): requests, feeds among them, may wait
                # unread in the socket. A device does not stall like this, so let them in before judging.
                grace_until = now + 0.02
            if self.owner is not None and now - self.last_feed > self.wd_timeout and now >= grace_until:
                self._release(tripped=True)
            self.stepper.advance(min(now - last, 0.05))
            last = now
            if self.fault != FAULT_CODES["freeze"]:
                self.seq += 1

    async def _listen(self) -> None:
        from pymodbus.simulator import DataType, SimData, SimDevice

        m = self.map
        dev = SimDevice(
            m.device_id,
            simdata=[SimData(0, count=_NREG, values=0, datatype=DataType.REGISTERS)],
            action=self._action,
        )
        if m.transport == "rtu":
            from pymodbus.framer import FramerType

            self._server = _server_class(self)(dev, framer=FramerType.RTU, port=m.serial_port, baudrate=m.baudrate)
            why = "not available"
            try:
                ok = await self._server.listen()
            except OSError as exc:  # pyserial's SerialException is an OSError
                ok, why = False, exc
            if not ok:
                self._server = None
                raise RigError(f"cannot open the serial line {m.serial_port} ({why})")
            self.listening = [m.where]
            return
        self._server = _server_class(self)(dev, address=(self.host, self.port))
        if not await self._server.listen():
            self._server = None
            raise RigError(f"cannot listen on {self.host}:{self.port} (address in use or not available here)")
        socks = self._server.transport.sockets
        self.port = socks[0].getsockname()[1]
        self.listening = [_address(s.getsockname()) for s in socks]

    async def serve(self, on_ready=None, stop: asyncio.Event | None = None) -> None:
        """Listen and run the twin until ``stop`` is set (or forever)."""
        self._make_stepper().advance(self.tick_s)  # load the compiled plant before any client waits on it
        await self._listen()
        ticker = asyncio.get_running_loop().create_task(self._tick())
        if on_ready is not None:
            on_ready(self.host, self.port)
        try:
            if stop is None:
                await asyncio.Event().wait()
            else:
                await stop.wait()
        finally:
            ticker.cancel()
            if self._server is not None:
                await self._server.shutdown()


def _address(sockname) -> str:
    host, port = sockname[0], sockname[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _check_layout(m: RegisterMap) -> None:
    """The map must fit the server's 64 registers and name its lease registers."""
    if m.lease_claim_address is None or m.lease_status_address is None:
        raise ParameterError(
            "the simulated rig server needs a [lease] table (claim_address, status_address) in its map")
    spans = {"ao_address": 1, "encoder_address": 2, "pressure_address": 2, "heartbeat_address": 1,
             "wd_timeout_address": 1, "wd_feed_address": 1, "wd_status_address": 1, "lease_claim_address": 1,
             "lease_status_address": 5}
    if isinstance(m, JointRegisterMap):
        spans.update(ao2_address=1, pressure2_address=2, safe_address=2)
    used: dict[int, str] = {}
    for name, width in spans.items():
        a = getattr(m, name)
        if a is None:
            continue
        for r in range(a, a + width):
            if r >= FAULT_ADDRESS or r in used:
                raise ParameterError(
                    f"`{name}` = {a} overlaps {used.get(r, 'the fault registers 32-33')}; "
                    f"the server's map must use distinct registers below {FAULT_ADDRESS}")
            used[r] = name


class SimJointServer(SimRigServer):
    """The joint twin served on a :class:`~mckibben.rig.regmap.JointRegisterMap`, with a configured safe state.

    Parameters
    ----------
    plant : JointPlant
        Advanced under the two outputs' pressures (its own ``P0`` is not used:
        the client splits its command).
    regmap : JointRegisterMap
    safe_state : {"vent", "hold-p0"}
        Where both outputs go when the watchdog trips or the master goes:
        0 bar, or ``p0_bar`` on both. Fixed for the server's life.
    p0_bar : float
        The pressure ``"hold-p0"`` holds, bar (> 0 for it).
    **kw
        As :class:`SimRigServer` (host, port, allow_remote, fault_injection, tick_s).
    """

    def __init__(self, plant: JointPlant, regmap: JointRegisterMap, *, safe_state: str = "vent",
                 p0_bar: float = 0.0, **kw) -> None:
        if not isinstance(plant, JointPlant):
            raise ParameterError(f"`plant` must be a JointPlant; got {type(plant).__name__}")
        if not isinstance(regmap, JointRegisterMap):
            raise ParameterError("`regmap` must be a joint map (two outputs: [analog_output_2]); "
                                 f"got a {type(regmap).__name__}")
        from .._validate import validate_choice, validate_interval

        self.safe_state = validate_choice("safe_state", safe_state, SAFE_STATES)
        self.p0_bar = validate_interval("p0_bar", p0_bar, 0.0, regmap.p_max_bar, unit="bar")
        if self.safe_state == "hold-p0" and self.p0_bar <= 0.0:
            raise ParameterError("`p0_bar` must be > 0 bar for safe_state 'hold-p0'; got 0")
        (lo, hi), (map_lo, map_hi) = plant.joint.theta_range, regmap.angle_range_rad
        if lo < map_lo - 1e-9 or hi > map_hi + 1e-9:
            raise ParameterError(
                f"`regmap.angle_range_rad` = [{map_lo:g}, {map_hi:g}] rad must cover the joint's range of motion "
                f"[{lo:g}, {hi:g}] rad (its stops): give a map whose [encoder] angle_range_rad matches the plant")
        if abs(plant.p_max / BAR - regmap.p_max_bar) > 1e-6 * regmap.p_max_bar:
            raise ParameterError(f"`regmap.p_max_bar` ({regmap.p_max_bar:g}) must be the joint's full scale "
                                 f"({plant.p_max / BAR:g} bar)")
        super().__init__(plant, regmap, **kw)

    def _make_stepper(self):
        return JointStepper(self.plant)

    def _output_addresses(self) -> tuple[int, ...]:
        return (self.map.ao_address, self.map.ao2_address)

    def _safe_raws(self) -> tuple[int, ...]:
        raw = 0 if self.safe_state == "vent" else self.map.raw_for_pressure(self.p0_bar)
        return (raw, raw)

    def _counts(self) -> int:
        return int(round(self.stepper.angle * self.map.counts_per_rad))

    def _image_pressures(self, nan: bool) -> None:
        m = self.map
        p1, p2 = self.stepper.pressures
        for addr, p in ((m.pressure_address, p1), (m.pressure2_address, p2)):
            if addr is not None:
                self.regs[addr:addr + 2] = RegisterMap.pack_f32(float("nan") if nan else p / BAR)
        self.regs[m.safe_address:m.safe_address + 2] = list(self._safe_raw)

    def _command_stepper(self, raws: tuple[int, ...]) -> None:
        m = self.map
        self.stepper.command(m.pressure_for_raw(raws[0]) * BAR, m.pressure_for_raw(raws[1]) * BAR)
