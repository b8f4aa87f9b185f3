"""Register maps of Modbus rigs, read from TOML (see ``rig/maps/coupler.toml``).

Units on the wire: the analog output in raw counts of a current module
(``raw_full_scale`` counts = ``mA_full_scale`` mA), the converter mapping
``i_min..i_max`` mA to ``0..p_max_bar``; the encoder in counts, turned
into metres through the pulley (``counts_per_rev / (2 pi r)`` counts/m).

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
from importlib import resources
from pathlib import Path
from urllib.parse import urlparse

from .._validate import validate_finite, validate_interval, validate_positive
from ..errors import ParameterError

__all__ = ["RegisterMap", "load_register_map", "parse_rig_url", "PRESET_MAP", "WD_MAX_MS"]

PRESET_MAP = "coupler"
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

    def __post_init__(self) -> None:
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


def _is_real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _whole(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParameterError(f"`{name}` must be a whole number in [{lo}, {hi}]; got {value!r}")
    return value


_TABLES = {
    "modbus": {"host": "host", "port": "port", "device_id": "device_id", "timeout_s": "timeout_s"},
    "analog_output": {"address": "ao_address", "raw_full_scale": "ao_raw_full_scale",
                      "mA_full_scale": "ao_mA_full_scale", "i_min_mA": "i_min_mA", "i_max_mA": "i_max_mA",
                      "p_max_bar": "p_max_bar"},
    "encoder": {"address": "encoder_address", "counts_per_rev": "counts_per_rev",
                "pulley_radius_m": "pulley_radius_m", "stroke_m": "stroke_m"},
    "pressure_sensor": {"address": "pressure_address"},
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
    try:
        return RegisterMap(**kw)
    except (ParameterError, TypeError) as exc:
        raise ParameterError(f"{source}: {exc}") from None


def load_register_map(path=None) -> RegisterMap:
    """A rig file's register map, or the preset map when ``path`` is None."""
    if path is None:
        return _parse(resources.files(__package__).joinpath(f"maps/{PRESET_MAP}.toml").read_text(), f"preset:{PRESET_MAP}")
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ParameterError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{p}: not a rig TOML file (not UTF-8 text at byte {exc.start})") from None
    return _parse(text, str(p))


def parse_rig_url(spec: str) -> RegisterMap:
    """``modbus://HOST:PORT`` with the preset map, or a path to a rig TOML file."""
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

        return dataclasses.replace(load_register_map(None), host=host, port=port)
    return load_register_map(spec)
