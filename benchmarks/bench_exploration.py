"""Exploration throughput: the design's target is 300 trials, stereo cameras in the loop,
in <= 5 min on 2 cores, near-linear in workers.

    python benchmarks/bench_exploration.py [--trials 40] [--seed 0] [--json] [--tactile-peer]
    python benchmarks/bench_exploration.py --trials 300     # the full run (~20 min)

Runs the same `--trials` trials (run seed `--seed`) with workers=1 and workers=2 (the
same table both times: checked), and reports
- wall time per trial, median, overall and by action (workers=1: one trial alone on a
  core);
- the run's wall time with 1 and 2 workers, the speed-up ratio, and the 300-trial
  time extrapolated from the 2-worker rate (LABELLED as extrapolated unless
  --trials 300);
- the realtime rate (simulated seconds per wall second of one worker);
- the CPU share of the trials' wall time (the machine may be shared: < 1 means the
  workers waited for a core) and the CPU-bound 300-trial estimate on 2 free cores;
- the per-frame cost in the loop (workers=1 run, in this process): rendering both
  eyes (VTK, software GL), and perception of the stereo pair (segmentation,
  descriptors, matching, triangulation, tracking), per perception frame; and the
  share of a trial's wall time they take;
- with --tactile-peer, the CPU time per trial with touch sampled at the playground's
  tactile rate against the same trials with touch sampled with the camera frames (a
  peer run after the others, on 2 workers): what the faster tactile sampling costs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


class FrameTimer:
    """Wraps ObjectPerception's update (before the diagram is built) to time, per
    perception frame, the rendering of both eyes and the perception itself."""

    def __init__(self):
        self.render = []
        self.perceive = []

    def install(self):
        from systems.perception import ObjectPerception
        original = ObjectPerception._update
        timer = self

        def timed(system, context, state):
            looking = system.GetInputPort("looking")
            if looking.HasValue(context) and not looking.Eval(context)[0] > 0.5:
                return original(system, context, state)     # a skipped frame
            start = time.perf_counter()
            for eye in ("left_eye", "right_eye"):      # rendered here, then cached
                system.GetInputPort(f"{eye}.rgb").Eval(context)
            middle = time.perf_counter()
            original(system, context, state)
            end = time.perf_counter()
            timer.render.append(middle - start)
            timer.perceive.append(end - middle)

        ObjectPerception._update = timed
        return original


def run(trials: int, seed: int, workers: int, out: Path, config=None) -> dict:
    from baltazar_drake.experiments.exploration import explore
    return explore(trials, seed, workers, out, progress=False, config=config)


def camera_rate_touch_config():
    """The default exploration, but touch sampled with the camera frames."""
    from baltazar_drake.experiments.exploration import make_config
    from systems.playground import load_playground_params
    defaults = load_playground_params()
    return make_config(params=dataclasses.replace(defaults, tactile_hz=defaults.perception_hz))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--tactile-peer", action="store_true",
                        help="also run the trials with touch sampled at the camera rate")
    args = parser.parse_args(argv)

    import os
    load = os.getloadavg()[0]
    timer = FrameTimer()
    timer.install()                     # affects this process only: the workers=1 run
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        one = run(args.trials, args.seed, 1, tmp / "w1.csv")
        two = run(args.trials, args.seed, 2, tmp / "w2.csv")
        same = (tmp / "w1.csv").read_text() == (tmp / "w2.csv").read_text()
        peer = (run(args.trials, args.seed, 2, tmp / "peer.csv", camera_rate_touch_config())
                if args.tactile_peer else None)

    ms = 1000.0
    render = statistics.median(timer.render) * ms
    perceive = statistics.median(timer.perceive) * ms
    frame_share = (sum(timer.render) + sum(timer.perceive)) / one["trial_wall_sec"]
    speedup = one["wall_sec"] / two["wall_sec"]
    per_300 = two["wall_sec"] * 300 / args.trials
    # The machine may be shared: cpu_share (CPU time / wall time of the trials, ~1 when
    # each worker has its core) says how much of the wall time was waiting; the
    # CPU-bound estimate is what the run takes on 2 free cores.
    cpu_per_trial = two["trial_cpu_sec"] / args.trials
    cpu_bound_300 = 300 * cpu_per_trial / 2
    result = {
        "trials": args.trials, "seed": args.seed, "same_table_1_and_2_workers": same,
        "failure_rate": two["failure_rate"], "status": two["status"],
        "median_trial_wall_sec": one["median_trial_wall_sec"],
        "median_trial_wall_sec_by_action": one["median_trial_wall_sec_by_action"],
        "mean_trial_sim_sec": one["sim_sec"] / args.trials,
        "realtime_rate_one_worker": one["realtime_rate"],
        "realtime_rate_per_worker_two_workers": two["realtime_rate"],
        "wall_sec_workers_1": one["wall_sec"], "wall_sec_workers_2": two["wall_sec"],
        "speedup_2_over_1": speedup, "parallel_efficiency": speedup / 2,
        "cpu_share_workers_1": one["cpu_share"], "cpu_share_workers_2": two["cpu_share"],
        "load_average_1min_at_start": load,
        "cpu_sec_per_trial": cpu_per_trial,
        "300_trials_cpu_bound_sec_workers_2": cpu_bound_300,
        "300_trials_sec_workers_2": per_300,
        "300_trials_extrapolated": args.trials != 300,
        "target_300_trials_sec": 300.0, "meets_target": per_300 <= 300.0,
        "perception_hz": 10.0,
        "frames": len(timer.render),
        "per_frame_ms": {"render_both_eyes": render, "perceive_stereo": perceive,
                         "total": render + perceive},
        "frame_share_of_trial_wall": frame_share,
    }
    if peer is not None:
        result["cpu_sec_per_trial_touch_at_camera_rate"] = peer["trial_cpu_sec"] / args.trials
        result["tactile_rate_cost_ratio"] = cpu_per_trial / result[
            "cpu_sec_per_trial_touch_at_camera_rate"]
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    label = "extrapolated from" if result["300_trials_extrapolated"] else "measured,"
    print(f"exploration: {args.trials} trials, run seed {args.seed} "
          f"(same table with 1 and 2 workers: {same})")
    print(f"  failures {100 * result['failure_rate']:.1f}%  {two['status']}")
    by_action = "  ".join(f"{a} {v:.2f} s" for a, v in
                          result["median_trial_wall_sec_by_action"].items())
    print(f"  wall per trial (median, one worker): {result['median_trial_wall_sec']:.2f} s"
          f"  [{by_action}]; mean simulated {result['mean_trial_sim_sec']:.2f} s")
    print(f"  realtime rate: {result['realtime_rate_one_worker']:.2f}x (one worker alone), "
          f"{result['realtime_rate_per_worker_two_workers']:.2f}x per worker with two")
    print(f"  run: workers=1 {one['wall_sec']:.1f} s, workers=2 {two['wall_sec']:.1f} s, "
          f"speed-up {speedup:.2f} (efficiency {100 * speedup / 2:.0f}%)")
    print(f"  300 trials on 2 workers: {per_300:.0f} s = {per_300 / 60:.1f} min ({label} "
          f"{args.trials} trials); target 300 s: "
          f"{'met' if per_300 <= 300 else f'missed by {per_300 / 300:.2f}x'}")
    print(f"  CPU share of the trials' wall time: {one['cpu_share']:.2f} (workers=1), "
          f"{two['cpu_share']:.2f} (workers=2) [< 1: other processes took cores; load "
          f"average at start {load:.2f}]; on 2 free cores 300 trials take ~"
          f"{cpu_bound_300:.0f} s ({cpu_per_trial:.2f} CPU s per trial)")
    print(f"  per perception frame (10 Hz): render both eyes {render:.1f} ms, perceive "
          f"{perceive:.1f} ms; frames take {100 * frame_share:.0f}% of a trial's wall time")
    if peer is not None:
        from systems.playground import load_playground_params
        print(f"  touch at {load_playground_params().tactile_hz:.0f} Hz against touch with the "
              f"frames (2 workers): "
              f"{cpu_per_trial:.3f} vs {result['cpu_sec_per_trial_touch_at_camera_rate']:.3f}"
              f" CPU s per trial ({result['tactile_rate_cost_ratio']:.3f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
