"""Exact inference, ours vs pgmpy VariableElimination, in one run: queries per second for
single queries and for batches, on (a) the affordance network learned from the real trials
and (b) random networks of 9 to 40 variables (how the cost grows). Medians of repeats.

    python benchmarks/bench_inference.py        (under a minute on 2 cores)
"""

from __future__ import annotations

import math
import statistics
import time
import warnings

import numpy as np

from baltazar_drake.affordances.inference import TABULATE_ROWS, InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.reference import PUBLISHED_EDGES as EDGES
from baltazar_drake.affordances.reference import REAL_ROOTS as ROOTS
from baltazar_drake.affordances.reference import REAL_TRIALS as DATA
from baltazar_drake.affordances.synthetic import random_network
from baltazar_drake.affordances.variables import load_table


EFFECTS = ["ObjVel", "ObjHandVel", "HandVel", "Contact"]
RANDOM_SIZES = (9, 15, 20, 30, 40)
REPEATS = 5
BATCH_ROWS = 20_000


def seconds_per_query(run, queries, repeats=REPEATS) -> float:
    """Median over repeats of the time per query of `run(targets, evidence)` over `queries`."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for targets, evidence in queries:
            run(targets, evidence)
        times.append((time.perf_counter() - start) / len(queries))
    return statistics.median(times)


def seconds_per_row(engine, batches, repeats=REPEATS) -> float:
    """Median time per evidence row of `query_batch` over (targets, names, codes) batches."""
    rows = sum(len(codes) for _, _, codes in batches)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for targets, names, codes in batches:
            engine.query_batch(targets, names, codes)
        times.append((time.perf_counter() - start) / rows)
    return statistics.median(times)


def as_queries(net: BayesNet, batches, per_kind: int):
    """The first `per_kind` rows of each batch as single (targets, evidence) queries."""
    return [(targets, {n: net.variables[net.index(n)].states[c] for n, c in zip(names, row)})
            for targets, names, codes in batches for row in codes[:per_kind]]


def affordance_batches(net: BayesNet, data):
    """Recognition from everything, recognition from effects only, and effect prediction,
    with the evidence values of every trial (so that the values vary query to query)."""
    features = [n for n in net.names if n not in EFFECTS and n != "Action"]
    kinds = [(["Action"], EFFECTS + features), (["Action"], EFFECTS),
             (["ObjVel", "Contact"], ["Action", "Shape", "Size"])]
    tile = -(-BATCH_ROWS // (len(kinds) * data.n_rows))
    return [(targets, names, np.tile(data.select(names).codes, (tile, 1)))
            for targets, names in kinds]


def random_batches(net: BayesNet, seed: int):
    """P(one variable | a third of the others), two kinds, evidence from sampled trials."""
    rng = np.random.default_rng(seed)
    trials = net.sample(BATCH_ROWS // 2, seed)
    batches = []
    for _ in range(2):
        order = rng.permutation(len(net.names))
        names = [net.names[i] for i in order[1:1 + len(net.names) // 3]]
        batches.append(([net.names[order[0]]], names, trials.select(names).codes))
    return batches


def pgmpy_queries_per_second(net: BayesNet, batches, per_kind: int) -> float:
    from pgmpy.inference import VariableElimination
    oracle = VariableElimination(net.to_pgmpy())
    return 1 / seconds_per_query(lambda t, e: oracle.query(t, evidence=e, show_progress=False),
                                 as_queries(net, batches, per_kind))


def path_of(engine: InferenceEngine, net: BayesNet, batches, tabulate_rows: int) -> str:
    if engine.uses_joint:
        return "joint"
    tabulated = [math.prod(net.variables[net.index(n)].cardinality for n in names) <=
                 tabulate_rows for _, names, _ in batches]
    return "elim.+table" if all(tabulated) else "elim.(mix)" if any(tabulated) else "elim."


def measure(label: str, net: BayesNet, batches, pgmpy: float, **engine_options) -> dict:
    """Ours on `batches` (single queries from their first rows, and whole batches)."""
    start = time.perf_counter()
    engine = InferenceEngine(net, **engine_options)
    for targets, names, codes in batches:   # compile every kind once: the cold cost
        engine.query_batch(targets, names, codes[:1])
    cold = time.perf_counter() - start
    return {"network": label, "variables": len(net.names),
            "path": path_of(engine, net, batches,
                            engine_options.get("tabulate_rows", TABULATE_ROWS)),
            "cold_ms": 1e3 * cold,
            "single": 1 / seconds_per_query(engine.query, as_queries(net, batches, 1000)),
            "batch": 1 / seconds_per_row(engine, batches), "pgmpy": pgmpy}


def print_table(rows) -> None:
    header = (f"{'network':<22}{'vars':>5}  {'path':<12}{'cold ms':>8}{'ours q/s':>12}"
              f"{'batch q/s':>13}{'pgmpy q/s':>11}{'ours/pgmpy':>12}{'batch/pgmpy':>13}")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['network']:<22}{r['variables']:>5}  {r['path']:<12}{r['cold_ms']:>8.1f}"
              f"{r['single']:>12,.0f}{r['batch']:>13,.0f}{r['pgmpy']:>11,.0f}"
              f"{r['single'] / r['pgmpy']:>11.0f}x{r['batch'] / r['pgmpy']:>12.0f}x")


def main() -> None:
    warnings.filterwarnings("ignore", category=FutureWarning)   # pgmpy's deprecations
    data = load_table(DATA, roots=ROOTS)
    net = BayesNet.from_edges(data, EDGES)
    batches = affordance_batches(net, data)
    pgmpy = pgmpy_queries_per_second(net, batches, per_kind=100)
    rows = [measure("affordance (real data)", net, batches, pgmpy),
            measure("  same, elimination", net, batches, pgmpy, joint_limit=0, tabulate_rows=0)]
    for n in RANDOM_SIZES:
        random_net = random_network(n, seed=n, max_parents=2, max_states=3)
        random_batch = random_batches(random_net, n)
        pgmpy = pgmpy_queries_per_second(random_net, random_batch, per_kind=max(5, 300 // n))
        rows.append(measure("random", random_net, random_batch, pgmpy))
        if rows[-1]["path"] in ("elim.+table", "elim.(mix)"):
            rows.append(measure("  same, no tables", random_net, random_batch, pgmpy,
                                tabulate_rows=0))
    print_table(rows)
    print(f"\nsingle: queries one at a time from evidence dicts (kinds cached); batch: "
          f"query_batch rows/s; pgmpy: VariableElimination.query one at a time; medians of "
          f"{REPEATS} repeats. Tables: elimination kinds with <= {TABULATE_ROWS} evidence "
          "configurations are tabulated once.")


if __name__ == "__main__":
    main()
