"""Register maps of Modbus rigs, read from TOML (see ``rig/maps/coupler.toml``).

Units on the wire: the analog output in raw counts of a current module
(``raw_full_scale`` counts = ``mA_full_scale`` mA), the converter mapping
``i_min..i_max`` mA to ``0..p_max_bar``; the encoder in counts, turned
into metres through the pulley (``counts_per_rev / (2 pi r)`` counts/m).

A joint rig's map (``rig/maps/joint.toml``, a :class:`JointRegisterMap`)
has a second analog output (``[analog_output_2]``, muscle 2, the same
scaling as muscle 1's), an optional second pressure sensor, the device's
safe-state registers (``[safe_state]``: the raw outputs it falls back to
when its watchdog trips) and an encoder on the joint axis, read in rad
(``counts_per_rev / (2 pi)`` counts/rad) within ``angle_range_rad``.

``[modbus] transport`` is ``"tcp"`` (``host``, ``port``) or ``"rtu"``
(Modbus RTU over the serial line ``serial_port`` at ``baudrate`` baud,
8 data bits, no parity, 1 stop bit).

The optional ``[lease]`` table names the command-lease registers of the
simulated rig server (see :mod:`mckibben.rig.server`); a map without it
describes a device that has no lease (a plain coupler), whose
single-master guarantee has to come from the coupler's own settings.
"""

from __future__ import annotations

import math
import struct
import tomllib
from dataclasses import dataclass
from typing import ClassVar
from importlib import resources
from pathlib import Path
from urllib.parse import urlparse

from .._validate import validate_finite, validate_interval, validate_positive
from ..errors import ParameterError

__all__ = ["RegisterMap", "JointRegisterMap", "load_register_map", "parse_rig_url", "PRESET_MAP", "JOINT_MAP",
           "WD_MAX_MS", "TRANSPORTS"]

PRESET_MAP = "coupler"
#: The preset map of a joint rig (two pressure outputs, one angle input).
JOINT_MAP = "joint"
#: Modbus transports: TCP, or RTU over a serial line.
TRANSPORTS = ("tcp", "rtu")
#: Longest watchdog timeout a map may ask for, ms: a dead controller leaves the muscle pressurised at most this long.
WD_MAX_MS = 1000


@dataclass(frozen=True)
class RegisterMap:
    """Addresses and scalings of one rig (all addresses 0-based 16-bit registers)."""

    host: str = "127.0.0.1"
    port: int = 502
    device_id: int = 1
    timeout_s: float = 0.2
    ao_address: int = 0
    ao_raw_full_scale: int = 32767
    ao_mA_full_scale: float = 20.0
    i_min_mA: float = 2.0
    i_max_mA: float = 20.0
    p_max_bar: float = 5.0
    encoder_address: int = 1
    counts_per_rev: int = 20000
    pulley_radius_m: float = 0.02
    stroke_m: tuple[float, float] = (0.0, 0.134)
    pressure_address: int | None = 3
    heartbeat_address: int | None = 5
    wd_timeout_address: int = 16
    wd_feed_address: int = 17
    wd_status_address: int = 18
    wd_timeout_ms: int = 300
    lease_claim_address: int | None = None
    lease_status_address: int | None = None
    transport: str = "tcp"
    serial_port: str | None = None
    baudrate: int = 115200

    #: Pressure outputs (muscles) the map drives.
    outputs: ClassVar[int] = 1

    def __post_init__(self) -> None:
        if self.transport not in TRANSPORTS:
            raise ParameterError(f"`transport` must be one of {', '.join(TRANSPORTS)}; got {self.transport!r}")
        if self.transport == "rtu" and (not isinstance(self.serial_port, str) or not self.serial_port):
            raise ParameterError(f"`serial_port` must name a serial device (e.g. /dev/ttyUSB0) for transport rtu; "
                                 f"got {self.serial_port!r}")
        _whole("baudrate", self.baudrate, 300, 4_000_000)
        if not isinstance(self.host, str) or not self.host:
            raise ParameterError(f"`host` must be a host name or address; got {self.host!r}")
        _whole("port", self.port, 1, 65535)
        _whole("device_id", self.device_id, 0, 255)
        validate_interval("timeout_s", self.timeout_s, 0.0, 10.0, unit="s", open_lo=True)
        for name in ("ao_address", "encoder_address", "pressure_address", "heartbeat_address", "wd_timeout_address",
                     "wd_feed_address", "wd_status_address", "lease_claim_address", "lease_status_address"):
            if getattr(self, name) is not None:
                _whole(name, getattr(self, name), 0, 65535)
        _whole("ao_raw_full_scale", self.ao_raw_full_scale, 1, 65535)
        _whole("counts_per_rev", self.counts_per_rev, 1, 2**31 - 1)
        _whole("wd_timeout_ms", self.wd_timeout_ms, 1, WD_MAX_MS)
        validate_positive("ao_mA_full_scale", self.ao_mA_full_scale, "mA")
        validate_finite("i_min_mA", self.i_min_mA)
        validate_finite("i_max_mA", self.i_max_mA)
        validate_positive("p_max_bar", self.p_max_bar, "bar")
        validate_positive("pulley_radius_m", self.pulley_radius_m, "m")
        st = self.stroke_m
        if (not isinstance(st, tuple) or len(st) != 2 or not all(map(_is_real, st))
                or not all(map(math.isfinite, st)) or not 0.0 <= st[0] < st[1] < 1.0):
            raise ParameterError(f"`stroke_m` must be a pair [lo, hi] of m with 0 <= lo < hi < 1; got {st!r}")
        if not self.i_max_mA > self.i_min_mA >= 0:
            raise ParameterError(f"`i_min_mA`, `i_max_mA` must satisfy 0 <= min < max; got {self.i_min_mA}, {self.i_max_mA}")
        if self.i_max_mA > self.ao_mA_full_scale:
            raise ParameterError(
                f"`i_max_mA` must be <= mA_full_scale = {self.ao_mA_full_scale:g}; got {self.i_max_mA:g}"
            )

    @property
    def where(self) -> str:
        """Where the device is: ``modbus://HOST:PORT`` or ``modbus-rtu:PORT@BAUD``."""
        if self.transport == "rtu":
            return f"modbus-rtu:{self.serial_port}@{self.baudrate}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"modbus://{host}:{self.port}"

    @property
    def counts_per_metre(self) -> float:
        """Encoder counts per metre of contraction."""
        return self.counts_per_rev / (2.0 * math.pi * self.pulley_radius_m)

    def raw_for_pressure(self, pressure_bar: float) -> int:
        """Analog-output raw value for a pressure in bar, clamped to the converter's range."""
        p = min(max(float(pressure_bar), 0.0), self.p_max_bar)
        mA = self.i_min_mA + p / self.p_max_bar * (self.i_max_mA - self.i_min_mA)
        return int(round(mA / self.ao_mA_full_scale * self.ao_raw_full_scale))

    def pressure_for_raw(self, raw: int) -> float:
        """Converter set pressure, bar, for a raw output (0 below i_min: the converter vents)."""
        mA = raw / self.ao_raw_full_scale * self.ao_mA_full_scale
        frac = (mA - self.i_min_mA) / (self.i_max_mA - self.i_min_mA)
        return min(max(frac, 0.0), 1.0) * self.p_max_bar

    @staticmethod
    def pack_i32(value: int) -> list[int]:
        """Two registers, low word first."""
        v = int(value) & 0xFFFFFFFF
        return [v & 0xFFFF, v >> 16]

    @staticmethod
    def unpack_i32(regs) -> int:
        v = (int(regs[1]) << 16) | int(regs[0])
        return v - (1 << 32) if v & 0x80000000 else v

    @staticmethod
    def pack_f32(value: float) -> list[int]:
        (v,) = struct.unpack("<I", struct.pack("<f", value))
        return [v & 0xFFFF, v >> 16]

    @staticmethod
    def unpack_f32(regs) -> float:
        v = (int(regs[1]) << 16) | int(regs[0])
        return struct.unpack("<f", struct.pack("<I", v))[0]


@dataclass(frozen=True)
class JointRegisterMap(RegisterMap):
    """The map of an antagonistic joint rig: two pressure outputs, one angle input (see ``rig/maps/joint.toml``).

    Both outputs share the scaling of :class:`RegisterMap`'s analog output
    (``i_min_mA..i_max_mA`` mA for ``0..p_max_bar`` bar). The encoder is on
    the joint axis: ``counts_per_rev`` counts per revolution, the angle in
    rad within ``angle_range_rad``. ``pulley_radius_m`` and ``stroke_m``
    do not apply.

    Parameters
    ----------
    ao2_address : int
        Analog output of muscle 2 (the antagonist).
    pressure2_address : int or None
        Muscle 2's pressure, float32 in bar (two registers), if measured.
    safe_address : int
        Two read-only registers: the raw outputs (muscle 1, muscle 2) the
        device holds once its watchdog trips or the master goes (its safe
        state: 0 to vent, the raw value of P0 to hold it).
    angle_range_rad : (float, float)
        Reachable joint angles, rad (the stops), at most one revolution
        wide; the encoder's frame, so not necessarily within [-pi, pi]
        (the laas-elbow's reaches 3.66 rad).
    """

    ao2_address: int = 6
    pressure2_address: int | None = 7
    safe_address: int = 9
    angle_range_rad: tuple[float, float] = (-1.5, 3.66)

    outputs: ClassVar[int] = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("ao2_address", "pressure2_address", "safe_address"):
            if getattr(self, name) is not None:
                _whole(name, getattr(self, name), 0, 65535)
        ar = self.angle_range_rad
        if (not isinstance(ar, tuple) or len(ar) != 2 or not all(map(_is_real, ar))
                or not all(map(math.isfinite, ar)) or not ar[0] < ar[1] <= ar[0] + 2.0 * math.pi):
            raise ParameterError(
                f"`angle_range_rad` must be a pair [lo, hi] of rad with lo < hi <= lo + 2 pi (at most one "
                f"revolution); got {ar!r}")

    @property
    def counts_per_rad(self) -> float:
        """Encoder counts per radian of the joint."""
        return self.counts_per_rev / (2.0 * math.pi)


_JOINT_ONLY = ("ao2_address", "pressure2_address", "safe_address", "angle_range_rad")
"""Fields only a joint map has: any of them in a file makes it a :class:`JointRegisterMap`."""


def _is_real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _whole(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParameterError(f"`{name}` must be a whole number in [{lo}, {hi}]; got {value!r}")
    return value


_TABLES = {
    "modbus": {"host": "host", "port": "port", "device_id": "device_id", "timeout_s": "timeout_s",
               "transport": "transport", "serial_port": "serial_port", "baudrate": "baudrate"},
    "analog_output": {"address": "ao_address", "raw_full_scale": "ao_raw_full_scale",
                      "mA_full_scale": "ao_mA_full_scale", "i_min_mA": "i_min_mA", "i_max_mA": "i_max_mA",
                      "p_max_bar": "p_max_bar"},
    "encoder": {"address": "encoder_address", "counts_per_rev": "counts_per_rev",
                "pulley_radius_m": "pulley_radius_m", "stroke_m": "stroke_m", "angle_range_rad": "angle_range_rad"},
    "pressure_sensor": {"address": "pressure_address"},
    "analog_output_2": {"address": "ao2_address"},
    "pressure_sensor_2": {"address": "pressure2_address"},
    "safe_state": {"address": "safe_address"},
    "heartbeat": {"address": "heartbeat_address"},
    "watchdog": {"timeout_address": "wd_timeout_address", "feed_address": "wd_feed_address",
                 "status_address": "wd_status_address", "timeout_ms": "wd_timeout_ms"},
    "lease": {"claim_address": "lease_claim_address", "status_address": "lease_status_address"},
}


def _parse(text: str, source: str) -> RegisterMap:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: not valid TOML: {exc}") from None
    kw = {}
    for table, body in doc.items():
        if table not in _TABLES or not isinstance(body, dict):
            raise ParameterError(f"{source}: unknown table [{table}]; allowed: {', '.join(_TABLES)}")
        for key, val in body.items():
            if key not in _TABLES[table]:
                raise ParameterError(f"{source}: unknown key `[{table}] {key}`; allowed: {', '.join(_TABLES[table])}")
            kw[_TABLES[table][key]] = tuple(val) if isinstance(val, list) else val
    joint = [k for k in _JOINT_ONLY if k in kw]
    if joint and "ao2_address" not in kw:
        raise ParameterError(f"{source}: `{joint[0]}` belongs to a joint map, which needs [analog_output_2] address")
    try:
        return (JointRegisterMap if joint else RegisterMap)(**kw)
    except (ParameterError, TypeError) as exc:
        raise ParameterError(f"{source}: {exc}") from None


def load_register_map(path=None, *, preset: str = PRESET_MAP) -> RegisterMap:
    """A rig file's register map, or the preset map ``preset`` (``"coupler"`` or ``"joint"``) when ``path`` is None."""
    if path is None:
        if preset not in (PRESET_MAP, JOINT_MAP):
            raise ParameterError(f"`preset` must be {PRESET_MAP!r} or {JOINT_MAP!r}; got {preset!r}")
        return _parse(resources.files(__package__).joinpath(f"maps/{preset}.toml").read_text(), f"preset:{preset}")
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ParameterError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{p}: not a rig TOML file (not UTF-8 text at byte {exc.start})") from None
    return _parse(text, str(p))


def parse_rig_url(spec: str, *, preset: str = PRESET_MAP) -> RegisterMap:
    """``modbus://HOST:PORT`` with the preset map ``preset``, or a path to a rig TOML file."""
    if spec.startswith("modbus://"):
        try:
            u = urlparse(spec)
            host, port = u.hostname, u.port
        except ValueError as exc:  # a bad IPv6 literal, a port outside 0-65535
            raise ParameterError(
                f"`rig` URL must look like modbus://HOST:PORT (port 1-65535); got {spec!r}: {exc}") from None
        if not host or not port:
            raise ParameterError(f"`rig` URL must look like modbus://HOST:PORT (port 1-65535); got {spec!r}")
        import dataclasses

        return dataclasses.replace(load_register_map(None, preset=preset), host=host, port=port)
    return load_register_map(spec)
