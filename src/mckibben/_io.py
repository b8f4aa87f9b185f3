"""Writing named columns to CSV or Parquet: one implementation for every table the project writes."""

from __future__ import annotations

import csv
import json
from numbers import Integral
from pathlib import Path

from .errors import OutputError

__all__ = ["write_csv", "write_parquet", "OutputError", "output_file", "output_dir"]


def write_csv(columns: dict, path, *, float_format: str = ".9g") -> Path:
    """Columns (name -> sequence, equal lengths) as CSV with a header row; integers are written as such."""
    path = output_file(path)
    names = list(columns)
    with _open_output(path) as fh:
        wr = csv.writer(fh)
        wr.writerow(names)
        for row in zip(*(columns[n] for n in names)):
            wr.writerow([str(v) if isinstance(v, (Integral, str)) else format(v, float_format) for v in row])
    return path


def write_parquet(columns: dict, path, *, metadata: dict | None = None) -> Path:
    """Columns as a Parquet file (needs pyarrow: ``pip install 'mckibben[parquet]'``)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        from .errors import OptionalDependencyError

        raise OptionalDependencyError(
            "Parquet output needs pyarrow; install it with `pip install 'mckibben[parquet]'`"
        ) from None
    table = pa.table({k: pa.array(v) for k, v in columns.items()})
    if metadata:
        table = table.replace_schema_metadata({k: json.dumps(v) for k, v in metadata.items()})
    path = output_file(path)
    try:
        pq.write_table(table, path)
    except OSError as exc:
        raise OutputError(f"`path` cannot be written: {str(path)!r} ({exc.strerror or exc})") from None
    return path


def _path(path, name: str) -> Path:
    if isinstance(path, str) and not path.strip():
        raise OutputError(f"`{name}` must be a non-empty path; got {path!r}")
    return Path(path)


def output_file(path, *, name: str = "path") -> Path:
    """Check that ``path`` can be written as a file and create its parent folders; returns it as a Path.

    Raises
    ------
    OutputError
        ``path`` is empty or a folder, or its parent cannot be created (a file in the way, no permission).
    """
    p = _path(path, name)
    if p.is_dir():
        raise OutputError(f"`{name}` must be a file path, not a folder; got {str(p)!r}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"`{name}` cannot be written: folder {str(p.parent)!r} cannot be created "
                          f"({exc.strerror or exc})") from None
    return p


def output_dir(path, *, name: str = "out_dir") -> Path:
    """Create the folder ``path`` (and its parents) if needed; returns it as a Path.

    Raises
    ------
    OutputError
        ``path`` is empty or an existing file, or the folder cannot be created.
    """
    p = _path(path, name)
    if p.exists() and not p.is_dir():
        raise OutputError(f"`{name}` must be a folder; got {str(p)!r}, an existing file")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"`{name}` cannot be created: {str(p)!r} ({exc.strerror or exc})") from None
    return p


def _open_output(path: Path):
    try:
        return path.open("w", newline="")
    except OSError as exc:
        raise OutputError(f"`path` cannot be written: {str(path)!r} ({exc.strerror or exc})") from None
