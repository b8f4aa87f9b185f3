"""Writing named columns to CSV or Parquet: one implementation for every table the project writes."""

from __future__ import annotations

import csv
import json
from numbers import Integral
from pathlib import Path

__all__ = ["write_csv", "write_parquet"]


def write_csv(columns: dict, path, *, float_format: str = ".9g") -> Path:
    """Columns (name -> sequence, equal lengths) as CSV with a header row; integers are written as such."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    with path.open("w", newline="") as fh:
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
    path = Path(path)
    pq.write_table(table, path)
    return path
