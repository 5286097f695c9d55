"""Learning from tables with unobserved cells (§5.2.3, learning by observation): the
parameters by EM and the structure by structural EM (Friedman 1998).

A row whose cells are not all observed stands for every joint state of its unobserved
cells; the E-step weights each completion by its posterior given the row's observed
cells under the current network (computed exactly from the CPTs, so a row may leave a
few variables out, as watching leaves out the action and the contact). Counts are then
weighted sums over the completed table, with one exception: an unobserved variable with
no observed descendant in the row (barren: Contact, a leaf, in a watched row) sums out
of the row's likelihood exactly, so its family counts nothing from that row. EM has the
same fixed points either way, but with imputed counts a barren variable's CPT would
near its fixed point slowly (each iteration closing the share of the gap that the rows
showing it have among all rows: 3% with 30 own trials beside 1000 watched ones), and
the structure step would score its family on rows the current network made up.

Parameter EM maximises the log posterior log P(D_obs | θ) + sum_ijk α_ijk log θ_ijk (the
Dirichlet(α + 1) density, α the BDeu pseudo-counts), whose maximiser given counts N is
(N + α) / (N + α) summed over the states: the estimate `BayesNet.fit` gives for complete
data, so a fully observed table gives today's network. Each iteration never decreases
that log posterior. Structural EM alternates parameter EM on a structure with structure
learning (exact or MCMC, as `learn` would) on the expected counts, until the structure
repeats.
"""

from __future__ import annotations

import itertools
import numpy as np

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members
from baltazar_drake.affordances.network import BayesNet, topological_order
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.errors import BaltazarError

MAX_COMPLETIONS = 1 << 16      # joint states of one row's unobserved cells
EM_ITERATIONS = 200            # parameter EM, at most, per structure
EM_TOLERANCE = 1e-6            # stop when the log posterior gains less than this
STRUCTURE_ITERATIONS = 20      # structural EM, at most


class Completions:
    """Every row of `data` with its unobserved cells filled in every joint way: `codes`
    (one row per completion, grouped by original row), `row` (the original row), and
    `pattern`, the index of its row's unobserved cells in `patterns` (the distinct ones,
    one boolean row each)."""

    def __init__(self, data: Dataset):
        cards = data.cardinalities
        blocks, rows, kinds = [], [], []
        missing = data.codes < 0
        patterns, which = np.unique(missing, axis=0, return_inverse=True)
        which = which.ravel()
        for p, pattern in enumerate(patterns):
            members = np.flatnonzero(which == p)
            hidden = np.flatnonzero(pattern)
            k = int(np.prod(cards[hidden])) if hidden.size else 1
            if k > MAX_COMPLETIONS:
                raise BaltazarError(
                    f"{data.source}: row {int(members[0]) + 1} leaves "
                    f"{[data.names[i] for i in hidden]} unobserved: {k} joint states, more "
                    f"than the {MAX_COMPLETIONS} EM completes a row with")
            block = np.repeat(data.codes[members], k, axis=0)
            if hidden.size:
                states = np.array(list(itertools.product(*(range(int(cards[i]))
                                                          for i in hidden))))
                block[:, hidden] = np.tile(states, (members.size, 1))
            blocks.append(block)
            rows.append(np.repeat(members, k))
            kinds.append(np.full(members.size * k, p))
        self.row = np.concatenate(rows)
        order = np.argsort(self.row, kind="stable")
        self.row = self.row[order]
        self.codes = np.concatenate(blocks)[order]
        self.patterns = patterns
        self.pattern = np.concatenate(kinds)[order]
        self.starts = np.flatnonzero(np.r_[True, self.row[1:] != self.row[:-1]])
        self.data = data

    def counted(self, net: BayesNet) -> np.ndarray:
        """Per pattern of unobserved cells (a row of `patterns`), the variables that are
        observed or have an observed descendant in `net`. The others are barren: summed out
        of the row exactly (their CPTs sum to 1), so their families count nothing from it."""
        below = ~self.patterns
        for i in reversed(topological_order(net.parents)):
            for p in net.parents[i]:
                below[:, p] |= below[:, i]
        return below

    def e_step(self, net: BayesNet) -> tuple[Dataset, float]:
        """The completed table weighted by each completion's posterior under `net`, and
        log P(observed cells | net). Where a row has barren variables (`counted`), the
        table's weights are per family (`Dataset.family_weights`): 0 in theirs."""
        log_p = np.zeros(len(self.codes))
        for i, (cpt, parents) in enumerate(zip(net.cpts, net.parents)):
            index = tuple(self.codes[:, p] for p in parents) + (self.codes[:, i],)
            with np.errstate(divide="ignore"):
                log_p += np.log(cpt[index])
        sizes = np.diff(np.r_[self.starts, len(log_p)])
        top = np.maximum.reduceat(log_p, self.starts)       # log-sum-exp per original row
        top[~np.isfinite(top)] = 0.0
        with np.errstate(divide="ignore"):
            log_rows = top + np.log(np.add.reduceat(np.exp(log_p - np.repeat(top, sizes)),
                                                    self.starts))
        weights = np.exp(log_p - np.repeat(log_rows, sizes))
        counted = self.counted(net)
        if not counted.all():
            weights = weights[:, None] * counted[self.pattern]
        completed = Dataset(self.data.variables, self.codes, self.data.source, weights)
        return completed, float(log_rows.sum())


def log_prior(net: BayesNet) -> float:
    """sum_ijk α_ijk log θ_ijk, α the BDeu pseudo-counts ess / (q_i r_i)."""
    total = 0.0
    for cpt in net.cpts:
        alpha = net.ess / cpt.size
        with np.errstate(divide="ignore"):
            total += alpha * float(np.log(cpt).sum())
    return total


def parameter_em(completions: Completions, parents, ess: float,
                 start: BayesNet | None = None) -> tuple[BayesNet, list[float]]:
    """EM for the CPTs of the structure `parents`, from `start` (None: the network fitted
    with every completion weighted equally). Returns the network and the log posterior
    after each iteration (non-decreasing)."""
    if start is None:
        uniform = np.ones(len(completions.codes))
        counts = np.bincount(completions.row)[completions.row]
        first = Dataset(completions.data.variables, completions.codes,
                        completions.data.source, uniform / counts)
        start = BayesNet.fit(first, parents, ess)
    net, trace = start, []
    for _ in range(EM_ITERATIONS):
        completed, log_lik = completions.e_step(net)
        trace.append(log_lik + log_prior(net))
        if len(trace) > 1 and trace[-1] - trace[-2] < EM_TOLERANCE:
            break
        net = BayesNet.fit(completed, parents, ess)
    return net, trace


def structural_em(data: Dataset, learn_structure, ess: float):
    """Structural EM: parameter EM on a structure, then `learn_structure(completed,
    scorer)` (a StructurePosterior and its chosen graph) on the expected counts, until the
    chosen structure is the one EM ran on. Starts from the structure and parameters
    learned on the fully observed rows (the empty graph without them): from the empty
    graph a mostly unobserved variable would stay unconnected, a fixed point of EM.

    Returns:
        (network, posterior, report): the network of the last chosen structure, its
        structure posterior, and a JSON-able dict: per structure iteration its edges and
        the log posterior after each EM iteration; converged; rows; unobserved cells.
    """
    completions = Completions(data)
    parents, start = [[] for _ in data.variables], None
    complete = np.flatnonzero((data.codes >= 0).all(axis=1))
    if complete.size:
        rows = Dataset(data.variables, data.codes[complete], data.source)
        _, graph = learn_structure(rows, BDeuScorer(rows, ess))
        parents = [mask_members(m) for m in graph]
        start = BayesNet.fit(rows, parents, ess)
    seen, report, converged = [], [], False
    for _ in range(STRUCTURE_ITERATIONS):
        net, trace = parameter_em(completions, parents, ess, start)
        completed, _ = completions.e_step(net)
        posterior, graph = learn_structure(completed, BDeuScorer(completed, ess))
        report.append({"edges": sum(len(p) for p in parents), "log_posterior": trace})
        chosen = [mask_members(m) for m in graph]
        if chosen == parents:
            converged = True
            break
        if chosen in seen:                       # a cycle of structures: stop on this one
            break
        seen.append(parents)
        parents = chosen
        start = BayesNet.fit(completed, parents, ess)
    if not converged:
        net, trace = parameter_em(completions, chosen, ess,
                                  BayesNet.fit(completed, chosen, ess))
        report.append({"edges": sum(len(p) for p in chosen), "log_posterior": trace})
    return net, posterior, {"iterations": report, "converged": converged,
                            "rows": data.n_rows,
                            "unobserved_cells": int((data.codes < 0).sum())}
