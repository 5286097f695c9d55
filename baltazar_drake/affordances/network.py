"""A discrete Bayesian network: variables, a DAG, and conditional probability tables.

Layout of a CPT: `cpts[i]` has shape `(card(parents[i][0]), ..., card(parents[i][-1]), card(i))`
and sums to 1 over its last axis. Parameters come from Dirichlet counts (§5.2.2): the counts are
kept, so new trials update the network online and the result equals a refit from scratch.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.variables import Dataset, Role, Variable
from baltazar_drake.errors import BaltazarError, shown

CPD_SUM_TOLERANCE = 1e-6     # how far a CPT row's sum may be from 1


def topological_order(parents: Sequence[Sequence[int]]) -> list[int]:
    n = len(parents)
    order, placed = [], [False] * n
    while len(order) < n:
        progress = False
        for i in range(n):
            if not placed[i] and all(placed[p] for p in parents[i]):
                placed[i] = True
                order.append(i)
                progress = True
        if not progress:
            raise BaltazarError(f"the structure has a cycle among variables "
                                f"{[i for i in range(n) if not placed[i]]}")
    return order


def find_cycle(parents: Sequence[Sequence[int]]) -> list[int] | None:
    """A shortest directed cycle `[a, b, ..., a]` (edges a -> b -> ...), or None for a DAG."""
    try:
        topological_order(parents)
        return None
    except BaltazarError:
        pass
    best = None
    for start in range(len(parents)):    # breadth-first along parent links, back to start
        back, frontier = {start: None}, [start]
        while frontier and start not in [p for i in frontier for p in parents[i]]:
            nxt = []
            for i in frontier:
                for p in parents[i]:
                    if p not in back:
                        back[p] = i
                        nxt.append(p)
            frontier = nxt
        if frontier:
            last = next(i for i in frontier if start in parents[i])
            path = [last]
            while path[-1] != start:
                path.append(back[path[-1]])
            cycle = [start] + path       # start -> last -> ... -> start
            if best is None or len(cycle) < len(best):
                best = cycle
    return best


def check_acyclic(variables: Sequence[Variable], parents: Sequence[Sequence[int]],
                  what: str = "the structure") -> None:
    cycle = find_cycle(parents)
    if cycle:
        raise BaltazarError(f"{what} has a cycle " +
                            " -> ".join(variables[i].name for i in cycle))


def is_finite_number(x) -> bool:
    """A real number (not a bool) that is finite as a float."""
    try:
        return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
    except OverflowError:          # an integer beyond the float range
        return False


def check_integer(value, what: str, low: int, high: int | None = None) -> int:
    """An integer (not a bool, not 2.0) >= low (and <= high)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low
            or (high is not None and value > high)):
        bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise BaltazarError(f"{what} must be an integer {bounds}, not {shown(value)}")
    return int(value)


def check_ess(ess, what: str = "ess") -> float:
    """The BDeu equivalent sample size: a finite number > 0."""
    if not (is_finite_number(ess) and ess > 0):
        raise BaltazarError(f"{what} (the BDeu equivalent sample size) must be a finite "
                            f"number > 0, not {ess!r}")
    return float(ess)


def check_cpd(variables: Sequence[Variable], child: int, parents: Sequence[int], table,
              kind: str = "probabilities") -> np.ndarray:
    """`table` as a float array of the CPT layout: finite, >= 0, and for probabilities rows
    summing to 1 (`kind` "counts": Dirichlet counts). The error names the first bad entry."""
    var = variables[child]
    try:
        a = np.asarray(table, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise BaltazarError(f"CPD of {var.name}: {kind} are not an array of numbers") from None
    shape = tuple(variables[p].cardinality for p in parents) + (var.cardinality,)
    if a.shape != shape:
        axes = " x ".join(f"{variables[k].name} ({variables[k].cardinality})"
                          for k in (*parents, child))
        raise BaltazarError(f"CPD of {var.name}: {kind} have shape {a.shape}, not {shape} "
                            f"({axes})")
    bad = np.argwhere(~np.isfinite(a) | (a < 0))
    if len(bad):
        k = tuple(int(c) for c in bad[0])
        word = "probability" if kind == "probabilities" else "count"
        raise BaltazarError(f"CPD of {var.name}: {word} {a[k]:g} of "
                            f"{cpd_entry(variables, child, parents, k)} is "
                            f"{'negative' if a[k] < 0 else 'not finite'}")
    if kind == "probabilities":
        sums = a.sum(axis=-1)
        off = np.argwhere(np.abs(sums - 1) > CPD_SUM_TOLERANCE)
        if len(off):
            k = tuple(int(c) for c in off[0])
            raise BaltazarError(f"CPD of {var.name}: probabilities"
                                f"{cpd_given(variables, parents, k)} sum to {sums[k]:.6g}, "
                                "not 1")
    return a


def cpd_given(variables: Sequence[Variable], parents: Sequence[int], k) -> str:
    """`" for parents (A=a, B=b)"` for the parent states `k` of a CPT row ("" for none)."""
    given = ", ".join(f"{variables[p].name}={variables[p].states[c]}" for p, c in zip(parents, k))
    return f" for parents ({given})" if given else ""


def cpd_entry(variables: Sequence[Variable], child: int, parents: Sequence[int], k) -> str:
    """`"C=c for parents (A=a, B=b)"` for the CPT entry at index `k`."""
    var = variables[child]
    return f"{var.name}={var.states[k[-1]]}{cpd_given(variables, parents, k[:-1])}"


def family_counts(codes: np.ndarray, cards: np.ndarray, child: int,
                  parents: Sequence[int], weights: np.ndarray | None = None) -> np.ndarray:
    """N_ijk as an array of shape (parent cards..., child card), by one bincount (of the
    rows' `weights` when given)."""
    parents = list(parents)
    shape = tuple(int(cards[p]) for p in parents) + (int(cards[child]),)
    flat = np.zeros(codes.shape[0], dtype=np.int64)
    for v in parents + [child]:
        flat = flat * int(cards[v]) + codes[:, v]
    return np.bincount(flat, weights=weights,
                       minlength=int(np.prod(shape))).reshape(shape).astype(float)


@dataclass
class BayesNet:
    """A discrete Bayesian network: variables, a DAG of parents, and one CPT per variable.

    Attributes:
        variables: The variables, in index order.
        parents: Per variable, the indices of its parents, in the order of its CPT's axes.
        cpts: Per variable, its CPT in the layout of the module docstring: one axis per
            parent, then one over its own states, each row summing to 1.
        counts: Per variable, the Dirichlet counts N_ijk in the same layout, when learned
            from data; None otherwise (then `update` is refused).
        ess: The BDeu equivalent sample size of the prior the CPTs were made with.

    Raises:
        BaltazarError: Lists of other lengths than `variables`, a cycle, an `ess` that is
            not a finite number > 0, or a CPT (or counts) of the wrong shape, with a
            negative or non-finite entry, or a row not summing to 1.
    """

    variables: tuple[Variable, ...]
    parents: tuple[tuple[int, ...], ...]
    cpts: tuple[np.ndarray, ...]
    counts: tuple[np.ndarray, ...] | None = None   # N_ijk when learned from data (same layout)
    ess: float = 1.0                               # BDeu equivalent sample size of the prior

    def __post_init__(self):
        n = len(self.variables)
        if len(self.parents) != n or len(self.cpts) != n or \
                (self.counts is not None and len(self.counts) != n):
            raise BaltazarError(f"{n} variables need {n} parent lists, CPTs (and counts)")
        check_acyclic(self.variables, self.parents)
        check_ess(self.ess)
        for i, ps in enumerate(self.parents):
            check_cpd(self.variables, i, ps, self.cpts[i])
            if self.counts is not None:
                check_cpd(self.variables, i, ps, self.counts[i], "counts")

    # ----------------------------------------------------------------- construction
    @staticmethod
    def fit(data: Dataset, parents: Sequence[Sequence[int]], ess: float = 1.0) -> "BayesNet":
        """Dirichlet (BDeu) posterior parameters for a given structure.

        Args:
            data: The trials to count.
            parents: Per variable of `data`, the column indices of its parents.
            ess: The BDeu equivalent sample size of the prior.

        Returns:
            The BayesNet, with its counts.

        Raises:
            BaltazarError: A family list of another length than the variables, or a cycle.
        """
        parents = tuple(tuple(int(p) for p in ps) for ps in parents)
        if len(parents) != len(data.variables):
            raise BaltazarError(f"the structure has {len(parents)} families for "
                                f"{len(data.variables)} variables")
        check_acyclic(data.variables, parents)
        cards = data.cardinalities
        counts = tuple(family_counts(data.codes, cards, i, ps, data.family_weights(i))
                       for i, ps in enumerate(parents))
        return BayesNet._from_counts(tuple(data.variables), parents, counts, float(ess))

    @staticmethod
    def _from_counts(variables, parents, counts, ess) -> "BayesNet":
        """Posterior-mean CPTs: (N_ijk + a/(q r)) / (N_ij + a/q), with a the ESS."""
        ess = check_ess(ess)
        counts = tuple(check_cpd(variables, i, ps, c, "counts")
                       for i, (ps, c) in enumerate(zip(parents, counts)))
        cpts = []
        for c in counts:
            q = int(np.prod(c.shape[:-1]))
            num = c + ess / (q * c.shape[-1])
            cpts.append(num / num.sum(axis=-1, keepdims=True))
        return BayesNet(variables, parents, tuple(cpts), counts, ess)

    @staticmethod
    def from_edges(data: Dataset, edges: Sequence[tuple[str, str]], ess: float = 1.0
                   ) -> "BayesNet":
        """`fit` for a structure given by named edges.

        Args:
            data: The trials to count.
            edges: The structure's edges as (FROM, TO) variable names.
            ess: The BDeu equivalent sample size of the prior.

        Returns:
            The BayesNet, with its counts.

        Raises:
            BaltazarError: An unknown variable, or a cycle.
        """
        parents = [[] for _ in data.variables]
        for a, b in edges:
            parents[data.index(b)].append(data.index(a))
        return BayesNet.fit(data, [sorted(ps) for ps in parents], ess)

    def update(self, data: Dataset) -> "BayesNet":
        """Online update with new trials (same variables): counts add, so this equals a refit.

        Args:
            data: The new trials, with the network's variables and states in its order.

        Returns:
            A new BayesNet with the added counts; this one is unchanged.

        Raises:
            BaltazarError: The network has no counts, or `data` has other variables or
                states.
        """
        if self.counts is None:
            raise BaltazarError("this network was not learned from data: it has no counts")
        if [v.name for v in data.variables] != self.names or \
                [v.states for v in data.variables] != [v.states for v in self.variables]:
            raise BaltazarError(f"{data.source}: new trials must have the network's variables "
                                f"and states ({self.names})")
        cards = data.cardinalities
        counts = tuple(c + family_counts(data.codes, cards, i, ps)
                       for i, (c, ps) in enumerate(zip(self.counts, self.parents)))
        return BayesNet._from_counts(self.variables, self.parents, counts, self.ess)

    # ----------------------------------------------------------------- views
    @property
    def names(self) -> list[str]:
        """The variables' names, in index order."""
        return [v.name for v in self.variables]

    @property
    def cardinalities(self) -> np.ndarray:
        """The number of states of each variable (an int64 array)."""
        return np.array([v.cardinality for v in self.variables], dtype=np.int64)

    def index(self, name: str) -> int:
        """The index of a variable.

        Args:
            name: The variable's name.

        Returns:
            Its index in `variables`, an int.

        Raises:
            BaltazarError: No variable has that name.
        """
        for i, v in enumerate(self.variables):
            if v.name == name:
                return i
        raise BaltazarError(f"unknown variable {name!r}; the network has {self.names}")

    @property
    def edges(self) -> list[tuple[str, str]]:
        """The structure's edges as (parent, child) names."""
        return [(self.variables[p].name, v.name)
                for i, v in enumerate(self.variables) for p in self.parents[i]]

    @property
    def n_trials(self) -> int:
        """The number of trials counted (0 without counts)."""
        return 0 if self.counts is None else int(self.counts[0].sum())

    # ----------------------------------------------------------------- pgmpy bridge
    def to_pgmpy(self):
        """The same network as a pgmpy DiscreteBayesianNetwork (files, and a test oracle)."""
        from pgmpy.factors.discrete import TabularCPD
        from pgmpy.models import DiscreteBayesianNetwork

        model = DiscreteBayesianNetwork()
        model.add_nodes_from(self.names)
        model.add_edges_from(self.edges)
        cpds = []
        for i, (v, cpt) in enumerate(zip(self.variables, self.cpts)):
            ps = self.parents[i]
            values = cpt.reshape(-1, v.cardinality).T   # (card, prod parent cards), C order
            cpds.append(TabularCPD(
                v.name, v.cardinality, values,
                evidence=[self.variables[p].name for p in ps] or None,
                evidence_card=[self.variables[p].cardinality for p in ps] or None,
                state_names={self.variables[k].name: list(self.variables[k].states)
                             for k in (*ps, i)}))
        model.add_cpds(*cpds)
        model.check_model()
        return model

    @staticmethod
    def from_pgmpy(model, roles: Mapping[str, Role] | None = None) -> "BayesNet":
        """A pgmpy DiscreteBayesianNetwork as a BayesNet (a BIF or XMLBIF file's network).

        Args:
            model: The pgmpy network, with a CPD for every node.
            roles: Variable name -> Role; the others are effects. None: all effects.

        Returns:
            The BayesNet, variables in the model's node order, without counts.

        Raises:
            BaltazarError: A node without a CPD, a state named twice, a cycle, or a CPD
                whose rows do not sum to one (named).
        """
        roles = dict(roles or {})
        names = [str(n) for n in model.nodes()]
        cpds = {}
        for name in names:
            cpd = model.get_cpds(name)
            if cpd is None:
                raise BaltazarError(f"variable {name!r} has no probability table")
            cpds[name] = cpd
        variables = tuple(Variable(n, tuple(str(s) for s in cpds[n].state_names[n]),
                                   roles.get(n, Role.EFFECT)) for n in names)
        index = {n: i for i, n in enumerate(names)}
        parents, cpts = [], []
        for i, name in enumerate(names):
            cpd = cpds[name]
            evidence = [str(v) for v in cpd.variables[1:]]
            for v in evidence:     # pgmpy keeps each evidence's states in its own order
                if [str(s) for s in cpd.state_names[v]] != list(variables[index[v]].states):
                    raise BaltazarError(f"the CPD of {name} orders the states of {v} "
                                        f"otherwise than its own CPD")
            parents.append(tuple(index[v] for v in evidence))
            values = np.asarray(cpd.values, dtype=float).reshape(
                [variables[i].cardinality] + [variables[index[v]].cardinality for v in evidence])
            cpts.append(check_cpd(variables, i, parents[-1], np.moveaxis(values, 0, -1)))
        return BayesNet(variables, tuple(parents), tuple(cpts))

    # ----------------------------------------------------------------- sampling
    def sample(self, n: int, seed, given: Mapping[int, object] | None = None) -> Dataset:
        """Forward (ancestral) sampling: `n` trials drawn from the network.

        Args:
            n: The number of trials.
            seed: The random seed (anything `numpy.random.default_rng` takes).
            given: Variable index -> its state code(s) in every trial (an int or `n`
                codes): those variables are set, not drawn (an intervention), and the
                others are drawn given them. None: every variable is drawn.

        Returns:
            A Dataset of `n` rows with the network's variables.
        """
        rng = np.random.default_rng(seed)
        codes = np.zeros((n, len(self.variables)), dtype=np.int64)
        cpts = self.cpts
        for i in topological_order(self.parents):
            if given is not None and i in given:
                codes[:, i] = given[i]
                continue
            probs = np.broadcast_to(cpts[i][tuple(codes[:, p] for p in self.parents[i])],
                                    (n, self.variables[i].cardinality))
            cum = np.cumsum(probs, axis=1)
            u = rng.random((n, 1)) * cum[:, -1:]
            codes[:, i] = np.minimum((u > cum).sum(axis=1), cum.shape[1] - 1)
        return Dataset(self.variables, codes, "<sampled>")
