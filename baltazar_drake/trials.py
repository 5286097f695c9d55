"""The raw trial table of exploration (the design's file contract) and its crash-safe writer.

One row per trial: `trial, seed, status, action, height`, the object descriptors, the effect
descriptors, and ground truth for evaluation only. Rows are appended (and flushed) as trials
finish, in any order; a resumed run reads the trials already written and skips them; when a
run completes the table is rewritten sorted by trial, so the same seed gives the same file
whatever the number of workers or interruptions. Provenance goes to a JSON sidecar.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.jsonfile import read_json, write_json
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES as DESCRIPTOR_COLUMNS
from baltazar_drake.perception.effects import EFFECT_NAMES as EFFECT_COLUMNS

TRUTH_COLUMNS = ("true_shape", "true_color", "true_size_m")
TRIAL_COLUMNS = (("trial", "seed", "status", "action", "height") + DESCRIPTOR_COLUMNS
                 + EFFECT_COLUMNS + TRUTH_COLUMNS)


def trial_seed(run_seed: int, trial: int) -> int:
    """Each trial's own seed, from the run's seed and its index (independent of order)."""
    return int(np.random.SeedSequence([run_seed, trial]).generate_state(1)[0])


def sidecar_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".json")


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


class TrialTableWriter:
    """Appends trial rows to a CSV as they finish; `resume` keeps the rows already there."""

    def __init__(self, path: str | Path, provenance: Mapping, resume: bool = False):
        self.path = Path(path)
        self.provenance = dict(provenance)
        self.done: set[int] = set()
        sidecar = sidecar_path(self.path)
        if resume and self.path.is_file():
            previous = read_json(sidecar, "trial table provenance") if sidecar.is_file() else {}
            for key in ("seed", "scenario", "objects", "actions", "lambda_range_m",
                        "action_lambda_ranges_m"):
                if key in previous and previous[key] != self.provenance.get(key):
                    raise BaltazarError(
                        f"{self.path}: cannot resume: the table was made with {key} "
                        f"{previous[key]!r}, this run has {self.provenance.get(key)!r}")
            self.done = set(self._valid_rows())
        elif self.path.exists() and not resume:
            raise BaltazarError(f"{self.path} exists: pass --resume to continue it, or choose "
                                "another --out")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_json(sidecar, self.provenance)
        new_file = not self.path.is_file() or self.path.stat().st_size == 0
        self._file = self.path.open("a", newline="")
        self._csv = csv.writer(self._file)
        if new_file:
            self._csv.writerow(TRIAL_COLUMNS)
            self._flush()

    def _valid_rows(self) -> dict[int, list[str]]:
        """Rows of finished trials; a last line cut by a crash is dropped (and rewritten)."""
        rows: dict[int, list[str]] = {}
        with self.path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                return rows
            if tuple(header) != TRIAL_COLUMNS:
                raise BaltazarError(f"{self.path}: not a trial table (its columns are "
                                    f"{header[:6]}...)")
            for line in reader:
                if len(line) == len(TRIAL_COLUMNS):
                    try:
                        rows[int(line[0])] = line
                    except ValueError:
                        continue
        # Rewrite without any partial line, so appending continues on a clean table.
        with self.path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(TRIAL_COLUMNS)
            w.writerows(rows.values())
        return rows

    def _flush(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, row: Mapping) -> None:
        missing = [c for c in TRIAL_COLUMNS if c not in row]
        if missing:
            raise BaltazarError(f"trial row lacks columns {missing}")
        self._csv.writerow([_cell(row[c]) for c in TRIAL_COLUMNS])
        self._flush()
        self.done.add(int(row["trial"]))

    def close(self, sort: bool = True) -> None:
        """Close; with `sort`, rewrite the table in trial order (atomically)."""
        self._file.close()
        if sort:
            with self.path.open(newline="") as f:
                reader = csv.reader(f)
                header = next(reader)
                rows = sorted(reader, key=lambda r: int(r[0]))
            tmp = self.path.with_name(self.path.name + ".tmp")
            with tmp.open("w", newline="") as f:
                w = csv.writer(f)
                w.writerow(header)
                w.writerows(rows)
            os.replace(tmp, self.path)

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
