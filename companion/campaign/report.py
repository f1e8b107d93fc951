"""Tables of a docs page generated from a campaign's results (``companion campaign FILE
--report PAGE.md``): each ``report:`` entry of the campaign file is one Markdown table, written
between its markers in the page; the prose around them stays as it is::

    <!-- campaign-table: ID -->
    | ... the table, regenerated ... |
    <!-- end campaign-table -->

An entry::

    table: ID                 # the marker's ID
    metric: rms_position_error_m
    pick: best | value | p50 | p90 | p99 | max   # how a cell's runs become one figure
    scale: 100                # the metric times this (m -> cm), shown with `digits` decimals
    digits: 2
    unit: cm                  # written after each figure (optional)
    positive_thrust: false    # best: prefer runs whose commanded thrust stayed > 0
    rows: [{field: NAME, header: TEXT, scale: K, unit: TEXT}, ...]
    row_header: TEXT          # the row fields joined in one column under this header
    columns: FIELD            # one column per value of this field (e.g. gains)
    headers: {VALUE: TEXT}    # a column's header (default: the value)
    ratio: [A, B]             # an extra column: column A / column B

A cell with no run that flew reads "diverged" (failed runs: ``inf`` for a diverged one and
``refused`` for one that raised, with ``pick: value``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.config.files import ConfigError, Fields, show_value

PICKS = ("best", "value", "p50", "p90", "p99", "max")
START = "<!-- campaign-table: {} -->"
END = "<!-- end campaign-table -->"


@dataclass(frozen=True)
class RowField:
    field: str
    header: str
    scale: float = 1.0
    unit: str = ""


@dataclass(frozen=True)
class ReportTable:
    table: str
    metric: str
    pick: str
    columns: str
    rows: tuple[RowField, ...]
    scale: float = 1.0
    digits: int = 2
    unit: str = ""
    positive_thrust: bool = False
    row_header: str | None = None
    headers: dict = field(default_factory=dict)
    ratio: tuple[str, str] | None = None


def parse_reports(source: str, value) -> list[ReportTable]:
    if not isinstance(value, list):
        raise ConfigError(source, "report", f"expected a list of tables, got {show_value(value)}")
    tables = []
    for i, item in enumerate(value):
        if not isinstance(item, dict):
            raise ConfigError(source, f"report[{i}]", f"expected a mapping, got "
                              f"{show_value(item)}")
        f = Fields(source, item, f"report[{i}]")
        rows = []
        raw_rows = f.raw("rows")
        if not isinstance(raw_rows, list) or not raw_rows:
            raise f.error("rows", "expected a non-empty list of {field: NAME, ...}")
        for j, r in enumerate(raw_rows):
            rf = Fields(source, r, f"report[{i}].rows[{j}]")
            name = rf.string("field")
            rows.append(RowField(name, rf.string("header", name),
                                 rf.number("scale", 1.0), rf.string("unit", "")))
            rf.finish()
        headers = f.raw("headers", {})
        if not isinstance(headers, dict):
            raise f.error("headers", "expected a mapping of column value: header")
        ratio = f.raw("ratio", None)
        if ratio is not None and (not isinstance(ratio, list) or len(ratio) != 2):
            raise f.error("ratio", f"expected [A, B] (two column values), got "
                          f"{show_value(ratio)}")
        table = ReportTable(
            table=f.string("table"), metric=f.string("metric", "rms_position_error_m"),
            pick=f.choice("pick", PICKS, "best"), columns=f.string("columns", "gains"),
            rows=tuple(rows), scale=f.number("scale", 1.0),
            digits=f.integer("digits", 2, minimum=0, maximum=10), unit=f.string("unit", ""),
            positive_thrust=f.boolean("positive_thrust", False),
            row_header=f.string("row_header", "") or None,
            headers={str(k): str(v) for k, v in headers.items()},
            ratio=tuple(str(x) for x in ratio) if ratio else None)
        f.finish()
        tables.append(table)
    ids = [t.table for t in tables]
    if len(set(ids)) != len(ids):
        raise ConfigError(source, "report", "two tables have the same table: ID")
    return tables


def _key(value) -> str:
    return format(value, "g") if isinstance(value, float) else str(value)


def _label(rf: RowField, value) -> str:
    if isinstance(value, int | float) and not isinstance(value, bool):
        x = value * rf.scale
        return "0" if x == 0 else f"{x:g}" + (f" {rf.unit}" if rf.unit else "")
    return str(value)


def finite_metric(row: dict, name: str) -> float | None:
    """``row[name]`` as a finite float, or None (missing, boolean, text, NaN or infinite)."""
    v = row.get(name)
    if v is None or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


class _Cell:
    def __init__(self, table: ReportTable, members: list[dict]):
        self.t = table
        self.members = members
        self.value: float | None = None
        self.positive_value: float | None = None  # best with thrust > 0 (positive_thrust)
        self.text = self._compute()

    @property
    def ratio_value(self) -> float | None:
        """What a ratio column compares: with ``positive_thrust``, the best run whose thrust
        stayed positive (the page's own rule), else the cell's value."""
        return self.positive_value if self.t.positive_thrust else self.value

    def _fmt(self, x: float) -> str:
        unit = f" {self.t.unit}" if self.t.unit else ""
        return f"{x * self.t.scale:.{self.t.digits}f}{unit}"

    def _compute(self) -> str:
        t, members = self.t, self.members
        if not members:
            return ""
        flown = [(r, finite_metric(r, t.metric)) for r in members if not r.get("failed")]
        flown = [(r, v) for r, v in flown if v is not None]
        if t.pick == "value":
            row = members[0]
            if row.get("failed"):
                return "inf" if row.get("diverged") else "refused"
            self.value = finite_metric(row, t.metric)
            return "n/a" if self.value is None else self._fmt(self.value)
        if not flown:
            return "diverged"
        if t.pick != "best":
            q = {"p50": 50, "p90": 90, "p99": 99, "max": 100}[t.pick]
            self.value = float(np.percentile([v for _, v in flown], q))
            return self._fmt(self.value)
        best_row, best = min(flown, key=lambda rv: rv[1])
        self.value = best
        if not t.positive_thrust:
            return self._fmt(best)
        positive = [(r, v) for r, v in flown if (finite_metric(r, "min_thrust_cmd_N") or 0.0) > 0.0]
        thrust = finite_metric(best_row, "min_thrust_cmd_N")
        if positive:
            self.positive_value = min(v for _, v in positive)
        if thrust is not None and thrust > 0.0:
            return self._fmt(best)
        text = self._fmt(best) + (f" (thrust down to {thrust:.1f} N)" if thrust is not None
                                  else "")
        if positive:
            text += f"; {self._fmt(min(v for _, v in positive))} with thrust > 0"
        return text


def build_table(table: ReportTable, rows: list[dict]) -> list[str]:
    """The Markdown lines of ``table`` over the campaign's ``rows``."""
    row_keys: dict[tuple, None] = {}
    col_keys: dict[str, object] = {}
    cells: dict[tuple, list[dict]] = {}
    for row in rows:
        if table.columns not in row or any(rf.field not in row for rf in table.rows):
            continue
        rk = tuple(_key(row[rf.field]) for rf in table.rows)
        row_keys.setdefault(rk, None)
        ck = _key(row[table.columns])
        col_keys.setdefault(ck, row[table.columns])
        cells.setdefault((rk, ck), []).append(row)
    if not row_keys:
        raise ValueError(f"report table {table.table}: no run has the fields "
                         f"{', '.join(rf.field for rf in table.rows)} and {table.columns}")
    first_values = {}
    for row in rows:
        if table.columns in row and all(rf.field in row for rf in table.rows):
            first_values.setdefault(tuple(_key(row[rf.field]) for rf in table.rows),
                                    [row[rf.field] for rf in table.rows])
    headers = [table.row_header] if table.row_header else [rf.header for rf in table.rows]
    headers += [table.headers.get(ck, ck) for ck in col_keys]
    if table.ratio:
        a, b = table.ratio
        headers.append(f"{table.headers.get(a, a)} / {table.headers.get(b, b)}")
    lines = ["| " + " | ".join(headers) + " |", "| " + " | ".join("---" for _ in headers) + " |"]
    for rk in row_keys:
        labels = [_label(rf, v) for rf, v in zip(table.rows, first_values[rk], strict=True)]
        out = [", ".join(labels)] if table.row_header else labels
        made = {ck: _Cell(table, cells.get((rk, ck), [])) for ck in col_keys}
        out += [made[ck].text for ck in col_keys]
        if table.ratio:
            a, b = (made.get(x) for x in table.ratio)
            va, vb = (c.ratio_value if c is not None else None for c in (a, b))
            out.append(f"{va / vb:.2f}" if va is not None and vb else "n/a")
        lines.append("| " + " | ".join(out) + " |")
    return lines


def write_report(tables: list[ReportTable], rows: list[dict], page: Path) -> list[str]:
    """Regenerate each table between its markers in ``page``; returns the tables' IDs.
    Raises ValueError naming the page and the marker when one is missing."""
    if not tables:
        raise ValueError("the campaign file has no report: section (the tables to write)")
    page = Path(page)
    try:
        lines = page.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ValueError(f"{page}: cannot read the page: {exc.strerror}") from None
    for table in tables:
        start = START.format(table.table)
        try:
            i = next(k for k, line in enumerate(lines) if line.strip() == start)
            j = next(k for k in range(i + 1, len(lines)) if lines[k].strip() == END)
        except StopIteration:
            raise ValueError(f"{page}: no '{start}' ... '{END}' markers for report table "
                             f"{table.table}: add them where the table goes") from None
        lines[i + 1:j] = build_table(table, rows)
    tmp = page.with_name(page.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tmp.replace(page)
    return [t.table for t in tables]
