"""A learned affordance model: structure posterior, chosen structure, CPDs; and its JSON file.

The file holds everything needed to answer queries and to audit the learning: the
variables (states, roles), the discretizer that made the states (when there is one), the
sampled structures with their posterior weights, the edge probabilities, the chosen
structure and its Dirichlet counts. JSON only (no pickle); BIF and XMLBIF through pgmpy.
Loading checks every field, so a file edited into nonsense fails with one message.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members
from baltazar_drake.affordances.em import structural_em
from baltazar_drake.affordances.network import (
    CPD_SUM_TOLERANCE, BayesNet, check_acyclic, check_cpd, check_ess, check_integer, cpd_entry,
    is_finite_number)
from baltazar_drake.affordances.structure import (
    EXACT_MAX_FREE, Constraints, StructurePosterior, exact_posterior, graph_edges,
    graph_from_edges, mcmc_posterior)
from baltazar_drake.affordances.samplers import DEFAULT_CANDIDATES
from baltazar_drake.affordances.variables import Dataset, Variable, parse_pairs
from baltazar_drake.errors import BaltazarError, repeated
from baltazar_drake.jsonfile import read_versioned, write_json

FORMAT = "baltazar-affordance-model"
VERSION = 1
METHODS = ("auto", "mcmc", "order", "exact")
PARTITION_MAX_FREE = 8           # auto: partition MCMC up to this many non-roots, then order
STORED_STRUCTURES = 200          # the most probable sampled structures kept in the file


@dataclass
class LearnSettings:
    """How `learn` learns: the structure search, the BDeu prior, and structural constraints.

    The defaults are `baltazar learn`'s.

    Attributes:
        method: "auto" (the exact posterior where enumeration is cheap: few variables that
            are not roots; else "mcmc" up to PARTITION_MAX_FREE of them, "order" beyond,
            where partition chains mix too slowly), "mcmc" (partition MCMC: the uniform prior over
            DAGs, as "exact"), "order" (order MCMC: faster mixing on large networks, under
            the order-modular prior) or "exact".
        samples: MCMC samples kept per chain, or with "exact" the structures drawn from
            the exact posterior.
        burn_in: MCMC steps discarded at the start of each chain.
        chains: MCMC chains, each from the partition of the required edges, pooled.
        ess: The BDeu equivalent sample size (the Dirichlet prior's weight), for the score
            and the CPDs.
        seed: The random seed of the sampling.
        choose: The chosen structure: "map" (the MAP structure), or "average"
            (model averaging: edges with P >= 0.5, added by decreasing probability while
            the graph stays acyclic).
        roots: The interventional variables (no parents). None: the data set's variables
            whose role is interventional; `learn` stores the roots it used.
        forbidden: (FROM, TO) edges the structure may not have.
        required: (FROM, TO) edges the structure must have.
        max_indegree: The most parents of a variable; None for no bound.
        seconds: MCMC: a wall-time budget for the sampling instead of `samples`.
        candidates: MCMC: the most candidate parents per variable (the others cannot be
            its parents; all of them on networks this small).
    """

    method: str = "auto"         # auto | mcmc | order | exact
    samples: int = 5000
    burn_in: int = 500
    chains: int = 2
    ess: float = 1.0
    seed: int = 0
    choose: str = "map"          # map | average
    roots: tuple[str, ...] | None = None
    forbidden: tuple[tuple[str, str], ...] = ()
    required: tuple[tuple[str, str], ...] = ()
    max_indegree: int | None = None
    seconds: float | None = None
    candidates: int = DEFAULT_CANDIDATES

    def resolved_method(self, constraints: Constraints) -> str:
        """The method `learn` uses: `method`, with "auto" resolved.

        Args:
            constraints: The structural constraints of the data (its roots).

        Returns:
            "exact", "mcmc" or "order".

        Raises:
            BaltazarError: An unknown method.
        """
        if self.method not in METHODS:
            raise BaltazarError(f"unknown method {self.method!r}: use auto, mcmc, order or "
                                "exact")
        if self.method != "auto":
            return self.method
        free = constraints.n - len(constraints.roots)
        if free <= EXACT_MAX_FREE - 1:
            return "exact"
        return "mcmc" if free <= PARTITION_MAX_FREE else "order"


@dataclass
class AffordanceModel:
    """A learned affordance model: the chosen network, its structure posterior, and how it
    was learned. Made by `learn`, or read by `load`.

    Attributes:
        network: The chosen structure with its CPDs (and their Dirichlet counts).
        posterior: The posterior over structures: sampled structures with their weights,
            edge probabilities, the MAP structure and the sampler's diagnostics.
        settings: The LearnSettings it was learned with (roots resolved).
        discretizer: The JSON (dict) of the Discretizer that made the states, or None.
        provenance: Where the trials came from (their source and number of rows).
    """

    network: BayesNet
    posterior: StructurePosterior
    settings: LearnSettings
    discretizer: dict | None = None
    provenance: dict = field(default_factory=dict)

    @property
    def variables(self) -> tuple[Variable, ...]:
        """The network's variables."""
        return self.network.variables

    @property
    def names(self) -> list[str]:
        """The network's variable names."""
        return self.network.names

    def edge_list(self) -> list[dict]:
        """Every edge with posterior probability > 0, most probable first."""
        p = self.posterior.edge_probabilities
        out = [{"from": self.names[i], "to": self.names[j], "probability": float(p[i, j])}
               for i, j in zip(*np.nonzero(p > 0))]
        return sorted(out, key=lambda e: (-e["probability"], e["from"], e["to"]))

    def structure_edges(self) -> list[list[str]]:
        """The chosen structure's edges as [FROM, TO] name pairs."""
        return [[a, b] for a, b in self.network.edges]

    def edge_probability(self, a: str, b: str) -> float:
        """The posterior probability of the edge a -> b.

        Args:
            a: The parent's name.
            b: The child's name.

        Returns:
            P(a -> b | data), a float in [0, 1].

        Raises:
            BaltazarError: An unknown variable.
        """
        return float(self.posterior.edge_probabilities[self.network.index(a),
                                                       self.network.index(b)])

    def variable_edge_probability(self, name: str) -> float:
        """The largest posterior probability of any edge into or out of a variable.

        Args:
            name: The variable's name.

        Returns:
            The probability, a float in [0, 1].

        Raises:
            BaltazarError: An unknown variable.
        """
        i = self.network.index(name)
        p = self.posterior.edge_probabilities
        return float(max(p[i, :].max(), p[:, i].max()))

    def top_structures(self, k: int = 3) -> list[dict]:
        """The most probable sampled structures.

        Args:
            k: How many, at most.

        Returns:
            A list, most probable first, of dicts: "edges" ([FROM, TO] pairs),
            "posterior" (its weight) and "log_marginal_likelihood".
        """
        return [{"edges": [[self.names[i], self.names[j]] for i, j in graph_edges(g)],
                 "posterior": float(w), "log_marginal_likelihood": float(s)}
                for g, w, s in zip(self.posterior.graphs[:k], self.posterior.weights[:k],
                                   self.posterior.log_scores[:k])]

    # ----------------------------------------------------------------- file
    def to_json(self) -> dict:
        """The model file's content: variables, settings, structure posterior, chosen
        structure, CPDs with their counts, discretizer and provenance."""
        net = self.network
        return {
            "format": FORMAT, "version": VERSION,
            "variables": [v.to_json() for v in net.variables],
            "settings": {**self.settings.__dict__,
                         "roots": list(self.settings.roots) if self.settings.roots else None,
                         "forbidden": [list(e) for e in self.settings.forbidden],
                         "required": [list(e) for e in self.settings.required]},
            "structure_posterior": {
                "method": self.posterior.method,
                "structures": self.top_structures(STORED_STRUCTURES),
                "edge_probabilities": self.edge_list(),
                "map_structure": [[self.names[i], self.names[j]]
                                  for i, j in graph_edges(self.posterior.map_graph)],
                "diagnostics": self.posterior.diagnostics,
            },
            "structure": self.structure_edges(),
            "ess": net.ess,
            "cpds": {v.name: {"parents": [net.variables[p].name for p in net.parents[i]],
                              "counts": net.counts[i].tolist() if net.counts else None,
                              "probabilities": net.cpts[i].tolist()}
                     for i, v in enumerate(net.variables)},
            "discretizer": self.discretizer,
            "provenance": self.provenance,
        }

    def save(self, path: str | Path) -> None:
        """Writes the model file (JSON, `to_json`), whole or not at all.

        Args:
            path: The JSON file to write.
        """
        write_json(path, self.to_json())

    @staticmethod
    def load(path: str | Path) -> "AffordanceModel":
        """The model in a file that `save` wrote.

        Args:
            path: The model file (JSON).

        Returns:
            The AffordanceModel.

        Raises:
            BaltazarError: The file is missing, not JSON, of another format or version, or
                edited into nonsense; the message names the file and what is wrong.
        """
        d = read_versioned(path, FORMAT, VERSION, "baltazar affordance model")
        try:
            return AffordanceModel._from_json(d)
        except BaltazarError as e:
            raise BaltazarError(f"{path}: {e}") from None
        except (KeyError, TypeError, ValueError, AttributeError, IndexError,
                OverflowError) as e:
            raise BaltazarError(f"{path}: malformed model file ({type(e).__name__}: {e})") \
                from None

    @staticmethod
    def _from_json(d: dict) -> "AffordanceModel":
        """The model `to_json` wrote, every field checked (the file checks below)."""
        variables = tuple(Variable.from_json(v) for v in d["variables"])
        names = [v.name for v in variables]
        idx = {n: i for i, n in enumerate(names)}
        if len(idx) < len(names):
            raise BaltazarError(f"variables: {repeated(names)[0]!r} appears twice")
        net = _network(variables, idx, d["cpds"], d["ess"])
        _same_edges(variables, _dag(variables, idx, d["structure"], "structure"),
                    [(p, i) for i, ps in enumerate(net.parents) for p in ps])
        posterior = _posterior(variables, idx, d["structure_posterior"])
        settings = _settings(idx, d["settings"], net.ess)
        discretizer = d.get("discretizer")
        if discretizer is not None:
            _check_discretizer(discretizer, variables)
        return AffordanceModel(net, posterior, settings, discretizer, d.get("provenance", {}))

    def export(self, path: str | Path) -> None:
        """Writes the network as BIF or XMLBIF, by pgmpy.

        Args:
            path: The file to write; its suffix gives the format: `.bif` for BIF, `.xml`
                or `.xmlbif` for XMLBIF.

        Raises:
            BaltazarError: Another suffix.
        """
        from pgmpy.readwrite import BIFWriter, XMLBIFWriter
        path = Path(path)
        kind = NETWORK_SUFFIXES.get(path.suffix.lower())
        if kind is None:
            raise BaltazarError(f"{path}: export format by suffix: .bif or .xmlbif")
        writer = BIFWriter if kind == "BIF" else XMLBIFWriter
        writer(self.network.to_pgmpy()).write(str(path))


NETWORK_SUFFIXES = {".bif": "BIF", ".xml": "XMLBIF", ".xmlbif": "XMLBIF"}


def read_network(path: str | Path, roots=()) -> BayesNet:
    """A network from a BIF or XMLBIF file (what `AffordanceModel.export` writes, or any
    other tool's), read by pgmpy.

    Args:
        path: The file; its suffix gives the format: `.bif`, or `.xml` / `.xmlbif`.
        roots: Variables that are interventional (they get their catalogue role); the
            others are effects.

    Returns:
        The BayesNet (no counts), variables in the file's order.

    Raises:
        BaltazarError: No such file, another suffix, a file pgmpy cannot read, or a
            network that is not a valid one (each named with the file).
    """
    from baltazar_drake.affordances.variables import catalogue_role
    path = Path(path)
    kind = NETWORK_SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise BaltazarError(f"{path}: a network file is BIF (.bif) or XMLBIF (.xml, "
                            ".xmlbif), by its suffix")
    if not path.is_file():
        raise BaltazarError(f"{path}: no such file")
    import warnings
    from pgmpy.readwrite import BIFReader, XMLBIFReader
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = (BIFReader if kind == "BIF" else XMLBIFReader)(str(path)).get_model()
    except Exception as e:    # pyparsing's and ElementTree's errors: not a readable file
        message = " ".join(str(e).split())[:200]
        raise BaltazarError(f"{path}: not a readable {kind} network ({type(e).__name__}: "
                            f"{message})") from None
    try:
        net = BayesNet.from_pgmpy(model, {r: catalogue_role(r) for r in roots})
    except BaltazarError as e:
        raise BaltazarError(f"{path}: {e}") from None
    unknown = [r for r in roots if r not in net.names]
    if unknown:
        raise BaltazarError(f"{path}: {unknown[0]!r} is not a variable of the network; its "
                            f"variables are {', '.join(net.names)}")
    return net


def declared_states(source: str | Path) -> dict[str, tuple[str, ...]]:
    """The states a source declares for the variables it names (`load_table`'s `states`).

    Args:
        source: "catalogue" (`variables.catalogue_states`: Action's and Height's), or a
            network file (BIF, XMLBIF: every variable's states, e.g. a world's).

    Returns:
        Variable name -> its states, in order.

    Raises:
        BaltazarError: A file that `read_network` cannot read.
    """
    from baltazar_drake.affordances.variables import catalogue_states
    if str(source) == "catalogue":
        return catalogue_states()
    return {v.name: v.states for v in read_network(source).variables}


def learn(data: Dataset, settings: LearnSettings | None = None,
          discretizer: dict | None = None, workers: int = 1) -> AffordanceModel:
    """Structure posterior (exact where cheap, else MCMC), the chosen structure, its CPDs.

    Args:
        data: The discrete trials; the variables' roles give the default roots.
        settings: How to learn; None: the defaults of LearnSettings.
        discretizer: The JSON (dict) of the Discretizer that made the states, kept in the
            model (and its file); None for none.
        workers: Processes for the MCMC chains (the result does not depend on it).

    Returns:
        The AffordanceModel.

    Raises:
        BaltazarError: An unknown method or structure choice; a constraint that names an
            unknown variable or cannot be met (a required edge into a root, or also
            forbidden; required edges that form a cycle or exceed `max_indegree`);
            "exact" with too many variables that are not roots.
    """
    settings = settings or LearnSettings()
    constraints = Constraints.for_data(data, settings.roots, settings.forbidden,
                                       settings.required, settings.max_indegree)
    settings = replace(settings, roots=tuple(data.names[i] for i in sorted(constraints.roots)))
    method = settings.resolved_method(constraints)

    def structure(table: Dataset, scorer: BDeuScorer):
        if method == "exact":
            posterior = exact_posterior(table, constraints, settings.ess, settings.samples,
                                        settings.seed, scorer)
        else:
            posterior = mcmc_posterior(table, constraints, settings.samples, settings.burn_in,
                                       settings.chains, settings.ess, settings.seed, scorer,
                                       workers=workers, seconds=settings.seconds,
                                       max_candidates=settings.candidates,
                                       sampler="order" if method == "order" else "partition")
        return posterior, posterior.chosen(settings.choose, constraints)

    provenance = {"source": data.source, "rows": data.n_rows}
    if data.has_unobserved:
        network, posterior, report = structural_em(data, structure, settings.ess)
        posterior.diagnostics["em"] = report
        return AffordanceModel(network, posterior, settings, discretizer, provenance)
    posterior, graph = structure(data, BDeuScorer(data, settings.ess))
    network = BayesNet.fit(data, [mask_members(m) for m in graph], settings.ess)
    return AffordanceModel(network, posterior, settings, discretizer, provenance)


# --------------------------------------------------------------------------- file checks

def _number(value, what: str, low: float | None = None, high: float | None = None) -> float:
    """A finite number within [low, high] (high allowing rounding of CPD_SUM_TOLERANCE)."""
    if not (is_finite_number(value) and (low is None or value >= low) and
            (high is None or value <= high + CPD_SUM_TOLERANCE)):
        bounds = (f" in [{low:g}, {high:g}]" if high is not None else
                  f" >= {low:g}" if low is not None else "")
        raise BaltazarError(f"{what} must be a finite number{bounds}, not {value!r}")
    return float(value)


def _index(idx: dict, name, what: str, kind: str = "variable") -> int:
    if not isinstance(name, str) or name not in idx:
        raise BaltazarError(f"{what}: unknown {kind} {name!r} (the variables are "
                            f"{', '.join(idx)})")
    return idx[name]


def _edges(idx: dict, edges, what: str) -> list[tuple[int, int]]:
    """`[[FROM, TO], ...]` as index pairs: known variables, no edge twice."""
    out = []
    for e in edges:
        if not isinstance(e, (list, tuple)) or len(e) != 2:
            raise BaltazarError(f"{what}: {e!r} is not an edge [FROM, TO]")
        where = f"{what}: edge {e[0]} -> {e[1]}"
        pair = (_index(idx, e[0], where), _index(idx, e[1], where))
        if pair in out:
            raise BaltazarError(f"{what} lists the edge {e[0]} -> {e[1]} twice")
        out.append(pair)
    return out


def _dag(variables, idx: dict, edges, what: str) -> list[tuple[int, int]]:
    """`_edges`, acyclic."""
    pairs = _edges(idx, edges, what)
    parents = [[i for i, jj in pairs if jj == j] for j in range(len(variables))]
    check_acyclic(variables, parents, what)
    return pairs


def _same_edges(variables, structure, cpd_edges) -> None:
    """The file's `structure` is the graph of its CPD parents."""
    name = lambda e: f"{variables[e[0]].name} -> {variables[e[1]].name}"
    for e in structure:
        if e not in cpd_edges:
            raise BaltazarError(f"structure has the edge {name(e)} but the CPD of "
                                f"{variables[e[1]].name} has no parent {variables[e[0]].name}")
    for e in cpd_edges:
        if e not in structure:
            raise BaltazarError(f"structure lacks the edge {name(e)} of the CPD of "
                                f"{variables[e[1]].name}")


def _network(variables, idx: dict, cpds: dict, ess) -> BayesNet:
    """The CPDs: parents, probabilities, and (all or none) counts that give them."""
    names = [v.name for v in variables]
    for n in cpds:
        _index(idx, n, "cpds")
    missing = [n for n in names if n not in cpds]
    if missing:
        raise BaltazarError(f"cpds: no CPD for {', '.join(missing)}")
    parents = []
    for n in names:
        ps = [_index(idx, p, f"CPD of {n}", "parent") for p in cpds[n]["parents"]]
        if len(set(ps)) < len(ps):
            raise BaltazarError(f"CPD of {n}: parents list {names[repeated(ps)[0]]} twice")
        parents.append(tuple(ps))
    parents = tuple(parents)
    check_acyclic(variables, parents, "the graph of the CPD parents")
    ess = check_ess(ess)
    probabilities = tuple(check_cpd(variables, i, ps, cpds[n]["probabilities"])
                          for i, (n, ps) in enumerate(zip(names, parents)))
    counts = [cpds[n]["counts"] for n in names]
    if all(c is None for c in counts):
        return BayesNet(variables, parents, probabilities, None, ess)
    if any(c is None for c in counts):
        raise BaltazarError(f"CPD of {names[counts.index(None)]} has no counts but others "
                            "have: counts are given for every CPD or for none")
    net = BayesNet._from_counts(variables, parents, tuple(counts), ess)
    totals = [float(c.sum()) for c in net.counts]
    for n, t in zip(names, totals):
        if abs(t - totals[0]) > CPD_SUM_TOLERANCE * max(1.0, totals[0]):
            raise BaltazarError(f"CPD of {n}: counts sum to {t:g} trials, those of "
                                f"{names[0]} to {totals[0]:g} (every CPD counts the same "
                                "trials)")
    for i, (given, made) in enumerate(zip(probabilities, net.cpts)):
        off = np.argwhere(np.abs(given - made) > CPD_SUM_TOLERANCE)
        if len(off):
            k = tuple(int(c) for c in off[0])
            raise BaltazarError(f"CPD of {names[i]}: probability {given[k]:.6g} of "
                                f"{cpd_entry(variables, i, parents[i], k)} is not the "
                                f"{made[k]:.6g} its counts (and ess {ess:g}) give")
    return net


def _posterior(variables, idx: dict, sp: dict) -> StructurePosterior:
    """Sampled structures (DAGs, weights >= 0 summing to <= 1), edge probabilities, MAP."""
    graph = lambda edges, what: graph_from_edges(len(variables),
                                                 _dag(variables, idx, edges, what))
    stored = [(f"sampled structure {k}", s) for k, s in enumerate(sp["structures"], 1)]
    weights = [_number(s["posterior"], f"{what}: posterior", 0) for what, s in stored]
    if sum(weights) > 1 + CPD_SUM_TOLERANCE:
        raise BaltazarError(f"the posteriors of the sampled structures sum to "
                            f"{sum(weights):.6g}, more than 1")
    return StructurePosterior(
        sp["method"], [graph(s["edges"], what) for what, s in stored], np.array(weights),
        np.array([_number(s["log_marginal_likelihood"], f"{what}: log_marginal_likelihood")
                  for what, s in stored]),
        _edge_probabilities(idx, sp["edge_probabilities"]),
        graph(sp["map_structure"], "map_structure"), sp["diagnostics"])


def _edge_probabilities(idx: dict, entries) -> np.ndarray:
    p = np.zeros((len(idx), len(idx)))
    seen = []
    for e in entries:
        what = f"edge_probabilities: edge {e['from']} -> {e['to']}"
        i, j = _index(idx, e["from"], what), _index(idx, e["to"], what)
        if i == j or (i, j) in seen:
            raise BaltazarError(f"{what}: " + ("an edge from a variable to itself" if i == j
                                               else "listed twice"))
        seen.append((i, j))
        p[i, j] = _number(e["probability"], f"{what}: probability", 0, 1)
    return p


def _settings(idx: dict, s: dict, ess: float) -> LearnSettings:
    """The learning settings, with the checks `learn` applies to them."""
    known = {f.name for f in fields(LearnSettings)}
    unknown = [k for k in s if k not in known]
    if unknown:
        raise BaltazarError(f"settings: unknown field {unknown[0]!r}")
    s = dict(s)
    if "ess" in s and check_ess(s["ess"], "settings: ess") != ess:
        raise BaltazarError(f"settings: ess {s['ess']!r} is not the ess {ess:g} of the CPDs")
    for key, low in (("samples", 1), ("burn_in", 0), ("chains", 1), ("seed", 0),
                     ("candidates", 1)):
        if key in s:
            check_integer(s[key], f"settings: {key}", low)
    if s.get("seconds") is not None:
        _number(s["seconds"], "settings: seconds", 0.0)
    if s.get("max_indegree") is not None:
        check_integer(s["max_indegree"], "settings: max_indegree", 0)
    for key, allowed in (("method", METHODS), ("choose", ("map", "average"))):
        if key in s and s[key] not in allowed:
            raise BaltazarError(f"settings: {key} must be one of {', '.join(allowed)}, not "
                                f"{s[key]!r}")
    s["roots"] = tuple(s["roots"]) if s.get("roots") else None
    for r in s["roots"] or ():
        _index(idx, r, "settings: roots")
    for key in ("forbidden", "required"):
        s[key] = tuple(tuple(e) for e in s.get(key, ()))
        _edges(idx, s[key], f"settings: {key}")
    return LearnSettings(**s)


def _check_discretizer(content, variables) -> None:
    """The discretizer the file carries parses, and names the model's states."""
    from baltazar_drake.affordances.discretize import Discretizer
    disc = Discretizer.from_json(content, "discretizer")
    for v in variables:
        g = disc.group(v.name)
        if g is not None and g.variable.states != v.states:
            raise BaltazarError(f"discretizer: {v.name} has states {list(g.variable.states)}, "
                                f"the model's {v.name} {list(v.states)}")


def parse_edges(text: str | None) -> tuple[tuple[str, str], ...]:
    """`"A->B,C->D"` -> `(("A","B"), ("C","D"))`."""
    return tuple(parse_pairs(text, "->", "edge", "FROM->TO"))
