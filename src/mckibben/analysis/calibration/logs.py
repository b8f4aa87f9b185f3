"""Recorded runs as calibration data: what drove the rig, and what it did.

A :class:`CalibrationLog` holds one run in SI units: its sample times (s), the
pressure commands that drove it (Pa; on the LAAS elbow's logs, the recorded
pressures, which stand for the commands), the measured output (position in m,
or joint angle in rad) and, where logged, the measured pressures (Pa).
:func:`log_from_columns` maps the columns of a plain CSV or of the project's
own run logs (``mckibben run``'s ``.mlog``, read by ``mckibben.rig.log``) onto
it and refuses, with a one-line reason, a log the calibration cannot use:
unsorted or repeated times, gaps, faults, non-finite values, too little
excitation, or columns it cannot map.

References
----------
Tondu 2014, Sections 3-4 (the rig's signals).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import DataError
from ...models.mckibben import BAR

__all__ = ["CalibrationLog", "LAYOUTS", "log_from_columns", "read_csv_log", "noise_level", "GAP_FACTOR",
           "MIN_COMMAND_SPAN_BAR", "MIN_SAMPLES", "NOISE_WINDOW", "PRESSURE_RANGE_BAR", "OUTPUT_RANGE",
           "MISSING_CELLS"]

LAYOUTS = {
    "joint-csv": {"kind": "joint", "t": "t_s", "commands": ("p1_bar", "p2_bar"), "output": "theta_rad",
                  "pressures": None},
    "joint-log": {"kind": "joint", "t": "t_s", "commands": ("p1_cmd_bar", "p2_cmd_bar"), "output": "x_rad",
                  "pressures": ("p1_meas_bar", "p2_meas_bar")},
    "muscle-log": {"kind": "muscle", "t": "t_s", "commands": ("p_cmd_bar",), "output": "x_m",
                   "pressures": ("p_meas_bar",)},
}
"""The column layouts understood, by name: the time (s), the pressure commands (bar), the measured output
(rad or m) and the measured pressures (bar, optional). ``joint-csv`` is the LAAS elbow's
(``t_s, p1_bar, p2_bar, theta_rad``: the recorded pressures drive the model); ``joint-log`` and
``muscle-log`` are ``mckibben run``'s logs (or a CSV with the same header)."""
GAP_FACTOR = 3.0
"""A sample interval longer than this many times the median one is a gap: the log is refused."""
MIN_COMMAND_SPAN_BAR = 0.05
"""A log whose every command stays within this span (bar) has too little excitation to fit anything."""
MIN_SAMPLES = 20
"""Fewest samples of a usable log."""
NOISE_WINDOW = 5
PRESSURE_RANGE_BAR = (-1.0, 20.0)
"""Gauge pressures (bar) a ``*_bar`` column may hold: beyond, the column is in another unit (Pa given as bar)."""
OUTPUT_RANGE = {"rad": (-2.0 * math.pi, 2.0 * math.pi), "m": (-1.0, 1.0)}
"""Values an output column (``*_rad``, ``*_m``) may hold: a joint turns less than a turn either way, a muscle's
position is within a metre; beyond, the column is in another unit (degrees, mm) or corrupt."""
MISSING_CELLS = ("", "nan", "none")
"""CSV cells (any case) read as a missing value (NaN): what ``mckibben run``'s logs leave where nothing was measured."""
"""Samples of the moving average :func:`noise_level` subtracts."""
TRIMMED_RMS_90 = 0.7889
"""rms of the 90 % smallest absolute values of a standard normal sample (its standard deviation is 1)."""


@dataclass(frozen=True)
class CalibrationLog:
    """One recorded run, in SI units.

    Attributes
    ----------
    name : str
        The file's name (or a label).
    kind : {"muscle", "joint"}
        What the log records: a single muscle (output ``x`` in m) or an antagonistic joint (angle in rad).
    t : ndarray, shape (n,)
        Sample times from the log's first, s (strictly increasing).
    commands : ndarray, shape (n, m)
        Pressure commands, Pa gauge (m = 1 muscle, 2 joint), each held until the next sample.
    output : ndarray, shape (n,)
        Measured position, m (muscle contraction), or angle, rad (joint).
    pressures : ndarray, shape (n, m), or None
        Measured pressures, Pa gauge, where logged.
    layout : str
        The :data:`LAYOUTS` entry it was read with.
    """

    name: str
    kind: str
    t: np.ndarray
    commands: np.ndarray
    output: np.ndarray
    pressures: np.ndarray | None
    layout: str

    @property
    def duration_s(self) -> float:
        """Span of the samples, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def output_unit(self) -> str:
        """``"rad"`` (joint) or ``"m"`` (muscle)."""
        return "rad" if self.kind == "joint" else "m"

    def excerpt(self, t_from: float, t_to: float) -> "CalibrationLog":
        """The samples with ``t_from <= t <= t_to`` (s), times counted from the first kept one; named
        ``NAME[FROM-TO s]``."""
        keep = (self.t >= t_from) & (self.t <= t_to)
        if np.count_nonzero(keep) < MIN_SAMPLES:
            raise DataError(f"`t_from`, `t_to` = {t_from:g}, {t_to:g} s keep fewer than {MIN_SAMPLES} samples "
                            f"of {self.name!r} (0 to {self.duration_s:g} s)")
        pr = None if self.pressures is None else self.pressures[keep]
        return CalibrationLog(f"{self.name}[{t_from:g}-{t_to:g} s]", self.kind, self.t[keep] - self.t[keep][0],
                              self.commands[keep],
                              self.output[keep], pr, self.layout)


def _layout_of(columns: dict, name: str) -> str:
    for key, lay in LAYOUTS.items():
        need = (lay["t"], *lay["commands"], lay["output"])
        if all(c in columns for c in need):
            return key
    known = "; ".join(f"{k}: {', '.join((v['t'], *v['commands'], v['output']))}" for k, v in LAYOUTS.items())
    raise DataError(f"{name}: columns {', '.join(map(str, columns)) or '(none)'} cannot be mapped; "
                    f"expected one of: {known}")


def _numeric(columns: dict, key: str, name: str, n: int | None = None) -> np.ndarray:
    """Column ``key`` as a 1-D float array (of ``n`` samples, the time's, where given), else DataError."""
    try:
        a = np.asarray(columns[key], dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is not None:
        if a.ndim != 1:
            raise DataError(f"{name}: column `{key}` must be a 1-D sequence of numbers; got shape {a.shape}")
        if n is not None and a.size != n:
            raise DataError(f"{name}: column `{key}` must hold one number per sample of `t_s` ({n}); got {a.size}")
        return a
    for k, cell in enumerate(columns[key]):
        try:
            float(cell)
        except (TypeError, ValueError):
            raise DataError(f"{name}: column `{key}` must be numeric; row {k} holds {cell!r}") from None
    raise DataError(f"{name}: column `{key}` must be a sequence of numbers")


def _check_bar(a: np.ndarray, keys, name: str, t: np.ndarray) -> None:
    """Refuse a finite pressure outside :data:`PRESSURE_RANGE_BAR` in the columns ``keys`` of ``a`` (n, m)."""
    lo, hi = PRESSURE_RANGE_BAR
    with np.errstate(invalid="ignore"):
        bad = np.isfinite(a) & ((a < lo) | (a > hi))
    if np.any(bad):
        k, j = (int(i[0]) for i in np.nonzero(bad))
        raise DataError(f"{name}: `{keys[j]}` holds {a[k, j]:g} at row {k} (t = {t[k]:g} s), outside {lo:g} to "
                        f"{hi:g} bar: wrong unit? (the *_bar columns are gauge pressures in bar, not Pa)")


def _check_output(y: np.ndarray, key: str, name: str, t: np.ndarray) -> None:
    """Refuse an output outside :data:`OUTPUT_RANGE` of its unit (the suffix of ``key``)."""
    unit = key.rsplit("_", 1)[-1]
    lo, hi = OUTPUT_RANGE[unit]
    bad = (y < lo) | (y > hi)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise DataError(f"{name}: `{key}` holds {y[k]:g} at row {k} (t = {t[k]:g} s), outside {lo:.4g} to {hi:.4g} "
                        f"{unit}: wrong unit? (`{key}` is in {unit})")


def _check_time(t: np.ndarray, name: str) -> None:
    if t.size < MIN_SAMPLES:
        raise DataError(f"{name}: {t.size} samples; at least {MIN_SAMPLES} needed")
    if not np.all(np.isfinite(t)):
        raise DataError(f"{name}: `t_s` has a non-finite value at row {int(np.flatnonzero(~np.isfinite(t))[0])}")
    d = np.diff(t)
    if np.any(d <= 0.0):
        k = int(np.flatnonzero(d <= 0.0)[0])
        what = "repeated" if d[k] == 0.0 else "unsorted"
        raise DataError(f"{name}: time is {what} at row {k + 1} (t = {t[k + 1]:g} s after {t[k]:g} s); "
                        "samples must be in strictly increasing time")
    med = float(np.median(d))
    if np.any(d > GAP_FACTOR * med):
        k = int(np.flatnonzero(d > GAP_FACTOR * med)[0])
        raise DataError(f"{name}: a gap of {d[k]:g} s at t = {t[k]:g} s (the median interval is {med:g} s; "
                        f"more than {GAP_FACTOR:g}x is a gap): cut the log there")


def _check_finite(a: np.ndarray, key: str, name: str, t: np.ndarray) -> None:
    bad = ~np.isfinite(a)
    if np.any(bad):
        k = int(np.flatnonzero(bad.any(axis=1) if a.ndim == 2 else bad)[0])
        raise DataError(f"{name}: `{key}` has a missing or non-finite value at row {k} (t = {t[k]:g} s)")


def log_from_columns(columns: dict, *, name: str = "<log>", faults=()) -> CalibrationLog:
    """A :class:`CalibrationLog` from named columns (arrays or lists), checked.

    Parameters
    ----------
    columns : dict
        Column name -> values; units as in :data:`LAYOUTS` (s, bar, rad or m). A ``fault`` column with any
        non-empty cell, like a non-empty ``faults``, refuses the log. A pressure (bar) outside
        :data:`PRESSURE_RANGE_BAR` refuses it too (a column in Pa, most likely), and so does an output outside
        :data:`OUTPUT_RANGE` (degrees or mm). A refusal names the row (from 0, after the header) and its time.
    name : str
        The log's label, in every message.
    faults : sequence
        The faults a run log records (``RunLog.faults``).

    Raises
    ------
    DataError
        Columns that map onto no layout, unsorted or repeated time, a gap, a fault, a non-finite value, too
        few samples, too little excitation (every command within :data:`MIN_COMMAND_SPAN_BAR`) or a pressure
        in the wrong unit.
    """
    if not isinstance(columns, dict):
        raise DataError(f"{name}: `columns` must be a dict of column name -> values; got {type(columns).__name__}")
    lay = _layout_of(columns, name)
    spec = LAYOUTS[lay]
    if faults is None or isinstance(faults, (str, bytes)) or not hasattr(faults, "__len__"):
        raise DataError(f"{name}: `faults` must be a sequence (the run's recorded faults, empty if none); got "
                        f"{faults!r:.60}")
    fault_cells = [str(f) for f in columns.get("fault", ()) if str(f).strip() not in ("", "nan", "None")]
    if len(faults) or fault_cells:
        first = faults[0] if len(faults) else fault_cells[0]
        raise DataError(f"{name}: the run faulted ({first}); a faulted log is not used for calibration")
    t = _numeric(columns, spec["t"], name)
    _check_time(t, name)
    cmd = np.column_stack([_numeric(columns, c, name, t.size) for c in spec["commands"]])
    out = _numeric(columns, spec["output"], name, t.size)
    _check_finite(cmd, "/".join(spec["commands"]), name, t)
    _check_finite(out, spec["output"], name, t)
    _check_bar(cmd, spec["commands"], name, t)
    _check_output(out, spec["output"], name, t)
    span = float(np.max(np.ptp(cmd, axis=0)))
    if span < MIN_COMMAND_SPAN_BAR:
        raise DataError(f"{name}: too little excitation to fit anything: the commands span {span:.3g} bar "
                        f"(at least {MIN_COMMAND_SPAN_BAR:g} bar needed)")
    pressures = None
    if spec["pressures"] and all(c in columns for c in spec["pressures"]):
        pr = np.column_stack([_numeric(columns, c, name, t.size) for c in spec["pressures"]])
        _check_bar(pr, spec["pressures"], name, t)
        pressures = pr * BAR if np.all(np.isfinite(pr)) else None
    return CalibrationLog(name=name, kind=spec["kind"], t=t - t[0], commands=cmd * BAR, output=out,
                          pressures=pressures, layout=lay)


def read_csv_log(path) -> CalibrationLog:
    """Read a plain CSV with a header (see :data:`LAYOUTS`) as a :class:`CalibrationLog`; lines before the
    header that start with ``#`` are comments.

    The file is UTF-8 (a byte-order mark is skipped) and read with the :mod:`csv` module: a cell in
    :data:`MISSING_CELLS` is a missing value (NaN), a column that is not all numbers (``mckibben run``'s
    ``fault``) is kept as text, and blank lines are skipped.

    Raises
    ------
    DataError
        The file cannot be read, has no header or no data row, names a column twice or not at all, has a
        row of another length than the header, or :func:`log_from_columns` refuses it.
    """
    if not isinstance(path, (str, os.PathLike)) or (isinstance(path, str) and not path.strip()):
        raise DataError(f"`path` of a log must be a file path (str or Path); got {type(path).__name__} {path!r:.60}")
    p = Path(path)
    try:
        with p.open(encoding="utf-8-sig", newline="") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise DataError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise DataError(f"{p}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); expected a CSV") from None
    k = next((i for i, ln in enumerate(lines) if not ln.startswith("#")), len(lines))
    try:
        rows = [r for r in csv.reader(lines[k:]) if any(c.strip() for c in r)]
    except csv.Error as exc:
        raise DataError(f"{p}: not a CSV the reader can parse ({exc})") from None
    if not rows:
        raise DataError(f"{p}: no header line; expected a CSV with a header (see LAYOUTS)")
    header, data = [h.strip() for h in rows[0]], rows[1:]
    _check_header(header, p)
    if not data:
        raise DataError(f"{p}: a header and no data rows")
    for i, r in enumerate(data):
        if len(r) != len(header):
            raise DataError(f"{p}: data row {i} has {len(r)} cells; the header names {len(header)} columns")
    return log_from_columns({h: _column([r[j] for r in data]) for j, h in enumerate(header)}, name=p.name)


def _check_header(header: list[str], p: Path) -> None:
    if "" in header:
        raise DataError(f"{p}: column {header.index('') + 1} of the header has no name")
    twice = [h for i, h in enumerate(header) if h in header[:i]]
    if twice:
        raise DataError(f"{p}: the header names column `{twice[0]}` twice; each column must be named once")


def _column(cells: list[str]):
    """A CSV column: floats (NaN for a missing cell) if every cell is a number or missing, else its text."""
    out = np.empty(len(cells))
    for i, c in enumerate(cells):
        c = c.strip()
        if c.lower() in MISSING_CELLS:
            out[i] = np.nan
            continue
        try:
            out[i] = float(c)
        except ValueError:
            return [x.strip() for x in cells]
    return out


def noise_level(y: np.ndarray) -> float:
    """A robust estimate of the white measurement noise of a sampled signal, in its unit.

    The signal minus its centred moving average over :data:`NOISE_WINDOW` samples; the largest 10 % of
    those deviations (steps, fast motion) are dropped and the rest's rms is scaled so that white noise of
    standard deviation sigma gives sigma (``y - MA_w`` has variance ``sigma^2 (1 - 1/w)``; the trimmed rms of
    a Gaussian is 0.79 of its standard deviation at 90 % kept). Unlike a median of differences it does not
    vanish on a quantised signal.
    """
    try:
        y = np.asarray(y, dtype=float)
    except (TypeError, ValueError):
        y = None
    if y is None or y.ndim != 1:
        raise DataError(f"`y` must be a 1-D sequence of numbers (one signal); got {getattr(y, 'shape', None)}")
    w = NOISE_WINDOW
    if y.size < 2 * w:
        return float("nan")
    e = y[w // 2: y.size - w // 2] - np.convolve(y, np.ones(w) / w, mode="valid")
    a = np.sort(np.abs(e))[: int(0.9 * e.size)]
    return float(np.sqrt(np.mean(a ** 2) / (1.0 - 1.0 / w)) / TRIMMED_RMS_90)
