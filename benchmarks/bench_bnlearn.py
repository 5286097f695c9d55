"""Structure learning on the bnlearn networks pgmpy ships, ours against pgmpy's learners on
the same forward-sampled data: how close each learned structure is to the true network, and
what it costs.

Networks: asia (8 variables, 8 edges), sachs (11, 17), child (20, 25), insurance (27, 52),
alarm (37, 46), hailfinder (56, 66); hepar2 (70, 123) with `--networks`. Data: 1000 and 5000
rows forward-sampled from the network (`BayesianModelSampling.forward_sample`, seed fixed),
the same table (state names) for every learner; a column with one state in every row
(insurance's Theft at 1000 rows, seed 0) is left out for all of them, its true edges
counting as missing; the table says which. Learners:

  ours order      `mcmc_posterior(sampler="order")`: order MCMC, 4 chains of `--samples`
                  kept moves after a tenth as many of burn-in, BDeu ess 1, at most
                  `--candidates` candidate parents per node (default: the library's
                  `samplers.DEFAULT_CANDIDATES`), one process.
  ours partition  the same with `sampler="partition"` (partition MCMC, uniform DAG prior).
                  Each gives two graphs: "P>=0.5", the pairs with P(i->j) + P(j->i) >= 0.5,
                  oriented by the larger of the two (i -> j on a tie, i before j in the
                  table), and "MAP", the posterior's best DAG.
  pgmpy HC        `pgmpy.causal_discovery.HillClimbSearch` (pgmpy 1.x) with
                  `pgmpy.structure_score.BDeu(equivalent_sample_size=1)` (the string
                  "bdeu" would give pgmpy's default ess 10), empty start, tabu list 100,
                  returning the DAG it stops at.
  pgmpy PC        `pgmpy.causal_discovery.PC`: PC-stable, chi-square tests at 0.01, at most
                  5 conditioning variables, one process; its PDAG extended to a DAG
                  (`return_type="dag"`).

Per learner: skeleton SHD, the number of unordered pairs adjacent in one graph and not in
the other (missing plus extra edges, orientation ignored); oriented SHD, the skeleton SHD
plus the edges present in both skeletons with the other orientation (a reversed edge counts
1); both against the true network. Wall time: `time.perf_counter` around the learning from
the shared table to the graph only (ours: `dataset_from_frame` and `mcmc_posterior`;
pgmpy: the score object and `fit`). Memory: each learning runs in a fresh (spawned) child
process, after every learner's imports; "peak MB" is that child's peak resident set size
during the learning (Linux VmHWM, the figure getrusage's ru_maxrss reports, reset through
/proc/self/clear_refs just before the learning: interpreter, libraries and data included),
"+MB" that peak less the resident size just before the learning. For ours also the chains'
diagnostics: the largest split R-hat of an edge indicator (inf: chains stuck apart), the
smallest effective sample size and whether converged (R-hat <= 1.1 and ESS >= 100).
Children run with PYTHONHASHSEED=0 (pgmpy's hill climbing breaks ties in set order).

Printed: a markdown table per network and data size as it finishes, then the whole table and
a summary (per learner, medians over the runs that finished of oriented SHD / true edges
and of the time over pgmpy HC's on the same data). `--out` writes the table as JSON,
rewritten after every network and data size, so a crash loses only the run under way.

    python benchmarks/bench_bnlearn.py --quick                       (a few minutes)
    python benchmarks/bench_bnlearn.py --out bnlearn.json            (the full measurement)
    python benchmarks/bench_bnlearn.py --networks hepar2 --rows 1000,5000
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import sys
import time
import warnings

from baltazar_drake.affordances.structure import shd

NETWORKS = ("asia", "sachs", "child", "insurance", "alarm", "hailfinder")
LEARNERS = ("ours-order", "ours-partition", "pgmpy-hc", "pgmpy-pc")
CHAINS = 4
STARTUP_SECONDS = 600            # a child's start and imports, before its timeout counts


# --------------------------------------------------------------------------- graphs

def thresholded_edges(p, names) -> list[tuple[str, str]]:
    """Pairs with P(i->j) + P(j->i) >= 0.5, oriented by the larger (i -> j on a tie)."""
    n = len(names)
    return [(names[i], names[j]) if p[i][j] >= p[j][i] else (names[j], names[i])
            for i in range(n) for j in range(i + 1, n) if p[i][j] + p[j][i] >= 0.5]


def load_network(network: str):
    from pgmpy.utils import get_example_model
    return get_example_model(network)


def sample_network(model, rows: int, seed: int):
    """`rows` rows of state names forward-sampled from `model`, in its node order."""
    from pgmpy.sampling import BayesianModelSampling
    frame = BayesianModelSampling(model).forward_sample(size=rows, seed=seed,
                                                        show_progress=False)
    return frame[list(model.nodes())].astype(str)


# --------------------------------------------------------------------------- learners
# Each runs in its own child process and times only its learning.

def _imports():
    warnings.simplefilter("ignore")
    import pgmpy.causal_discovery  # noqa: F401
    import pgmpy.structure_score  # noqa: F401
    import baltazar_drake.affordances.structure  # noqa: F401
    import baltazar_drake.affordances.variables  # noqa: F401


def learn_ours(frame, name, settings, sampler):
    from baltazar_drake.affordances.structure import Constraints, graph_edges, mcmc_posterior
    from baltazar_drake.affordances.variables import dataset_from_frame
    start = time.perf_counter()
    data = dataset_from_frame(frame, name, roots=(), index_columns=())
    post = mcmc_posterior(data, Constraints(len(data.names)), samples=settings["samples"],
                          burn_in=settings["burn_in"], chains=CHAINS, ess=1.0,
                          seed=settings["seed"], workers=1,
                          max_candidates=settings["candidates"], sampler=sampler)
    seconds = time.perf_counter() - start
    names = data.names
    d = post.diagnostics
    return {"seconds": seconds,
            "graphs": {"P>=0.5": thresholded_edges(post.edge_probabilities.tolist(), names),
                       "MAP": [(names[i], names[j]) for i, j in graph_edges(post.map_graph)]},
            "max_edge_rhat": d["max_edge_rhat"], "min_edge_ess": d["min_edge_ess"],
            "converged": d["converged"],
            "max_edge_disagreement": d["max_edge_disagreement_between_chains"],
            "acceptance": statistics.mean(d["acceptance"]),
            "family_scores": d.get("family_scores")}


def learn_hc(frame, name, settings):
    from pgmpy.causal_discovery import HillClimbSearch
    from pgmpy.structure_score import BDeu
    start = time.perf_counter()
    hc = HillClimbSearch(scoring_method=BDeu(frame, equivalent_sample_size=1),
                         return_type="dag", show_progress=False).fit(frame)
    seconds = time.perf_counter() - start
    return {"seconds": seconds, "graphs": {"DAG": list(hc.causal_graph_.edges())}}


def learn_pc(frame, name, settings):
    from pgmpy.causal_discovery import PC
    start = time.perf_counter()
    pc = PC(variant="stable", ci_test="chi_square", significance_level=0.01,
            max_cond_vars=5, return_type="dag", n_jobs=1, show_progress=False).fit(frame)
    seconds = time.perf_counter() - start
    return {"seconds": seconds, "graphs": {"DAG": list(pc.causal_graph_.edges())}}


LEARN = {"ours-order": lambda f, n, s: learn_ours(f, n, s, "order"),
         "ours-partition": lambda f, n, s: learn_ours(f, n, s, "partition"),
         "pgmpy-hc": learn_hc, "pgmpy-pc": learn_pc}


def _status_mb(field: str) -> float:
    """VmRSS or VmHWM (peak RSS, what getrusage's ru_maxrss reports) of this process."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    raise OSError(f"no {field} in /proc/self/status")


def _reset_peak() -> bool:
    """Sets the peak RSS to the current RSS (Linux >= 4.0); False where not allowed."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _child(conn, learner, frame, name, settings):
    try:
        _imports()
        conn.send("ready")                        # the parent's timeout starts now
        reset = _reset_peak()
        before = _status_mb("VmRSS")
        out = LEARN[learner](frame, name, settings)
        out["peak_mb"] = _status_mb("VmHWM")
        out["learn_mb"] = out["peak_mb"] - before
        out["peak_reset"] = reset
        conn.send(out)
    except BaseException as e:                    # noqa: BLE001 - reported in the table
        conn.send({"error": f"{type(e).__name__}: {e}"[:300]})
    finally:
        conn.close()


def run_isolated(learner, frame, name, settings, timeout):
    """`learner` on `frame` in a fresh child process; its result, or {"error": ...}
    (`timeout` counts from the end of the child's imports)."""
    ctx = multiprocessing.get_context("spawn")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(send, learner, frame, name, settings))
    child.start()
    send.close()
    try:
        out = receive.recv() if receive.poll(STARTUP_SECONDS) else {
            "error": f"no start within {STARTUP_SECONDS} s"}
        if out == "ready":
            out = receive.recv() if receive.poll(timeout) else {
                "error": f"timeout after {timeout:g} s"}
    except EOFError:
        out = None
    child.join(60 if out is not None and "error" not in out else 5)   # let it exit
    if child.is_alive():                          # timed out or hung: stop our child
        child.terminate()
        child.join()
    return out if out is not None else {"error": f"child died, exit code {child.exitcode}"}


# --------------------------------------------------------------------------- table

COLUMNS = ("network", "rows", "learner", "graph", "edges", "skel SHD", "SHD", "time s",
           "peak MB", "+MB", "R-hat", "ESS", "conv.")


def _fmt(x, digits=1):
    if x is None:
        return ""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def table_lines(results) -> list[str]:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in results:
        if "error" in r:
            cells = [r["network"], r["rows"], r["learner"], "", "", "", "", "", "", "", "",
                     "", r["error"]]
        else:
            rhat = r.get("max_edge_rhat", "")
            cells = [f"{r['network']} ({r['variables']} vars, {r['true_edges']} edges)",
                     r["rows"], r["learner"], r["graph"], r["edges"], r["skeleton_shd"],
                     r["shd"], _fmt(r["seconds"]), _fmt(r["peak_mb"], 0),
                     _fmt(r["learn_mb"], 0),
                     "inf" if "max_edge_rhat" in r and rhat is None else _fmt(rhat, 2),
                     _fmt(r.get("min_edge_ess"), 0), _fmt(r.get("converged"))]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


def summary_lines(results) -> list[str]:
    """Per learner and graph: medians of SHD / true edges and of time / pgmpy HC's time."""
    hc = {(r["network"], r["rows"]): r["seconds"] for r in results
          if r["learner"] == "pgmpy-hc" and "error" not in r}
    groups: dict = {}
    for r in results:
        if "error" not in r:
            groups.setdefault((r["learner"], r["graph"]), []).append(r)
    lines = ["| learner | graph | runs | median SHD / true edges | median skel SHD / true "
             "edges | median time / pgmpy HC time |", "|---|---|---|---|---|---|"]
    for (learner, graph), rs in groups.items():
        ratios = [r["seconds"] / hc[r["network"], r["rows"]] for r in rs
                  if (r["network"], r["rows"]) in hc]
        lines.append(
            f"| {learner} | {graph} | {len(rs)} | "
            f"{statistics.median(r['shd'] / r['true_edges'] for r in rs):.2f} | "
            f"{statistics.median(r['skeleton_shd'] / r['true_edges'] for r in rs):.2f} | "
            + (f"{statistics.median(ratios):.2f}x |" if ratios else " |"))
    return lines


def write_json(path, settings, results):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump({"settings": settings, "results": results}, f, indent=1)
    os.replace(tmp, path)


# --------------------------------------------------------------------------- main

def main():
    from baltazar_drake.affordances.samplers import DEFAULT_CANDIDATES
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--networks", default=",".join(NETWORKS),
                    help="comma-separated pgmpy example networks (default: %(default)s)")
    ap.add_argument("--rows", default="1000,5000", help="data sizes (default: %(default)s)")
    ap.add_argument("--samples", type=int, default=20000,
                    help="kept MCMC moves per chain (default: %(default)s)")
    ap.add_argument("--burn-in", type=int, default=None,
                    help="MCMC burn-in moves per chain (default: samples / 10)")
    ap.add_argument("--candidates", type=int, default=DEFAULT_CANDIDATES,
                    help="ours: the most candidate parents per node (default: the "
                         "library's, %(default)s)")
    ap.add_argument("--learners", default=",".join(LEARNERS),
                    help="comma-separated subset of %(default)s")
    ap.add_argument("--seed", type=int, default=0, help="data and chain seed")
    ap.add_argument("--timeout", type=float, default=3600,
                    help="seconds a learning run may take before it is stopped "
                         "(default: %(default)s)")
    ap.add_argument("--quick", action="store_true",
                    help="asia, sachs and child at 1000 rows, 2000 samples per chain")
    ap.add_argument("--out", help="also write the results as JSON to this file")
    args = ap.parse_args()
    if args.quick:
        args.networks, args.rows, args.samples = "asia,sachs,child", "1000", 2000
    networks = [n.strip() for n in args.networks.split(",") if n.strip()]
    rows_list = [int(r) for r in args.rows.split(",")]
    learners = [x.strip() for x in args.learners.split(",") if x.strip()]
    unknown = [x for x in learners if x not in LEARN]
    if unknown:
        ap.error(f"unknown learner(s) {unknown}: use some of {', '.join(LEARNERS)}")
    settings = {"samples": args.samples, "chains": CHAINS, "candidates": args.candidates,
                "burn_in": args.burn_in if args.burn_in is not None else args.samples // 10,
                "seed": args.seed}
    os.environ["PYTHONHASHSEED"] = "0"             # inherited by the spawned children
    warnings.simplefilter("ignore")
    import pgmpy
    meta = dict(settings, networks=networks, rows=rows_list, learners=learners,
                pgmpy=pgmpy.__version__, python=sys.version.split()[0],
                timeout=args.timeout)
    print(f"pgmpy {pgmpy.__version__}; ours: {CHAINS} chains x {settings['samples']} samples "
          f"(burn-in {settings['burn_in']}), <= {settings['candidates']} candidate parents; "
          f"one process per learner")
    try:                                           # a wrong name fails now, not hours on
        models = {network: load_network(network) for network in networks}
    except ValueError as e:
        ap.error(str(e))
    results = []
    for network in networks:
        model = models[network]
        for rows in rows_list:
            frame = sample_network(model, rows, args.seed)
            true_edges = list(model.edges())
            constant = [c for c in frame.columns if frame[c].nunique() < 2]
            learn_frame = frame.drop(columns=constant)   # no learner sees a constant column
            block = []
            for learner in learners:
                out = run_isolated(learner, learn_frame, network, settings, args.timeout)
                base = {"network": network, "rows": rows, "learner": learner,
                        "variables": len(model.nodes()), "true_edges": len(true_edges),
                        "constant_columns": constant}
                if "error" in out:
                    block.append(dict(base, error=out["error"]))
                    continue
                graphs = out.pop("graphs")
                for graph, edges in graphs.items():
                    skeleton, oriented = shd(true_edges, [tuple(e) for e in edges])
                    block.append(dict(base, graph=graph, edges=len(edges),
                                      skeleton_shd=skeleton, shd=oriented,
                                      learned_edges=[list(e) for e in edges], **out))
            results += block
            dropped = f"\n(constant, left out: {', '.join(constant)})" if constant else ""
            print("\n" + "\n".join(table_lines(block)) + dropped, flush=True)
            if args.out:
                write_json(args.out, meta, results)
    print("\n== all runs ==\n" + "\n".join(table_lines(results)))
    print("\n== summary ==\n" + "\n".join(summary_lines(results)))


if __name__ == "__main__":
    main()
