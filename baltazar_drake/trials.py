"""The raw trial table of exploration (the design's file contract) and its crash-safe writer.

One row per trial: `trial, seed, status, action, height`, the object descriptors, the effect
descriptors, and ground truth for evaluation only. Rows are appended (and flushed) as trials
finish, in any order; a resumed run reads the trials already written and skips them; when a
run completes the table is rewritten sorted by trial, so the same seed gives the same file
whatever the number of workers or interruptions. Provenance goes to a JSON sidecar.

Every rewrite (the sort at the end, dropping a torn last line on resume) goes to a
temporary file beside the table, fsynced, then renamed over it (`replace_table`): a crash
leaves the old table or the new one, never a part of either. On resume every row kept is
checked: its fields, an integer trial seen once, a status, numbers in the numeric columns,
and the seed `trial_seed(run seed, trial)` of the run being resumed (with or without the
sidecar); only a last line without its line terminator (cut by a crash) is dropped.

`COLUMN_RANGES` gives each numeric column's valid values in an ok row (readers of the table,
such as `baltazar discretize`, refuse anything else).
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.files import atomic_open
from baltazar_drake.jsonfile import read_json, write_json
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES as DESCRIPTOR_COLUMNS
from baltazar_drake.perception.descriptors import HUE_COLUMNS
from baltazar_drake.perception.effects import EFFECT_NAMES as EFFECT_COLUMNS

TRUTH_COLUMNS = ("true_shape", "true_color", "true_size_m")
TRIAL_COLUMNS = (("trial", "seed", "status", "action", "height") + DESCRIPTOR_COLUMNS
                 + EFFECT_COLUMNS + TRUTH_COLUMNS)
TEXT_COLUMNS = ("status", "action", "true_shape", "true_color")


@dataclass(frozen=True)
class ValueRange:
    """The values a numeric column can take: finite, from `low` to `high`, each end included
    unless it is open (infinite ends are always open)."""

    low: float
    high: float
    meaning: str
    low_open: bool = False
    high_open: bool = False

    def contains(self, values):
        """True where a value (a float or an array) is finite and in the range."""
        v = np.asarray(values, dtype=float)
        above = v > self.low if self.low_open else v >= self.low
        below = v < self.high if self.high_open else v <= self.high
        return np.isfinite(v) & above & below

    def __str__(self) -> str:
        low_open = self.low_open or math.isinf(self.low)
        high_open = self.high_open or math.isinf(self.high)
        low, high = (f"{x:g}" if isinstance(x, float) else str(x) for x in (self.low, self.high))
        return f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"


_INF = math.inf
_HUE = ValueRange(0.0, 1.0, "a hue histogram entry (the fraction of the blob's pixels in "
                  "the bin)")
_HULL_RATIO = ValueRange(0.0, 1.0, "a shape ratio of a blob (see perception.descriptors)",
                         low_open=True)
_VELOCITY = ValueRange(0.0, _INF, "the norm of an image velocity (px/s)")

# The valid values of each numeric column of an "ok" row (failed rows have empty
# measurements), from the definitions in perception.descriptors and perception.effects.
# Every column of TRIAL_COLUMNS is either here or in TEXT_COLUMNS.
COLUMN_RANGES: dict[str, ValueRange] = {
    "trial": ValueRange(0, _INF, "a trial index"),
    "seed": ValueRange(0, 2 ** 32 - 1, "a trial seed (32 bits, see trial_seed)"),
    # λ: the hand's height above the object's estimated centre; its range is the run's
    # choice (make_config), so only finite here.
    "height": ValueRange(-_INF, _INF, "a hand height (m)"),
    **{c: _HUE for c in HUE_COLUMNS},
    "convexity": _HULL_RATIO,
    "eccentricity": ValueRange(0.0, 1.0, "an eccentricity (sqrt(1 - l2 / l1))"),
    "compactness": _HULL_RATIO,
    "roundness": _HULL_RATIO,
    "squareness": _HULL_RATIO,
    "size": ValueRange(0.0, _INF, "a blob's equivalent diameter (px)", low_open=True),
    "obj_vel": _VELOCITY,
    "hand_vel": _VELOCITY,
    "obj_hand_vel": _VELOCITY,
    "contact": ValueRange(0.0, _INF, "a total contact time (s)"),
    "true_size_m": ValueRange(0.0, _INF, "an object's size (m)", low_open=True),
}
NUMERIC_COLUMNS = tuple(c for c in TRIAL_COLUMNS if c in COLUMN_RANGES)
assert set(COLUMN_RANGES) | set(TEXT_COLUMNS) == set(TRIAL_COLUMNS), \
    "every trial column needs a range (COLUMN_RANGES) or to be text (TEXT_COLUMNS)"
assert not set(COLUMN_RANGES) & set(TEXT_COLUMNS)


def trial_seed(run_seed: int, trial: int) -> int:
    """Each trial's own seed, from the run's seed and its index (independent of order)."""
    return int(np.random.SeedSequence([run_seed, trial]).generate_state(1)[0])


def trial_scenario(scenario_yaml: str) -> str:
    """A scenario's YAML text without its top-level `visualization` section: what decides a
    trial (Meshcat only publishes), so a table explored before a viewing setting changed
    still resumes."""
    kept, skipping = [], False
    for line in scenario_yaml.splitlines(keepends=True):
        if line[:1] not in (" ", "\t", "\n", "-", ""):
            skipping = line.startswith("visualization:")
        if not skipping:
            kept.append(line)
    return "".join(kept)


def sidecar_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".json")


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def replace_table(path: Path, header: Sequence[str], rows: Iterable[Sequence[str]]) -> None:
    """Rewrite a CSV table whole or not at all (`files.atomic_open`).

    Args:
        path: The table.
        header: Its column names.
        rows: Its rows, as cells (strings).
    """
    with atomic_open(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def read_records(path: Path) -> tuple[list[tuple[int, list[str]]], bool]:
    """The records of an appended CSV table with their first lines, the header first,
    without a last line cut by a crash: csv.writer ends every row with a line terminator,
    so a last line without one is torn.

    Args:
        path: The table.

    Returns:
        ([(line, cells), ...], torn): torn says whether a last line was dropped.
    """
    with path.open(newline="") as f:
        text = f.read()
    reader = csv.reader(io.StringIO(text, newline=""))
    records, first_line = [], 1
    for record in reader:
        records.append((first_line, record))
        first_line = reader.line_num + 1
    torn = bool(text) and not text.endswith("\n")
    if torn:
        records.pop()
    return records, torn


def refuse_resume(path: Path, key: str, made, now) -> None:
    """The error of a table that another run made: its `key` was `made`, this run's is
    `now`."""
    raise BaltazarError(f"{path}: cannot resume: the table was made with {key} {made!r}, "
                        f"this run has {now!r}")


class RowAppender:
    """A CSV table appended one row at a time, each row flushed and fsynced: a crash
    leaves at most a torn last line (`read_records` drops it).

    Args:
        path: The table; its folder is made.
        header: Its column names, written when the file is new or empty.
    """

    def __init__(self, path: Path, header: Sequence[str]):
        path.parent.mkdir(parents=True, exist_ok=True)
        new_file = not path.is_file() or path.stat().st_size == 0
        self._file = path.open("a", newline="")
        self._csv = csv.writer(self._file)
        if new_file:
            self.append(header)

    def append(self, cells: Sequence[str]) -> None:
        """Writes one row and makes it durable."""
        self._csv.writerow(cells)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Closes the file."""
        self._file.close()


def _row_fault(record: Sequence[str], lines: Mapping[int, int]) -> tuple[str, str] | None:
    """(column, problem) of a row that is not a trial row (column "" for the whole row), or
    None. `lines` maps the trials already read to their lines."""
    if len(record) != len(TRIAL_COLUMNS):
        return "", f"it has {len(record)} fields, a trial row has {len(TRIAL_COLUMNS)}"
    cells = dict(zip(TRIAL_COLUMNS, record))
    for column in ("trial", "seed"):
        try:
            if int(cells[column]) < 0:
                return column, f"{cells[column]!r} is negative"
        except ValueError:
            return column, f"{cells[column]!r} is not an integer"
    trial = int(cells["trial"])
    if trial in lines:
        return "trial", f"trial {trial} is also the row at line {lines[trial]}"
    if not cells["status"].strip():
        return "status", "empty (an ok row says 'ok', a failed one its reason)"
    for column in NUMERIC_COLUMNS:
        if cells[column] != "":
            try:
                float(cells[column])
            except ValueError:
                return column, f"non-numeric value {cells[column]!r}"
    return None


class TrialTableWriter:
    """Appends trial rows to a CSV as they finish; `resume` keeps the rows already there."""

    def __init__(self, path: str | Path, provenance: Mapping, resume: bool = False):
        self.path = Path(path)
        self.provenance = dict(provenance)
        self.done: set[int] = set()
        sidecar = sidecar_path(self.path)
        if resume and self.path.is_file():
            previous = read_json(sidecar, "trial table provenance") if sidecar.is_file() else {}
            # A table without a strategy was explored at random (as before strategies).
            previous.setdefault("strategy", "random")
            for key in ("seed", "scenario", "objects", "actions", "lambda_range_m",
                        "action_lambda_ranges_m", "strategy", "active"):
                now = self.provenance.get(key, "random" if key == "strategy" else None)
                if key == "scenario" and "scenario_yaml" in previous:
                    same = (trial_scenario(previous["scenario_yaml"])
                            == trial_scenario(self.provenance.get("scenario_yaml", "")))
                else:
                    same = key not in previous or previous[key] == now
                if not same:
                    refuse_resume(self.path, key, previous[key], now)
            self.done = set(self._valid_rows())
        elif self.path.exists() and not resume:
            raise BaltazarError(f"{self.path} exists: pass --resume to continue it, or choose "
                                "another --out")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_json(sidecar, self.provenance)
        self._rows = RowAppender(self.path, TRIAL_COLUMNS)

    def _valid_rows(self) -> dict[int, list[str]]:
        """The rows of the trials already finished, each checked. A last line cut by a
        crash (`read_records`) is dropped (its trial runs again) and the table rewritten
        without it. Any other row that is not a trial row of this run is an error naming
        its line and column."""
        records, torn = read_records(self.path)
        if not records:                     # empty, or only a torn header: start afresh
            if torn:
                replace_table(self.path, TRIAL_COLUMNS, [])
            return {}
        header = records[0][1]
        if tuple(header) != TRIAL_COLUMNS:
            raise BaltazarError(f"{self.path}: not a trial table (its columns are "
                                f"{header[:6]}...)")
        rows: dict[int, list[str]] = {}
        lines: dict[int, int] = {}
        for line, record in records[1:]:
            trial = self._check_row(line, record, lines)
            rows[trial], lines[trial] = record, line
        if torn:
            replace_table(self.path, TRIAL_COLUMNS, rows.values())
        return rows

    def _check_row(self, line: int, record: list[str], lines: Mapping[int, int]) -> int:
        """The trial of a row read back from the table (`lines`: the line of each trial read
        so far), or an error naming the line and the column."""
        fault = _row_fault(record, lines)
        if fault is not None:
            column, problem = fault
            where = f"line {line}" + (f", column {column!r}" if column else "")
            raise BaltazarError(f"{self.path}: cannot resume: the row at {where}: {problem}; "
                                "repair the row, or remove it to run its trial again")
        trial, seed = int(record[0]), int(record[1])
        run_seed = self.provenance.get("seed")
        if run_seed is not None and seed != trial_seed(int(run_seed), trial):
            raise BaltazarError(
                f"{self.path}: cannot resume: the row at line {line} (trial {trial}) was "
                f"drawn with seed {seed}, this run's seed {run_seed} gives "
                f"{trial_seed(int(run_seed), trial)}")
        return trial

    def append(self, row: Mapping) -> None:
        missing = [c for c in TRIAL_COLUMNS if c not in row]
        if missing:
            raise BaltazarError(f"trial row lacks columns {missing}")
        self._rows.append([_cell(row[c]) for c in TRIAL_COLUMNS])
        self.done.add(int(row["trial"]))

    def close(self, sort: bool = True) -> None:
        """Close; with `sort`, rewrite the table in trial order (atomically)."""
        self._rows.close()
        if sort:
            with self.path.open(newline="") as f:
                reader = csv.reader(f)
                header = next(reader)
                rows = sorted(reader, key=lambda r: int(r[0]))
            replace_table(self.path, header, rows)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *_):
        self.close(sort=exc_type is None)


def failed_row(trial: int, seed: int, reason: str, action: str = "", height: float = math.nan,
               truth: Mapping | None = None) -> dict:
    """A row for a trial that did not finish: its reason, and empty measurements."""
    row = {c: math.nan for c in TRIAL_COLUMNS}
    row.update(trial=trial, seed=seed, status=reason, action=action, height=height)
    row.update({c: (truth or {}).get(c, "") for c in TRUTH_COLUMNS})
    return row


def pending(trials: Iterable[int], done: set[int]) -> list[int]:
    return [t for t in trials if t not in done]
