"""Register maps of Modbus rigs, read from TOML (see ``rig/maps/coupler.toml``).

Units on the wire: the analog output in raw counts of a current module
(``raw_full_scale`` counts = ``mA_full_scale`` mA), the converter mapping
``i_min..i_max`` mA to ``0..p_max_bar``; the encoder in counts, turned
into metres through the pulley (``counts_per_rev / (2 pi r)`` counts/m).
"""

from __future__ import annotations

import math
import struct
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from urllib.parse import urlparse

from .._validate import validate_positive
from ..errors import ParameterError

__all__ = ["RegisterMap", "load_register_map", "parse_rig_url", "PRESET_MAP"]

PRESET_MAP = "coupler"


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

    def __post_init__(self) -> None:
        validate_positive("p_max_bar", self.p_max_bar, "bar")
        validate_positive("pulley_radius_m", self.pulley_radius_m, "m")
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
}


def _parse(text: str, source: str) -> RegisterMap:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: not valid TOML: {exc}") from None
    kw = {}
    for table, body in doc.items():
        if table not in _TABLES:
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
        return _parse(p.read_text(), str(p))
    except OSError as exc:
        raise ParameterError(f"{p}: cannot be read ({exc.strerror or exc})") from None


def parse_rig_url(spec: str) -> RegisterMap:
    """``modbus://HOST:PORT`` with the preset map, or a path to a rig TOML file."""
    if spec.startswith("modbus://"):
        u = urlparse(spec)
        if not u.hostname or not u.port:
            raise ParameterError(f"`rig` URL must look like modbus://HOST:PORT; got {spec!r}")
        import dataclasses

        return dataclasses.replace(load_register_map(None), host=u.hostname, port=u.port)
    return load_register_map(spec)
