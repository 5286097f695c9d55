"""Exact inference on a discrete Bayesian network (§5.2.2), fast enough for the control loop.

Every query belongs to a *kind*: (targets, evidence variables, soft-evidence variables). A kind
is compiled once and cached, so that a repeated kind costs little more than coding its evidence
values. Two exact back ends compile kinds:

- the joint path, for networks whose joint has at most `JOINT_LIMIT` entries (the affordance
  network has a few thousand): the joint is built once and a kind becomes the table
  P(targets | evidence variables), so that a query is one array index;
- the elimination path, for larger networks: variable elimination on the network pruned for
  the kind (barren nodes dropped; when no CPT entry is zero, also every factor the evidence
  separates from the targets), along a greedy min-weight / min-fill order planned once. A kind
  with at most `TABULATE_ROWS` evidence configurations is then tabulated like a joint-path
  kind, by one elimination batched over all of them.

Both answer batches of evidence rows with the same vectorised code as single queries.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.variables import Variable
from baltazar_drake.errors import BaltazarError

# Largest joint (entries) the joint path builds: 16 MB of float64, a few ms to marginalise.
JOINT_LIMIT = 2 ** 21
# Evidence configurations up to which an elimination kind is tabulated (about a millisecond).
TABULATE_ROWS = 1024
# Entries of the largest factor over a chunk of evidence rows (32 MB) in batched elimination.
_ELIMINATION_BUDGET = 2 ** 22
_NO_EVIDENCE: Mapping = {}
_BATCH = -1   # the label of the evidence-row axis in elimination plans


@dataclass(frozen=True, eq=False, slots=True)
class Distribution:
    """A distribution over the query targets (axis k of `probabilities` is `variables[k]`).

    Attributes:
        variables: The target variables.
        probabilities: An array with one axis per target, over its states; it sums to 1.
            It may be a read-only view of the engine's tables.
    """

    variables: tuple[Variable, ...]
    probabilities: np.ndarray

    @property
    def names(self) -> list[str]:
        """The targets' names."""
        return [v.name for v in self.variables]

    def to_dict(self) -> dict[str, float]:
        """State -> probability; joint states are joined by "," in target order.

        Returns:
            A dict state name (or "a,b" for a joint state) -> probability (float).
        """
        states = itertools.product(*(v.states for v in self.variables))
        return {",".join(s): float(p) for s, p in zip(states, self.probabilities.ravel())}

    def prob(self, *states: str) -> float:
        """The probability of one (joint) state.

        Args:
            *states: One state name per target, in target order.

        Returns:
            The probability, a float.

        Raises:
            BaltazarError: Not one state per target, or an unknown state.
        """
        if len(states) != len(self.variables):
            raise BaltazarError(f"prob() needs one state for each of {self.names}; "
                                f"got {list(states)}")
        return float(self.probabilities[tuple(v.code(s) for v, s in zip(self.variables, states))])

    def argmax(self) -> tuple[str, ...]:
        """The most probable (joint) state, one state name per target."""
        index = np.unravel_index(int(np.argmax(self.probabilities)), self.probabilities.shape)
        return tuple(v.states[i] for v, i in zip(self.variables, index))

    def marginal(self, name: str) -> "Distribution":
        """The distribution of one target, the others summed out.

        Args:
            name: The target's name.

        Returns:
            A Distribution over that target.

        Raises:
            BaltazarError: `name` is not a target of this distribution.
        """
        names = self.names
        if name not in names:
            raise BaltazarError(f"{name!r} is not a variable of this distribution ({names})")
        axis = names.index(name)
        others = tuple(a for a in range(len(names)) if a != axis)
        return Distribution((self.variables[axis],), self.probabilities.sum(axis=others))


def _normalise(joint: np.ndarray, n_targets: int) -> tuple[np.ndarray, np.ndarray]:
    """(P(targets | e), P(e) up to the pruned constant) from P(targets, e) over trailing axes."""
    axes = tuple(range(joint.ndim - n_targets, joint.ndim))
    total = joint.sum(axis=axes)
    with np.errstate(invalid="ignore", divide="ignore"):
        return joint / total.reshape(total.shape + (1,) * n_targets), total


class _Kind:
    """What every compiled kind knows: its variables, and how to code evidence values."""

    def __init__(self, targets: tuple[Variable, ...], hard: tuple[Variable, ...],
                 soft: tuple[Variable, ...]):
        self.targets, self.hard, self.soft = targets, hard, soft
        self.lookups = [{s: k for k, s in enumerate(v.states)} for v in hard]
        self.hard_cards = np.array([v.cardinality for v in hard], dtype=np.int64)

    def encode(self, evidence: Mapping[str, str]) -> tuple[int, ...]:
        try:
            return tuple(map(dict.__getitem__, self.lookups, evidence.values()))
        except (KeyError, TypeError):
            for v, state in zip(self.hard, evidence.values()):
                v.code(state)   # raises, naming the variable's states
            raise

    def likelihoods(self, soft_evidence: Mapping) -> list[np.ndarray]:
        """Soft evidence as likelihood vectors; a mapping may leave states out (likelihood 0)."""
        out = []
        for v, given in zip(self.soft, soft_evidence.values()):
            if isinstance(given, Mapping):
                by_code = {v.code(state): weight for state, weight in given.items()}
                given = [by_code.get(k, 0.0) for k in range(v.cardinality)]
            try:
                vector = np.asarray(given, dtype=float)
            except (TypeError, ValueError):
                raise BaltazarError(f"soft evidence on {v.name!r} must be numbers; got "
                                    f"{given!r}") from None
            if vector.shape != (v.cardinality,):
                raise BaltazarError(f"soft evidence on {v.name!r} needs {v.cardinality} "
                                    f"likelihoods (one per state {list(v.states)}); got "
                                    f"{np.shape(given)}")
            if not np.all(np.isfinite(vector)) or (vector < 0).any() or not (vector > 0).any():
                raise BaltazarError(f"soft evidence on {v.name!r} must be finite, non-negative "
                                    f"and not all zero; got {vector.tolist()}")
            out.append(vector)
        return out


class _TableKind(_Kind):
    """A kind answered from a table over (hard, targets, soft-only) axes, proportional to
    P(hard, targets, soft-only) within each evidence configuration."""

    def __init__(self, targets, hard, soft, table: np.ndarray, soft_axes: Sequence[int]):
        super().__init__(targets, hard, soft)
        if soft:
            self.table = table
            trailing = table.ndim - len(hard)
            self.soft_shapes = [(-1,) + (1,) * (trailing - a - 1) for a in soft_axes]
            self.n_soft_only = trailing - len(targets)
        else:
            self.cond, self.p_evidence = (_read_only(a) for a in _normalise(table, len(targets)))

    def posterior(self, codes, likelihoods=()):
        """(P(targets | e), its normaliser: P(e), or a positive multiple of it after pruning)
        for one row of codes (ints) or a batch (arrays of codes, one per evidence variable)."""
        if not self.soft:
            return self.cond[codes], self.p_evidence[codes]
        joint = self.table[codes]
        for vector, shape in zip(likelihoods, self.soft_shapes):
            joint = joint * vector.reshape(shape)
        if self.n_soft_only:
            joint = joint.sum(axis=tuple(range(-self.n_soft_only, 0)))
        return _normalise(joint, len(self.targets))


class _EliminationKind(_Kind):
    """A kind answered by variable elimination along a plan made once for it.

    `inputs` are (table with evidence axes first, evidence columns) per CPT factor; `steps` are
    (operand ids, their einsum sublists, output sublist); factor ids grow in creation order.
    Batches go through in chunks small enough for the largest factor to fit the budget.
    """

    def __init__(self, targets, hard, soft, inputs, soft_used, steps, largest_factor: int):
        super().__init__(targets, hard, soft)
        self.inputs, self.soft_used, self.steps = inputs, soft_used, steps
        self.rows_per_chunk = max(1, _ELIMINATION_BUDGET // largest_factor)

    def posterior(self, codes, likelihoods=()):
        return _normalise(self.joint(codes, likelihoods), len(self.targets))

    def joint(self, codes, likelihoods=()) -> np.ndarray:
        """P(targets, e), up to the positive factor of what was pruned, as `posterior` takes."""
        if not codes:
            return self._eliminate([], likelihoods)
        if not isinstance(codes[0], np.ndarray):
            return self._eliminate([np.array([c]) for c in codes], likelihoods)[0]
        step = self.rows_per_chunk
        return np.concatenate([self._eliminate([c[i:i + step] for c in codes], likelihoods)
                               for i in range(0, max(len(codes[0]), 1), step)])

    def _eliminate(self, columns, likelihoods) -> np.ndarray:
        values = [np.ones(len(columns[0])) if columns else np.ones(())]
        values += [table[tuple(columns[j] for j in cols)] for table, cols in self.inputs]
        values += [likelihoods[k] for k in self.soft_used]
        for operand_ids, sublists, output in self.steps:
            operands = []
            for i, sublist in zip(operand_ids, sublists):
                operands += (values[i], sublist)
                values[i] = None   # free intermediate factors as soon as they are used
            values.append(np.einsum(*operands, output))
        return values[-1]


def _read_only(a: np.ndarray) -> np.ndarray:
    """Cached tables are shared by every answer (answers are views): nobody may write them."""
    a = np.array(a, order="C")
    a.flags.writeable = False
    return a


def _joint_table(net: BayesNet) -> np.ndarray:
    cards = tuple(int(c) for c in net.cardinalities)
    joint = np.ones(cards)
    for i, cpt in enumerate(net.cpts):
        scope = (*net.parents[i], i)
        shape = [1] * len(cards)
        for v in scope:
            shape[v] = cards[v]
        joint *= cpt.transpose(np.argsort(scope)).reshape(shape)
    return joint


def kl_divergence(p: BayesNet, q: BayesNet, given: Sequence[str] = ()) -> float:
    """KL(p || q) in nats, exactly, from the two networks' joints; with `given`, the
    conditional KL of the other variables given those, averaged under p:
    sum_x p(x) log(p(x_rest | x_given) / q(x_rest | x_given)).

    Args:
        p: The reference network (the truth).
        q: The approximating network, with p's variables and states in p's order.
        given: The variables to condition on; () for the KL of the joints.

    Returns:
        The divergence, a float >= 0 (inf where q gives probability 0 to what p does not).

    Raises:
        BaltazarError: Networks over other variables or states; a joint of more than
            JOINT_LIMIT entries; an unknown variable in `given`.
    """
    if [(v.name, v.states) for v in p.variables] != [(v.name, v.states) for v in q.variables]:
        raise BaltazarError(f"KL of networks over other variables or states: {p.names} and "
                            f"{q.names}")
    size = math.prod(int(c) for c in p.cardinalities)
    if size > JOINT_LIMIT:
        raise BaltazarError(f"the joint of {p.names} has {size} entries, more than the "
                            f"{JOINT_LIMIT} the exact KL enumerates")
    rest = tuple(sorted(set(range(len(p.variables))) - {p.index(n) for n in given}))
    joints = _joint_table(p), _joint_table(q)
    logs = []
    for joint in joints:
        with np.errstate(divide="ignore", invalid="ignore"):
            log = np.log(joint) - np.log(joint.sum(axis=rest, keepdims=True))
        logs.append(np.where(np.isnan(log), -np.inf, log))     # 0 / 0: q gives it nothing
    seen = joints[0] > 0
    return float(np.sum(joints[0][seen] * (logs[0][seen] - logs[1][seen])))


def _einsum_step(ids, operand_labels, output_labels):
    """One np.einsum call, with labels renumbered from 0 (einsum takes at most 52 labels)."""
    local = {label: k for k, label in enumerate(sorted(set().union(*operand_labels)))}
    return (ids, [[local[label] for label in ls] for ls in operand_labels],
            [local[label] for label in output_labels])


def _ancestral_set(parents, nodes) -> set[int]:
    seen, stack = set(), list(nodes)
    while stack:
        v = stack.pop()
        if v not in seen:
            seen.add(v)
            stack.extend(parents[v])
    return seen


def _component_of(start, scopes: list[frozenset]) -> set[int]:
    """Variables connected to `start` through factor scopes (the moral graph minus evidence)."""
    reached, frontier = set(start), list(start)
    while frontier:
        v = frontier.pop()
        for scope in scopes:
            if v in scope:
                new = scope - reached
                reached |= new
                frontier.extend(new)
    return reached


def _elimination_order(scopes: dict[int, frozenset], eliminate: set[int], cards):
    """Greedy order: next, the variable whose product factor is smallest (min-weight), ties
    broken by fewest moral edges added (min-fill). Yields (variable, ids of the factors it
    touches); the factor it leaves gets the next id."""
    scopes, eliminate = dict(scopes), set(eliminate)
    next_id = max(scopes) + 1

    def cost(v):
        neighbours = sorted(frozenset().union(*(s for s in scopes.values() if v in s)) - {v})
        fill = sum(1 for a, b in itertools.combinations(neighbours, 2)
                   if not any(a in s and b in s for s in scopes.values()))
        return math.prod(cards[u] for u in neighbours) * cards[v], fill, v

    while eliminate:
        v = min(eliminate, key=cost)
        ids = [i for i, s in scopes.items() if v in s]
        scopes[next_id] = frozenset().union(*(scopes.pop(i) for i in ids)) - {v}
        next_id += 1
        eliminate.discard(v)
        yield v, ids


class InferenceEngine:
    """Exact P(targets | evidence, soft evidence) on `net`; see the module docstring.

    Each kind of query is compiled on first use and cached, so reuse one engine per network.

    Args:
        net: The network to query.
        joint_limit: The largest joint (entries) the joint path builds; a larger network
            is answered by variable elimination.
        tabulate_rows: The evidence configurations up to which an elimination kind is
            tabulated.
    """

    def __init__(self, net: BayesNet, joint_limit: int = JOINT_LIMIT,
                 tabulate_rows: int = TABULATE_ROWS):
        self.net = net
        self._tabulate_rows = tabulate_rows
        self._position = {v.name: i for i, v in enumerate(net.variables)}
        self._positive = all(bool((cpt > 0).all()) for cpt in net.cpts)
        size = math.prod(int(c) for c in net.cardinalities)
        self._joint = _joint_table(net) if size <= joint_limit else None
        self._kinds: dict[tuple, _Kind] = {}

    @property
    def uses_joint(self) -> bool:
        """Whether queries go by the joint path (else by elimination)."""
        return self._joint is not None

    def variable(self, name: str) -> Variable:
        """The network's variable of that name.

        Args:
            name: The variable's name.

        Returns:
            The Variable.

        Raises:
            BaltazarError: No variable has that name.
        """
        return self.net.variables[self._index(name)]

    def _index(self, name: str) -> int:
        i = self._position.get(name)
        return self.net.index(name) if i is None else i   # net.index raises, naming variables

    # ----------------------------------------------------------------- queries
    def query(self, targets: Sequence[str], evidence: Mapping[str, str] | None = None,
              soft_evidence: Mapping[str, Mapping[str, float] | Sequence[float]] | None = None
              ) -> Distribution:
        """P(targets | evidence) with soft evidence multiplied in as likelihood vectors.

        Args:
            targets: The target variables' names (a single name is one target); several
                give their joint distribution.
            evidence: Hard evidence, variable name -> state name; None for none.
            soft_evidence: Variable name -> its likelihood per state: a sequence (one
                number per state, in state order) or a mapping state -> likelihood (a
                state left out has likelihood 0); None for none.

        Returns:
            The Distribution over the targets.

        Raises:
            BaltazarError: An unknown variable or state; a variable given twice, as both
                target and evidence, or with both hard and soft evidence; soft evidence that
                is not finite, non-negative and non-zero, one number per state; evidence of
                probability zero in the network.
        """
        targets = (targets,) if isinstance(targets, str) else tuple(targets)
        evidence = evidence or _NO_EVIDENCE
        soft_evidence = soft_evidence or _NO_EVIDENCE
        kind = self._kind(targets, tuple(evidence), tuple(soft_evidence))
        codes = kind.encode(evidence)
        if soft_evidence:
            probabilities, p_evidence = kind.posterior(codes, kind.likelihoods(soft_evidence))
        else:
            probabilities, p_evidence = kind.posterior(codes)
        if not p_evidence > 0:
            soft = f" and soft evidence {dict(soft_evidence)}" if soft_evidence else ""
            raise BaltazarError(f"the evidence {dict(evidence)}{soft} has probability zero in "
                                "the network: nothing can be inferred from it")
        return Distribution(kind.targets, probabilities)

    def query_batch(self, targets: Sequence[str], evidence_names: Sequence[str],
                    evidence_codes: np.ndarray) -> np.ndarray:
        """P(targets | row r of evidence state codes) for all rows at once: (M, *target cards).

        Args:
            targets: The target variables' names (a single name is one target).
            evidence_names: The evidence variables' names, one per column of
                `evidence_codes`.
            evidence_codes: An (M, len(evidence_names)) integer array of state codes, one
                row per query.

        Returns:
            A float array of shape (M, *target cardinalities): row r is the distribution
            of the targets given row r of the evidence.

        Raises:
            BaltazarError: An unknown variable; codes of the wrong shape or type, or
                outside a variable's states; a row whose evidence has probability zero.
        """
        targets = (targets,) if isinstance(targets, str) else tuple(targets)
        kind = self._kind(targets, tuple(evidence_names), ())
        codes = np.asarray(evidence_codes)
        if codes.ndim != 2 or codes.shape[1] != len(kind.hard) or \
                not (codes.size == 0 or np.issubdtype(codes.dtype, np.integer)):
            raise BaltazarError(f"evidence codes must be an integer array of shape (M, "
                                f"{len(kind.hard)}) for {list(evidence_names)}; got "
                                f"{codes.dtype} {codes.shape}")
        outside = (codes < 0) | (codes >= kind.hard_cards)
        if outside.any():
            row, col = np.argwhere(outside)[0]
            v = kind.hard[col]
            raise BaltazarError(f"evidence codes row {row}: code {codes[row, col]} for "
                                f"{v.name!r} is outside 0..{v.cardinality - 1} "
                                f"(its states are {list(v.states)})")
        if not kind.hard:
            probabilities, _ = kind.posterior(())
            return np.broadcast_to(probabilities, (len(codes), *probabilities.shape)).copy()
        probabilities, p_evidence = kind.posterior(tuple(codes.T))
        impossible = np.flatnonzero(~(p_evidence > 0))
        if impossible.size:
            row = int(impossible[0])
            states = {v.name: v.states[c] for v, c in zip(kind.hard, codes[row])}
            raise BaltazarError(f"evidence codes row {row}: the evidence {states} has "
                                "probability zero in the network: nothing can be inferred from it")
        return probabilities

    def probability_of_evidence(self, evidence: Mapping[str, str]) -> float:
        """P(evidence): the marginal likelihood of an observation (1 for no evidence).

        Args:
            evidence: Variable name -> state name.

        Returns:
            The probability, a float.

        Raises:
            BaltazarError: An unknown variable or state.
        """
        evidence = evidence or _NO_EVIDENCE
        kind = self._kind((), tuple(evidence), ())
        return float(kind.posterior(kind.encode(evidence))[1])

    # ----------------------------------------------------------------- compilation
    def _kind(self, targets: tuple, hard: tuple, soft: tuple) -> _Kind:
        key = (targets, hard, soft)
        kind = self._kinds.get(key)
        if kind is None:
            kind = self._kinds[key] = self._compile(targets, hard, soft)
        return kind

    def _compile(self, targets, hard, soft) -> _Kind:
        t, e, s = ([self._index(n) for n in names] for names in (targets, hard, soft))
        for what, names in (("target", targets), ("evidence", hard)):
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise BaltazarError(f"{what} variable(s) {repeated} given more than once")
        both = [n for n in targets if n in hard]
        if both:
            raise BaltazarError(f"{both} cannot be both target and evidence: "
                                "drop them from the evidence")
        both = [n for n in soft if n in hard]
        if both:
            raise BaltazarError(f"{both} cannot have both hard and soft evidence: give one")
        variables = self.net.variables
        args = tuple(tuple(variables[i] for i in idx) for idx in (t, e, s))
        if self._joint is not None:
            return self._compile_joint(t, e, s, args)
        kind = self._compile_elimination(t, e, s, args)
        grid = [v.cardinality for v in kind.hard]
        if soft or math.prod(grid) > self._tabulate_rows:
            return kind
        every_configuration = tuple(axis.ravel() for axis in np.indices(grid))
        table = kind.joint(every_configuration).reshape(
            grid + [v.cardinality for v in kind.targets])
        return _TableKind(*args, _read_only(table), ())

    def _compile_joint(self, t, e, s, args) -> _TableKind:
        soft_only = [v for v in s if v not in t]
        axes = e + t + soft_only
        kept = sorted(axes)
        others = tuple(v for v in range(self._joint.ndim) if v not in set(axes))
        table = self._joint.sum(axis=others).transpose([kept.index(v) for v in axes])
        soft_axes = [(t + soft_only).index(v) for v in s]
        return _TableKind(*args, _read_only(table), soft_axes)

    def _compile_elimination(self, t, e, s, args) -> _EliminationKind:
        net, cards = self.net, [int(c) for c in self.net.cardinalities]
        evidence = set(e)
        families = sorted(_ancestral_set(net.parents, t + e + s))   # the rest is barren
        free = {i: frozenset((*net.parents[i], i)) - evidence for i in families}
        if t and self._positive:
            # Evidence has probability > 0 anywhere, so what it separates from the targets
            # only scales P(targets, e): drop it.
            relevant = _component_of(t, list(free.values()))
            families = [i for i in families if free[i] & relevant]
            s_used = [k for k, v in enumerate(s) if v in relevant]
        else:
            s_used = list(range(len(s)))

        # Factor ids: 0 is the unit (over evidence rows), then CPTs, then soft likelihoods.
        labels = {0: (_BATCH,) if e else ()}
        inputs = []
        for i in families:
            scope = (*net.parents[i], i)
            ev_axes = [a for a, v in enumerate(scope) if v in evidence]
            table = np.moveaxis(net.cpts[i], ev_axes, list(range(len(ev_axes))))
            inputs.append((table, [e.index(scope[a]) for a in ev_axes]))
            rest = tuple(v for v in scope if v not in evidence)
            labels[len(labels)] = ((_BATCH,) if ev_axes else ()) + rest
        for k in s_used:
            labels[len(labels)] = (s[k],)

        def size(scope):
            return math.prod(cards[u] for u in scope if u != _BATCH)

        steps, next_id = [], len(labels)
        largest = max(size(t), *map(size, labels.values()))
        scopes = {i: frozenset(ls) - {_BATCH} for i, ls in labels.items()}
        for v, ids in _elimination_order(scopes, set().union(*scopes.values()) - set(t), cards):
            operand_labels = [labels.pop(i) for i in ids]
            union = set().union(*operand_labels) - {v}
            largest = max(largest, size(union | {v}))
            output = tuple(sorted(union - {_BATCH}))
            labels[next_id] = ((_BATCH,) if _BATCH in union else ()) + output
            steps.append(_einsum_step(ids, operand_labels, labels[next_id]))
            next_id += 1
        remaining = sorted(labels)
        steps.append(_einsum_step(remaining, [labels[i] for i in remaining],
                                  ((_BATCH,) if e else ()) + tuple(t)))
        return _EliminationKind(*args, inputs, s_used, steps, largest)
