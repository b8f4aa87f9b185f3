"""Crash-safe run logs: one text file per run, appended by a writer thread, synced often.

Format (``.mlog``, UTF-8 text): a first line ``# mckibben-log 1 {json}`` with
the run's metadata, a CSV header, then one CSV row per control cycle; a
final ``# end {json}`` line when the run ends normally. The writer calls
``flush`` and ``os.fsync`` at least every ``sync_every`` s (default 50 ms),
so a run killed with SIGKILL leaves a readable log missing at most that
much; the reader drops a torn last line (cut mid-row, or cut inside a
multi-byte character).

A joint rig's log has its own columns (:data:`JOINT_COLUMNS`, the fields
of :class:`JointLogRow`: angles in rad, both muscles' commands and
pressures); the header says which. Rows after the fault row (or after the
last controlled cycle), with an empty reference, record the joint in its
safe state once the loop stopped.
"""

from __future__ import annotations

import csv
import io
import json
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._io import write_csv, write_parquet
from ..errors import LogError, ParameterError

__all__ = ["COLUMNS", "JOINT_COLUMNS", "LogRow", "JointLogRow", "LogWriter", "RunLog", "read_log", "convert_log",
           "LogError"]

MAGIC = "# mckibben-log 1 "


class LogRow(NamedTuple):
    """One row of a run log: a control cycle, or the fault row that ends a faulted run.

    Its field names are the log's columns (:data:`COLUMNS`), in file order;
    None is written as an empty cell.

    Attributes
    ----------
    t_s : float
        Time from the start of the cycles, s.
    unix_s : float
        Wall-clock time, s since the Unix epoch.
    x_ref_m, x_m : float or None
        Reference and measured position, m (None in the fault row).
    p_cmd_bar : float
        Pressure command written to the rig, bar.
    p_meas_bar : float or None
        Measured pressure, bar (None where the rig does not measure it).
    lateness_s, cycle_s : float or None
        Wake-up lateness after the deadline and measured period, s.
    overruns : int
        Cycles so far that woke more than one period late.
    fault : str
        ``"reason: detail"`` in the fault row, else empty.
    """

    t_s: float
    unix_s: float
    x_ref_m: float | None
    x_m: float | None
    p_cmd_bar: float
    p_meas_bar: float | None
    lateness_s: float | None
    cycle_s: float | None
    overruns: int
    fault: str = ""


COLUMNS = LogRow._fields
"""The log's columns, in file order: the fields of :class:`LogRow`."""


class JointLogRow(NamedTuple):
    """One row of a joint rig's log (its field names are :data:`JOINT_COLUMNS`, in file order).

    Attributes
    ----------
    t_s, unix_s : float
        Time from the start of the cycles, s; wall-clock time, s since the Unix epoch.
    x_ref_rad, x_rad : float or None
        Reference and measured joint angle, rad (reference None in the fault
        row and in the safe-state rows after a stop).
    p1_cmd_bar, p2_cmd_bar : float
        Pressure commands of muscle 1 and muscle 2, bar.
    p1_meas_bar, p2_meas_bar : float or None
        Measured pressures, bar (None where not measured).
    lateness_s, cycle_s : float or None
        Wake-up lateness and measured period, s.
    overruns : int
    fault : str
        ``"reason: detail"`` in the fault row, else empty.
    """

    t_s: float
    unix_s: float
    x_ref_rad: float | None
    x_rad: float | None
    p1_cmd_bar: float
    p2_cmd_bar: float
    p1_meas_bar: float | None
    p2_meas_bar: float | None
    lateness_s: float | None
    cycle_s: float | None
    overruns: int
    fault: str = ""


JOINT_COLUMNS = JointLogRow._fields
"""A joint rig log's columns, in file order: the fields of :class:`JointLogRow`."""
_FORMATS = (COLUMNS, JOINT_COLUMNS)


class LogWriter:
    """Append samples from a bounded queue to ``path`` in a background thread.

    ``put()`` never blocks: it returns False when the queue is full (the
    loop treats that as a fault rather than stall).
    """

    def __init__(self, path, meta: dict, *, maxsize: int = 100_000, sync_every: float = 0.05,
                 columns: tuple[str, ...] = COLUMNS) -> None:
        if columns not in _FORMATS:
            raise ParameterError(f"`columns` must be COLUMNS or JOINT_COLUMNS; got {columns!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._q: queue.Queue = queue.Queue(maxsize=maxsize)
        self._sync_every = sync_every
        self._fh = self.path.open("w", encoding="utf-8", newline="")
        self._fh.write(MAGIC + json.dumps(meta, sort_keys=True) + "\n")
        self._fh.write(",".join(columns) + "\n")
        self._sync()
        self.written = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mckibben-log", daemon=True)
        self._thread.start()

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def put(self, row: LogRow | tuple) -> bool:
        """Queue one row (a :class:`LogRow`, or values in :data:`COLUMNS` order); False if the buffer is full."""
        try:
            self._q.put_nowait(row)
            return True
        except queue.Full:
            return False

    def _drain(self, buf: io.StringIO) -> int:
        n = 0
        wr = csv.writer(buf, lineterminator="\n")
        while True:
            try:
                row = self._q.get_nowait()
            except queue.Empty:
                return n
            wr.writerow(["" if v is None else (repr(float(v)) if isinstance(v, float) else v) for v in row])
            n += 1

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            time.sleep(min(0.01, self._sync_every / 2))
            buf = io.StringIO()
            n = self._drain(buf)
            if n:
                self._fh.write(buf.getvalue())
                self.written += n
            now = time.monotonic()
            if n or now - last >= self._sync_every:
                self._sync()
                last = now

    def close(self, summary: dict | None = None) -> None:
        """Write what is queued, the end line, sync and close."""
        self._stop.set()
        self._thread.join()
        buf = io.StringIO()
        self.written += self._drain(buf)
        self._fh.write(buf.getvalue())
        self._fh.write("# end " + json.dumps(summary or {}, sort_keys=True, default=str) + "\n")
        self._sync()
        self._fh.close()


@dataclass(frozen=True)
class RunLog:
    """A run log read back: metadata, columns, and how it ended."""

    path: Path
    meta: dict
    columns: dict[str, np.ndarray]
    faults: list[tuple[float, str]]
    end: dict | None = None
    torn_lines: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """True if the run ended normally (an end line was written)."""
        return self.end is not None

    @property
    def duration_s(self) -> float:
        """Time span of the samples, s."""
        t = self.columns["t_s"]
        return float(t[-1] - t[0]) if t.size else 0.0


def _decode(p: Path, data: bytes) -> tuple[str, int]:
    """The file's text and 1 if a torn non-UTF-8 tail (bytes after the last newline) was dropped, else 0."""
    try:
        return data.decode("utf-8"), 0
    except UnicodeDecodeError as exc:
        cut = data.rfind(b"\n", 0, exc.start) + 1
        if cut == 0 or b"\n" in data[exc.start:]:
            raise LogError(f"{p}: not a mckibben log (not UTF-8 text at byte {exc.start})") from None
        return data[:cut].decode("utf-8", errors="strict"), 1


def _json(p: Path, text: str, what: str) -> dict:
    try:
        doc = json.loads(text)
    except ValueError:
        doc = None
    if not isinstance(doc, dict):
        raise LogError(f"{p}: not a mckibben log (its {what} is not a JSON object)")
    return doc


def read_log(path) -> RunLog:
    """Read a ``.mlog`` file, tolerating a torn last line (a killed run).

    ``columns`` holds the numeric columns as float arrays (``overruns`` as
    int64) and ``fault`` as an array of str ('' where none).
    """
    p = Path(path)
    if p.is_dir():
        logs = sorted(p.glob("*.mlog"))
        if not logs:
            raise LogError(f"{p}: no .mlog file in this folder")
        p = logs[-1]
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise LogError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    text, torn = _decode(p, data)
    lines = text.split("\n")
    if not lines or not lines[0].startswith(MAGIC):
        raise LogError(f"{p}: not a mckibben log (first line must start with {MAGIC.strip()!r})")
    meta = _json(p, lines[0][len(MAGIC):], "first line")
    header = tuple(lines[1].split(",")) if len(lines) > 1 else ()
    if header not in _FORMATS:
        raise LogError(f"{p}: unexpected columns {list(header)}")
    body = _Body(p, header)
    lines = lines[2:]
    for i, ln in enumerate(lines):
        body.add(ln, torn_if_cut=i == len(lines) - 1 and not text.endswith("\n"))
    return RunLog(p, meta, body.columns(), body.faults, body.end, torn + body.torn)


class _Body:
    """The rows of a log read back, line by line: numbers, fault texts, the end line, torn lines."""

    def __init__(self, path: Path, columns: tuple[str, ...] = COLUMNS) -> None:
        self.path = path
        self.cols = columns
        self.numeric = tuple(c for c in columns if c != "fault")  # every column but ``fault``: numbers
        self.numbers: list[list[float]] = []
        self.fault_col: list[str] = []
        self.faults: list[tuple[float, str]] = []
        self.end: dict | None = None
        self.torn = 0

    def add(self, line: str, *, torn_if_cut: bool) -> None:
        """One line; ``torn_if_cut``: the file's last line, without its newline (a killed writer)."""
        if not line:
            return
        if line.startswith("# end "):
            self.end = _json(self.path, line[len("# end "):], "end line")
            return
        vals = next(csv.reader([line]))
        if len(vals) != len(self.cols) or torn_if_cut:
            self.torn += 1
            return
        cells = dict(zip(self.cols, vals))
        try:
            num = {c: float(cells[c]) if cells[c] != "" else np.nan for c in self.numeric}
        except ValueError:
            self.torn += 1
            return
        if not np.isfinite(num["overruns"]):
            self.torn += 1
            return
        self.numbers.append([num[c] for c in self.numeric])
        self.fault_col.append(cells["fault"])
        if cells["fault"]:
            self.faults.append((num["t_s"], cells["fault"]))

    def columns(self) -> dict[str, np.ndarray]:
        """Float arrays per numeric column (``overruns`` as int64), ``fault`` as str."""
        arr = np.array(self.numbers, dtype=float).reshape(-1, len(self.numeric))
        cols = {c: arr[:, j] for j, c in enumerate(self.numeric)}
        cols["overruns"] = cols["overruns"].astype(np.int64)
        cols["fault"] = np.array(self.fault_col, dtype=str)
        return cols


def convert_log(log: RunLog, out, *, fmt: str | None = None) -> Path:
    """Write a log's samples as CSV or Parquet (``fmt`` from the suffix if not given).

    Every column of the log (:data:`COLUMNS`, or :data:`JOINT_COLUMNS`), in order, loses nothing: floats are
    written in their shortest exact form (``unix_s`` keeps its microseconds),
    ``overruns`` as integers, ``fault`` as text ('' where none).
    """
    out = Path(out)
    fmt = fmt or out.suffix.lstrip(".").lower()
    if fmt not in ("csv", "parquet"):
        raise ParameterError(f"`format` must be 'csv' or 'parquet'; got {fmt!r}")
    if out.is_dir():
        raise ParameterError(f"`out` must be a file path; got {str(out)!r}, a folder")
    names = JOINT_COLUMNS if "x_rad" in log.columns else COLUMNS
    cols = {c: log.columns[c] for c in names}
    try:
        if fmt == "csv":
            return write_csv({c: v.tolist() for c, v in cols.items()}, out, float_format="")
        return write_parquet(cols, out, metadata={"mckibben": log.meta})
    except OSError as exc:
        raise ParameterError(f"`out` must be a writable file path; got {str(out)!r} ({exc.strerror or exc})") from None
