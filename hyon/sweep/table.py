"""The results table of a sweep: ``results.csv`` and ``results.json``,
rewritten atomically after every finished run; rows are keyed by a hash of
their overrides, so running the sweep again resumes it."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from hyon.measure.report import write_atomically, write_json
from hyon.sweep.executors import PROCESS_DIED, RESULT_FIELDS
from hyon.sweep.spec import Sweep, Task

# Report fields that depend on the machine (left out when comparing tables).
TIMING_FIELDS = ("wall_time_s",)
TABLE_FILES = ("results.json", "results.csv", "search.csv")


class ResultsTable:
    """The rows of a sweep, in plan order, in ``results.csv`` and
    ``results.json`` (rewritten atomically after every finished run)."""

    def __init__(self, out_dir: Path, sweep: Sweep, resume: bool = True):
        self.out_dir = out_dir
        self.sweep = sweep
        self.columns = ["key", *sweep.value_names, *RESULT_FIELDS]
        self.previous: dict[str, dict] = self._read() if resume else {}
        self.rows: dict[str, dict] = {}
        self.order: dict[str, tuple] = {}
        self.searches: list[dict] = []

    @property
    def json_path(self) -> Path:
        return self.out_dir / "results.json"

    @property
    def csv_path(self) -> Path:
        return self.out_dir / "results.csv"

    def _read(self) -> dict[str, dict]:
        try:
            data = json.loads(self.json_path.read_text())
            rows = data["rows"]
            return {row["key"]: row for row in rows if isinstance(row, dict) and "key" in row
                    and "fell" in row}
        except (OSError, ValueError, KeyError, TypeError):
            return {}

    def cached(self, task: Task) -> dict | None:
        row = self.rows.get(task.key) or self.previous.get(task.key)
        if row is None or str(row.get("error") or "").startswith(PROCESS_DIED):
            return None  # never run, or its process died: run it (again)
        if any(field not in row for field in RESULT_FIELDS):
            return None  # a row of an older table lacks a column: run it again
        return {**row, **task.values, "key": task.key}

    def add(self, row: dict, order: tuple) -> None:
        self.rows[row["key"]] = row
        self.order.setdefault(row["key"], order)
        self.write()

    def sorted_rows(self) -> list[dict]:
        keys = sorted(self.rows, key=lambda k: self.order[k])
        return [{c: self.rows[k].get(c) for c in self.columns} for k in keys]

    def write(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        rows = self.sorted_rows()
        data = {"spec": str(self.sweep.path), "scenario": self.sweep.spec.scenario,
                "columns": self.columns, "rows": rows}
        if self.sweep.spec.search is not None:
            data["search"] = {"name": self.sweep.spec.search.name, "rows": self.searches}
        write_json(self.json_path, data, indent=1)
        write_atomically(self.csv_path, _csv_text(self.columns, rows))
        if self.sweep.spec.search is not None:
            columns = [*self.sweep.axis_names, "largest_recovered", "smallest_fallen",
                       "probes", "steps_at_largest"]
            write_atomically(self.out_dir / "search.csv", _csv_text(columns, self.searches))


def _csv_text(columns: list[str], rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_cell(row.get(c)) for c in columns])
    return buffer.getvalue()


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


