"""The calibration's parameters by name, and the model file they live in.

A calibrated model is a preset file (TOML: a muscle rig as
``models/presets/*.toml``, or a joint as ``models/presets/joints/*.toml``):
every parameter the calibration may free is one key of one table of that
file (:data:`PARAMETERS`), or of its ``[calibration]`` table for what a
preset does not hold (the command gain, the position offset and the load of
a single muscle). :class:`ModelSpec` is such a file's text; it builds the
plant and writes new values into the text, keeping its comments.

References
----------
Tondu 2014, Eq. (1)-(6), Section 3 (the rig), Section 4 (the joint).
"""

from __future__ import annotations

import functools
import re
import tomllib
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...errors import ParameterError, PresetError
from ...models.joint_presets import file_kind, joint_preset_text, parse_joint_text
from ...models.mckibben import BAR
from ...models.presets import parse_text, preset_text, read_toml_text

__all__ = ["Parameter", "PARAMETERS", "DEFAULT_FREE", "ModelSpec", "parameter_names", "check_free",
           "CALIBRATION_TABLE", "CALIBRATION_KEYS", "check_calibration", "friction_parameter", "FRICTION_PREFIX",
           "EQ6_FIELDS", "set_key", "drop_key", "PRESSURE_MODEL_OF"]

CALIBRATION_TABLE = "calibration"
"""The table of a calibrated file that holds what a preset has no key for, and the calibration's record."""


@dataclass(frozen=True)
class Parameter:
    """One parameter the calibration may free.

    Attributes
    ----------
    name : str
        Its name on the command line (``--free``).
    table, key : str
        Where it lives in the model file (its unit is the key's: see ``unit``).
    unit : str
        The key's unit (the file's: bar, deg, kg, s, ...).
    lo, hi : float
        Bounds of the search, in ``unit``.
    log : bool
        Searched on a log scale (a positive quantity spanning decades).
    get : callable
        The value in ``unit`` from the parsed preset (``RigPreset`` or ``JointPreset``) and the
        ``[calibration]`` table (a dict).
    doc : str
        What it is.
    pin_tol : float or None
        A linear parameter: the largest 95 % half-width, in ``unit``, at which the data pin it (an absolute
        tolerance: an angle's or an offset's value says nothing of how well it is known). The shipped ones:
        0.02 rad for the joint's angles (mounting, gravity's zero), 1 mm for a muscle's position offset, 1 deg
        for alpha0, 0.05 for k and for the command gain, 0.02 for the pre-contraction, 0.05 bar for the pressure
        threshold, 0.5 kg for a load. None (and every log-scale parameter): the relative rules of
        :func:`~mckibben.analysis.calibration.fit.pinning`.
    """

    name: str
    table: str
    key: str
    unit: str
    lo: float
    hi: float
    log: bool
    get: Callable
    doc: str
    pin_tol: float | None = None


def _friction(attr: str) -> Callable:
    def get(preset, cal):
        law = preset.friction_law
        fs = getattr(law, "f_s", getattr(law, "f_c", None))
        need = {"fs": fs, "ratio": getattr(law, "f_k", None), "vk": getattr(law, "v_k", None)}[attr]
        if need is None or fs is None:
            raise ParameterError(f"the friction law of {preset.source} ({type(law).__name__}) has no "
                                 f"{'f_s' if attr == 'fs' else 'f_k' if attr == 'ratio' else 'v_k'}: free its own "
                                 "fields as friction.FIELD (e.g. friction.sigma0)")
        return {"fs": fs, "ratio": need / fs if attr == "ratio" and fs else need, "vk": need}[attr]
    return get


EQ6_FIELDS = ("f_s", "f_c", "f_k", "v_k")
"""Friction-law fields the Eq. (6) keys hold (freed as ``friction_fs``, ``friction_fk_ratio``, ``friction_vk``)."""
FRICTION_PREFIX = "friction."
"""``--free friction.FIELD`` frees any other numeric field of the file's friction law (SI, at full-scale pressure)."""


def friction_parameter(spec: "ModelSpec", name: str) -> Parameter:
    """The :class:`Parameter` of ``friction.FIELD``: a field of ``spec``'s friction law, under its own key of the
    ``[friction]`` table, searched on a log scale from a hundredth to a hundred times its value."""
    import dataclasses

    field = name[len(FRICTION_PREFIX):]
    law = spec.physics().friction_law
    fields = [f.name for f in dataclasses.fields(law)] if dataclasses.is_dataclass(law) else []
    other = [f for f in fields if f not in EQ6_FIELDS and isinstance(getattr(law, f), float)]
    if field in EQ6_FIELDS:
        raise ParameterError(f"`free` names {name!r}: free it as friction_fs, friction_fk_ratio or friction_vk")
    if field not in other:
        raise ParameterError(f"`free` names {name!r}, not a field of the friction law {type(law).__name__}; "
                             f"allowed: {', '.join(FRICTION_PREFIX + f for f in other) or 'none'}")
    v = float(getattr(law, field))
    if not v > 0.0:
        raise ParameterError(f"`free` names {name!r} = {v:g}: a log-scale search needs a positive start value; "
                             "set one in the file's [friction] table")
    return Parameter(name, "friction", field, "SI", v / 100.0, v * 100.0, True,
                     lambda p, c, f=field: float(getattr(p.friction_law, f)), f"the friction law's {field}")


def _common(kind: str) -> tuple[Parameter, ...]:
    """The parameters of the muscle(s) and their supply, ``kind`` "muscle" or "joint" (the tables differ)."""
    pn = "pneumatics" if kind == "muscle" else "pressure"
    return (
        Parameter("converter_lag", pn, "converter_time_constant_s", "s", 0.002, 1.0, True,
                  lambda p, c: p.pneumatics.converter.time_constant, "the I/P converter's time constant"),
        Parameter("converter_gain", CALIBRATION_TABLE, "command_gain", "", 0.5, 1.5, False,
                  lambda p, c: float(c.get("command_gain", 1.0)),
                  "the delivered pressure over the commanded one (the converter's gain)", 0.05),
        Parameter("orifice_conductance", pn, "sonic_conductance_m3_per_s_Pa", "m^3/(s Pa)", 1e-10, 1e-7, True,
                  lambda p, c: p.pneumatics.orifice.sonic_conductance, "the supply's ISO 6358 sonic conductance"),
        Parameter("friction_fs", "friction", "fs_5bar_N", "N", 0.1, 300.0, True, _friction("fs"),
                  "the sleeve's static friction at 5 bar, Eq. (6)"),
        Parameter("friction_fk_ratio", "friction", "fk_over_fs", "", 0.2, 10.0, True, _friction("ratio"),
                  "kinetic over static friction, Eq. (6)"),
        Parameter("friction_vk", "friction", "vk_m_per_s", "m/s", 1e-3, 1.0, True, _friction("vk"),
                  "the friction's speed constant, Eq. (6)"),
        Parameter("r0", "muscle", "radius_m", "m", 1e-3, 0.05, True,
                  lambda p, c: _muscle_of(p).radius, "the muscle's initial radius, Eq. (1)"),
        Parameter("alpha0", "muscle", "braid_angle_deg", "deg", 5.0, 50.0, False,
                  lambda p, c: _muscle_of(p).braid_angle_deg, "the initial braid angle, Eq. (1)", 1.0),
        Parameter("k", "muscle", "k", "", 1.0, 3.0, False, lambda p, c: _muscle_of(p).k,
                  "the end-effect correction of the Tondu-Lopez muscle", 0.05),
    )


def _muscle_of(preset):
    return preset.muscle if hasattr(preset, "muscle") else preset.joint.muscle


_MUSCLE_ONLY = (
    Parameter("bladder_stiffness", "muscle", "bladder_stiffness_N_per_m", "N/m", 1.0, 1e4, True,
              lambda p, c: p.bladder_stiffness, "the rubber bladder's elastic return"),
    Parameter("mounting_offset", CALIBRATION_TABLE, "offset_m", "m", -0.02, 0.02, False,
              lambda p, c: float(c.get("offset_m", 0.0)), "measured minus model position (the encoder's zero)",
              1e-3),
    Parameter("load", CALIBRATION_TABLE, "load_kg", "kg", 0.0, 30.0, False,
              lambda p, c: float(c.get("load_kg", 0.0)), "the load the muscle lifts", 0.5),
    Parameter("inertia", "mechanics", "mobile_mass_kg", "kg", 1e-3, 10.0, True,
              lambda p, c: p.mechanics.mobile_mass, "the moving mass besides the load"),
)
_JOINT_ONLY = (
    Parameter("mounting_offset", "joint", "symmetric_angle_rad", "rad", -3.5, 3.5, False,
              lambda p, c: p.joint.symmetric_angle, "the angle where both muscles are at eps0 (the mounting)", 0.02),
    Parameter("pre_contraction", "joint", "pre_contraction", "", 0.0, 0.3, False,
              lambda p, c: p.joint.pre_contraction, "both muscles' contraction at the symmetric angle", 0.02),
    Parameter("inertia", "joint", "inertia_kg_m2", "kg m^2", 1e-4, 10.0, True,
              lambda p, c: p.joint.inertia, "the link's moment of inertia about the joint"),
    Parameter("viscous", "joint", "viscous_Nms_per_rad", "N m s/rad", 1e-3, 20.0, True,
              lambda p, c: p.joint.viscous, "the joint's viscous friction"),
    Parameter("link_mass", "joint", "link_mass_kg", "kg", 0.01, 50.0, True,
              lambda p, c: p.joint.link_mass, "the link's mass at link_com_m (its gravity torque)"),
    Parameter("gravity_zero", "joint", "gravity_zero_rad", "rad", -3.5, 3.5, False,
              lambda p, c: p.joint.gravity_zero, "the angle where the link hangs straight down", 0.02),
    Parameter("pressure_threshold", "joint", "pressure_threshold_bar", "bar", 0.0, 2.0, False,
              lambda p, c: p.joint.pressure_threshold / BAR, "the pressure a muscle needs before it pulls", 0.05),
    Parameter("load", "joint", "load_mass_kg", "kg", 0.0, 30.0, False,
              lambda p, c: p.joint.load_mass, "a load at load_arm_m", 0.5),
    Parameter("pressure_lag", "pressure", "lag_s", "s", 0.002, 1.0, True,
              lambda p, c: p.lag, "the pressures' first-order lag (pressure model \"lag\" only)"),
)
PARAMETERS = {
    "muscle": {p.name: p for p in (*_common("muscle"), *_MUSCLE_ONLY)},
    "joint": {p.name: p for p in (*_common("joint"), *_JOINT_ONLY)},
}
"""The parameters by plant kind and name."""
DEFAULT_FREE = {
    "muscle": ("converter_lag", "orifice_conductance", "bladder_stiffness", "friction_fs", "friction_fk_ratio", "k"),
    "joint": ("converter_lag", "inertia", "viscous", "friction_fs", "mounting_offset", "pressure_threshold"),
}
"""What ``mckibben calibrate`` frees without ``--free``: six parameters that ordinary runs excite (the
supply's dynamics, the friction, the static level), leaving the geometry the maker measured. A joint
whose pressure model is ``"lag"`` frees ``pressure_lag`` instead of ``converter_lag``."""


def parameter_names(kind: str) -> tuple[str, ...]:
    """The names that may be freed on a ``kind`` ("muscle" or "joint") model."""
    if kind not in PARAMETERS:
        raise ParameterError(f"`kind` must be one of 'muscle', 'joint'; got {kind!r}")
    return tuple(PARAMETERS[kind])


def check_free(kind: str, free, spec: "ModelSpec | None" = None) -> tuple[str, ...]:
    """``free`` (names, or one comma-separated string) checked against :data:`PARAMETERS` of ``kind`` (and, with
    ``spec``, the ``friction.FIELD`` names of its friction law, and on a joint its pressure model: a parameter
    of the other model (:data:`PRESSURE_MODEL_OF`) has no effect and is refused)."""
    names = parameter_names(kind)
    if isinstance(free, str):
        free = [f.strip() for f in free.split(",") if f.strip()]
    if not hasattr(free, "__iter__") or not all(isinstance(f, str) for f in free):
        raise ParameterError(f"`free` must be parameter names (a sequence of str, or one comma-separated str); "
                             f"got {free!r:.60}")
    free = tuple(free)
    if spec is not None and not isinstance(spec, ModelSpec):
        raise ParameterError(f"`spec` must be a ModelSpec or None; got {type(spec).__name__}")
    if not free:
        raise ParameterError(f"`free` must name at least one parameter of a {kind}; allowed: {', '.join(names)}")
    for f in free:
        if spec is not None and f.startswith(FRICTION_PREFIX):
            friction_parameter(spec, f)
        elif f not in names:
            raise ParameterError(f"`free` names an unknown {kind} parameter {f!r}; allowed: {', '.join(names)}"
                                 f", {FRICTION_PREFIX}FIELD")
    if len(set(free)) != len(free):
        raise ParameterError(f"`free` names a parameter twice: {', '.join(free)}")
    if spec is not None and kind == "joint":
        _check_pressure_model(free, spec.physics().pressure_model)
    return free


PRESSURE_MODEL_OF = {"pressure_lag": "lag", "converter_lag": "twin", "orifice_conductance": "twin"}
"""The joint's pressure model (``[pressure] model``) a parameter acts in: on the other, it has no effect."""


def _check_pressure_model(free, model: str) -> None:
    for f in free:
        need = PRESSURE_MODEL_OF.get(f)
        if need is not None and need != model:
            alt = ", ".join(n for n, m in PRESSURE_MODEL_OF.items() if m == model)
            raise ParameterError(f"`free` names {f!r}, which acts in the joint's pressure model {need!r} only; the "
                                 f"file's [pressure] model is {model!r} (free {alt} instead)")


_TABLE = re.compile(r"""^\s*\[\s*(?:"(?P<dq>[^"]*)"|'(?P<sq>[^']*)'|(?P<bare>[A-Za-z0-9_-]+))\s*\]\s*(?:#.*)?$""")
"""A table header ``[name]``, ``[ name ]``, ``["name"]`` or ``['name']`` (a trailing comment allowed)."""
_ANY_HEADER = re.compile(r"^\s*\[\[?[^\]=,]*\]\]?\s*(?:#.*)?$")
"""Any table or array-of-tables header (dotted names included): where a table's lines end."""
_SEPARATOR = "  # "
"""Between a new comment and the replaced line's old one."""


def _format(value) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_format(v) for v in value) + "]"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    v = float(value)
    if not np.isfinite(v):
        return "nan" if np.isnan(v) else ("inf" if v > 0 else "-inf")
    return repr(v)


def _table_name(line: str) -> str | None:
    m = _TABLE.match(line)
    if m is None:
        return None
    return next(g for g in (m.group("dq"), m.group("sq"), m.group("bare")) if g is not None)


def _split_comment(line: str) -> tuple[str, str]:
    """``(code, comment)`` of a TOML line: the comment is what follows the first ``#`` outside a string."""
    quote, i = None, 0
    while i < len(line):
        c = line[i]
        if quote is not None:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "#":
            return line[:i].rstrip(), line[i + 1:].strip()
        i += 1
    return line.rstrip(), ""


def _value_end(lines: list[str], i: int) -> int:
    """The last line of the key/value pair that starts on line ``i`` (a multi-line array spans several)."""
    depth, j = 0, i
    while True:
        code = _split_comment(lines[j])[0]
        code = re.sub(r'"(?:\\.|[^"\\])*"|\'[^\']*\'', "", code)
        depth += code.count("[") - code.count("]")
        if depth <= 0 or j + 1 >= len(lines):
            return j
        j += 1


def _merged_comment(new: str, old: str) -> str:
    """The comment of a replaced line: the new one, then the old one's parts (a preset's source tags such as
    ``[F]`` or ``[P7R]``) but those with the new one's leading ``[TAG]`` (a previous fit's)."""
    if not new:
        return old
    tag = re.match(r"\[[^\]]*\]", new)
    kept = [c.strip() for c in old.split(_SEPARATOR.strip()) if c.strip()] if old else []
    if tag:
        kept = [c for c in kept if not c.startswith(tag.group(0))]
    return _SEPARATOR.join([new, *kept])


def _key_lines(lines: list[str], table: str, key: str):
    """``(start, end, first, last)``: the table's header line and end (exclusive; None, None if absent) and the
    key's first and last lines (None, None if absent). A key may be bare or quoted."""
    start = next((i for i, s in enumerate(lines) if _table_name(s) == table), None)
    if start is None:
        return None, None, None, None
    end = next((i for i in range(start + 1, len(lines)) if _ANY_HEADER.match(lines[i])), len(lines))
    q = re.escape(key)
    pat = re.compile(rf"""^\s*(?:{q}|"{q}"|'{q}')\s*=""")
    for i in range(start + 1, end):
        if pat.match(lines[i]):
            return start, end, i, _value_end(lines, i)
    return start, end, None, None


def set_key(text: str, table: str, key: str, value, comment: str = "") -> str:
    """``text`` (TOML) with ``[table] key = value`` (replacing the key's line, else added to the table, else a
    new table at the end); ``comment`` is appended to the line.

    A table header may be spaced or quoted (``[ muscle ]``, ``["muscle"]``), a key quoted (``"k" = 1.0``). A
    replaced line keeps its old comment after the new one (the preset's source tags), less a previous comment
    with the new one's leading ``[TAG]``.
    """
    lines = text.splitlines()
    start, end, first, last = _key_lines(lines, table, key)
    if start is None:
        line = f"{key} = {_format(value)}" + (f"  # {comment}" if comment else "")
        return text.rstrip("\n") + f"\n\n[{table}]\n{line}\n"
    if first is not None:
        old = _split_comment(lines[first])[1] if first == last else ""
        merged = _merged_comment(comment, old)
        lines[first:last + 1] = [f"{key} = {_format(value)}" + (f"  # {merged}" if merged else "")]
        return "\n".join(lines) + "\n"
    line = f"{key} = {_format(value)}" + (f"  # {comment}" if comment else "")
    last_line = max((i for i in range(start, end) if lines[i].strip()), default=start)
    lines.insert(last_line + 1, line)
    return "\n".join(lines) + "\n"


def drop_key(text: str, table: str, key: str, why: str) -> str:
    """``text`` with ``[table] key``'s line(s) commented out, ``why`` after them (unchanged if absent)."""
    lines = text.splitlines()
    _start, _end, first, last = _key_lines(lines, table, key)
    if first is None:
        return text
    old = " ".join(ln.strip() for ln in lines[first:last + 1])
    lines[first:last + 1] = [f"# {old}{_SEPARATOR}{why}"]
    return "\n".join(lines) + "\n"


CALIBRATION_KEYS = {"command_gain": ("a finite number > 0", 1.0), "offset_m": ("a finite number (m)", 0.0),
                    "load_kg": ("a finite number >= 0 (kg)", 0.0)}
"""The ``[calibration]`` keys the model reads (what each must be, and its default); the rest is the fit's record."""


def check_calibration(table, source: str) -> dict:
    """``command_gain``, ``offset_m`` and ``load_kg`` of a ``[calibration]`` table, checked, as floats (their
    defaults where absent).

    Raises
    ------
    PresetError
        One line naming ``source`` and the key: a value that is not a finite number, a gain <= 0, a load < 0.
    """
    if not isinstance(table, dict):
        raise PresetError(f"{source}: `calibration` must be a table ([calibration]); got {table!r}")
    out = {}
    for key, (what, default) in CALIBRATION_KEYS.items():
        v = table.get(key, default)
        ok = not isinstance(v, bool) and isinstance(v, (int, float)) and np.isfinite(v)
        if ok and key == "command_gain":
            ok = v > 0.0
        elif ok and key == "load_kg":
            ok = v >= 0.0
        if not ok:
            raise PresetError(f"{source}: `[calibration] {key}` must be {what}; got {v!r}")
        out[key] = float(v)
    return out


def _step_held(step, x_max: float) -> bool:
    return all(not isinstance(s, bool) and isinstance(s, (int, float)) and 0.0 <= s <= x_max for s in step)


@functools.lru_cache(maxsize=256)
def _parsed(text: str) -> dict:
    return tomllib.loads(text)


@functools.lru_cache(maxsize=256)
def _preset_of(kind: str, text: str, source: str):
    """The preset a text parses to (frozen: safe to share); a refusal is raised again on every call."""
    parse = parse_text if kind == "muscle" else parse_joint_text
    return parse(text, source=source)


def _checked_values(spec, values) -> dict:
    """``values`` (name -> number) as floats, each name one of the model's parameters, else ParameterError."""
    if not isinstance(values, dict):
        raise ParameterError(f"`values` must be a dict of parameter name -> number; got {type(values).__name__}")
    out = {}
    for n, v in values.items():
        if not isinstance(n, str) or not (n.startswith(FRICTION_PREFIX) or n in PARAMETERS[spec.kind]):
            raise ParameterError(f"`values` names an unknown {spec.kind} parameter {n!r}; allowed: "
                                 f"{', '.join(PARAMETERS[spec.kind])}, or friction.FIELD")
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
            raise ParameterError(f"`values[{n!r}]` must be a finite number; got {v!r}")
        out[n] = float(v)
    return out


def _checked_comments(comments) -> dict:
    """``comments`` (name -> one line of text) checked: a line break would write TOML of its own."""
    comments = {} if comments is None else comments
    if not isinstance(comments, dict) or not all(isinstance(c, str) and "\n" not in c and "\r" not in c
                                                 for c in comments.values()):
        raise ParameterError(f"`comments` must be a dict of parameter name -> one line of text; got {comments!r:.80}")
    return dict(comments)


@dataclass(frozen=True)
class ModelSpec:
    """A model file's text (a muscle rig or a joint preset, calibrated or not) and what it builds.

    Attributes
    ----------
    kind : {"muscle", "joint"}
    text : str
        The TOML text.
    source : str
        Where it came from (``preset:NAME`` or a path).

    Notes
    -----
    ``[control] tuning_step_m`` (a tuning setting, not physics) does not stop a candidate's plant from being
    built: :meth:`plant` parses the text without it, and :meth:`with_tuning_step_held` comments it out of a
    fitted file whose muscle no longer reaches it (``mckibben tune`` then steps between 15 % and 65 % of the
    stroke). ``friction_fs`` moves F_s and keeps F_k/F_s; on a file that gives ``fk_5bar_N`` (not
    ``fk_over_fs``) that key is written too: ``fk_5bar_N = ratio * fs_5bar_N``, with the ratio freed
    (``friction_fk_ratio``) or kept.
    """

    kind: str
    text: str
    source: str

    @classmethod
    def from_preset(cls, name: str, kind: str) -> "ModelSpec":
        """A shipped preset (``kind`` "muscle": rayon, plastic, metal; "joint": laas-elbow, rayon-joint)."""
        if kind not in PARAMETERS:
            raise ParameterError(f"`plant` must be one of 'muscle', 'joint'; got {kind!r}")
        text = preset_text(name) if kind == "muscle" else joint_preset_text(name)
        return cls(kind, text, f"preset:{name}")

    @classmethod
    def from_file(cls, path) -> "ModelSpec":
        """A model file; its kind is "joint" where it has a ``[joint]`` table, else "muscle". Its preset and its
        ``[calibration]`` keys (:func:`check_calibration`) are checked."""
        text, source = read_toml_text(path, "model file")
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise PresetError(f"{source}: not valid TOML: {exc}") from None
        spec = cls(file_kind(doc, source), text, source)
        spec.preset()
        spec.calibration()
        return spec

    def document(self) -> dict:
        """The parsed TOML (parsed once per text: a fit builds the same few texts many times; do not modify it)."""
        return _parsed(self.text)

    def table(self, name: str = CALIBRATION_TABLE) -> dict:
        """One table of the file (empty if absent)."""
        return dict(self.document().get(name, {}))

    def calibration(self) -> dict:
        """The ``[calibration]`` table with its model keys checked (:func:`check_calibration`: floats, defaults
        filled in)."""
        table = self.document().get(CALIBRATION_TABLE, {})
        return {**table, **check_calibration(table, self.source)}

    def preset(self):
        """The parsed preset (``RigPreset`` or ``JointPreset``)."""
        return _preset_of(self.kind, self.text, self.source)

    def _physics_text(self) -> str:
        """The text without ``[control] tuning_step_m`` (a tuning setting the parser checks against the stroke)."""
        if self.kind != "muscle":
            return self.text
        return drop_key(self.text, "control", "tuning_step_m", "left out to build the plant")

    def physics(self):
        """The parsed preset whatever its ``[control] tuning_step_m`` (see the class notes): what the plant and the
        parameters' values are read from."""
        return _preset_of(self.kind, self._physics_text(), self.source)

    def with_tuning_step_held(self) -> tuple["ModelSpec", str | None]:
        """``(spec, note)``: this file, with a ``[control] tuning_step_m`` that its muscle's stroke no longer holds
        commented out (and a note saying so; None if nothing changed)."""
        step = self.document().get("control", {}).get("tuning_step_m") if self.kind == "muscle" else None
        if not isinstance(step, list):
            return self, None
        x_max = self.physics().muscle.x_max
        if _step_held(step, x_max):
            return self, None
        why = f"dropped by mckibben calibrate: the fitted stroke x_max = {x_max:.4g} m does not hold it"
        text = drop_key(self.text, "control", "tuning_step_m", why)
        return (ModelSpec(self.kind, text, self.source),
                f"`[control] tuning_step_m` = {step} m is commented out of the fitted file: the fitted muscle's "
                f"stroke x_max = {x_max:.4g} m does not hold it (mckibben tune steps between 15 % and 65 % of it)")

    def parameter(self, name: str) -> Parameter:
        """The :class:`Parameter` called ``name`` on this model (:data:`PARAMETERS`, or ``friction.FIELD``)."""
        if name.startswith(FRICTION_PREFIX):
            return friction_parameter(self, name)
        check_free(self.kind, [name])
        return PARAMETERS[self.kind][name]

    def values(self, names) -> dict:
        """The current value of each named parameter, in its key's unit."""
        preset, cal = self.physics(), self.calibration()
        return {n: float(self.parameter(n).get(preset, cal)) for n in names}

    def with_values(self, values: dict, comments: dict | None = None) -> "ModelSpec":
        """A copy with ``values`` (name -> value in the key's unit) written into its text (see the class notes
        for the friction's keys)."""
        values, comments = _checked_values(self, values), _checked_comments(comments)
        text = self._friction_kinetic(values, comments)
        for n, v in values.items():
            p = self.parameter(n)
            text = set_key(text, p.table, p.key, float(v), comments.get(n, ""))
        return ModelSpec(self.kind, text, self.source)

    def _friction_kinetic(self, values: dict, comments: dict) -> str:
        """The text with ``fk_5bar_N = ratio * fs_5bar_N`` where the file gives ``fk_5bar_N`` and ``values`` moves
        F_s or the ratio (which it then loses from ``values``: ``fk_over_fs`` may not sit beside ``fk_5bar_N``)."""
        fric = self.table("friction")
        moved = {"friction_fs", "friction_fk_ratio"} & set(values)
        if "fk_5bar_N" not in fric or not moved:
            return self.text
        fs, fk = float(fric.get("fs_5bar_N", 0.0)), float(fric["fk_5bar_N"])
        new_fs = float(values.get("friction_fs", fs))
        if "friction_fk_ratio" in values:
            fk_new = float(values.pop("friction_fk_ratio")) * new_fs
            note = comments.pop("friction_fk_ratio", "")
        else:
            fk_new, note = (fk * new_fs / fs if fs > 0.0 else fk), ""
        return set_key(self.text, "friction", "fk_5bar_N", fk_new, note)

    def plant(self, preset=None):
        """The plant of the file (a muscle: the twin at the ``[calibration] load_kg``, 0 by default), built
        whatever its ``[control] tuning_step_m`` (see the class notes)."""
        preset = self.physics() if preset is None else preset
        if self.kind == "muscle":
            return preset.plant(self.calibration()["load_kg"])
        return preset.plant()

    @property
    def command_gain(self) -> float:
        """Delivered over commanded pressure (``[calibration] command_gain``, 1 by default)."""
        return self.calibration()["command_gain"]

    @property
    def offset(self) -> float:
        """Measured minus model position of a muscle, m (``[calibration] offset_m``; 0 on a joint)."""
        return self.calibration()["offset_m"] if self.kind == "muscle" else 0.0
