"""The paper's three prototypes, and muscle/rig files a user writes, in TOML.

A **muscle file** has a ``[muscle]`` table (``length_m``, ``radius_m``,
``braid_angle_deg``, optionally ``k``, ``bladder_stiffness_N_per_m``,
``name``) and a ``[friction]`` table (``law``, a registered friction law,
``"textile"`` by default; for it ``fs_5bar_N``, ``fk_5bar_N`` or
``fk_over_fs``, ``vk_m_per_s``; other laws take
their dataclass fields as keys, SI, at full-scale pressure). A **rig file** adds ``[pneumatics]`` and
``[mechanics]`` (missing ones take the default rig of
:class:`~mckibben.models.pneumatics.PneumaticChain` and
:class:`~mckibben.models.rig.RigMechanics`), and may carry a ``[control]``
table with the tuned gain ``k_i_bar_per_m_s``. Unknown tables or keys,
wrong types and physically impossible values are refused with a message
naming the file and the key.

The shipped presets (``rayon``, ``plastic``, ``metal``) say, key by key,
where each number comes from: Table 1, Section 3.1/3.2, or our assumption.

References
----------
Tondu 2014, Table 1, Sections 3.1-3.2.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from numbers import Real
from pathlib import Path

from ..._validate import validate_interval, validate_nonnegative, validate_positive
from ...errors import ParameterError, PresetError
from ..mckibben import MAGIC_ANGLE_DEG, TonduLopezMuscle
from ..pneumatics import IPConverter, Orifice, PneumaticChain
from ..rig import RigMechanics, SleeveFriction, TwinPlant
from ._friction import FRICTION_KEYS, parse_friction, sleeve_of

__all__ = ["PRESET_NAMES", "PresetError", "RigPreset", "load_preset", "load_file", "parse_text", "preset_text"]

PRESET_NAMES = ("rayon", "plastic", "metal")
"""The paper's three prototypes (Table 1), usable with :func:`load_preset`."""

_KEYS = {
    "muscle": {"name", "length_m", "radius_m", "braid_angle_deg", "k", "bladder_stiffness_N_per_m"},
    "friction": FRICTION_KEYS,
    "pneumatics": {
        "i_min_mA", "i_max_mA", "p_max_bar", "converter_time_constant_s",
        "sonic_conductance_m3_per_s_Pa", "critical_ratio", "polytropic_index",
        "dead_volume_m3", "temperature_K",
    },
    "mechanics": {
        "mobile_mass_kg", "pulley_radius_m", "pulley_inertia_kg_m2", "encoder_counts",
        "hard_stop_m", "period_s",
    },
    "control": {"paper_k_i", "k_i_bar_per_m_s", "tuning_load_kg", "tuning_step_m"},
    "calibration": None,
    "baseline": None,
}
"""Allowed keys per table; ``[calibration]`` and ``[baseline]`` (written by ``mckibben calibrate``) are read and
checked by :mod:`mckibben.analysis.calibration`, not here."""
_REQUIRED = {"muscle": ("length_m", "radius_m", "braid_angle_deg"), "friction": ()}
"""Required keys (the ``[friction]`` ones depend on its law: see ``_friction``)."""


@dataclass(frozen=True)
class RigPreset:
    """A muscle on a rig, as read from a preset or a file.

    Attributes
    ----------
    name : str
    muscle : TonduLopezMuscle
    bladder_stiffness : float
        N/m.
    friction : SleeveFriction
        The twin's sleeve friction, Eq. (6) scaled by ``p / p_max``.
    pneumatics : PneumaticChain
    mechanics : RigMechanics
    k_i : float or None
        Tuned gain, bar/(m s).
    paper_k_i : float or None
        The gain number printed in the paper.
    tuning_load_kg : float or None
    tuning_step : tuple of float or None
        (from, to), m.
    source : str
        ``preset:NAME`` or the file path.
    friction_law : a registered friction law, or None
        The ``[friction]`` table's law (``law = "NAME"``), forces in N at
        full-scale pressure ``p_max``.
    """

    name: str
    muscle: TonduLopezMuscle
    bladder_stiffness: float
    friction: SleeveFriction
    pneumatics: PneumaticChain
    mechanics: RigMechanics
    k_i: float | None = None
    paper_k_i: float | None = None
    tuning_load_kg: float | None = None
    tuning_step: tuple[float, float] | None = None
    source: str = ""
    friction_law: object = None

    def plant(self, load_mass: float) -> TwinPlant:
        """The twin with a load, kg."""
        return TwinPlant(
            muscle=self.muscle,
            friction=self.friction,
            pneumatics=self.pneumatics,
            mechanics=self.mechanics,
            load_mass=load_mass,
            bladder_stiffness=self.bladder_stiffness,
            name=self.name,
        )

    def controller_parameters(self, k_i: float | None = None) -> dict:
        """The pressure-unit integral controller's parameters, with ``k_i`` (bar/(m s)) or the tuned one.

        Returns ``{"k_i": bar/(m s), "p_max_bar": bar, "period": s}``, the
        arguments of ``mckibben.control.PressureController`` (the models
        layer does not import the controllers: build it there).

        Raises
        ------
        PresetError
            If neither ``k_i`` nor a tuned gain (``[control] k_i_bar_per_m_s``) is given.
        """
        k = self.k_i if k_i is None else k_i
        if k is None:
            raise PresetError(f"{self.source}: no tuned gain ([control] k_i_bar_per_m_s); pass k_i")
        return {"k_i": k, "p_max_bar": self.pneumatics.converter.p_max_bar, "period": self.mechanics.period}


def load_preset(name: str) -> RigPreset:
    """One of the paper's prototypes: ``"rayon"``, ``"plastic"`` or ``"metal"``."""
    return parse_text(preset_text(name), source=f"preset:{name}")


def preset_text(name: str) -> str:
    """The TOML text of one of the paper's prototypes (:data:`PRESET_NAMES`), comments included."""
    if name not in PRESET_NAMES:
        allowed = ", ".join(repr(n) for n in PRESET_NAMES)
        raise PresetError(f"`preset` must be one of {allowed}; got {name!r}")
    return resources.files(__name__).joinpath(f"{name}.toml").read_text(encoding="utf-8")


def read_toml_text(path, what: str) -> tuple[str, str]:
    """``(text, source)`` of a TOML file a user names (``what``: the kind of file, for the messages)."""
    if isinstance(path, str) and not path.strip():
        raise PresetError(f"`path` of a {what} must be non-empty; got {path!r}")
    if not isinstance(path, (str, os.PathLike)):
        raise PresetError(f"`path` of a {what} must be a file path (str or Path); got {type(path).__name__} {path!r:.60}")
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise PresetError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise PresetError(f"{p}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); expected TOML") from None
    return text, str(p)


def load_file(path) -> RigPreset:
    """Read a muscle or rig TOML file."""
    text, source = read_toml_text(path, "muscle or rig file")
    return parse_text(text, source=source)


def _num(src: str, table: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise PresetError(f"{src}: `[{table}] {key}` must be a number; got {value!r}")
    return float(value)


@dataclass(frozen=True)
class _Reader:
    """Typed access to a parsed TOML document, every error naming the file and the key."""

    doc: dict
    source: str

    def get(self, table: str, key: str, default=None):
        body = self.doc.get(table, {})
        if key not in body:
            return default
        return _num(self.source, table, key, body[key])

    def checked(self, fn, table: str, key: str, *args, **kw):
        try:
            return fn(f"[{table}] {key}", *args, **kw)
        except ParameterError as exc:
            raise PresetError(f"{self.source}: {exc}") from None


def _read(text: str, source: str) -> _Reader:
    """The TOML document, its tables and keys checked (``[friction]``'s keys depend on its law)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"{source}: not valid TOML: {exc}") from None
    for table, body in doc.items():
        if table not in _KEYS:
            allowed = ", ".join(f"[{t}]" for t in _KEYS)
            raise PresetError(f"{source}: unknown table or key `{table}`; allowed tables: {allowed}")
        if not isinstance(body, dict):
            raise PresetError(f"{source}: `{table}` must be a table ([{table}]); got {body!r}")
        for key in body:
            if table != "friction" and _KEYS[table] is not None and key not in _KEYS[table]:
                allowed = ", ".join(sorted(_KEYS[table]))
                raise PresetError(f"{source}: unknown key `[{table}] {key}`; allowed: {allowed}")
    for table, keys in _REQUIRED.items():
        if table not in doc:
            raise PresetError(f"{source}: missing table [{table}]")
        for key in keys:
            if key not in doc[table]:
                raise PresetError(f"{source}: missing key `[{table}] {key}`")
    return _Reader(doc, source)


def _muscle(r: _Reader) -> tuple[str, dict, float]:
    """The muscle's name, its TonduLopezMuscle arguments (m, deg) and the bladder stiffness (N/m)."""
    source = r.source
    name = r.doc["muscle"].get("name", Path(source).stem if not source.startswith("preset:") else source[7:])
    if not isinstance(name, str):
        raise PresetError(f"{source}: `[muscle] name` must be a string; got {name!r}")
    length = r.checked(validate_positive, "muscle", "length_m", r.get("muscle", "length_m"), "m")
    radius = r.checked(validate_positive, "muscle", "radius_m", r.get("muscle", "radius_m"), "m")
    angle = r.checked(
        validate_interval, "muscle", "braid_angle_deg", r.get("muscle", "braid_angle_deg"), 0.0,
        MAGIC_ANGLE_DEG, unit="deg (54.74 deg gives no force)", open_lo=True, open_hi=True,
    )
    k = r.get("muscle", "k", 1.0)
    if k < 1.0:
        raise PresetError(f"{source}: `[muscle] k` (end-effect correction) must be >= 1; got {k:g}")
    k_el = r.checked(
        validate_nonnegative, "muscle", "bladder_stiffness_N_per_m",
        r.get("muscle", "bladder_stiffness_N_per_m", 0.0), "N/m",
    )
    return name, {"length": length, "radius": radius, "braid_angle_deg": angle, "k": k}, k_el


def _pneumatics(r: _Reader) -> PneumaticChain:
    pn_defaults = PneumaticChain()
    conv = pn_defaults.converter
    orf = pn_defaults.orifice
    get = r.get
    try:
        converter = IPConverter(
            i_min_mA=get("pneumatics", "i_min_mA", conv.i_min_mA),
            i_max_mA=get("pneumatics", "i_max_mA", conv.i_max_mA),
            p_max_bar=get("pneumatics", "p_max_bar", conv.p_max_bar),
            time_constant=get("pneumatics", "converter_time_constant_s", conv.time_constant),
        )
        orifice = Orifice(
            sonic_conductance=get("pneumatics", "sonic_conductance_m3_per_s_Pa", orf.sonic_conductance),
            critical_ratio=get("pneumatics", "critical_ratio", orf.critical_ratio),
        )
        return PneumaticChain(
            converter=converter,
            orifice=orifice,
            polytropic_index=get("pneumatics", "polytropic_index", pn_defaults.polytropic_index),
            temperature=get("pneumatics", "temperature_K", pn_defaults.temperature),
            dead_volume=get("pneumatics", "dead_volume_m3", pn_defaults.dead_volume),
        )
    except ParameterError as exc:
        raise PresetError(f"{r.source}: [pneumatics] {exc}") from None


def _mechanics_and_muscle(r: _Reader, muscle_args: dict) -> tuple[RigMechanics, TonduLopezMuscle]:
    me_defaults = RigMechanics()
    counts = r.doc.get("mechanics", {}).get("encoder_counts", me_defaults.encoder_counts)
    if isinstance(counts, bool) or not isinstance(counts, int):
        raise PresetError(f"{r.source}: `[mechanics] encoder_counts` must be a whole number; got {counts!r}")
    get = r.get
    try:
        mechanics = RigMechanics(
            mobile_mass=get("mechanics", "mobile_mass_kg", me_defaults.mobile_mass),
            pulley_radius=get("mechanics", "pulley_radius_m", me_defaults.pulley_radius),
            pulley_inertia=get("mechanics", "pulley_inertia_kg_m2", me_defaults.pulley_inertia),
            encoder_counts=counts,
            hard_stop=get("mechanics", "hard_stop_m", None),
            period=get("mechanics", "period_s", me_defaults.period),
        )
        muscle = TonduLopezMuscle(**muscle_args)
    except ParameterError as exc:
        raise PresetError(f"{r.source}: {exc}") from None
    if mechanics.hard_stop is not None and mechanics.hard_stop > muscle.x_max:
        raise PresetError(
            f"{r.source}: `[mechanics] hard_stop_m` must be <= the muscle's maximum contraction "
            f"{muscle.x_max:g} m; got {mechanics.hard_stop:g}"
        )
    return mechanics, muscle


def _control(r: _Reader, x_max: float) -> dict:
    """The ``[control]`` entries of :class:`RigPreset` (gains in bar/(m s), load kg, step m)."""
    out = {}
    for key, field, fn, unit in (
        ("k_i_bar_per_m_s", "k_i", validate_positive, "bar/(m s)"),
        ("paper_k_i", "paper_k_i", validate_positive, ""),
        ("tuning_load_kg", "tuning_load_kg", validate_nonnegative, "kg"),
    ):
        value = r.get("control", key)
        out[field] = None if value is None else r.checked(fn, "control", key, value, unit)
    step = r.doc.get("control", {}).get("tuning_step_m")
    if step is not None:
        if not (isinstance(step, list) and len(step) == 2):
            raise PresetError(f"{r.source}: `[control] tuning_step_m` must be [from, to] in m; got {step!r}")
        step = tuple(
            r.checked(validate_interval, "control", "tuning_step_m", _num(r.source, "control", "tuning_step_m", s),
                      0.0, x_max, unit="m")
            for s in step
        )
    out["tuning_step"] = step
    return out


def parse_text(text: str, *, source: str = "<string>") -> RigPreset:
    """Parse TOML text (see the module docstring for the schema)."""
    r = _read(text, source)
    name, muscle_args, k_el = _muscle(r)
    law = parse_friction(r.doc["friction"], source)
    pneumatics = _pneumatics(r)
    mechanics, muscle = _mechanics_and_muscle(r, muscle_args)
    friction = sleeve_of(law, pneumatics.converter.p_max_bar, source)
    return RigPreset(
        name=name,
        muscle=muscle,
        bladder_stiffness=k_el,
        friction=friction,
        pneumatics=pneumatics,
        mechanics=mechanics,
        source=source,
        friction_law=law,
        **_control(r, muscle.x_max),
    )
