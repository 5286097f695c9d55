#!/usr/bin/env python3
"""Copies a finished `baltazar reproduce` run into the test fixtures under tests/data.

The tests that check the chapter's tables on Baltazar's own exploration read a stored default
run rather than simulating 300 trials: after a change to the simulation, rerun

    baltazar reproduce --out out/report --fresh
    python scripts/refresh-fixtures.py out/report

and commit tests/data with the change. Written: simulated-trials.csv (the raw trial table),
simulated-model.json (the learned model) and reproduce-results.json (every stage's result,
the per-step lists of the demonstrations emptied, and each stage's wall time).
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from baltazar_drake.experiments.reproduce import NEEDS  # noqa: E402

DATA = ROOT / "tests" / "data"
STAGES = NEEDS["report"]          # every stage whose result the report reads
# Lists that hold one entry per demonstrated step: long, and read by no test.
EMPTIED = (("demonstrator", "demonstrations"), ("imitation", "demo1", "steps"),
           ("imitation", "demo2", "steps"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="the --out directory of a finished run")
    run = parser.parse_args().run
    needed = [f"stages/{s}.json" for s in STAGES] + ["raw.csv", "model.json"]
    missing = [name for name in needed if not (run / name).is_file()]
    if missing:
        print(f"{run}: not a finished run (missing: {', '.join(missing)})", file=sys.stderr)
        return 1
    records = {s: json.loads((run / "stages" / f"{s}.json").read_text()) for s in STAGES}
    results = {s: r["result"] for s, r in records.items()}
    for path in EMPTIED:
        node = results
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = []
    trials = results["explore"]["trials"]
    stored = {"source": f"stages/*.json of `baltazar reproduce --out {run}` ({trials} "
                        f"trials, seed {results['explore']['seed']}), long per-trial lists "
                        "emptied",
              "results": results,
              "walls": {s: round(r["wall_sec"], 1) for s, r in records.items()}}
    (DATA / "reproduce-results.json").write_text(json.dumps(stored, separators=(",", ":")))
    shutil.copyfile(run / "raw.csv", DATA / "simulated-trials.csv")
    shutil.copyfile(run / "model.json", DATA / "simulated-model.json")
    print(f"tests/data refreshed from {run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
