"""Joint files (TOML) and the shipped joint presets: two muscles on a pulley, read into an :class:`AntagonisticJoint`.

A **joint file** has four tables (``[friction]`` and ``[control]`` optional)::

    [muscle]      both muscles: the keys of a muscle file (length_m, radius_m, braid_angle_deg, k, name)
    [joint]       pulley_radius_m, pre_contraction, inertia_kg_m2 (required); link_mass_kg, link_com_m,
                  viscous_Nms_per_rad, load_mass_kg, load_arm_m, stop_min_rad, stop_max_rad,
                  encoder_counts, period_s, gravity_zero_rad (where the link hangs down),
                  symmetric_angle_rad (where both muscles are at eps0: the encoder's frame),
                  pressure_threshold_bar (what a muscle needs before it pulls), name (optional)
    [pressure]    model = "lag" | "twin", lag_s, max_bar, p0_bar, span_bar; for "twin" the keys of a rig
                  file's [pneumatics] (i_min_mA, i_max_mA, converter_time_constant_s, ...)
    [friction]    any registered law, per muscle, forces at full-scale pressure (as a muscle file)
    [control]     k_i_bar_per_rad_s: a tuned joint integral gain

Units are those in the key names (SI, pressures in bar gauge). Defaults:
no link mass, no viscous friction, no load (a load hangs at ``link_com_m``
unless ``load_arm_m`` says otherwise), no stops beyond the muscles' own
range (one stop may be given alone), an exact encoder, ``model = "lag"``
with ``lag_s = 0.05`` (the paper's transmission lag ``T``), ``max_bar = 5``,
``p0_bar = max_bar / 2``, ``span_bar = max_bar``, no sleeve friction.
``[muscle] bladder_stiffness_N_per_m`` is accepted only as 0: the joint
model has no bladder spring. Unknown tables or keys, wrong types and
impossible values are refused with a :class:`~mckibben.errors.PresetError`
naming the file and the key.

The shipped presets (:data:`JOINT_PRESET_NAMES`) tag every number with its source.

References
----------
Tondu 2014, Section 4 (the antagonistic actuator), Table 1 and Sections 3.1-3.2 (muscle, friction, pneumatics).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .._validate import validate_choice, validate_interval, validate_nonnegative, validate_positive
from ..errors import ParameterError, PresetError
from .joint import AntagonisticJoint
from .joint_plant import JointPlant
from .mckibben import BAR, TonduLopezMuscle
from .pneumatics import PneumaticChain
from .presets import _KEYS as _RIG_KEYS
from .presets import _muscle, _pneumatics, _Reader, read_toml_text
from .presets._friction import parse_friction

__all__ = ["JOINT_PRESET_NAMES", "JointPreset", "file_kind", "load_joint_file", "load_joint_preset", "parse_joint_text",
           "joint_preset_text"]

JOINT_PRESET_NAMES = ("laas-elbow", "rayon-joint")
"""The shipped joints, usable with :func:`load_joint_preset`."""

PRESSURE_MODELS = ("lag", "twin")
"""``[pressure] model``: the ideal lag or the twin's pneumatic chain."""

_PNEUMATIC_KEYS = frozenset(_RIG_KEYS["pneumatics"])
_KEYS = {
    "muscle": set(_RIG_KEYS["muscle"]),
    "joint": {"name", "pulley_radius_m", "pre_contraction", "inertia_kg_m2", "link_mass_kg", "link_com_m",
              "viscous_Nms_per_rad", "load_mass_kg", "load_arm_m", "stop_min_rad", "stop_max_rad",
              "encoder_counts", "period_s", "gravity_zero_rad", "symmetric_angle_rad", "pressure_threshold_bar"},
    "pressure": {"model", "lag_s", "max_bar", "p0_bar", "span_bar", *_PNEUMATIC_KEYS},
    "friction": None,
    "control": {"k_i_bar_per_rad_s"},
    "calibration": None,
    "baseline": None,
}
"""Allowed keys per table (``[friction]``'s depend on its law: checked by ``parse_friction``)."""
_REQUIRED = {"muscle": ("length_m", "radius_m", "braid_angle_deg"),
             "joint": ("pulley_radius_m", "pre_contraction", "inertia_kg_m2"), "pressure": ()}


@dataclass(frozen=True)
class JointPreset:
    """An antagonistic joint with its pressure supply, as read from a preset or a joint file.

    Attributes
    ----------
    name : str
    joint : AntagonisticJoint
        Geometry, inertia, gravity, viscous friction (N m s/rad), stops (rad), ``p_max`` (Pa).
    pressure_model : str
        ``"lag"`` or ``"twin"``.
    lag : float
        The ideal joint's pressure lag, s.
    p0 : float
        Default co-contraction pressure ``P0``, Pa (gauge).
    span : float
        ``dP`` at command 1, Pa.
    pneumatics : PneumaticChain
        The twin's chain per muscle (also kept for a ``"lag"`` file: the defaults, at ``p_max``).
    friction_law : a registered friction law, or None
        Sleeve friction per muscle, forces in N at ``p_max``.
    encoder_counts : int
        Counts per revolution (0: exact).
    period : float or None
        Controller period, s.
    k_i : float or None
        Tuned joint integral gain, bar/(rad s).
    source : str
        ``preset:NAME`` or the file path.

    References
    ----------
    Tondu 2014, Section 4.
    """

    name: str
    joint: AntagonisticJoint
    pressure_model: str
    lag: float
    p0: float
    span: float
    pneumatics: PneumaticChain
    friction_law: object = None
    encoder_counts: int = 0
    period: float | None = None
    k_i: float | None = None
    source: str = ""

    @property
    def p_max_bar(self) -> float:
        """Full-scale pressure, bar."""
        return self.joint.p_max / BAR

    def plant(self, p0_bar: float | None = None, load_kg: float | None = None,
              pressure: str | None = None) -> JointPlant:
        """The joint as a plant of the engine.

        Parameters
        ----------
        p0_bar : float or None
            Co-contraction pressure ``P0``, bar gauge, in [0, max_bar]; None: the file's.
        load_kg : float or None
            A load at ``load_arm_m`` (kg, >= 0); None: the file's.
        pressure : {"lag", "twin"} or None
            The pressure model; None: the file's. A ``"lag"`` file run as
            ``"twin"`` takes the default chain at its ``max_bar``.
        """
        model = self.pressure_model if pressure is None else validate_choice("pressure", pressure, PRESSURE_MODELS)
        p0 = self.p0 if p0_bar is None else BAR * validate_interval(
            "p0_bar", p0_bar, 0.0, self.p_max_bar, unit="bar (0 to max_bar)")
        joint = self.joint if load_kg is None else dataclasses.replace(
            self.joint, load_mass=validate_nonnegative("load_kg", load_kg, "kg"))
        return JointPlant(
            joint=joint, p0=p0, friction=self.friction_law, lag=self.lag,
            pneumatics=self.pneumatics if model == "twin" else None, span=self.span,
            encoder_counts=self.encoder_counts, period=self.period, name=self.name,
        )

    def controller_gain(self, k_i_bar_per_rad_s: float | None = None) -> float:
        """The controller gain, 1/(rad s), of a joint gain in bar/(rad s) (default: the tuned one).

        Raises
        ------
        PresetError
            If no gain is given and the file has no ``[control] k_i_bar_per_rad_s``.
        """
        k = self.k_i if k_i_bar_per_rad_s is None else validate_positive(
            "k_i_bar_per_rad_s", k_i_bar_per_rad_s, "bar/(rad s)")
        if k is None:
            raise PresetError(f"{self.source}: no tuned gain ([control] k_i_bar_per_rad_s); pass one")
        return k * BAR / (2.0 * self.span)


def load_joint_preset(name: str) -> JointPreset:
    """One of the shipped joints (:data:`JOINT_PRESET_NAMES`)."""
    return parse_joint_text(joint_preset_text(name), source=f"preset:{name}")


def joint_preset_text(name: str) -> str:
    """The TOML text of one of the shipped joints (:data:`JOINT_PRESET_NAMES`), comments included."""
    if name not in JOINT_PRESET_NAMES:
        allowed = ", ".join(repr(n) for n in JOINT_PRESET_NAMES)
        raise PresetError(f"`preset` must be one of {allowed}; got {name!r}")
    return resources.files("mckibben.models.presets").joinpath("joints", f"{name}.toml").read_text(encoding="utf-8")


def file_kind(doc: dict, source: str) -> str:
    """``"joint"`` for a parsed model file with a ``[joint]`` table, else ``"muscle"``.

    Raises
    ------
    PresetError
        The file has a joint file's ``[pressure]`` table, none of a muscle file's, and no ``[joint]``.
    """
    if "joint" in doc:
        return "joint"
    if "pressure" in doc and not any(t in doc for t in ("control", "mechanics", "pneumatics")):
        raise PresetError(f"{source}: a joint file (it has the [pressure] table) needs its [joint] table; "
                          "none found")
    return "muscle"


def load_joint_file(path) -> JointPreset:
    """Read a joint TOML file (see the module docstring for its tables)."""
    text, source = read_toml_text(path, "joint file")
    return parse_joint_text(text, source=source)


def _read(text: str, source: str) -> _Reader:
    """The TOML document with its tables and keys checked."""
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
            if _KEYS[table] is not None and key not in _KEYS[table]:
                allowed = ", ".join(sorted(_KEYS[table]))
                raise PresetError(f"{source}: unknown key `[{table}] {key}`; allowed: {allowed}")
    for table, keys in _REQUIRED.items():
        if table not in doc and keys:
            raise PresetError(f"{source}: missing table [{table}]")
        for key in keys:
            if key not in doc[table]:
                raise PresetError(f"{source}: missing key `[{table}] {key}`")
    return _Reader(doc, source)


def _whole(r: _Reader, table: str, key: str, default: int) -> int:
    value = r.doc.get(table, {}).get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise PresetError(f"{r.source}: `[{table}] {key}` must be a whole number >= 0; got {value!r}")
    return value


def _name(r: _Reader, table: str, key: str, default: str) -> str:
    value = r.doc.get(table, {}).get(key, default)
    if not isinstance(value, str) or not value.strip():
        raise PresetError(f"{r.source}: `[{table}] {key}` must be a non-empty string; got {value!r}")
    return value


def _muscle_of(r: _Reader) -> TonduLopezMuscle:
    """Both muscles (Tondu-Lopez), from ``[muscle]``; a bladder spring is refused (the joint has none)."""
    _, args, k_el = _muscle(r)
    if k_el != 0.0:
        raise PresetError(f"{r.source}: `[muscle] bladder_stiffness_N_per_m` must be 0 for a joint (the joint "
                          f"model has no bladder spring); got {k_el:g}")
    try:
        return TonduLopezMuscle(**args)
    except ParameterError as exc:
        raise PresetError(f"{r.source}: [muscle] {exc}") from None


def _joint_args(r: _Reader) -> dict:
    """The :class:`AntagonisticJoint` arguments of ``[joint]`` (SI), each key checked on its own."""
    spec = (("pulley_radius_m", "pulley_radius", validate_positive, "m", None),
            ("pre_contraction", "pre_contraction", validate_nonnegative, "", None),
            ("inertia_kg_m2", "inertia", validate_positive, "kg m^2", None),
            ("link_mass_kg", "link_mass", validate_nonnegative, "kg", 0.0),
            ("link_com_m", "link_com", validate_nonnegative, "m", 0.0),
            ("viscous_Nms_per_rad", "viscous", validate_nonnegative, "N m s/rad", 0.0),
            ("load_mass_kg", "load_mass", validate_nonnegative, "kg", 0.0))
    args = {field: r.checked(fn, "joint", key, r.get("joint", key, default), unit)
            for key, field, fn, unit, default in spec}
    for key, field in (("gravity_zero_rad", "gravity_zero"), ("symmetric_angle_rad", "symmetric_angle")):
        value = r.get("joint", key)
        if value is not None:
            args[field] = r.checked(_finite_angle, "joint", key, value, "rad")
    thr = r.get("joint", "pressure_threshold_bar")
    if thr is not None:
        args["pressure_threshold"] = BAR * r.checked(validate_nonnegative, "joint", "pressure_threshold_bar", thr, "bar")
    arm = r.get("joint", "load_arm_m")
    args["load_arm"] = None if arm is None else r.checked(validate_nonnegative, "joint", "load_arm_m", arm, "m")
    return args


def _finite_angle(name: str, value, unit: str = "") -> float:
    """An angle in rad: any finite number."""
    from .._validate import validate_finite

    return validate_finite(name, value)


def _joint(r: _Reader, muscle: TonduLopezMuscle, p_max: float) -> AntagonisticJoint:
    """The joint of ``[joint]``: one stop alone keeps the muscles' own limit on the other side."""
    args = _joint_args(r)
    stops = (r.get("joint", "stop_min_rad"), r.get("joint", "stop_max_rad"))
    try:
        joint = AntagonisticJoint(muscle=muscle, p_max=p_max, **args)
        if stops != (None, None):
            lo, hi = joint.theta_limits
            stops = (lo if stops[0] is None else stops[0], hi if stops[1] is None else stops[1])
            joint = dataclasses.replace(joint, stops=stops)
    except ParameterError as exc:
        raise PresetError(f"{r.source}: [joint] {exc}") from None
    return joint


def _pressure(r: _Reader) -> dict:
    """``[pressure]``: the model, the lag (s), ``p_max``, ``P0``, the span (Pa) and the chain."""
    body = r.doc.get("pressure", {})
    model = body.get("model", "lag")
    if model not in PRESSURE_MODELS:
        raise PresetError(f"{r.source}: `[pressure] model` must be one of 'lag', 'twin'; got {model!r}")
    max_bar, conv_bar = r.get("pressure", "max_bar"), r.get("pressure", "p_max_bar")
    if max_bar is not None and conv_bar is not None and max_bar != conv_bar:
        raise PresetError(f"{r.source}: `[pressure] p_max_bar` ({conv_bar:g}) must equal `[pressure] max_bar` "
                          f"({max_bar:g}) when both are given (the converter's full scale is the joint's)")
    max_bar = max_bar if max_bar is not None else (conv_bar if conv_bar is not None else 5.0)
    max_bar = r.checked(validate_positive, "pressure", "max_bar", max_bar, "bar")
    p0 = r.checked(validate_interval, "pressure", "p0_bar", r.get("pressure", "p0_bar", max_bar / 2.0),
                   0.0, max_bar, unit="bar (0 to max_bar)")
    span = r.checked(validate_positive, "pressure", "span_bar", r.get("pressure", "span_bar", max_bar), "bar")
    lag = r.checked(validate_nonnegative, "pressure", "lag_s", r.get("pressure", "lag_s", 0.05), "s")
    chain_body = {k: v for k, v in body.items() if k in _PNEUMATIC_KEYS}
    chain_body["p_max_bar"] = max_bar
    try:
        chain = _pneumatics(_Reader({"pneumatics": chain_body}, r.source))
    except PresetError as exc:
        raise PresetError(str(exc).replace("[pneumatics]", "[pressure]")) from None
    return {"pressure_model": model, "lag": lag, "p0": p0 * BAR, "span": span * BAR, "pneumatics": chain}


def _gain(r: _Reader) -> float | None:
    value = r.get("control", "k_i_bar_per_rad_s")
    return None if value is None else r.checked(validate_positive, "control", "k_i_bar_per_rad_s", value,
                                                "bar/(rad s)")


def parse_joint_text(text: str, *, source: str = "<string>") -> JointPreset:
    """Parse a joint file's TOML text (see the module docstring for its tables).

    Raises
    ------
    PresetError
        An unknown table or key, a missing key, a wrong type or an impossible value, naming file and key.
    """
    r = _read(text, source)
    muscle = _muscle_of(r)
    pressure = _pressure(r)
    joint = _joint(r, muscle, pressure["pneumatics"].converter.p_max)
    friction = None if "friction" not in r.doc else parse_friction(r.doc["friction"], source)
    period = r.get("joint", "period_s")
    default = Path(source).stem if not source.startswith("preset:") else source[len("preset:"):]
    preset = JointPreset(
        name=_name(r, "joint", "name", default), joint=joint, friction_law=friction,
        encoder_counts=_whole(r, "joint", "encoder_counts", 0),
        period=None if period is None else r.checked(validate_positive, "joint", "period_s", period, "s"),
        k_i=_gain(r), source=source, **pressure,
    )
    try:
        preset.plant()
    except ParameterError as exc:
        raise PresetError(f"{source}: {exc}") from None
    return preset
