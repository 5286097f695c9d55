"""Structure learning (§5.2.1): MCMC over DAGs, the exact posterior, and greedy search.

Graphs are tuples of parent bitmasks (`parents[j]` has bit i set when i -> j), which makes
the moves, the acyclicity test and the cache keys a few integer operations each. The
structure prior is uniform over the DAGs that the constraints allow, as in BNT.

MCMC is partition MCMC over parent-set scores computed once (`partition`), which samples
that same posterior; greedy search climbs the single-edge neighbourhood (add, delete or
reverse one edge).
"""

from __future__ import annotations

import math
import random
from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Iterable, Sequence

import numpy as np
from scipy.special import logsumexp

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members
from baltazar_drake.affordances.samplers import (DEFAULT_CANDIDATES, PROPOSALS, ChainResult,
                                                 edge_diagnostics, parent_sets, run_chain)
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map

Graph = tuple[int, ...]
RHAT_CONVERGED = 1.1         # every edge indicator's R-hat at most this ...
ESS_CONVERGED = 100          # ... and its effective sample size at least this: converged


# --------------------------------------------------------------------------- constraints

@dataclass(frozen=True)
class Constraints:
    """What a structure may contain. Roots (interventional variables) get no parents."""

    n: int
    roots: frozenset[int] = frozenset()
    forbidden: frozenset[tuple[int, int]] = frozenset()
    required: frozenset[tuple[int, int]] = frozenset()
    max_indegree: int | None = None
    allowed: tuple[int, ...] = field(init=False)        # allowed parent mask per child
    required_masks: tuple[int, ...] = field(init=False)  # required parent mask per child

    def __post_init__(self):
        allowed, required = [], []
        for j in range(self.n):
            mask = 0 if j in self.roots else ((1 << self.n) - 1) & ~(1 << j)
            for i, jj in self.forbidden:
                if jj == j:
                    mask &= ~(1 << i)
            req = 0
            for i, jj in self.required:
                if jj == j:
                    req |= 1 << i
            allowed.append(mask)
            required.append(req)
        object.__setattr__(self, "allowed", tuple(allowed))
        object.__setattr__(self, "required_masks", tuple(required))
        for i, j in self.required:
            if not self.allowed[j] >> i & 1:
                raise BaltazarError(f"required edge {i} -> {j} is impossible: the child is a "
                                    "root or the edge is also forbidden")
        if self.max_indegree is not None:
            if self.max_indegree < 0:
                raise BaltazarError(f"max in-degree must be >= 0, got {self.max_indegree}")
            for j, req in enumerate(required):
                if bin(req).count("1") > self.max_indegree:
                    raise BaltazarError(f"variable {j} has more required parents than the "
                                        f"maximum in-degree {self.max_indegree}")
        if not is_acyclic(tuple(required)):
            raise BaltazarError("the required edges form a cycle")

    @staticmethod
    def for_data(data: Dataset, roots: Iterable[str] | None = None,
                 forbidden: Iterable[tuple[str, str]] = (),
                 required: Iterable[tuple[str, str]] = (),
                 max_indegree: int | None = None) -> "Constraints":
        """Roots default to the data set's interventional variables (their roles)."""
        if roots is None:
            root_idx = {i for i, v in enumerate(data.variables) if v.role.interventional}
        else:
            root_idx = {data.index(r) for r in roots}
        pairs = lambda edges: frozenset((data.index(a), data.index(b)) for a, b in edges)
        return Constraints(len(data.variables), frozenset(root_idx), pairs(forbidden),
                           pairs(required), max_indegree)

    def admits(self, graph: Graph) -> bool:
        return all((m & ~self.allowed[j]) == 0 and (m & self.required_masks[j]) ==
                   self.required_masks[j] and (self.max_indegree is None or
                                               bin(m).count("1") <= self.max_indegree)
                   for j, m in enumerate(graph)) and is_acyclic(graph)


# --------------------------------------------------------------------------- graph helpers

def descendants(graph: Graph) -> list[int] | None:
    """Bitmask of the strict descendants of every node, or None when the graph has a cycle."""
    n = len(graph)
    children = [0] * n
    for j, m in enumerate(graph):
        for i in mask_members(m):
            children[i] |= 1 << j
    desc = [0] * n
    done = 0
    remaining = list(range(n))
    while remaining:
        progressed = []
        for i in remaining:
            if children[i] & ~done == 0:        # all children finished
                d = children[i]
                for c in mask_members(children[i]):
                    d |= desc[c]
                desc[i] = d
                progressed.append(i)
        if not progressed:
            return None
        for i in progressed:
            done |= 1 << i
        remaining = [i for i in remaining if not done >> i & 1]
    return desc


def is_acyclic(graph: Graph) -> bool:
    return descendants(graph) is not None


def graph_edges(graph: Graph) -> list[tuple[int, int]]:
    return [(i, j) for j, m in enumerate(graph) for i in mask_members(m)]


def graph_from_edges(n: int, edges: Iterable[tuple[int, int]]) -> Graph:
    masks = [0] * n
    for i, j in edges:
        masks[j] |= 1 << i
    return tuple(masks)


def shd(true_edges: Iterable[tuple], learned_edges: Iterable[tuple]) -> tuple[int, int]:
    """The structural Hamming distances of directed edges (a, b) to the true ones.

    Asia's 8 edges with asia -> tub dropped, smoke -> xray added and bronc -> dysp
    reversed: the skeletons differ by 2 pairs (asia-tub, smoke-xray), one common pair has
    the other orientation, so (2, 3).

    Args:
        true_edges: The true graph's edges, (parent, child) pairs of names or indices.
        learned_edges: The learned graph's edges, in the same terms.

    Returns:
        (skeleton SHD, oriented SHD): the unordered pairs adjacent in one graph and not in
        the other (missing plus extra edges, orientation ignored); that plus the pairs
        adjacent in both with the other orientation (a reversed edge counts 1).

    Raises:
        BaltazarError: A graph with an edge in both directions.
    """
    graphs = []
    for edges in (true_edges, learned_edges):
        edges = set(edges)
        pairs = {frozenset(e) for e in edges}
        if len(pairs) < len(edges):
            raise BaltazarError(f"{sorted(edges)} has an edge in both directions")
        graphs.append((edges, pairs))
    (true_edges, true_pairs), (learned_edges, learned_pairs) = graphs
    skeleton = len(true_pairs ^ learned_pairs)
    return skeleton, skeleton + sum(1 for a, b in learned_edges if (b, a) in true_edges)


def structural_hamming_distance(a: Graph, b: Graph) -> int:
    """Edges to add, delete or reverse to turn `a` into `b` (a reversal counts once): the
    oriented `shd` of their edges."""
    return shd(graph_edges(a), graph_edges(b))[1]


def random_dag(c: Constraints, rng: random.Random, edge_probability: float = 0.2) -> Graph:
    """A random DAG that the constraints admit: edges follow a random order of the nodes."""
    order = list(range(c.n))
    rng.shuffle(order)
    position = {v: k for k, v in enumerate(order)}
    masks = list(c.required_masks)
    for j in range(c.n):
        for i in mask_members(c.allowed[j]):
            full = c.max_indegree is not None and bin(masks[j]).count("1") >= c.max_indegree
            if position[i] < position[j] and not full and rng.random() < edge_probability:
                masks[j] |= 1 << i
    graph = tuple(masks)
    return graph if c.admits(graph) else tuple(c.required_masks)


# --------------------------------------------------------------------------- results

@dataclass
class StructurePosterior:
    """A posterior over structures: distinct graphs with weights, and edge marginals."""

    method: str
    graphs: list[Graph]                 # distinct structures, most probable first
    weights: np.ndarray                 # their posterior weights (sum <= 1)
    log_scores: np.ndarray              # log P(D | G) of each
    edge_probabilities: np.ndarray      # (n, n): P(i -> j | D)
    map_graph: Graph
    diagnostics: dict = field(default_factory=dict)

    def chosen(self, rule: str = "map", constraints: Constraints | None = None) -> Graph:
        """MAP, or model averaging: edges with P >= 0.5, added by decreasing probability
        while the graph stays acyclic (and within the constraints)."""
        if rule == "map":
            return self.map_graph
        if rule != "average":
            raise BaltazarError(f"unknown structure choice {rule!r}: use 'map' or 'average'")
        n = self.edge_probabilities.shape[0]
        masks = [0] * n
        order = np.dstack(np.unravel_index(np.argsort(-self.edge_probabilities, axis=None),
                                           (n, n)))[0]
        for i, j in order:
            if self.edge_probabilities[i, j] < 0.5:
                break
            trial = list(masks)
            trial[j] |= 1 << int(i)
            if is_acyclic(tuple(trial)) and (constraints is None or
                                             constraints.max_indegree is None or
                                             bin(trial[j]).count("1") <=
                                             constraints.max_indegree):
                masks = trial
        return tuple(masks)


def _posterior_from_samples(method: str, samples: Sequence[Graph], scorer: BDeuScorer,
                            n: int, diagnostics: dict) -> StructurePosterior:
    counts = Counter(samples)
    graphs = sorted(counts, key=lambda g: (-counts[g], g))
    weights = np.array([counts[g] for g in graphs], dtype=float) / len(samples)
    log_scores = np.array([scorer.structure(g) for g in graphs])
    edge_p = np.zeros((n, n))
    for g, w in zip(graphs, weights):
        for i, j in graph_edges(g):
            edge_p[i, j] += w
    best = graphs[int(np.argmax(log_scores))]
    return StructurePosterior(method, graphs, weights, log_scores, edge_p, best, diagnostics)


# --------------------------------------------------------------------------- MCMC

class _Neighbourhood:
    """Legal moves of a graph, counted once per distinct graph and cached.

    Candidate pairs (i, j) are those where i may be a parent of j; a move is
    ("toggle", i, j) -- add or delete i -> j -- or ("reverse", i, j) of a present edge."""

    CACHE_LIMIT = 500_000

    def __init__(self, c: Constraints):
        self.c = c
        self.pairs = [(i, j) for j in range(c.n) for i in mask_members(c.allowed[j])]
        self._cache: dict[Graph, tuple[int, list[int]]] = {}

    def legal(self, graph: Graph, desc: list[int], reverse: bool, i: int, j: int) -> bool:
        c = self.c
        bit = 1 << i
        present = graph[j] & bit
        if reverse:
            if not present or c.required_masks[j] & bit or not c.allowed[i] >> j & 1:
                return False
            if c.max_indegree is not None and bin(graph[i]).count("1") >= c.max_indegree:
                return False
            return (graph[j] & ~bit) & desc[i] == 0     # no other path i ~> j
        if present:
            return not c.required_masks[j] & bit
        if c.max_indegree is not None and bin(graph[j]).count("1") >= c.max_indegree:
            return False
        return not desc[j] & bit                        # i is not below j

    def neighbours(self, graph: Graph):
        """Every graph one legal move away (the MCMC's hot loop applies moves inline)."""
        desc = descendants(graph)
        for i, j in self.pairs:
            for reverse in (False, True):
                if self.legal(graph, desc, reverse, i, j):
                    new = list(graph)
                    if reverse:
                        new[j] &= ~(1 << i)
                        new[i] |= 1 << j
                    else:
                        new[j] ^= 1 << i
                    yield tuple(new)

    def info(self, graph: Graph) -> tuple[int, list[int]]:
        """(number of legal moves, descendant masks) of a graph."""
        hit = self._cache.get(graph)
        if hit is None:
            desc = descendants(graph)
            size = sum(self.legal(graph, desc, rev, i, j)
                       for i, j in self.pairs for rev in (False, True))
            if len(self._cache) >= self.CACHE_LIMIT:
                self._cache.clear()
            hit = self._cache[graph] = (size, desc)
        return hit


def mcmc_posterior(data: Dataset, constraints: Constraints, samples: int = 5000,
                   burn_in: int = 500, chains: int = 2, ess: float = 1.0, seed: int = 0,
                   scorer: BDeuScorer | None = None, workers: int | None = 1,
                   seconds: float | None = None, max_candidates: int = DEFAULT_CANDIDATES,
                   sampler: str = "partition") -> StructurePosterior:
    """The structure posterior by MCMC (`baltazar_drake.affordances.samplers`): `chains`
    chains of `samples` kept moves each after `burn_in`, on the project's executor (in
    parallel with `workers` > 1). "partition" samples under the uniform prior over the
    DAGs the constraints allow (as `exact_posterior`), "order" under the order-modular
    prior (a DAG weighted by its number of topological orders), mixing faster.

    Args:
        data: the discrete data set.
        constraints: roots, forbidden and required edges, maximum in-degree.
        samples: moves kept per chain (ignored with `seconds`).
        burn_in: moves discarded at the start of each chain.
        chains: independent chains, each from the partition of the required edges.
        ess: BDeu's equivalent sample size.
        seed: the chains' seeds derive from it.
        scorer: a BDeuScorer of `data` to reuse (its cache), else a new one.
        workers: processes for the chains (1: in this process).
        seconds: a wall-time budget for the whole sampling instead of `samples` (the
            result then depends on the machine's speed, not only the seed).
        max_candidates: the most candidate parents per node (`samplers.candidate_parents`).
        sampler: "partition" or "order".
        sampler: "partition" or "order".

    Returns:
        The StructurePosterior: edge probabilities Rao-Blackwellised over every kept
        move, the DAGs drawn at evenly spaced moves with their frequencies, the best DAG
        found, and `diagnostics` (`samplers.edge_diagnostics`, acceptance, "converged":
        every edge's R-hat <= RHAT_CONVERGED and effective sample size >= ESS_CONVERGED).

    Raises:
        BaltazarError: samples < 1, burn_in < 0, chains < 1, seconds <= 0,
            max_candidates < 1 or an unknown sampler.
    """
    if sampler not in PROPOSALS:
        raise BaltazarError(f"unknown MCMC sampler {sampler!r}: use {' or '.join(PROPOSALS)}")
    if samples < 1 or burn_in < 0 or chains < 1 or max_candidates < 1 or (
            seconds is not None and not seconds > 0):
        raise BaltazarError(f"MCMC needs samples >= 1, burn-in >= 0, chains >= 1, "
                            f"candidates >= 1 and seconds > 0 (got {samples}, {burn_in}, "
                            f"{chains}, {max_candidates}, {seconds})")
    scorer = scorer or BDeuScorer(data, ess)
    n = constraints.n
    sets = parent_sets(scorer, constraints, max_candidates)
    rounds = -(-chains // max(workers or 1, 1))
    budget = None if seconds is None else seconds / rounds
    seeds = np.random.SeedSequence(seed).generate_state(chains)
    jobs = [(sets, sampler, constraints.required_masks, samples, burn_in, int(s), budget)
            for s in seeds]
    results = parallel_map(_chain_job, jobs, workers, desc="MCMC chains", progress=False)
    diagnostics = edge_diagnostics(results, n)
    diagnostics.update({
        "sampler": sampler, "chains": chains, "burn_in": burn_in,
        "samples_per_chain": [r.samples for r in results],
        "acceptance": [r.acceptance for r in results],
        "max_candidates": max_candidates, "family_scores": scorer.cache_size,
        "distinct_structures": len({g for r in results for g in r.draws})})
    diagnostics["converged"] = bool(diagnostics["max_edge_rhat"] <= RHAT_CONVERGED and
                                    diagnostics["min_edge_ess"] >= ESS_CONVERGED)
    if not math.isfinite(diagnostics["max_edge_rhat"]):
        diagnostics["max_edge_rhat"] = None        # JSON has no infinity: chains stuck apart
    draws = [g for r in results for g in r.draws]
    posterior = _posterior_from_samples("mcmc", draws, scorer, n, diagnostics)
    posterior.edge_probabilities = np.mean([r.edge_probabilities for r in results], axis=0)
    best = max(results, key=lambda r: r.best_score)
    if best.best_score > scorer.structure(posterior.map_graph):
        posterior.map_graph = best.best_graph
    return posterior


def _chain_job(job) -> ChainResult:
    return run_chain(*job)


# --------------------------------------------------------------------------- exact posterior

@lru_cache(maxsize=8)
def _all_dags(f: int) -> np.ndarray:
    """Every DAG on f labelled nodes as rows of parent masks (f <= 5: 29281 DAGs)."""
    pairs = [(i, j) for j in range(f) for i in range(f) if i != j]
    subsets = np.arange(1 << len(pairs), dtype=np.int64)
    adj = np.zeros((subsets.size, f, f), dtype=np.int8)
    for k, (i, j) in enumerate(pairs):
        adj[:, i, j] = (subsets >> k) & 1
    reach = adj.copy()
    power = adj.astype(np.int32)
    for _ in range(f - 1):                                  # nilpotent <=> acyclic
        power = np.minimum(np.einsum("nij,njk->nik", power, adj), 1)
        reach |= power.astype(np.int8)
    acyclic = ~np.any(np.einsum("nii->ni", reach), axis=1)
    adj = adj[acyclic].astype(np.int64)
    weights = 1 << np.arange(f, dtype=np.int64)
    return np.einsum("nij,i->nj", adj, weights)             # parent mask of each node


EXACT_MAX_FREE = 5


def exact_posterior(data: Dataset, constraints: Constraints, ess: float = 1.0,
                    n_samples: int = 5000, seed: int = 0,
                    scorer: BDeuScorer | None = None) -> StructurePosterior:
    """The exact posterior by enumeration, when roots leave at most EXACT_MAX_FREE free nodes.

    The score factorises over families and root parents never close a cycle, so
    P(G|D) ~ prod_j exp(s(j, E_j u R_j)); summing each node's root-parent set R_j out
    leaves a sum over the DAGs on the free nodes only. Returned structures are i.i.d.
    draws from the exact posterior, each weighted by its exact posterior probability."""
    scorer = scorer or BDeuScorer(data, ess)
    c = constraints
    free = [j for j in range(c.n) if j not in c.roots]
    f = len(free)
    if f > EXACT_MAX_FREE:
        raise BaltazarError(f"exact enumeration needs <= {EXACT_MAX_FREE} non-root variables, "
                            f"got {f}: use --method mcmc")
    dags = _all_dags(f) if f else np.zeros((1, 0), dtype=np.int64)
    root_mask = sum(1 << r for r in c.roots)

    def to_global(local_mask: int) -> int:
        return sum(1 << free[k] for k in mask_members(local_mask))

    # local[k][E] = (log sum_R exp s, [(R, s)...]) for free node k with free parents E.
    tables = []
    for k, j in enumerate(free):
        per_e = {}
        for e_local in range(1 << f):
            if e_local >> k & 1:
                continue
            e = to_global(e_local)
            if e & ~c.allowed[j]:
                continue
            options = []
            r_allowed = c.allowed[j] & root_mask
            for r in _submasks(r_allowed):
                m = e | r
                if m & c.required_masks[j] != c.required_masks[j]:
                    continue
                if c.max_indegree is not None and bin(m).count("1") > c.max_indegree:
                    continue
                options.append((m, scorer.family(j, m)))
            if options:
                per_e[e_local] = (logsumexp([s for _, s in options]), options)
        tables.append(per_e)

    node_logz = np.full((dags.shape[0], f), -np.inf)
    for k in range(f):
        lut = np.full(1 << f, -np.inf)
        for e_local, (lz, _) in tables[k].items():
            lut[e_local] = lz
        node_logz[:, k] = lut[dags[:, k]] if f else 0.0
    dag_log_w = node_logz.sum(axis=1) if f else np.zeros(1)
    log_z = logsumexp(dag_log_w)
    if not np.isfinite(log_z):
        raise BaltazarError("no structure satisfies the constraints")
    dag_p = np.exp(dag_log_w - log_z)
    log_evidence = log_z + sum(scorer.family(r, 0) for r in c.roots)   # roots: no parents

    # Edge marginals: free->free from the DAG weights, root->free from each node's R sums.
    n = c.n
    edge_p = np.zeros((n, n))
    for k, j in enumerate(free):
        for kk, i in enumerate(free):
            if kk != k:
                edge_p[i, j] = dag_p[(dags[:, k] >> kk) & 1 == 1].sum()
        e_values = dags[:, k]
        for e_local, (lz, options) in tables[k].items():
            p_e = dag_p[e_values == e_local].sum()
            if p_e == 0:
                continue
            for m, s in options:
                w = p_e * math.exp(s - lz)
                for i in mask_members(m & root_mask):
                    edge_p[i, j] += w

    # MAP: the best DAG with every node's best root set.
    best_node = np.full((dags.shape[0], f), -np.inf)
    for k in range(f):
        lut = np.full(1 << f, -np.inf)
        for e_local, (_, options) in tables[k].items():
            lut[e_local] = max(s for _, s in options)
        best_node[:, k] = lut[dags[:, k]]
    best_dag = int(np.argmax(best_node.sum(axis=1))) if f else 0
    map_graph = [0] * n
    for k, j in enumerate(free):
        _, options = tables[k][int(dags[best_dag, k])]
        map_graph[j] = max(options, key=lambda o: o[1])[0]

    # Exact i.i.d. draws, for the posterior over sampled structures (Fig. 5.9d).
    rng = np.random.default_rng(seed)
    draws = rng.choice(dags.shape[0], size=n_samples, p=dag_p)
    drawn = np.zeros((n_samples, n), dtype=np.int64)
    for k, j in enumerate(free):
        e_of_draw = dags[draws, k]
        for e_local in np.unique(e_of_draw):
            rows = np.flatnonzero(e_of_draw == e_local)
            lz, options = tables[k][int(e_local)]
            probs = np.exp(np.array([s for _, s in options]) - lz)
            picks = rng.choice(len(options), size=rows.size, p=probs / probs.sum())
            drawn[rows, j] = np.array([m for m, _ in options])[picks]
    sampled = {tuple(int(m) for m in row) for row in np.unique(drawn, axis=0)}
    graphs = sorted(sampled, key=lambda g: -scorer.structure(g))
    log_scores = np.array([scorer.structure(g) for g in graphs])
    weights = np.exp(log_scores - log_evidence)      # exact posterior probability of each
    diagnostics = {"free_variables": f, "dags_enumerated": int(dags.shape[0]),
                   "log_evidence": float(log_evidence), "family_scores": scorer.cache_size}
    return StructurePosterior("exact", graphs, weights, log_scores, edge_p, tuple(map_graph),
                              diagnostics)


def _submasks(mask: int) -> list[int]:
    out, sub = [], mask
    while True:
        out.append(sub)
        if sub == 0:
            return out
        sub = (sub - 1) & mask


# --------------------------------------------------------------------------- greedy search

def greedy_search(data: Dataset, constraints: Constraints, ess: float = 1.0, seed: int = 0,
                  restarts: int = 1, scorer: BDeuScorer | None = None
                  ) -> tuple[Graph, float]:
    """Hill climbing on the BDeu score from random starts (the chapter's §5.5.1.1): take the
    best add / delete / reverse move until none improves. Returns the best graph and score."""
    scorer = scorer or BDeuScorer(data, ess)
    rng = random.Random(seed)
    nbd = _Neighbourhood(constraints)
    best_graph, best_score = None, -math.inf
    for _ in range(max(restarts, 1)):
        graph = random_dag(constraints, rng)
        score = scorer.structure(graph)
        while True:
            move, gain = None, 1e-12
            for new in nbd.neighbours(graph):
                d = scorer.structure(new) - score
                if d > gain:
                    move, gain = new, d
            if move is None:
                break
            graph, score = move, score + gain
        if score > best_score:
            best_graph, best_score = graph, score
    return best_graph, best_score
