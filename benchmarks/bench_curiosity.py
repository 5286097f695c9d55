"""Curious (active) against random exploration: learning curves, and the time a choice takes.

In worlds given as networks (`experiments.curiosity.world_learning_curves`), the
`benchmark_worlds`: the chapter's playground network (baltazar_drake.affordances.synthetic,
roots Action, Height, Color, Shape, Size: 720 settings) and a 10-variable network,
`random_network(10, seed=10, n_roots=3)` (bench_structure.py's network of that size). Each strategy explores each world with every
seed for `--trials` trials; every 10 trials the network learned from the rows so far
(`learn`, the world's roots) is scored by its KL divergence to the world averaged over the
roots' settings. Reported per world: the mean KL at the last trial, active's over random's,
and for each length N the trials active needs to reach random's mean KL at N (interpolated
between the points; the goal: at most N / 2).

The choice time: on the chapter's network after 100 trials (structure relearned every 10),
choosing among its 720 settings, median of 21 choices, wall and CPU time (target 50 ms).

With `--playground DIR --held-out RAW.csv --discretizer D.json`, also the simulated
playground (`playground_learning_curves`; ~1 h on 2 cores): `--playground-seeds` runs of
`--playground-trials` trials per strategy (tables in DIR, resumed), scored after n trials
by leave-one-out recognition of the action, its recognition on the held-out table and the
held-out table's log-likelihood. Without it, the playground section of an earlier
results file is kept.

    python benchmarks/bench_curiosity.py [--seeds 8] [--trials 200] [--measure predictive]
    python benchmarks/bench_curiosity.py --playground out/curiosity \
        --held-out out/curiosity/held-out.csv --discretizer out/curiosity/held-out-disc.json

Writes benchmarks/results/curiosity.json and benchmarks/results/curiosity.png.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

RESULTS = ROOT / "benchmarks" / "results"


def choice_time(settings) -> dict:
    """A choice among the chapter network's 720 settings after 100 trials: ms, median of 21."""
    from baltazar_drake.affordances.curiosity import Curiosity
    from baltazar_drake.experiments.curiosity import benchmark_worlds
    world = benchmark_worlds()["chapter network"]
    model = Curiosity(world.variables, world.roots, settings)
    for row in world.network.sample(100, seed=5).codes:
        model.observe(row)
    candidates = world.candidates()
    wall, cpu = [], []
    for k in range(21):
        w, c = time.perf_counter(), time.process_time()
        model.choose(candidates, np.random.default_rng(k))
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return {"candidates": len(candidates), "rows": 100, "structures": len(model.structures),
            "wall_ms_median": 1e3 * statistics.median(wall),
            "cpu_ms_median": 1e3 * statistics.median(cpu),
            "relearn_ms_median": 1e3 * statistics.median(model.relearn_seconds)}


def print_world(name: str, r: dict) -> None:
    print(f"\n== {name}: {r['variables']} variables, roots {', '.join(r['roots'])}, "
          f"{len(r['seeds'])} seeds ==")
    print(f"{'trials':>7} {'random KL':>10} {'active KL':>10} {'ratio':>6} "
          f"{'active needs':>13} {'fraction':>9}")
    for n, a, b, m in zip(r["points"], r["mean_kl"]["random"], r["mean_kl"]["active"],
                          r["match"]):
        needed = "-" if m["needed"] is None else f"{m['needed']:.0f}"
        fraction = "-" if m["fraction"] is None else f"{m['fraction']:.2f}"
        print(f"{n:>7} {a:>10.3f} {b:>10.3f} {b / a:>6.2f} {needed:>13} {fraction:>9}")


def print_playground(r: dict) -> None:
    print(f"\n== playground: {len(r['seeds'])} seeds, {r['held_out_rows']} held-out rows ==")
    print(f"{'trials':>7} {'LOO rand':>9} {'LOO act':>8} {'held rec rand':>14} "
          f"{'held rec act':>13} {'logP/row rand':>14} {'logP/row act':>13}")
    m, rows = r["mean"], r["held_out_rows"]
    for k, n in enumerate(r["points"]):
        print(f"{n:>7} {100 * m['random']['loo'][k]:>9.1f} {100 * m['active']['loo'][k]:>8.1f} "
              f"{100 * m['random']['held_out_recognition'][k]:>14.1f} "
              f"{100 * m['active']['held_out_recognition'][k]:>13.1f} "
              f"{m['random']['held_out_conditional_log_likelihood'][k] / rows:>14.3f} "
              f"{m['active']['held_out_conditional_log_likelihood'][k] / rows:>13.3f}")


def main():
    from baltazar_drake.affordances.curiosity import CuriositySettings
    from baltazar_drake.experiments.curiosity import curiosity_curves
    from baltazar_drake.experiments.figures import plot_curiosity
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--measure", default="predictive", choices=["predictive", "parameters"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--playground", type=Path, help="run the playground curves, tables here")
    ap.add_argument("--held-out", type=Path, help="the playground's held-out raw table")
    ap.add_argument("--discretizer", type=Path, help="the playground's discretizer JSON")
    ap.add_argument("--playground-trials", type=int, default=100)
    ap.add_argument("--playground-seeds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=RESULTS / "curiosity.json")
    args = ap.parse_args()
    settings = CuriositySettings(measure=args.measure)
    previous = json.loads(args.out.read_text()) if args.out.is_file() else {}
    result = {"measure": args.measure, "settings": settings.to_json(),
              "choice_time": choice_time(settings)}
    t = result["choice_time"]
    print(f"choice among the chapter network's {t['candidates']} settings after "
          f"{t['rows']} trials ({t['structures']} structures): median {t['wall_ms_median']:.1f}"
          f" ms wall, {t['cpu_ms_median']:.1f} ms CPU (target 50 ms); a relearn "
          f"{t['relearn_ms_median']:.0f} ms every 10 trials")
    start = time.perf_counter()
    result.update(curiosity_curves(
        args.playground, args.held_out if args.playground else None, args.discretizer,
        range(args.seeds), args.trials, args.playground_trials,
        range(args.playground_seeds), settings, args.workers))
    result["wall_sec"] = time.perf_counter() - start
    for name, r in result["worlds"].items():
        print_world(name, r)
        print(f"active / random mean KL at {args.trials} trials: {r['ratio_at_end']:.3f}")
    if result["playground"] is None:
        result["playground"] = previous.get("playground")
    if result["playground"]:
        print_playground(result["playground"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    plot_curiosity(result, args.out.with_suffix(".png"))
    print(f"\nwritten: {args.out}, {args.out.with_suffix('.png')} "
          f"({result['wall_sec']:.0f} s)")


if __name__ == "__main__":
    main()
