"""A learned affordance model: structure posterior, chosen structure, CPDs; and its JSON file.

The file holds everything needed to answer queries and to audit the learning: the
variables (states, roles), the discretizer that made the states (when there is one), the
sampled structures with their posterior weights, the edge probabilities, the chosen
structure and its Dirichlet counts. JSON only (no pickle); BIF and XMLBIF through pgmpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from baltazar_drake.affordances.bdeu import BDeuScorer, mask_members
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.structure import (
    EXACT_MAX_FREE, Constraints, StructurePosterior, exact_posterior, graph_edges,
    graph_from_edges, mcmc_posterior)
from baltazar_drake.affordances.variables import Dataset, Variable, parse_pairs
from baltazar_drake.errors import BaltazarError
from baltazar_drake.jsonfile import read_versioned, write_json

FORMAT = "baltazar-affordance-model"
VERSION = 1
STORED_STRUCTURES = 200          # the most probable sampled structures kept in the file


@dataclass
class LearnSettings:
    method: str = "auto"         # auto | mcmc | exact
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

    def resolved_method(self, constraints: Constraints) -> str:
        if self.method not in ("auto", "mcmc", "exact"):
            raise BaltazarError(f"unknown method {self.method!r}: use auto, mcmc or exact")
        if self.method != "auto":
            return self.method
        free = constraints.n - len(constraints.roots)
        return "exact" if free <= EXACT_MAX_FREE - 1 else "mcmc"


@dataclass
class AffordanceModel:
    network: BayesNet
    posterior: StructurePosterior
    settings: LearnSettings
    discretizer: dict | None = None
    provenance: dict = field(default_factory=dict)

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.network.variables

    @property
    def names(self) -> list[str]:
        return self.network.names

    def edge_list(self) -> list[dict]:
        """Every edge with posterior probability > 0, most probable first."""
        p = self.posterior.edge_probabilities
        out = [{"from": self.names[i], "to": self.names[j], "probability": float(p[i, j])}
               for i, j in zip(*np.nonzero(p > 0))]
        return sorted(out, key=lambda e: (-e["probability"], e["from"], e["to"]))

    def structure_edges(self) -> list[list[str]]:
        return [[a, b] for a, b in self.network.edges]

    def edge_probability(self, a: str, b: str) -> float:
        return float(self.posterior.edge_probabilities[self.network.index(a),
                                                       self.network.index(b)])

    def variable_edge_probability(self, name: str) -> float:
        """The largest posterior probability of any edge into or out of a variable."""
        i = self.network.index(name)
        p = self.posterior.edge_probabilities
        return float(max(p[i, :].max(), p[:, i].max()))

    def top_structures(self, k: int = 3) -> list[dict]:
        return [{"edges": [[self.names[i], self.names[j]] for i, j in graph_edges(g)],
                 "posterior": float(w), "log_marginal_likelihood": float(s)}
                for g, w, s in zip(self.posterior.graphs[:k], self.posterior.weights[:k],
                                   self.posterior.log_scores[:k])]

    # ----------------------------------------------------------------- file
    def to_json(self) -> dict:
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
        write_json(path, self.to_json())

    @staticmethod
    def load(path: str | Path) -> "AffordanceModel":
        d = read_versioned(path, FORMAT, VERSION, "baltazar affordance model")
        try:
            return AffordanceModel._from_json(d)
        except (KeyError, TypeError, ValueError) as e:
            raise BaltazarError(f"{path}: malformed model file ({type(e).__name__}: {e})") \
                from None

    @staticmethod
    def _from_json(d: dict) -> "AffordanceModel":
        variables = tuple(Variable.from_json(v) for v in d["variables"])
        names = [v.name for v in variables]
        idx = {n: i for i, n in enumerate(names)}
        parents = tuple(tuple(idx[p] for p in d["cpds"][n]["parents"]) for n in names)
        counts = [d["cpds"][n]["counts"] for n in names]
        if all(c is not None for c in counts):
            net = BayesNet._from_counts(variables, parents,
                                        tuple(np.array(c, dtype=float) for c in counts),
                                        float(d["ess"]))
        else:
            net = BayesNet(variables, parents,
                           tuple(np.array(d["cpds"][n]["probabilities"]) for n in names),
                           None, float(d["ess"]))
        sp = d["structure_posterior"]
        n = len(names)
        to_graph = lambda edges: graph_from_edges(n, [(idx[a], idx[b]) for a, b in edges])
        edge_p = np.zeros((n, n))
        for e in sp["edge_probabilities"]:
            edge_p[idx[e["from"]], idx[e["to"]]] = e["probability"]
        posterior = StructurePosterior(
            sp["method"], [to_graph(s["edges"]) for s in sp["structures"]],
            np.array([s["posterior"] for s in sp["structures"]]),
            np.array([s["log_marginal_likelihood"] for s in sp["structures"]]),
            edge_p, to_graph(sp["map_structure"]), sp["diagnostics"])
        s = dict(d["settings"])
        s["roots"] = tuple(s["roots"]) if s.get("roots") else None
        s["forbidden"] = tuple(tuple(e) for e in s.get("forbidden", ()))
        s["required"] = tuple(tuple(e) for e in s.get("required", ()))
        return AffordanceModel(net, posterior, LearnSettings(**s), d.get("discretizer"),
                               d.get("provenance", {}))

    def export(self, path: str | Path) -> None:
        """BIF (`.bif`) or XMLBIF (`.xml`, `.xmlbif`), written by pgmpy."""
        from pgmpy.readwrite import BIFWriter, XMLBIFWriter
        path = Path(path)
        suffix = path.suffix.lower()
        model = self.network.to_pgmpy()
        if suffix == ".bif":
            BIFWriter(model).write(str(path))
        elif suffix in (".xml", ".xmlbif"):
            XMLBIFWriter(model).write(str(path))
        else:
            raise BaltazarError(f"{path}: export format by suffix: .bif or .xmlbif")


def learn(data: Dataset, settings: LearnSettings | None = None,
          discretizer: dict | None = None) -> AffordanceModel:
    """Structure posterior (exact where cheap, else MCMC), the chosen structure, its CPDs."""
    settings = settings or LearnSettings()
    constraints = Constraints.for_data(data, settings.roots, settings.forbidden,
                                       settings.required, settings.max_indegree)
    settings = replace(settings, roots=tuple(data.names[i] for i in sorted(constraints.roots)))
    scorer = BDeuScorer(data, settings.ess)
    method = settings.resolved_method(constraints)
    if method == "exact":
        posterior = exact_posterior(data, constraints, settings.ess, settings.samples,
                                    settings.seed, scorer)
    else:
        posterior = mcmc_posterior(data, constraints, settings.samples, settings.burn_in,
                                   settings.chains, 1, settings.ess, settings.seed, scorer)
    graph = posterior.chosen(settings.choose, constraints)
    network = BayesNet.fit(data, [mask_members(m) for m in graph], settings.ess)
    provenance = {"source": data.source, "rows": data.n_rows}
    return AffordanceModel(network, posterior, settings, discretizer, provenance)


def parse_edges(text: str | None) -> tuple[tuple[str, str], ...]:
    """`"A->B,C->D"` -> `(("A","B"), ("C","D"))`."""
    return tuple(parse_pairs(text, "->", "edge", "FROM->TO"))
