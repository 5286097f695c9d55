"""MCMC over DAGs on BDeu parent-set scores computed once: partition MCMC (Kuipers & Moffa
2017) and order MCMC (Friedman & Koller 2003).

Partition MCMC. A DAG's ordered partition: its sources form the first part, the sources
of what is left the second, and so on. So each node of part k+1 has all its parents in
parts 1..k and at least one in part k, and every DAG has exactly one partition. A
partition's weight

    P(Λ | D) ∝ prod_j  sum over the parent sets Pa admissible for j in Λ of exp s(j, Pa)

is therefore the sum of its DAGs' scores, and the chain samples the DAG posterior under
the uniform prior over the DAGs the constraints allow: the prior of `exact_posterior`.
Moves, each with its Hastings ratio: split a part in two or join two adjacent parts, swap
two nodes of different parts, move one node to another part or to a new one.

Order MCMC. A node order's weight sums the DAGs consistent with it (each node's parents
before it): a DAG is counted once per topological order it has, so this samples the
posterior under the order-modular prior, P(G) proportional to the number of topological
orders of G (it favours DAGs with many orders, such as sparse and unchained ones). It is
not corrected here. Moves: swap two nodes of the order (symmetric). Its chains mix far
faster on large networks, where orientations of score-equivalent edges flip with one
transposition.

Both sum a node's parent sets with two lookups in a table of subset sums over its
candidate parents (zeta transform), and Rao-Blackwellise the edge probabilities: each
visited state contributes its exact edge marginals given the state. Candidate parents: a
node's parents are drawn from at most `max_candidates` others (all of them on small
networks), those whose single-parent score gain is largest; required parents always.
"""

from __future__ import annotations

import bisect
import itertools
import math
import random
import time
from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members

DEFAULT_CANDIDATES = 8
DIAGNOSTIC_DRAWS = 1000            # DAGs drawn per chain for the diagnostics and structures
NEG_INF = -math.inf


@dataclass
class ParentSets:
    """Every node's admissible parent sets among its candidates, their scores and subset
    sums; sets are bitmasks over the node's candidates ("local") or all nodes ("global")."""

    n: int
    candidates: list[list[int]]          # per node: candidate parents, ascending
    local_sets: list[np.ndarray]         # per node: admissible sets, local masks
    global_sets: list[list[int]]         # the same sets as global masks
    scores: list[np.ndarray]             # their BDeu family scores
    members: list[np.ndarray]            # (sets, candidates) bool: candidate k in set s
    zeta: list[list[float]]              # log sum of exp scores of the sets within mask U
    luts: list[list[list[int]]]          # per node, per byte of a global mask: local bits
    _summaries: dict = field(default_factory=dict, repr=False)

    def local(self, j: int, mask: int) -> int:
        """A global mask as node j's local mask (members that are not candidates dropped)."""
        out, luts, b = 0, self.luts[j], 0
        while mask:
            out |= luts[b][mask & 255]
            mask >>= 8
            b += 1
        return out

    def node_score(self, j: int, earlier: int, meet: int) -> float:
        """log sum of exp scores of j's sets within `earlier` that meet `meet` (global
        masks; `meet` 0: no such condition)."""
        zeta = self.zeta[j]
        within = self.local(j, earlier)
        a = zeta[within]
        if meet == 0 or a == NEG_INF:
            return a
        b = zeta[within & ~self.local(j, meet)]
        if b == NEG_INF:
            return a
        if b >= a:
            return NEG_INF
        return a + math.log1p(-math.exp(b - a))

    def summary(self, j: int, earlier: int, meet: int) -> "NodeSummary":
        """What j's admissible sets (those `node_score` sums) give, cached by context."""
        key = (j, self.local(j, earlier), self.local(j, meet))
        hit = self._summaries.get(key)
        if hit is None:
            sets = self.local_sets[j]
            ok = (sets & ~key[1]) == 0
            if meet:
                ok &= (sets & key[2]) != 0
            rows = np.flatnonzero(ok)
            s = self.scores[j][rows]
            w = np.exp(s - s.max())
            w /= w.sum()
            top = rows[int(np.argmax(s))]
            hit = self._summaries[key] = NodeSummary(
                key, w @ self.members[j][rows], self.global_sets[j][top],
                float(self.scores[j][top]), np.cumsum(w).tolist(),
                [self.global_sets[j][r] for r in rows])
        return hit


@dataclass(frozen=True)
class NodeSummary:
    """A node's admissible parent sets in one context: its edge marginals (over its
    candidates), its best set and that set's score, and the sets with their cumulative
    probabilities, to draw one."""

    key: tuple
    edge_probabilities: np.ndarray
    best_set: int
    best_score: float
    cumulative: list
    sets: list

    def draw(self, u: float) -> int:
        """The set whose cumulative probability interval holds u in [0, 1)."""
        return self.sets[min(bisect.bisect_right(self.cumulative, u), len(self.sets) - 1)]


def candidate_parents(scorer: BDeuScorer, allowed: int, required: int, child: int,
                      max_candidates: int) -> list[int]:
    """The allowed parents of `child` if there are few enough, else the required ones and
    those with the largest single-parent score gain s(child, {i}) - s(child, {})."""
    pool = mask_members(allowed)
    if len(pool) <= max_candidates:
        return pool
    must = mask_members(required)
    base = scorer.family(child, 0)
    ranked = sorted((i for i in pool if i not in must),
                    key=lambda i: (base - scorer.family(child, 1 << i), i))
    return sorted(must + ranked[:max(max_candidates - len(must), 0)])


def _zeta(k: int, local_sets: np.ndarray, scores: np.ndarray) -> list[float]:
    """log of the subset sums: out[U] = log sum of exp scores over sets S with S ⊆ U."""
    table = np.full(1 << k, NEG_INF)
    table[local_sets] = scores
    for bit in range(k):
        view = table.reshape(-1, 2, 1 << bit)
        view[:, 1, :] = np.logaddexp(view[:, 1, :], view[:, 0, :])
    return table.tolist()


def _byte_luts(n: int, candidates: list[int]) -> list[list[int]]:
    position = {g: 1 << k for k, g in enumerate(candidates)}
    luts = []
    for b in range((n + 7) // 8):
        lut = []
        for byte in range(256):
            bits = 0
            for t in range(8):
                if byte >> t & 1:
                    bits |= position.get(8 * b + t, 0)
            lut.append(bits)
        luts.append(lut)
    return luts


def parent_sets(scorer: BDeuScorer, constraints, max_candidates: int = DEFAULT_CANDIDATES
                ) -> ParentSets:
    """Scores every admissible parent set of every node once (`candidate_parents`, the
    constraints' forbidden and required edges, roots and maximum in-degree)."""
    c = constraints
    cands, local_sets, global_sets, scores, members, zetas, luts = ([] for _ in range(7))
    for j in range(c.n):
        cand = candidate_parents(scorer, c.allowed[j], c.required_masks[j], j, max_candidates)
        k = len(cand)
        position = {g: t for t, g in enumerate(cand)}
        must = [position[g] for g in mask_members(c.required_masks[j])]
        free = [t for t in range(k) if t not in must]
        most = k if c.max_indegree is None else c.max_indegree
        sets = []
        for size in range(0, max(most - len(must), -1) + 1):
            for extra in itertools.combinations(free, size):
                sets.append(sum(1 << t for t in (*must, *extra)))
        local = np.array(sets, dtype=np.int64)
        glob = [sum(1 << cand[t] for t in mask_members(s)) for s in sets]
        score = np.array([scorer.family(j, g) for g in glob])
        cands.append(cand)
        local_sets.append(local)
        global_sets.append(glob)
        scores.append(score)
        members.append(((local[:, None] >> np.arange(k)) & 1).astype(bool))
        zetas.append(_zeta(k, local, score))
        luts.append(_byte_luts(c.n, cand))
    return ParentSets(c.n, cands, local_sets, global_sets, scores, members, zetas, luts)


# --------------------------------------------------------------------------- one chain

def _contexts(parts, meet_previous: bool, n: int) -> list[tuple[int, int]]:
    """Per node of the n: (the nodes of the earlier parts, the mask its parents must
    meet): the previous part for a partition (none for the first), 0 for an order."""
    out = [None] * n
    earlier, previous = 0, 0
    for part in parts:
        for j in _members(part):
            out[j] = (earlier, previous if meet_previous else 0)
        earlier |= part
        previous = part
    return out


@lru_cache(maxsize=1 << 16)
def _members(mask: int) -> tuple[int, ...]:
    return tuple(mask_members(mask))


def _layers(required_masks, n: int) -> list[int]:
    """The partition of the DAG of the required edges alone (one part when there are
    none): the sources, then the sources of what is left, ..."""
    left, parts, placed = (1 << n) - 1, [], 0
    while left:
        sources = sum(1 << j for j in _members(left) if required_masks[j] & ~placed == 0)
        parts.append(sources)
        placed |= sources
        left &= ~sources
    return parts


def start_state(kind: str, required_masks, n: int, rng: random.Random) -> list[int]:
    """A start of positive weight: for a partition the layers of the required edges, for
    an order those layers each shuffled (a random order the required edges allow)."""
    parts = _layers(required_masks, n)
    if kind == "partition":
        return parts
    order = []
    for part in parts:
        nodes = list(_members(part))
        rng.shuffle(nodes)
        order += [1 << j for j in nodes]
    return order


def _node_destinations(parts: list[int], k: int) -> int:
    """How many places a node of part k can move to: another part, or a new part of its own
    in a gap between parts (not beside its own part when it is alone there)."""
    m = len(parts)
    alone = parts[k].bit_count() == 1
    return (m - 1) + (m - 1 if alone else m + 1)


def _propose_partition(parts: list[int], n: int, rng: random.Random):
    """A neighbour of `parts` and the log Hastings ratio q(back) / q(forth), or None when
    the move drawn does not exist here (a swap with one part). Moves, each a third of the
    time: split a part or join two neighbours, swap two nodes of different parts, move one
    node to another part or to a new part."""
    kind = rng.randrange(3)
    if kind == 0:                                # split or join: n - 1 choices, always
        r = rng.randrange(n - 1)
        for k, part in enumerate(parts):
            size = part.bit_count()
            if r < size - 1:                     # split part k, first piece of r + 1 nodes
                first = sum(1 << j for j in rng.sample(_members(part), r + 1))
                return (parts[:k] + [first, part & ~first] + parts[k + 1:],
                        math.log(math.comb(size, r + 1)))
            r -= size - 1
            if r == 0:                           # join parts k and k + 1
                merged = part | parts[k + 1]
                return (parts[:k] + [merged] + parts[k + 2:],
                        -math.log(math.comb(merged.bit_count(), size)))
            r -= 1
        raise AssertionError("unreachable: n - 1 split and join choices")
    where = [0] * n
    for k, part in enumerate(parts):
        for j in _members(part):
            where[j] = k
    if kind == 1:                                # swap two nodes of different parts
        if len(parts) < 2:
            return None
        u = rng.randrange(n)
        others = [j for j in range(n) if where[j] != where[u]]
        v = others[rng.randrange(len(others))]
        new = list(parts)
        bits = (1 << u) | (1 << v)
        new[where[u]] ^= bits
        new[where[v]] ^= bits
        return new, 0.0
    j = rng.randrange(n)                         # move node j
    k = where[j]
    m = len(parts)
    choices = _node_destinations(parts, k)
    if choices == 0:
        return None
    r = rng.randrange(choices)
    rest = [part & ~(1 << j) for part in parts]
    if r < m - 1:                                # into another part
        dest = r if r < k else r + 1
        rest[dest] |= 1 << j
        new = [part for part in rest if part]
    else:                                        # alone, into a gap
        gaps = [g for g in range(m + 1)
                if not (parts[k].bit_count() == 1 and g in (k, k + 1))]
        g = gaps[r - (m - 1)]
        new = rest[:g] + [1 << j] + rest[g:]
        new = [part for part in new if part]
    back = next(i for i, part in enumerate(new) if part >> j & 1)
    return new, math.log(choices) - math.log(_node_destinations(new, back))


def _propose_order(order: list[int], n: int, rng: random.Random):
    """The order with two of its nodes swapped (symmetric: log ratio 0)."""
    i, k = rng.sample(range(n), 2)
    new = list(order)
    new[i], new[k] = new[k], new[i]
    return new, 0.0


PROPOSALS = {"partition": (_propose_partition, True), "order": (_propose_order, False)}


@dataclass
class ChainResult:
    """What one chain gives back (small, picklable)."""

    edge_probabilities: np.ndarray       # (n, n) Rao-Blackwellised over its samples
    draws: list                          # DAGs (tuples of parent masks), one per kept draw
    best_graph: tuple
    best_score: float
    acceptance: float
    iterations: int
    samples: int


def run_chain(ps: ParentSets, kind: str, required_masks, samples: int, burn_in: int,
              seed: int, seconds: float | None = None,
              draws: int = DIAGNOSTIC_DRAWS) -> ChainResult:
    """One chain of `kind` ("partition" or "order"): `burn_in` moves, then `samples`
    moves each kept (or, with `seconds`, as many as that wall time allows after the
    burn-in), from `start_state`.

    The edge probabilities average each kept state's exact edge marginals given the
    state: each node's marginals depend on its context only, so the chain adds up how
    long each node stays in each context. The best DAG is the best of every state
    visited (each node's best set in its context)."""
    propose, meet_previous = PROPOSALS[kind]
    rng = random.Random(seed)
    draw_rng = np.random.default_rng(seed)
    n = ps.n
    state = start_state(kind, required_masks, n, rng)
    context = _contexts(state, meet_previous, n)
    scores = [ps.node_score(j, *context[j]) for j in range(n)]
    if NEG_INF in scores:
        raise ValueError("the start state has zero weight")
    nodes = [ps.summary(j, *context[j]) for j in range(n)]
    best_now = sum(node.best_score for node in nodes)
    best_score, best_graph = best_now, tuple(node.best_set for node in nodes)
    dwell: Counter = Counter()
    since = [burn_in + 1] * n
    dags: list = []
    accepted = iterations = 0
    deadline = None if seconds is None else time.perf_counter() + seconds
    target = burn_in + samples
    every = max(samples // draws, 1)
    while True:
        if deadline is None:
            if iterations >= target:
                break
        elif iterations >= burn_in and iterations % 64 == 0 and time.perf_counter() > deadline:
            break
        iterations += 1
        move = propose(state, n, rng) if n > 1 else None
        if move is not None:
            new, log_ratio = move
            new_context = _contexts(new, meet_previous, n)
            changed = {j: ps.node_score(j, *new_context[j]) for j in range(n)
                       if new_context[j] != context[j]}
            log_alpha = sum(changed.values()) - sum(scores[j] for j in changed) + log_ratio
            if log_alpha >= 0 or rng.random() < math.exp(log_alpha):
                state, context = new, new_context
                accepted += 1
                for j, score in changed.items():
                    scores[j] = score
                    if iterations > burn_in:
                        dwell[nodes[j].key] += iterations - since[j]
                        since[j] = iterations
                    node = ps.summary(j, *context[j])
                    best_now += node.best_score - nodes[j].best_score
                    nodes[j] = node
                if best_now > best_score:
                    best_score, best_graph = best_now, tuple(node.best_set for node in nodes)
        if iterations > burn_in and (iterations - burn_in - 1) % every == 0:
            u = draw_rng.random(n)
            dags.append(tuple(node.draw(u[j]) for j, node in enumerate(nodes)))
    kept = iterations - burn_in
    for j, node in enumerate(nodes):
        dwell[node.key] += iterations + 1 - since[j]
    edges = np.zeros((n, n))
    for (j, within, meet), count in dwell.items():
        if count and ps.candidates[j]:
            node = ps._summaries[(j, within, meet)]
            edges[ps.candidates[j], j] += count * node.edge_probabilities
    return ChainResult(edges / max(kept, 1), dags, best_graph, best_score,
                       accepted / max(iterations, 1), iterations, kept)


# --------------------------------------------------------------------------- diagnostics

def split_rhat(x: np.ndarray) -> np.ndarray:
    """Split potential scale reduction (Gelman et al., BDA3 §11.4) of each column of
    x (chains, draws, quantities); 1 where a quantity never varies."""
    m, d = x.shape[:2]
    half = d // 2
    if half < 2:
        return np.full(x.shape[2:], np.nan)
    split = np.concatenate([x[:, :half], x[:, half:2 * half]], axis=0).astype(float)
    means = split.mean(axis=1)
    within = split.var(axis=1, ddof=1).mean(axis=0)
    between = half * means.var(axis=0, ddof=1)
    var_plus = (half - 1) / half * within + between / half
    with np.errstate(divide="ignore", invalid="ignore"):
        rhat = np.sqrt(var_plus / within)
    rhat[(within == 0) & (between == 0)] = 1.0      # (chains constant and apart: inf)
    return rhat


def effective_sample_size(x: np.ndarray) -> float:
    """Multi-chain effective sample size of x (chains, draws) (BDA3 §11.5: autocorrelations
    combined over chains, summed in pairs while positive, Geyer's initial monotone
    sequence); the number of draws when x never varies."""
    m, d = x.shape
    x = x.astype(float)
    within = x.var(axis=1, ddof=1).mean()
    var_plus = (d - 1) / d * within + x.mean(axis=1).var(ddof=1) if m > 1 else within
    if var_plus <= 0:
        return float(m * d)
    centred = x - x.mean(axis=1, keepdims=True)
    size = 1 << (2 * d - 1).bit_length()
    f = np.fft.rfft(centred, size, axis=1)
    acov = np.fft.irfft(f * np.conj(f), size, axis=1)[:, :d] / d
    rho = 1.0 - (within - acov.mean(axis=0)) / var_plus
    total, previous, t = 0.0, math.inf, 0
    while t + 1 < d:
        pair = rho[t] + rho[t + 1]
        if pair <= 0:
            break
        pair = min(pair, previous)
        total += pair
        previous = pair
        t += 2
    tau = max(-1.0 + 2.0 * total, 1.0 / math.log10(max(m * d, 10)))
    return float(m * d / tau)


def edge_diagnostics(chains: list[ChainResult], n: int) -> dict:
    """R-hat and effective sample size of the edge indicators of the chains' DAG draws
    (edges that vary in some draw), and the chains' largest edge disagreement."""
    length = min(len(c.draws) for c in chains)
    indicators = np.zeros((len(chains), length, n, n), dtype=np.int8)
    for a, chain in enumerate(chains):
        for t, graph in enumerate(chain.draws[:length]):
            for j, mask in enumerate(graph):
                for i in mask_members(mask):
                    indicators[a, t, i, j] = 1
    flat = indicators.reshape(len(chains), length, n * n)
    varying = np.flatnonzero(flat.min(axis=(0, 1)) != flat.max(axis=(0, 1)))
    rhat = split_rhat(flat[:, :, varying]) if varying.size else np.ones(0)
    ess = [effective_sample_size(flat[:, :, e]) for e in varying]
    disagreement = max((float(np.abs(a.edge_probabilities - b.edge_probabilities).max())
                        for a, b in itertools.combinations(chains, 2)), default=0.0)
    finite = rhat[np.isfinite(rhat)] if rhat.size else rhat
    return {"max_edge_rhat": float(rhat.max()) if rhat.size and np.isfinite(rhat).all()
            else (math.inf if rhat.size else 1.0),
            "min_edge_ess": float(min(ess)) if ess else float(len(chains) * length),
            "max_edge_disagreement_between_chains": disagreement,
            "varying_edges": int(varying.size),
            "draws_per_chain": length,
            "median_edge_rhat": float(np.median(finite)) if finite.size else 1.0}
