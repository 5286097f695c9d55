"""Structure learning speed, measured in one run against a peer.

Peer: the same Metropolis-Hastings sampler (same moves, same Hastings correction) whose
family scores come from pgmpy's BDeu without a cache (`_local_score`), i.e. what a sampler
built on pgmpy's scorer costs. Ours: vectorised counting with a family-score cache and
bitmask graphs. Also: the exact posterior with fixed roots, and how the MCMC cost grows
from 9 to 40 variables and from 300 to 100k rows.

    python benchmarks/bench_structure.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members
from baltazar_drake.affordances.structure import (
    Constraints, _run_chain, exact_posterior, mcmc_posterior)
from baltazar_drake.affordances.synthetic import playground_trials, random_network


class PgmpyScorer:
    """Family scores straight from pgmpy's BDeu, uncached (the peer)."""

    def __init__(self, data, ess=1.0):
        warnings.simplefilter("ignore", FutureWarning)
        from pgmpy.structure_score import BDeu
        self.names = data.names
        self.bdeu = BDeu(data.to_frame(), equivalent_sample_size=ess)

    def family(self, child, mask):
        return self.bdeu._local_score(self.names[child],
                                      tuple(self.names[p] for p in mask_members(mask)))


def iterations_per_second(scorer, constraints, iterations, seed, repeats):
    rates = []
    for r in range(repeats):
        t = time.perf_counter()
        _run_chain(scorer, constraints, iterations, 0, 1, seed + r, None)
        rates.append(iterations / (time.perf_counter() - t))
    return statistics.median(rates)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer iterations and sizes")
    args = ap.parse_args()
    ours_its = 5500 if args.quick else 20000

    print("== structure MCMC, 9 variables (chapter playground), 300 rows ==")
    data = playground_trials(300, seed=0)
    c = Constraints.for_data(data)
    peer = iterations_per_second(PgmpyScorer(data), c, 200 if args.quick else 400, 1, 3)
    # Ours from a cold cache each repeat (a fresh scorer), so the cache warm-up is counted.
    ours = statistics.median(
        iterations_per_second(BDeuScorer(data), c, ours_its, 1 + r, 1) for r in range(3))
    print(f"peer (pgmpy BDeu, no cache): {peer:10.0f} it/s")
    print(f"ours (cached, bitmask)     : {ours:10.0f} it/s")
    print(f"ratio ours / peer          : {ours / peer:10.1f}x   (target >= 100x, >= 40k it/s)")

    print("\n== exact posterior with fixed roots ==")
    for label, d in [("playground 9 vars, 300 rows", data)]:
        times = []
        for _ in range(5):
            t = time.perf_counter()
            exact_posterior(d, Constraints.for_data(d))
            times.append(time.perf_counter() - t)
        print(f"{label}: median {statistics.median(times) * 1e3:.1f} ms (target <= 100 ms)")

    print("\n== MCMC cost as the network grows (300 rows, 5500 iterations incl. burn-in) ==")
    print(f"{'variables':>10} {'it/s':>10} {'distinct graphs':>16}")
    for n in ([9, 20, 30] if args.quick else [9, 15, 20, 30, 40]):
        net = random_network(n, seed=n, n_roots=n // 3)
        d = net.sample(300, seed=1)
        cn = Constraints.for_data(d)
        t = time.perf_counter()
        post = mcmc_posterior(d, cn, samples=5000, burn_in=500, chains=1, seed=2)
        rate = 5500 / (time.perf_counter() - t)
        print(f"{n:>10} {rate:>10.0f} {post.diagnostics['distinct_structures']:>16}")

    print("\n== MCMC cost as the data grows (9 variables, 5500 iterations) ==")
    print(f"{'rows':>10} {'it/s':>10} {'family scores':>14}")
    for rows in ([300, 10000, 100000] if args.quick else [300, 3000, 10000, 30000, 100000]):
        d = playground_trials(rows, seed=3)
        scorer = BDeuScorer(d)
        t = time.perf_counter()
        mcmc_posterior(d, Constraints.for_data(d), samples=5000, burn_in=500, chains=1,
                       seed=2, scorer=scorer)
        rate = 5500 / (time.perf_counter() - t)
        print(f"{rows:>10} {rate:>10.0f} {scorer.cache_size:>14}")


if __name__ == "__main__":
    main()
