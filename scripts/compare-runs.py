#!/usr/bin/env python3
"""Do two `baltazar reproduce` runs give the same numbers? Stage by stage, timings left out.

    python scripts/compare-runs.py OLD NEW

OLD and NEW are report directories (their stages/*.json) or a stored run's results
(tests/data/reproduce-results.json). Prints each stage shared by both as SAME or with its
first differences (a JSON path and both values; NaN equals NaN), and exits 1 if any differ.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

# Keys whose values are timings or machine measurements, not results.
TIMINGS = ("wall", "cpu", "realtime", "trials_per_minute", "seconds",
           "_ms", "relearn")      # the curiosity stage's choice, perception, relearning


def stage_results(path: Path) -> dict:
    if path.is_dir():
        return {f.stem: json.loads(f.read_text())["result"]
                for f in sorted((path / "stages").glob("*.json"))}
    return json.loads(path.read_text())["results"]


def differences(a, b, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if any(t in key for t in TIMINGS):
                continue
            if key not in a or key not in b:
                out.append(f"{where}/{key}: only in {'NEW' if key in b else 'OLD'}")
            else:
                out += differences(a[key], b[key], f"{where}/{key}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for k, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{k}]")]
    both_nan = all(isinstance(v, float) and math.isnan(v) for v in (a, b))
    return [] if a == b or both_nan else [f"{where}: {str(a)[:60]} != {str(b)[:60]}"]


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    runs = []
    for path in map(Path, args):
        try:
            runs.append(stage_results(path))
        except (OSError, ValueError, KeyError, TypeError) as e:
            print(f"compare-runs: {path}: cannot read the run ({type(e).__name__}: {e})",
                  file=sys.stderr)
            return 2
    old, new = runs
    changed = False
    for stage in [s for s in old if s in new]:
        found = differences(old[stage], new[stage])
        changed |= bool(found)
        print(f"{stage}: " + ("SAME" if not found else f"{len(found)} differences"))
        for line in found[:10]:
            print(f"  {line}")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
