"""Structure learning speed, measured in one run against a peer.

The MCMC (`baltazar_drake.affordances.samplers`) scores every admissible parent set of every
node once into a table (`parent_sets`), then runs its chains on the table alone. Peer: the
same partition sampler on the same table built from pgmpy's BDeu without a cache
(`pgmpy.structure_score.BDeu._local_score`, ess 1), i.e. what the sampler costs on pgmpy's
scorer. Ours: vectorised counting (`BDeuScorer`). On the chapter's 9-variable playground
(300 rows, its 5 roots), per side: the time to score the table, the chain's iterations per
second on it (`run_chain`, "partition", the same for both up to the scores' rounding), and
the end-to-end time (table and chain) with its ratio; also the largest difference between
the two tables' scores. Then the exact posterior with fixed roots, and how the MCMC cost
(`mcmc_posterior`, one chain) grows from 9 to 40 variables and from 300 to 100k rows: the
table's scoring time from a cold cache and the chain's iterations per second after it.
Medians of repeats.

    python benchmarks/bench_structure.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members
from baltazar_drake.affordances.samplers import DEFAULT_CANDIDATES, parent_sets, run_chain
from baltazar_drake.affordances.structure import Constraints, exact_posterior, mcmc_posterior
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


def table_seconds(make_scorer, constraints, repeats):
    """Median time to build the parent-set table from a new scorer (cold cache), and the
    last table."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        sets = parent_sets(make_scorer(), constraints, DEFAULT_CANDIDATES)
        times.append(time.perf_counter() - t)
    return statistics.median(times), sets


def chain_rate(sets, constraints, samples, burn_in, seed, repeats, kind="partition"):
    """Median iterations per second of one chain on the table (`run_chain` alone)."""
    rates = []
    for r in range(repeats):
        t = time.perf_counter()
        run_chain(sets, kind, constraints.required_masks, samples, burn_in, seed + r)
        rates.append((samples + burn_in) / (time.perf_counter() - t))
    return statistics.median(rates)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer iterations and sizes")
    args = ap.parse_args()
    samples, burn_in = (5000, 500) if args.quick else (20000, 2000)
    its = samples + burn_in

    print(f"== structure MCMC, 9 variables (chapter playground), 300 rows, "
          f"{its} iterations incl. burn-in ==")
    data = playground_trials(300, seed=0)
    c = Constraints.for_data(data)
    peer_table, peer_sets = table_seconds(lambda: PgmpyScorer(data), c, 1 if args.quick else 3)
    ours_table, ours_sets = table_seconds(lambda: BDeuScorer(data), c, 5)
    diff = max(abs(a - b) for pa, oa in zip(peer_sets.scores, ours_sets.scores)
               for a, b in zip(pa, oa))
    peer_rate = chain_rate(peer_sets, c, samples, burn_in, 1, 3)
    ours_rate = chain_rate(ours_sets, c, samples, burn_in, 1, 3)
    peer_total = peer_table + its / peer_rate
    ours_total = ours_table + its / ours_rate
    n_sets = sum(len(s) for s in ours_sets.scores)
    print(f"{'':28} {'table s':>9} {'chain it/s':>11} {'end-to-end s':>13}")
    print(f"{'peer (pgmpy BDeu, no cache)':28} {peer_table:>9.3f} {peer_rate:>11.0f} "
          f"{peer_total:>13.3f}")
    print(f"{'ours':28} {ours_table:>9.3f} {ours_rate:>11.0f} {ours_total:>13.3f}")
    print(f"ratio peer / ours: table {peer_table / ours_table:.1f}x, chain "
          f"{ours_rate / peer_rate:.2f}x, end-to-end {peer_total / ours_total:.1f}x   "
          f"({n_sets} parent sets; largest score difference {diff:.1e})")

    print("\n== exact posterior with fixed roots ==")
    for label, d in [("playground 9 vars, 300 rows", data)]:
        times = []
        for _ in range(5):
            t = time.perf_counter()
            exact_posterior(d, Constraints.for_data(d))
            times.append(time.perf_counter() - t)
        print(f"{label}: median {statistics.median(times) * 1e3:.1f} ms (target <= 100 ms)")

    # mcmc_posterior with one chain on a scorer whose cache the timed `parent_sets` just
    # filled: its time is the chain's (and the table's assembly from the cache).
    def growth_row(d, cn, sampler_kinds):
        scorer = BDeuScorer(d)
        t = time.perf_counter()
        parent_sets(scorer, cn, DEFAULT_CANDIDATES)
        scoring = time.perf_counter() - t
        rates = []
        for kind in sampler_kinds:
            t = time.perf_counter()
            mcmc_posterior(d, cn, samples=samples, burn_in=burn_in, chains=1, seed=2,
                           scorer=scorer, sampler=kind)
            rates.append(its / (time.perf_counter() - t))
        return scorer.cache_size, scoring, rates

    print(f"\n== MCMC cost as the network grows (300 rows, a third roots, {its} iterations, "
          f"<= {DEFAULT_CANDIDATES} candidate parents) ==")
    print(f"{'variables':>10} {'family scores':>14} {'scoring s':>10} {'partition it/s':>15} "
          f"{'order it/s':>11}")
    for n in ([9, 20, 30] if args.quick else [9, 15, 20, 30, 40]):
        net = random_network(n, seed=n, n_roots=n // 3)
        d = net.sample(300, seed=1)
        scores, scoring, (partition, order) = growth_row(d, Constraints.for_data(d),
                                                         ("partition", "order"))
        print(f"{n:>10} {scores:>14} {scoring:>10.2f} {partition:>15.0f} {order:>11.0f}")

    print(f"\n== MCMC cost as the data grows (9 variables, {its} iterations, partition) ==")
    print(f"{'rows':>10} {'family scores':>14} {'scoring s':>10} {'it/s':>10}")
    for rows in ([300, 10000, 100000] if args.quick else [300, 3000, 10000, 30000, 100000]):
        d = playground_trials(rows, seed=3)
        scores, scoring, (rate,) = growth_row(d, Constraints.for_data(d), ("partition",))
        print(f"{rows:>10} {scores:>14} {scoring:>10.2f} {rate:>10.0f}")


if __name__ == "__main__":
    main()
