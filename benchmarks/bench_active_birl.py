"""Active against random demonstration requests (active BIRL, `imitation.active`): the number
of demonstrations until the learned policy is optimal, active learners against random state
orders, on the recycling game built from the real trials' affordance model (the chapter's
optimal actions as the teacher) and on a small grid, without and with 15% recognition errors
(as Fig. 5.16); and what a question costs beside the BIRL run it follows, with Table 5.4's
time against its 2 s target.

    python benchmarks/bench_active_birl.py [--runs 5 --orders 5 --seed 0]   (about 9 minutes)
    python benchmarks/bench_active_birl.py --measure entropy   (the other question's measure)
    python benchmarks/bench_active_birl.py --chains 6   (less noisy BIRL updates: 3x longer)
    python benchmarks/bench_active_birl.py --subsets 300 --expected 2   (also how few
        demonstrations could do, and questions by the expected entropy reduction: about
        17 minutes more)

Writes benchmarks/results/active_birl.json and benchmarks/results/active_birl.png (with
--measure entropy: active_birl-entropy.json and .png; with --chains 6:
active_birl-6-chains.json, ...).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time
from pathlib import Path

import numpy as np

from baltazar_drake.affordances.model import learn
from baltazar_drake.affordances.reference import REAL_TRIALS
from baltazar_drake.affordances.variables import load_table
from baltazar_drake.experiments.figures import plot_active_learning
from baltazar_drake.imitation.active import (ASK_MEASURES, LOOP_CHAINS, MEASURES, Belief,
                                             action_entropy, active_learning_experiments,
                                             ask_states, confident, grid_task, loop_measures,
                                             recycling_task)
from baltazar_drake.imitation.birl import birl, birl_batch
from baltazar_drake.imitation.chapter import demo2, table_5_4
from baltazar_drake.imitation.mdp import Demonstration

RESULTS = Path(__file__).parent / "results"


def best_time(run, repeats: int) -> tuple[float, float, object]:
    """The shortest wall and CPU (this process's) times of `repeats` calls of `run()` (the
    machine is shared: the best is the least disturbed, and CPU time does not count the
    waits for a core), and the last call's result."""
    wall = cpu = float("inf")
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = run()
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return wall, cpu, result


def timing(mdp, repeats: int = 3) -> dict:
    """Table 5.4 against its 2 s target; one `imitate --ask` question by each measure (the
    belief, its values and the ranking) against the BIRL run it follows (the CLI's
    defaults, on Demo2); the prior's first question by each measure. Each the best of
    `repeats`, with the machine's load average beside them."""
    table, table_cpu, _ = best_time(lambda: table_5_4(mdp, seed=0), repeats)
    demo = demo2(mdp)
    run, _, result = best_time(lambda: birl(mdp, demo, seed=0, chains=LOOP_CHAINS), repeats)
    every = range(mdp.n_states)

    def question(belief, measure):
        return lambda: ask_states(belief().informativeness(measure, every), demo.states, 5, 0)

    ask = {m: best_time(question(lambda: Belief.posterior(mdp, result), m), repeats)[0]
           for m in ASK_MEASURES}
    prior = {m: best_time(question(lambda: Belief.prior(mdp, seed=0), m), repeats)[0]
             for m in ASK_MEASURES}
    return {"table_5_4_sec": table, "table_5_4_cpu_sec": table_cpu,
            "table_5_4_target_met": table <= 2.0, "birl_sec": run, "ask_sec": ask,
            "ask_over_birl": {m: t / run for m, t in ask.items()},
            "ask_within_birl": all(t <= run for t in ask.values()),
            "prior_question_sec": prior, "load_average": list(os.getloadavg()),
            "repeats": repeats}


def subsets(mdp, teacher, k: int, samples: int, seed: int = 0) -> dict:
    """How few demonstrations could do: for up to `samples` random k-sets of the askable
    states (all of them when there are fewer), each shown by the teacher once, whether the
    learned policy is optimal with two BIRL seeds; and per state the share of the sets
    holding it that are, beside the state's entropy under the prior (what active asks
    first)."""
    states = teacher.candidates
    every = list(itertools.combinations(states, k))
    rng = np.random.default_rng(seed)
    chosen = [every[j] for j in sorted(rng.choice(len(every), min(samples, len(every)),
                                                  replace=False))]
    demos = [Demonstration(np.array(s), teacher.policy[list(s)]) for s in chosen]
    optimal = np.ones(len(chosen), dtype=bool)
    for birl_seed in range(2):
        for start in range(0, len(demos), 100):
            part = demos[start:start + 100]
            results = birl_batch(mdp, part, [(birl_seed, start + j) for j in range(len(part))],
                                 chains=LOOP_CHAINS)
            optimal[start:start + len(part)] &= [teacher.wrong_states(r.mean_policy, states)
                                                 == 0 for r in results]
    prior = action_entropy(Belief.prior(mdp, seed=seed).frequency)
    per_state = {mdp.states[x]: {
        "share_optimal": float(np.mean([o for s, o in zip(chosen, optimal) if x in s])),
        "prior_entropy": float(prior[x])} for x in states}
    return {"k": k, "sets": len(chosen), "of": len(every),
            "share_optimal": float(optimal.mean()), "per_state": per_state}


def expected_reduction_runs(mdp, teacher, runs: int, budget: int, seed: int = 0) -> dict:
    """What the other measure would do: each question the state whose answer is expected to
    reduce the entropy summed over the askable states most, by brute force (BIRL on the
    pairs so far plus each state and each answer with posterior share > 1%: tens of BIRL
    runs per question), noise-free, `budget` questions per learner."""
    states = teacher.candidates
    prior = Belief.prior(mdp, seed=[seed, 4]).frequency
    records = []
    for run in range(runs):
        pairs, frequency, steps = [], prior, []
        for t in range(budget):
            options = [(x, int(a)) for x in states for a in np.flatnonzero(frequency[x] > 0.01)]
            shown = [(x, int(teacher.policy[x])) for x in states]
            options += [o for o in shown if o not in options]
            demos = [Demonstration(np.array([p[0] for p in pairs + [o]]),
                                   np.array([p[1] for p in pairs + [o]])) for o in options]
            results = birl_batch(mdp, demos, [(seed, run, t, j) for j in range(len(demos))],
                                 chains=LOOP_CHAINS)
            expected = dict.fromkeys(states, 0.0)
            weight = dict.fromkeys(states, 0.0)
            for (x, a), r in zip(options, results):
                if frequency[x, a] > 0.01:
                    expected[x] += frequency[x, a] * action_entropy(r.action_frequency)[
                        states].sum()
                    weight[x] += frequency[x, a]
            x = min(states, key=lambda s: expected[s] / weight[s])
            pairs.append((x, int(teacher.policy[x])))
            result = results[options.index(pairs[-1])]
            frequency = result.action_frequency
            steps.append({"state": mdp.states[x],
                          "wrong_states": teacher.wrong_states(result.mean_policy, states),
                          "confident": confident(result, states)})
        records.append({"steps": steps, **loop_measures(steps)})
        print(f"  expected-reduction learner {run}: "
              f"{''.join(str(min(s['wrong_states'], 9)) for s in steps)}", flush=True)
    values = [r["demonstrations_to_optimal"] for r in records]
    median = float(np.median([np.inf if v is None else v for v in values]))
    return {"demonstrations_to_optimal": values,
            "median": median if np.isfinite(median) else None, "runs": records}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="active learners per case")
    parser.add_argument("--orders", type=int, default=5, help="random orders per case")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--measure", default=ASK_MEASURES[0], choices=ASK_MEASURES,
                        help="the active learners' measure (`Belief.informativeness`)")
    parser.add_argument("--chains", type=int, default=LOOP_CHAINS,
                        help="BIRL chains per update in the loop")
    parser.add_argument("--subsets", type=int, default=0,
                        help="also test this many random k-sets of demonstrations per task, k "
                        "half of random's median (0: not)")
    parser.add_argument("--expected", type=int, default=0,
                        help="also this many learners asking by the expected entropy "
                        "reduction, by brute force (0: not; minutes per learner)")
    args = parser.parse_args()

    model = learn(load_table(REAL_TRIALS))
    mdp, _ = recycling_task(model.network)
    times = timing(mdp)
    print(f"Table 5.4: {times['table_5_4_sec']:.2f} s, CPU {times['table_5_4_cpu_sec']:.2f} s "
          f"(target <= 2 s: "
          f"{'met' if times['table_5_4_target_met'] else 'MISSED'}); one BIRL run "
          f"{times['birl_sec']:.2f} s; one --ask on it by "
          + ", ".join(f"{m} {1e3 * t:.1f} ms ({100 * times['ask_over_birl'][m]:.1f}% of it)"
                      for m, t in times["ask_sec"].items())
          + "; the prior's first question by " + ", ".join(
              f"{m} {t:.2f} s" for m, t in times["prior_question_sec"].items())
          + f" (best of {times['repeats']}; load average "
          f"{times['load_average'][0]:.1f} on {os.cpu_count()} cores)")

    start = time.perf_counter()
    cases = active_learning_experiments(model.network, runs=args.runs,
                                        random_orders=args.orders, seed=args.seed,
                                        measure=args.measure, chains=args.chains)
    wall = time.perf_counter() - start
    print(f"\nactive ({args.runs} learners, by {args.measure}; BIRL {args.chains} chains) "
          f"against random "
          f"({args.orders} orders), "
          f"{wall:.0f} s; medians of the demonstrations until")
    print(f"{'case':<18}{'optimal for good':>20}{'first optimal':>18}{'confident':>14}"
          f"{'ratio':>8}  goal (<= 0.5)")
    for task, by_rate in cases.items():
        for rate, c in by_rate.items():
            cells = [f"{c['active'][m]['median'] or '-'} / {c['random'][m]['median'] or '-'}"
                     for m in MEASURES]
            ratio = "-" if c["ratio"] is None else f"{c['ratio']:.2f}"
            print(f"{task + ', ' + format(float(rate), '.0%'):<18}{cells[0]:>20}"
                  f"{cells[1]:>18}{cells[2]:>14}{ratio:>8}  "
                  f"{'met' if c['goal_met'] else 'not met'}")

    tasks = {"recycling": recycling_task(model.network), "grid": grid_task()}
    diagnostic, expected = {}, {}
    if args.subsets:
        for task, (task_mdp, teacher) in tasks.items():
            median = cases[task]["0.0"]["random"]["demonstrations_to_optimal"]["median"]
            k = max(1, int((median or 2) // 2))
            diagnostic[task] = subsets(task_mdp, teacher, k, args.subsets, args.seed)
            d = diagnostic[task]
            print(f"\n{task}: {100 * d['share_optimal']:.0f}% of {d['sets']} random sets of "
                  f"{k} demonstrations (of {d['of']}) give the optimal policy (two BIRL seeds)")
            for state, v in sorted(d["per_state"].items(), key=lambda kv:
                                   -kv[1]["share_optimal"]):
                print(f"  {state:<22} sets holding it optimal {100 * v['share_optimal']:5.1f}%"
                      f"   prior entropy {v['prior_entropy']:.2f}")

    for task, (task_mdp, teacher) in tasks.items() if args.expected else ():
        print(f"\n{task}: questions by the expected entropy reduction (noise-free)")
        budget = cases[task]["0.0"]["settings"]["budget"]
        expected[task] = expected_reduction_runs(task_mdp, teacher, args.expected, budget,
                                                 args.seed)
        random = cases[task]["0.0"]["random"]["demonstrations_to_optimal"]["median"]
        print(f"  demonstrations until optimal for good: "
              f"{expected[task]['demonstrations_to_optimal']}, median "
              f"{expected[task]['median']} (random's {random})")

    RESULTS.mkdir(exist_ok=True)
    out = {"timing": times, "cases": cases, "wall_sec": wall, "subsets": diagnostic,
           "expected_reduction": expected,
           "settings": {"runs": args.runs, "orders": args.orders, "seed": args.seed,
                        "measure": args.measure, "chains": args.chains,
                        "subsets": args.subsets, "expected": args.expected,
                        "model": "learn(load_table(REAL_TRIALS))"}}
    name = "active_birl" + ("" if args.measure == ASK_MEASURES[0] else f"-{args.measure}") + \
        ("" if args.chains == LOOP_CHAINS else f"-{args.chains}-chains")
    (RESULTS / f"{name}.json").write_text(json.dumps(out, indent=1) + "\n")
    plot_active_learning(cases, RESULTS / f"{name}.png")
    print(f"\nwritten: {RESULTS / (name + '.json')}, {RESULTS / (name + '.png')}")


if __name__ == "__main__":
    main()
