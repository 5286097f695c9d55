"""Speed of one action in the whole diagram (Fig. 5.6): station + ActionPrimitives +
VisualServoController + TactileSensor + HandTracker, the diagrams of tests/test_actions.py.

    python benchmarks/bench_actions.py [--json]

Runs each action on the objects tests/test_actions.py runs it on, in a fresh context of one
diagram: first with the servo's target from the object's true position (no rendering),
then the grasp of the small box with both eyes rendered at 15 Hz (VTK, software GL), and
with ObjectPerception triangulating the target from the two eyes in the loop (as
exploration runs). Prints per trial the simulated and wall time and the realtime rate
(simulated seconds per wall second; one process: on a shared machine the rate falls with
the load). The speed depends on the machine, so it is measured here; the tests check
what the actions do.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / "tests"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

# (action, λ, object) as the tests run them.
TRIALS = (("grasp", 0.02, "box_small"), ("tap", 0.0, "ball_small"),
          ("touch", 0.05, "ball_small"), ("touch", 0.05, "box_small"),
          ("grasp", 0.02, "ball_big"), ("touch", 0.03, "ball_small"),
          ("tap", 0.02, "box_small"))


def timed(loop, what: str, action: str, lam: float, name: str, render: bool = False) -> dict:
    loop.trial(name, action, lam, render=render)
    wall, sim = loop.last_timing
    return {"trial": what, "sim_sec": sim, "wall_sec": wall, "realtime": sim / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args()
    from test_actions import Loop
    rows = []
    loop = Loop()
    for action, lam, name in TRIALS:
        rows.append(timed(loop, f"{action}({lam}) {name}", action, lam, name))
    rows.append(timed(loop, "grasp(0.02) box_small +cameras", "grasp", 0.02, "box_small",
                      render=True))
    rows.append(timed(Loop(perception=True), "grasp(0.02) box_small +perception", "grasp",
                      0.02, "box_small"))
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    for r in rows:
        print(f"{r['trial']:40s} {r['sim_sec']:5.2f} s sim  {r['wall_sec']:5.2f} s wall  "
              f"{r['realtime']:5.2f}x")


if __name__ == "__main__":
    main()
