"""BIRL on the recycling game built from the affordance network learned on the real trials
(published structure): Table 5.4 (both experiments) against its 2 s target, and the whole
Fig. 5.16 sweep (11 error rates x 100 noisy 45-pair demonstrations) against its 2 min target
on 2 cores; also the cost of one PolicyWalk step as the batch of chains grows.

    python benchmarks/bench_birl.py [--workers 2] [--out fig516.png]   (about a minute)
"""

from __future__ import annotations

import argparse
import time

from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.variables import load_table
from baltazar_drake.experiments.figures import plot_figure_5_16
from baltazar_drake.imitation.birl import DEFAULT_CHAINS, DEFAULT_STEPS, birl_batch
from baltazar_drake.imitation.chapter import (demo1, figure_5_16, format_figure_5_16,
                                                  format_table_5_4, table_5_4)
from baltazar_drake.affordances.reference import PUBLISHED_EDGES as EDGES
from baltazar_drake.affordances.reference import REAL_ROOTS as ROOTS
from baltazar_drake.affordances.reference import REAL_TRIALS as DATA
from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="fig516.png")
    args = parser.parse_args()

    net = BayesNet.from_edges(load_table(DATA, roots=ROOTS), EDGES)
    start = time.perf_counter()
    mdp = build_task_mdp(load_task_spec("recycling"), net)
    print(f"recycling MDP from the affordance network: {mdp.n_states} states, "
          f"{mdp.n_actions} actions, {time.perf_counter() - start:.3f} s")

    print("\nPolicyWalk step cost by batch size (chains in lockstep):")
    demo = demo1(mdp)
    for chains in (1, 4, 40, 400):
        start = time.perf_counter()
        birl_batch(mdp, [demo], [0], steps=1000, chains=chains)
        per_step = (time.perf_counter() - start) / 1000
        print(f"  {chains:4d} chains: {1e6 * per_step:8.1f} us/step, "
              f"{1e6 * per_step / chains:6.1f} us per chain-step")

    start = time.perf_counter()
    table = table_5_4(mdp, seed=0)
    seconds = time.perf_counter() - start
    print(f"\nTable 5.4 ({DEFAULT_STEPS} steps x {DEFAULT_CHAINS} chains per experiment): "
          f"{seconds:.2f} s "
          f"(target <= 2 s: {'met' if seconds <= 2 else 'MISSED'})")
    print(format_table_5_4(table))

    start = time.perf_counter()
    fig = figure_5_16(mdp, workers=args.workers)
    seconds = time.perf_counter() - start
    plot_figure_5_16(fig, args.out)
    settings = fig["settings"]
    print(f"\nFig. 5.16, {fig['trials']} trials per rate ({settings['steps']} steps x "
          f"{settings['chains']} chains each), {args.workers} workers: {seconds:.1f} s "
          f"(target <= 120 s: {'met' if seconds <= 120 else 'MISSED'}); plot: {args.out}")
    print(format_figure_5_16(fig))
    low = [w for r, w in zip(fig["error_rates"], fig["wrong_percent"]) if r <= 0.15]
    print(f"recognition error <= 15%: at most {max(low):.2f}% wrong actions (claim <= 1%: "
          f"{'met' if max(low) <= 1.0 else 'MISSED'})")


if __name__ == "__main__":
    main()
