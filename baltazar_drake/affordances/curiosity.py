"""Curious exploration: the next trial where the affordance network expects to learn most.

An explorer sets the interventional variables of its next trial (the roots: the action, λ,
and, through the object it acts on, the object's features) to one of its candidates, and
the world gives the others (the effects). `Curiosity` is the explorer's model of what it
does not know yet; `choose` is its choice, by one of `STRATEGIES`.

The measures, over the M most probable structures G of the structure posterior (the
sampled ones of largest marginal likelihood, weights w_G proportional to exp(log P(D | G))); alpha_ij are the Dirichlet posterior parameters of row j of
family i (its counts plus the BDeu pseudo-counts ess / (q_i r_i)), and P(pa_i = j | x) the
probability that a trial with root values x shows parent configuration j in the
posterior-mean network of G:

    I(alpha) = H(alpha / alpha0) - psi(alpha0 + 1) + sum_k (alpha_k / alpha0) psi(alpha_k + 1)
    D(alpha) = I(alpha) - sum_k (alpha_k / alpha0) I(alpha + e_k)

    "parameters":  EIG(x) = sum_G w_G sum_{i not a root} sum_j P(pa_i = j | x) I(alpha_ij)
    "predictive":  EIG(x) = sum_G w_G sum_{i not a root} sum_j P(pa_i = j | x)
                                                          Pbar(pa_i = j) D(alpha_ij)

I(alpha) is the mutual information between one draw of a family row and its parameters:
the expected decrease of their entropy (the expected KL of the posterior from the prior)
that one trial brings. By the chain rule over the outcome's variables in a topological
order, and because the families' parameters are independent a posteriori, "parameters" is
exactly the mutual information between the trial's outcome and all the parameters of G.
D(alpha) is the mutual information between two draws of one row, and Pbar(pa_i = j) is
P(pa_i = j | x') averaged over every root setting x' (`grid`; a uniform sample of
`target_settings` of them when there are more): "predictive" (the default) is the mutual
information between the trial's outcome and the outcome of a trial at a root setting
drawn uniformly, i.e. the expected reduction of the network's log-loss Bayes risk over
everything it may be asked to predict. It is exact when the outcome's parents are roots,
and to first order otherwise (the parents' probabilities are held at the current
network's). A row never seen gains most (I = log r), one seen N times about (r - 1) /
(2 N), a nearly deterministic one less; a family the trial cannot reach gains nothing;
"predictive" also discounts rows the predictions rarely need.

The sums over parent configurations are exact (`_marginal`: over the candidates and the
joint states of each family's free ancestors, by broadcasting, memoised across structures
that share them) up to DENSE_LIMIT terms, and beyond that a Monte Carlo average of
`CuriositySettings.particles` forward draws per candidate, seeded by the seed, the rows so
far and the ancestry. The counts are updated online after every trial; the structure
posterior (`model.learn`'s, with the explorer's roots) is relearned after every K trials,
so the choice depends only on the rows so far, and ties are broken by the caller's seeded
generator.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from scipy.special import digamma

from baltazar_drake.affordances.bdeu import mask_members
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.network import check_integer, family_counts, topological_order
from baltazar_drake.affordances.variables import Dataset, Variable
from baltazar_drake.errors import BaltazarError

STRATEGIES = ("random", "active")
MEASURES = ("predictive", "parameters")
DENSE_LIMIT = 1 << 22        # candidates x joint parent states summed exactly, at most
TIE_TOLERANCE = 1e-9         # gains within this fraction of the best are a tie


def dirichlet_information(alpha: np.ndarray) -> np.ndarray:
    """The mutual information between one categorical draw and its Dirichlet parameters.

    Args:
        alpha: Dirichlet parameters, (..., r), all > 0.

    Returns:
        I(X; theta) for theta ~ Dir(alpha), X | theta ~ Cat(theta), in nats, shape (...).
    """
    alpha = np.asarray(alpha, dtype=float)
    total = alpha.sum(axis=-1, keepdims=True)
    mean = alpha / total
    return (-(mean * np.log(mean)).sum(axis=-1) - digamma(total[..., 0] + 1)
            + (mean * digamma(alpha + 1)).sum(axis=-1))


@dataclass
class CuriositySettings:
    """How the curious explorer learns and chooses.

    Attributes:
        measure: "predictive" (the information about the outcome at every root setting)
            or "parameters" (about the parameters): the module docstring's.
        relearn_every: K: the structure posterior is relearned from the rows so far after
            every K rows; in between only the counts are updated (online).
        structures: M: the most probable structures of the posterior the gain averages
            over (before the first relearn: the empty structure alone).
        particles: Monte Carlo draws per candidate for a structure whose exact sum has
            more than DENSE_LIMIT terms.
        target_settings: "predictive": the root settings Pbar averages over, at most (all
            of them up to this many, else a seeded uniform sample).
        learn: How the structure is relearned (`model.learn`); its roots are the
            explorer's, its ESS the pseudo-counts' of the gain.
    """

    measure: str = "predictive"
    relearn_every: int = 10
    structures: int = 10
    particles: int = 256
    target_settings: int = 4096
    learn: LearnSettings = field(default_factory=LearnSettings)

    def check(self) -> None:
        """Raises BaltazarError for an unknown measure, or unless K, M, the particles and
        the target settings are integers >= 1."""
        if self.measure not in MEASURES:
            raise BaltazarError(f"unknown measure {self.measure!r}: use "
                                f"{' or '.join(MEASURES)}")
        for name in ("relearn_every", "structures", "particles", "target_settings"):
            check_integer(getattr(self, name), name, 1)

    def to_json(self) -> dict:
        """The settings as plain JSON (a run's provenance)."""
        learned = {k: v for k, v in self.learn.__dict__.items()
                   if k not in ("roots", "forbidden", "required")}
        return {"measure": self.measure, "relearn_every": self.relearn_every,
                "structures": self.structures, "particles": self.particles,
                "target_settings": self.target_settings, "learn": learned}


class Curiosity:
    """The explorer's model of what it does not know yet: the rows so far, the M most
    probable structures of their posterior (relearned every K rows) and their families'
    Dirichlet counts (updated with every row).

    Args:
        variables: The network's variables (a row has one state code per variable).
        roots: The names of the variables the explorer sets; the others are outcomes.
        settings: How it learns and chooses; None: CuriositySettings().
        seed: The seed of the structure learning and of the Monte Carlo draws.

    Raises:
        BaltazarError: A root that is not a variable, or no variable left as an outcome.
    """

    def __init__(self, variables: Sequence[Variable], roots: Sequence[str],
                 settings: CuriositySettings | None = None, seed: int = 0):
        self.variables = tuple(variables)
        self.names = [v.name for v in self.variables]
        unknown = [r for r in roots if r not in self.names]
        if unknown:
            raise BaltazarError(f"{unknown[0]!r} is not a variable; the variables are "
                                f"{', '.join(self.names)}")
        self.roots = tuple(self.names.index(r) for r in roots)
        self._column = {r: c for c, r in enumerate(self.roots)}
        self.free = tuple(i for i in range(len(self.names)) if i not in self.roots)
        if not self.free:
            raise BaltazarError("every variable is a root: nothing is left to learn about")
        self.cards = np.array([v.cardinality for v in self.variables], dtype=np.int64)
        self.settings = settings or CuriositySettings()
        self.settings.check()
        self.seed = int(seed)
        self.grid = _settings_grid(self.cards[list(self.roots)],
                                   self.settings.target_settings, self.seed)
        self._rows: list[np.ndarray] = []
        self.structures: list[tuple[tuple[int, ...], float]] = [((0,) * len(self.names), 1.0)]
        self._counts: dict[tuple[int, tuple[int, ...]], np.ndarray] = {}
        self.relearn_seconds: list[float] = []
        self._refresh_families()

    @property
    def n_rows(self) -> int:
        """The rows observed so far."""
        return len(self._rows)

    def data(self) -> Dataset:
        """The rows so far as a Dataset of the network's variables."""
        codes = np.array(self._rows, dtype=np.int64).reshape(-1, len(self.names))
        return Dataset(self.variables, codes, "<explored so far>")

    # ----------------------------------------------------------------- learning
    def observe(self, codes) -> None:
        """Adds one trial's row: the counts of every family in use grow by it, and after
        every K-th row the structure posterior is relearned.

        Args:
            codes: The row's state code of every variable.

        Raises:
            BaltazarError: A row of another length, or a code outside its variable's states.
        """
        row = np.asarray(codes, dtype=np.int64).reshape(-1)
        if row.shape != (len(self.names),) or ((row < 0) | (row >= self.cards)).any():
            raise BaltazarError(f"a row has a state code for each of {self.names}, got "
                                f"{row.tolist()}")
        self._rows.append(row)
        for (child, parents), counts in self._counts.items():
            counts[tuple(row[list(parents)]) + (row[child],)] += 1
        if self.n_rows % self.settings.relearn_every == 0:
            self.relearn()

    def relearn(self) -> None:
        """The structure posterior of the rows so far (`learn`, seed `seed`): of its
        sampled structures, the M of largest marginal likelihood, each weighted by its
        posterior relative to theirs (proportional to exp(log P(D | G)) under the uniform
        structure prior: the exact posterior's weights renormalised; for MCMC, where few
        structures are drawn twice on few rows, not their sample frequencies)."""
        start = time.perf_counter()
        settings = replace(self.settings.learn, seed=self.seed,
                           roots=tuple(self.names[r] for r in self.roots))
        posterior = learn(self.data(), settings).posterior
        scores = np.asarray(posterior.log_scores, dtype=float)
        best = np.argsort(-scores, kind="stable")[:self.settings.structures]
        weights = np.exp(scores[best] - scores[best].max())
        self.structures = [(tuple(int(x) for x in posterior.graphs[k]), float(w))
                           for k, w in zip(best, weights / weights.sum())]
        self._refresh_families()
        self.relearn_seconds.append(time.perf_counter() - start)

    def _refresh_families(self) -> None:
        """Counts for the non-root families of the structures in use (kept ones stay)."""
        wanted = {(i, tuple(mask_members(g[i]))) for g, _ in self.structures
                  for i in self.free}
        data = self.data()
        self._counts = {key: self._counts[key] if key in self._counts else
                        family_counts(data.codes, self.cards, key[0], key[1])
                        for key in sorted(wanted)}

    # ----------------------------------------------------------------- the measure
    def information_gain(self, candidates) -> np.ndarray:
        """The measure (the module docstring's, `CuriositySettings.measure`) of each
        candidate.

        Args:
            candidates: (C, R) state codes of the roots, in the order of `roots`.

        Returns:
            The expected information gain of each candidate, in nats, shape (C,).

        Raises:
            BaltazarError: Codes of another shape, or outside the roots' states.
        """
        x = np.asarray(candidates, dtype=np.int64)
        root_cards = self.cards[list(self.roots)]
        if x.ndim != 2 or x.shape[1] != len(self.roots) or \
                ((x < 0) | (x >= root_cards)).any():
            raise BaltazarError(f"candidates are (C, {len(self.roots)}) state codes of "
                                f"{[self.names[r] for r in self.roots]}")
        tables = self._tables()
        predictive = self.settings.measure == "predictive"
        which = "grid" if predictive and np.array_equal(x, self.grid) else "candidates"
        memo = {}     # marginals and tables of this call, by the families' ancestry
        gain = np.zeros(len(x))
        for graph, weight in self.structures:
            parents = [tuple(mask_members(m)) for m in graph]
            for i in self.free:
                ancestry = self._ancestry(i, parents)
                key = ("gain", i, parents[i]) + ancestry
                if key not in memo:
                    value = tables[(i, parents[i])][1]
                    if predictive:
                        grid = self._marginal(ancestry, parents, self.grid, "grid", tables,
                                              memo)
                        value = value * self._average(parents[i], grid)
                    marginal = self._marginal(ancestry, parents, x, which, tables, memo)
                    looked_up = value[self._on(parents[i], x, marginal.ndim)]
                    memo[key] = (marginal * looked_up).reshape(len(x), -1).sum(axis=1)
                gain += weight * memo[key]
        return gain

    def _tables(self) -> dict:
        """Per family in use: its posterior-mean CPT and the information of each of its
        rows (I(alpha), or for "predictive" D(alpha) = I(alpha) - E_k I(alpha + e_k))."""
        ess = self.settings.learn.ess
        tables = {}
        for key, counts in self._counts.items():
            q = counts[..., 0].size
            alpha = counts + ess / (q * counts.shape[-1])
            theta = alpha / alpha.sum(axis=-1, keepdims=True)
            information = dirichlet_information(alpha)
            if self.settings.measure == "predictive":
                grown = alpha[..., None, :] + np.eye(alpha.shape[-1])
                information = information - (theta * dirichlet_information(grown)).sum(-1)
            tables[key] = (theta, information)
        return tables

    def _ancestry(self, i: int, parents: list) -> tuple:
        """(free parents of i, ((v, parents of v) for its free ancestors v)): what
        P(free parents of i | roots) depends on in a structure."""
        free = tuple(p for p in parents[i] if p not in self._column)
        seen, todo = set(), list(free)
        while todo:
            v = todo.pop()
            if v not in seen:
                seen.add(v)
                todo += [p for p in parents[v] if p not in self._column]
        return free, tuple((v, parents[v]) for v in sorted(seen))

    def _on(self, parents: tuple[int, ...], x: np.ndarray, ndim: int) -> tuple:
        """Index arrays of a family table's parent axes: a root's column of `x` (axis 0),
        the free parents' states on axes 1.. in parent order."""
        free = [p for p in parents if p not in self._column]
        out = []
        for p in parents:
            shape = [1] * ndim
            if p in self._column:
                shape[0] = len(x)
                out.append(x[:, self._column[p]].reshape(shape))
            else:
                shape[1 + free.index(p)] = int(self.cards[p])
                out.append(np.arange(self.cards[p]).reshape(shape))
        return tuple(out)

    def _average(self, parents: tuple[int, ...], marginal: np.ndarray) -> np.ndarray:
        """P-bar(pa = j): a family's parent configurations' probability averaged over
        `grid` (every root setting, or a uniform sample of them), in its table's layout;
        `marginal` is P(its free parents | grid rows) (`_marginal`)."""
        if not parents:
            return np.ones(())
        roots = [p for p in parents if p in self._column]
        free = [p for p in parents if p not in self._column]
        root_cards = tuple(int(self.cards[p]) for p in roots)
        free_size = math.prod(int(self.cards[p]) for p in free)
        r = (np.ravel_multi_index(tuple(self.grid[:, self._column[p]] for p in roots),
                                  root_cards) if roots else np.zeros(len(self.grid), int))
        flat = (r[:, None] * free_size + np.arange(free_size)).ravel()
        total = np.bincount(flat, weights=marginal.reshape(-1),
                            minlength=math.prod(root_cards) * free_size)
        total = total.reshape(root_cards + tuple(int(self.cards[p]) for p in free))
        order = roots + free
        return total.transpose([order.index(p) for p in parents]) / len(self.grid)

    def _marginal(self, ancestry: tuple, parents: list, x: np.ndarray, which: str,
                  tables: dict, memo: dict) -> np.ndarray:
        """P(free parents | x) in a structure's posterior-mean network: (C, their cards
        in parent order); (C,) ones without free parents. Exact (a product over the free
        ancestors, summed) up to DENSE_LIMIT terms, else the frequencies of `particles`
        forward draws per candidate, seeded by the seed, the rows so far and the
        ancestry. Memoised in `memo` by (which, ancestry)."""
        key = (which,) + ancestry
        if key in memo:
            return memo[key]
        free, ancestors = ancestry
        variables = [v for v, _ in ancestors]
        cards = [int(self.cards[v]) for v in variables]
        if not free:
            out = np.ones(len(x))
        elif len(x) * math.prod(cards) <= DENSE_LIMIT:
            ndim = 1 + len(variables)

            def index(v):
                shape = [1] * ndim
                if v in self._column:
                    shape[0] = len(x)
                    return x[:, self._column[v]].reshape(shape)
                shape[1 + variables.index(v)] = int(self.cards[v])
                return np.arange(self.cards[v]).reshape(shape)

            joint = np.ones((len(x),) + (1,) * len(variables))
            for v, ps in ancestors:
                joint = joint * tables[(v, ps)][0][tuple(index(u) for u in ps + (v,))]
            keep = [1 + variables.index(p) for p in free]
            out = joint.sum(axis=tuple(a for a in range(1, ndim) if a not in keep))
            out = out.reshape((len(x),) + tuple(int(self.cards[p]) for p in free))
        else:
            out = self._drawn_marginal(ancestry, parents, x, tables)
        memo[key] = out
        return out

    def _drawn_marginal(self, ancestry, parents, x, tables) -> np.ndarray:
        """`_marginal` by forward draws (a structure too large to sum exactly)."""
        free, ancestors = ancestry
        entropy = [self.seed, self.n_rows, len(x)] + [u for v, ps in ancestors
                                                      for u in (v, len(ps), *ps)]
        rng = np.random.default_rng(entropy)
        s = self.settings.particles
        drawn = {}

        def codes(v):
            return (np.broadcast_to(x[:, self._column[v]][:, None], (len(x), s))
                    if v in self._column else drawn[v])

        ranked = {v: k for k, v in enumerate(topological_order(parents))}
        for v, ps in sorted(ancestors, key=lambda a: ranked[a[0]]):
            probs = tables[(v, ps)][0][tuple(codes(u) for u in ps)]
            cumulative = np.cumsum(probs, axis=-1)
            u = rng.random((len(x), s, 1)) * cumulative[..., -1:]
            drawn[v] = np.minimum((u > cumulative).sum(axis=-1), probs.shape[-1] - 1)
        cards = tuple(int(self.cards[p]) for p in free)
        flat = np.zeros((len(x), s), dtype=np.int64)
        for p in free:
            flat = flat * int(self.cards[p]) + drawn[p]
        size = math.prod(cards)
        rows = np.repeat(np.arange(len(x)), s)
        counts = np.bincount(rows * size + flat.ravel(), minlength=len(x) * size)
        return (counts / s).reshape((len(x),) + cards)

    def choose(self, candidates, rng: np.random.Generator) -> int:
        """The candidate of largest EIG; ties (within TIE_TOLERANCE of the best) broken
        uniformly by `rng`.

        Args:
            candidates: (C, R) state codes of the roots (`information_gain`).
            rng: The trial's seeded generator.

        Returns:
            The index of the chosen candidate.
        """
        return best_of(self.information_gain(candidates), rng)


def _settings_grid(cards: np.ndarray, limit: int, seed: int) -> np.ndarray:
    """Every joint setting of roots of these cardinalities, (S, R) codes (the last root
    fastest); more than `limit` of them: `limit` drawn uniformly (seeded)."""
    total = math.prod(int(c) for c in cards)
    flat = (np.arange(total) if total <= limit else
            np.random.default_rng([seed, total]).choice(total, limit, replace=False))
    return np.stack(np.unravel_index(flat, tuple(int(c) for c in cards)),
                    axis=1).astype(np.int64).reshape(-1, len(cards))


def best_of(gains: np.ndarray, rng: np.random.Generator) -> int:
    """The index of the largest gain, ties within TIE_TOLERANCE broken uniformly by `rng`.

    Args:
        gains: One gain per candidate.
        rng: The generator that breaks ties (it draws one integer).

    Returns:
        The chosen index.
    """
    gains = np.asarray(gains, dtype=float)
    best = gains.max()
    ties = np.flatnonzero(gains >= best - TIE_TOLERANCE * abs(best))
    return int(ties[int(rng.integers(len(ties)))])


def choose(strategy: str, model: Curiosity | None, candidates,
           rng: np.random.Generator) -> int:
    """The candidate a strategy chooses.

    Args:
        strategy: "random" (uniformly, by `rng`) or "active" (`Curiosity.choose`).
        model: The explorer's Curiosity (not read by "random"; None allowed there).
        candidates: (C, R) state codes of the roots.
        rng: The trial's seeded generator.

    Returns:
        The index of the chosen candidate.

    Raises:
        BaltazarError: An unknown strategy.
    """
    check_strategy(strategy)
    if strategy == "random":
        return int(rng.integers(len(candidates)))
    return model.choose(candidates, rng)


def check_strategy(strategy: str) -> str:
    """`strategy` if it is one of STRATEGIES, else a BaltazarError naming them."""
    if strategy not in STRATEGIES:
        raise BaltazarError(f"unknown strategy {strategy!r}: use {' or '.join(STRATEGIES)}")
    return strategy
