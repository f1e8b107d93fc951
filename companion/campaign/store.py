"""A campaign's records on disk.

- ``runs.jsonl``, the journal: one JSON line per finished run, appended and flushed as each
  run ends, so a killed campaign loses only the runs in flight. A line cut short by a kill
  is dropped when the journal is read again. It is what resuming reads.
- ``results.parquet`` (pyarrow) or ``results.csv`` (without pyarrow): the table, every run's
  row, rewritten from the journal (atomically: written beside, then renamed).
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from companion.campaign.flight import ID_COLUMNS, OUTCOME_COLUMNS

JOURNAL = "runs.jsonl"
PARQUET = "results.parquet"
CSV = "results.csv"


def _json_ready(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class Journal:
    """The append-only journal of finished runs (module docstring)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._file = None

    def read(self) -> list[dict]:
        """Every complete row; a last line cut short is dropped (and cut from the file)."""
        if not self.path.exists():
            return []
        raw = self.path.read_bytes()
        rows, good = [], 0
        for line in raw.splitlines(keepends=True):
            if not line.endswith(b"\n"):
                break
            try:
                row = json.loads(line)
            except ValueError:
                break
            if not isinstance(row, dict) or "key" not in row:
                break
            rows.append(row)
            good += len(line)
        if good != len(raw):
            with self.path.open("r+b") as f:
                f.truncate(good)
        return rows

    def append(self, row: dict) -> None:
        if self._file is None:
            self._file = self.path.open("a", encoding="utf-8")
        self._file.write(json.dumps({k: _json_ready(v) for k, v in row.items()},
                                    allow_nan=False) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def columns_of(rows: list[dict]) -> list[str]:
    """Every column, in order: the run's identity, its parameters and figures as they first
    appear, its outcome last."""
    seen: dict[str, None] = dict.fromkeys(ID_COLUMNS)
    for row in rows:
        for key in row:
            seen.setdefault(key, None)
    ordered = [c for c in seen if c not in OUTCOME_COLUMNS]
    return ordered + [c for c in OUTCOME_COLUMNS if c in seen]


def _column(values: list) -> list:
    """One column's values of one type: int and float mixed become float, numbers and text
    mixed become text; None stays."""
    kinds = {type(v) for v in values if v is not None}
    if kinds <= {int, float} and float in kinds:
        return [None if v is None else float(v) for v in values]
    if len(kinds) > 1:
        return [None if v is None else (json.dumps(v) if isinstance(v, bool) else str(v))
                for v in values]
    return values


def have_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_table(rows: list[dict], out_dir: Path, parquet: bool | None = None) -> Path:
    """Write the table of ``rows`` into ``out_dir``: Parquet when ``parquet`` (None: when
    pyarrow imports), else CSV. Returns its path; the other format's stale file goes."""
    out_dir = Path(out_dir)
    use_parquet = have_pyarrow() if parquet is None else parquet
    columns = columns_of(rows)
    data = {c: _column([row.get(c) for row in rows]) for c in columns}
    target = out_dir / (PARQUET if use_parquet else CSV)
    tmp = target.with_name(target.name + ".tmp")
    if use_parquet:
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table(data), tmp)
    else:
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            for i in range(len(rows)):
                writer.writerow([_cell(data[c][i]) for c in columns])
    os.replace(tmp, target)
    stale = out_dir / (CSV if use_parquet else PARQUET)
    if stale.exists():
        stale.unlink()
    return target


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def read_table(path: Path) -> list[dict]:
    """The rows of a table written by :func:`write_table` (CSV cells come back as text)."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
