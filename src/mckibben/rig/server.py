"""A simulated rig that speaks Modbus TCP: the twin in real time behind the register map.

``mckibben rig serve-sim --preset rayon --load-kg 5`` runs it. It binds
127.0.0.1 (port 0 by default: it prints the port it got) and refuses any
other address unless told explicitly. A watchdog zeroes the pressure
output when it is not fed within its timeout; registers 32 (fault code)
and 33 (parameter) inject faults for tests:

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
=====  ===========  ===================================================
"""

from __future__ import annotations

import asyncio
import logging
import random
import time

from ..models.mckibben import BAR
from ..models.rig import TwinPlant
from .regmap import RegisterMap
from .simulated import TwinStepper

__all__ = ["SimRigServer", "FAULT_CODES", "LOOPBACK"]

logging.getLogger("pymodbus").setLevel(logging.CRITICAL)

FAULT_CODES = {"none": 0, "jump": 1, "garbage": 2, "nan": 3, "freeze": 4, "drop": 5, "delay": 6}
LOOPBACK = ("127.0.0.1", "::1", "localhost")
_NREG = 64
_FAULT_ADDR = 32


class SimRigServer:
    """The twin served on a register map.

    Parameters
    ----------
    plant : TwinPlant
    regmap : RegisterMap
    host, port : str, int
        Where to listen (port 0: any free port).
    allow_remote : bool
        Needed to bind anything but loopback.
    tick_s : float
        Period of the real-time twin stepping, s.
    """

    def __init__(self, plant: TwinPlant, regmap: RegisterMap, *, host: str = "127.0.0.1", port: int = 0,
                 allow_remote: bool = False, tick_s: float = 0.001) -> None:
        from ..errors import ParameterError

        if host not in LOOPBACK and not allow_remote:
            raise ParameterError(
                f"`host` must be a loopback address unless allow_remote is set; got {host!r}"
            )
        self.plant = plant
        self.map = regmap
        self.host, self.port = host, port
        self.tick_s = tick_s
        self.stepper = TwinStepper(plant)
        self.regs = [0] * _NREG
        self.fault, self.param = 0, 0
        self.enc_offset = 0
        self.wd_timeout = 0.0
        self.last_feed = time.monotonic()
        self.tripped = False
        self.seq = 0
        self._frozen: tuple[int, int] | None = None
        self._server = None

    # -- register image ---------------------------------------------------------
    def _image(self) -> None:
        m, st = self.map, self.stepper
        counts = int(round(st.position * m.counts_per_metre)) + self.enc_offset
        seq = self.seq
        if self.fault == FAULT_CODES["freeze"]:
            if self._frozen is None:
                self._frozen = (counts, seq)
            counts, seq = self._frozen
        else:
            self._frozen = None
        if self.fault == FAULT_CODES["garbage"]:
            counts = random.randint(-(1 << 31), (1 << 31) - 1)
        p_bar = st.pressure / BAR
        if self.fault == FAULT_CODES["nan"]:
            p_bar = float("nan")
        a = m.encoder_address
        self.regs[a:a + 2] = RegisterMap.pack_i32(counts)
        if m.pressure_address is not None:
            self.regs[m.pressure_address:m.pressure_address + 2] = RegisterMap.pack_f32(p_bar)
        if m.heartbeat_address is not None:
            self.regs[m.heartbeat_address] = seq & 0xFFFF
        self.regs[m.wd_status_address] = 0 if self.tripped else 1

    async def _action(self, function_code, start_address, address, count, current_registers, set_values):
        touches_faults = set_values is not None and address <= _FAULT_ADDR + 1 and address + count > _FAULT_ADDR
        if self.fault == FAULT_CODES["delay"] and self.param > 0 and not touches_faults:
            await asyncio.sleep(self.param / 1000.0)
        m = self.map
        if set_values is not None:
            for i, v in enumerate(set_values):
                a = address + i
                v = int(v)
                self.regs[a] = v
                if a == m.wd_feed_address:
                    self.last_feed = time.monotonic()
                    self.tripped = False
                elif a == m.wd_timeout_address:
                    self.wd_timeout = v / 1000.0
                    self.last_feed = time.monotonic()
                elif a == _FAULT_ADDR:
                    self._set_fault(v, self.regs[_FAULT_ADDR + 1])
                elif a == _FAULT_ADDR + 1:
                    self._set_fault(self.regs[_FAULT_ADDR], v)
            self._apply_output()
        else:
            self._image()
        for i in range(len(current_registers)):
            a = start_address + i
            if 0 <= a < _NREG:
                current_registers[i] = self.regs[a] if set_values is None else current_registers[i]
        return None

    def _set_fault(self, code: int, param: int) -> None:
        self.fault, self.param = code, param
        if code == FAULT_CODES["jump"]:
            self.enc_offset += param if param < 32768 else param - 65536
        if code == FAULT_CODES["drop"]:
            asyncio.get_running_loop().create_task(self._drop(param / 1000.0 if param else 1.0))

    def _apply_output(self) -> None:
        raw = 0 if self.tripped else self.regs[self.map.ao_address]
        self.stepper.command(self.map.pressure_for_raw(raw) * BAR)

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
        while True:
            await asyncio.sleep(self.tick_s)
            now = time.monotonic()
            if self.wd_timeout > 0 and not self.tripped and now - self.last_feed > self.wd_timeout:
                self.tripped = True
                self.regs[self.map.ao_address] = 0
                self._apply_output()
            self.stepper.advance(min(now - last, 0.05))
            last = now
            if self.fault != FAULT_CODES["freeze"]:
                self.seq += 1

    async def _listen(self) -> None:
        from pymodbus.server import ModbusTcpServer
        from pymodbus.simulator import DataType, SimData, SimDevice

        dev = SimDevice(
            self.map.device_id,
            simdata=[SimData(0, count=_NREG, values=0, datatype=DataType.REGISTERS)],
            action=self._action,
        )
        self._server = ModbusTcpServer(dev, address=(self.host, self.port))
        asyncio.get_running_loop().create_task(self._server.serve_forever())
        for _ in range(500):
            await asyncio.sleep(0.005)
            tr = getattr(self._server, "transport", None)
            if tr is not None and tr.sockets:
                self.port = tr.sockets[0].getsockname()[1]
                return
        raise RuntimeError("the Modbus server did not start listening")

    async def serve(self, on_ready=None, stop: asyncio.Event | None = None) -> None:
        """Listen and run the twin until ``stop`` is set (or forever)."""
        ticker = asyncio.get_running_loop().create_task(self._tick())
        await self._listen()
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
