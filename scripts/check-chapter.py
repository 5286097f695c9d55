#!/usr/bin/env python3
"""Compares a `baltazar reproduce` run's results.json with the chapter's figures.

    python scripts/check-chapter.py REPORT_DIR/results.json

Each check states the chapter's number and the threshold this run must meet; the script
prints every check and exits 1 naming each shortfall, so that CI fails when a change
breaks the chapter and not only when a unit breaks. The thresholds are for the default
run (300 trials, seed 0).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from baltazar_drake.imitation.chapter import TABLE_5_4

STARTS = len(TABLE_5_4)      # the 15 states with an object


def checks(r: dict) -> list[tuple[str, str, str, str, bool]]:
    """(what, chapter, threshold, ours, met) per check."""
    out = []

    def check(what, chapter, threshold, ours, met):
        out.append((what, chapter, threshold, ours, bool(met)))

    loo, loo_hidden = r["loo_accuracy_with_contact"], r["loo_accuracy_without_contact"]
    check("LOO recognition of the action, with contact", "98%", ">= 95%", f"{loo:.1%}",
          loo >= 0.95)
    check("LOO recognition of the action, without contact", "> 85%", ">= 85%",
          f"{loo_hidden:.1%}", loo_hidden >= 0.85)
    color = r["color_edge_probability"]
    check("Color's largest edge probability (Fig. 5.9)", "no edge", "< 0.05", f"{color:.2g}",
          color < 0.05)

    demo1, demo2 = r["table54_demo1_policy"], r["table54_demo2_policy"]
    optimal = sum(demo1.get(row.state) in row.demo1 for row in TABLE_5_4)
    check("Table 5.4, Demo1: a demonstrated (optimal) action learned", f"{STARTS} of {STARTS}",
          f"{STARTS} of {STARTS}", f"{optimal} of {STARTS}", optimal == STARTS)
    same = sum(demo2.get(row.state) == row.learned2 for row in TABLE_5_4)
    check("Table 5.4, Demo2: the chapter's learned column", f"{STARTS} of {STARTS}",
          f"{STARTS} of {STARTS}", f"{same} of {STARTS}", same == STARTS)

    low = {float(rate): wrong for rate, wrong in r["fig516"].items() if float(rate) <= 0.15}
    worst = max(low.values())
    check("Fig. 5.16: wrong actions at recognition errors <= 15%", "about 1%", "<= 2% at each",
          ", ".join(f"{100 * k:g}%: {v:.2f}%" for k, v in sorted(low.items())), worst <= 2.0)

    cleared = r["recycling_cleared"]
    check("recycling game cleared from the start states (Fig. 5.15)", "the policy clears it",
          f"{STARTS} of {STARTS}", f"{cleared} of {STARTS}", cleared == STARTS)
    recognition = r["demonstrator_recognition"]
    check("demonstrator's actions recognised", "85-90% per action", ">= 85% each",
          ", ".join(f"{a} {v:.0%}" for a, v in recognition.items()),
          set(recognition) == {"grasp", "tap", "touch"} and min(recognition.values()) >= 0.85)
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    path = Path(argv[0])
    try:
        results = json.loads(path.read_text())
        rows = checks(results)
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"check-chapter: {path}: cannot read the results ({type(e).__name__}: {e})",
              file=sys.stderr)
        return 2
    width = max(len(what) for what, *_ in rows)
    for what, chapter, threshold, ours, met in rows:
        print(f"{'ok  ' if met else 'FAIL'} {what:<{width}}  chapter {chapter}; "
              f"needs {threshold}; this run {ours}")
    failed = [what for what, *_, met in rows if not met]
    if failed:
        print(f"the run falls short of the chapter on: {'; '.join(failed)}", file=sys.stderr)
        return 1
    print(f"all {len(rows)} checks of the chapter met")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
