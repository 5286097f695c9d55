import itertools

import numpy as np
import pytest
from scipy.special import logsumexp

from baltazar_drake.affordances.bdeu import BDeuScorer
from baltazar_drake.affordances.structure import (
    Constraints, exact_posterior, graph_edges, greedy_search, is_acyclic, mcmc_posterior, shd,
    structural_hamming_distance)
from baltazar_drake.affordances.synthetic import playground_network, playground_trials
from baltazar_drake.affordances.variables import Dataset, Role, Variable
from baltazar_drake.errors import BaltazarError


def small_problem(n_rows=150, seed=3):
    """Two roots and three effects with real dependencies: R0 -> E2 -> E3, R1 -> E4."""
    rng = np.random.default_rng(seed)
    r0, r1 = rng.integers(0, 3, n_rows), rng.integers(0, 2, n_rows)
    e2 = np.where(rng.random(n_rows) < 0.75, r0 % 2, rng.integers(0, 2, n_rows))
    e3 = np.where(rng.random(n_rows) < 0.7, e2, rng.integers(0, 2, n_rows))
    e4 = np.where(rng.random(n_rows) < 0.6, r1, rng.integers(0, 2, n_rows))
    roles = [Role.ACTION, Role.FEATURE, Role.EFFECT, Role.EFFECT, Role.EFFECT]
    cards = [3, 2, 2, 2, 2]
    variables = tuple(Variable(f"V{i}", tuple(f"s{k}" for k in range(c)), r)
                      for i, (c, r) in enumerate(zip(cards, roles)))
    return Dataset(variables, np.column_stack([r0, r1, e2, e3, e4]))


def brute_force(data, constraints):
    """Edge marginals and log evidence by enumerating every admissible structure."""
    n = constraints.n
    scorer = BDeuScorer(data)
    options = [[m for m in range(1 << n) if (m & ~constraints.allowed[j]) == 0]
               for j in range(n)]
    graphs, scores = [], []
    for g in itertools.product(*options):
        if constraints.admits(g):
            graphs.append(g)
            scores.append(scorer.structure(g))
    scores = np.array(scores)
    log_z = logsumexp(scores)
    p = np.exp(scores - log_z)
    edges = np.zeros((n, n))
    for g, w in zip(graphs, p):
        for i, j in graph_edges(g):
            edges[i, j] += w
    return edges, log_z, graphs[int(np.argmax(scores))]


def test_exact_posterior_equals_brute_force_enumeration():
    data = small_problem()
    c = Constraints.for_data(data)
    edges, log_z, best = brute_force(data, c)
    post = exact_posterior(data, c)
    np.testing.assert_allclose(post.edge_probabilities, edges, atol=1e-10)
    assert post.diagnostics["log_evidence"] == pytest.approx(log_z, abs=1e-9)
    assert post.map_graph == best
    assert post.weights.sum() <= 1 + 1e-9 and post.weights[0] > 0


def test_exact_posterior_with_forbidden_required_and_indegree():
    data = small_problem()
    c = Constraints(5, frozenset({0, 1}), forbidden=frozenset({(0, 2)}),
                    required=frozenset({(1, 3)}), max_indegree=2)
    edges, log_z, best = brute_force(data, c)
    post = exact_posterior(data, c)
    np.testing.assert_allclose(post.edge_probabilities, edges, atol=1e-10)
    assert post.edge_probabilities[0, 2] == 0 and post.edge_probabilities[1, 3] == \
        pytest.approx(1)


def test_mcmc_edge_probabilities_match_the_exact_posterior():
    """Tolerance 0.05 on every edge for 2 x 30000 samples of a 5-variable problem."""
    data = small_problem()
    c = Constraints.for_data(data)
    exact = exact_posterior(data, c)
    mcmc = mcmc_posterior(data, c, samples=30000, burn_in=1000, chains=2, seed=11)
    assert np.abs(mcmc.edge_probabilities - exact.edge_probabilities).max() < 0.05
    assert mcmc.diagnostics["max_edge_disagreement_between_chains"] < 0.1


def roots_and_effects(n_roots, n_effects, n_rows, seed, dependence):
    """Binary roots R and a chain of binary effects, each a noisy copy of the one before it
    (the first copies root 0)."""
    rng = np.random.default_rng(seed)
    columns = [rng.integers(0, 2, n_rows) for _ in range(n_roots)]
    parent = columns[0]
    for _ in range(n_effects):
        parent = np.where(rng.random(n_rows) < dependence, parent, rng.integers(0, 2, n_rows))
        columns.append(parent)
    roles = [Role.ACTION] * n_roots + [Role.EFFECT] * n_effects
    return Dataset(tuple(Variable(f"V{i}", ("s0", "s1"), r) for i, r in enumerate(roles)),
                   np.column_stack(columns))


@pytest.mark.parametrize("n_roots, n_effects, n_rows, seed, dependence", [
    (4, 1, 60, 0, 0.3),     # 5 structures: the empty one has 4 moves, each 1-parent one 1
    (3, 2, 40, 1, 0.4),     # 24 structures with 2 to 8 moves, reversals among them
])
def test_mcmc_posterior_is_exact_where_neighbourhood_sizes_vary(n_roots, n_effects, n_rows,
                                                                 seed, dependence):
    """With max in-degree 1 a structure's number of single-edge moves varies fourfold (a
    single-edge sampler without its Hastings factor was off by 0.26 and 0.16 here); the
    partition sampler, whose moves have Hastings ratios of their own, is within 0.05."""
    from baltazar_drake.affordances.structure import _Neighbourhood
    data = roots_and_effects(n_roots, n_effects, n_rows, seed, dependence)
    c = Constraints(data.codes.shape[1], frozenset(range(n_roots)), max_indegree=1)
    exact = exact_posterior(data, c)
    sizes = [_Neighbourhood(c).info(g)[0] for g in exact.graphs]
    assert max(sizes) >= 4 * min(sizes)
    mcmc = mcmc_posterior(data, c, samples=20000, burn_in=500, chains=2, seed=3)
    error = np.abs(mcmc.edge_probabilities - exact.edge_probabilities).max()
    assert error < 0.05, f"an edge probability is {error:.3f} off the exact posterior"
    assert all(c.admits(g) for g in mcmc.graphs)        # no move breaks the in-degree bound
    visits = mcmc.weights * 2 * 1000                    # 2 chains draw 1000 DAGs each
    np.testing.assert_allclose(visits, np.round(visits), atol=1e-6)


def test_four_chains_on_the_real_trials_give_the_exact_posterior(real_trials):
    """The issue's check: 4 chains x 20000 samples, every edge within 0.05 of exact, and
    the diagnostics say the chains have converged."""
    c = Constraints.for_data(real_trials)
    exact = exact_posterior(real_trials, c)
    mcmc = mcmc_posterior(real_trials, c, samples=20000, burn_in=1000, chains=4, seed=0)
    assert np.abs(mcmc.edge_probabilities - exact.edge_probabilities).max() < 0.05
    d = mcmc.diagnostics
    assert d["converged"] and d["max_edge_rhat"] <= 1.1 and d["min_edge_ess"] >= 100
    assert d["samples_per_chain"] == [20000] * 4 and d["draws_per_chain"] == 1000
    assert exact.map_graph == mcmc.map_graph


def ordered_partitions(nodes):
    """Every ordered partition of `nodes` into non-empty parts, as lists of bitmasks."""
    if not nodes:
        yield []
        return
    for first in range(1, 1 << len(nodes)):
        part = [v for k, v in enumerate(nodes) if first >> k & 1]
        rest = [v for v in nodes if v not in part]
        for tail in ordered_partitions(rest):
            yield [sum(1 << v for v in part)] + tail


def test_partitions_sum_every_dag_once():
    """Each DAG has one partition, so the partitions' weights sum to the evidence over
    all DAGs (brute force), with constraints."""
    from baltazar_drake.affordances.samplers import _contexts, parent_sets
    data = small_problem()
    for c in (Constraints(5), Constraints(5, frozenset({0}), forbidden=frozenset({(2, 3)}),
                                          required=frozenset({(1, 4)}), max_indegree=2)):
        ps = parent_sets(BDeuScorer(data), c)
        weights = []
        for parts in ordered_partitions(list(range(5))):
            context = _contexts(parts, True, 5)
            weights.append(sum(ps.node_score(j, *context[j]) for j in range(5)))
        _, log_z, _ = brute_force(data, c)
        assert logsumexp(weights) == pytest.approx(log_z, abs=1e-9)


def test_order_mcmc_samples_the_order_modular_prior():
    """Order MCMC's target: each DAG weighted by its number of topological orders
    (brute force over the 120 orders of 5 nodes); partition MCMC's: the uniform prior. On
    20 rows the two posteriors differ by 0.22 on an edge."""
    data = small_problem(n_rows=20)
    c = Constraints(5, frozenset({0, 1}), max_indegree=2)
    scorer = BDeuScorer(data)
    graphs = [g for g in itertools.product(*[[m for m in range(32)
                                               if (m & ~c.allowed[j]) == 0]
                                              for j in range(5)]) if c.admits(g)]
    orders = list(itertools.permutations(range(5)))

    def extensions(g):
        return sum(all(order.index(i) < order.index(j) for i, j in graph_edges(g))
                   for order in orders)
    log_w = np.array([scorer.structure(g) + np.log(extensions(g)) for g in graphs])
    p = np.exp(log_w - logsumexp(log_w))
    truth = np.zeros((5, 5))
    for g, w in zip(graphs, p):
        for i, j in graph_edges(g):
            truth[i, j] += w
    mcmc = mcmc_posterior(data, c, samples=20000, burn_in=500, chains=2, seed=5,
                          sampler="order")
    assert np.abs(mcmc.edge_probabilities - truth).max() < 0.03
    uniform = exact_posterior(data, c).edge_probabilities
    assert np.abs(truth - uniform).max() > 0.2
    partition = mcmc_posterior(data, c, samples=20000, burn_in=500, chains=2, seed=5)
    assert np.abs(partition.edge_probabilities - uniform).max() < 0.03


def test_candidate_pruning_keeps_the_strongest_and_the_required_parents():
    from baltazar_drake.affordances.samplers import candidate_parents
    data = small_problem()
    scorer = BDeuScorer(data)
    c = Constraints(5, required=frozenset({(1, 3)}))
    assert candidate_parents(scorer, c.allowed[3], c.required_masks[3], 3, 4) == [0, 1, 2, 4]
    chosen = candidate_parents(scorer, c.allowed[3], c.required_masks[3], 3, 2)
    assert chosen == [1, 2]               # required V1, then V2 (V3 is a noisy copy of it)
    mcmc = mcmc_posterior(data, c, samples=3000, burn_in=100, seed=1, max_candidates=2)
    assert all(g[3] & ~0b110 == 0 and g[3] & 0b10 for g in mcmc.graphs)


def test_a_time_budget_instead_of_a_sample_count():
    data = small_problem()
    mcmc = mcmc_posterior(data, Constraints.for_data(data), samples=1, burn_in=10, chains=2,
                          seed=2, seconds=1.0)
    assert all(k > 100 for k in mcmc.diagnostics["samples_per_chain"])


def test_rhat_and_effective_sample_size_on_known_chains():
    from baltazar_drake.affordances.samplers import effective_sample_size, split_rhat
    rng = np.random.default_rng(0)
    iid = rng.normal(size=(4, 2000, 1))
    assert split_rhat(iid)[0] == pytest.approx(1.0, abs=0.01)
    assert effective_sample_size(iid[:, :, 0]) == pytest.approx(8000, rel=0.1)
    shifted = iid + np.array([0, 0, 0, 2.0])[:, None, None]      # one chain elsewhere
    assert split_rhat(shifted)[0] > 1.2
    ar = np.zeros((4, 4000))                                     # AR(1), rho 0.9
    for t in range(1, 4000):
        ar[:, t] = 0.9 * ar[:, t - 1] + rng.normal(size=4)
    assert effective_sample_size(ar) == pytest.approx(16000 * 0.1 / 1.9, rel=0.25)
    sticky = np.repeat(rng.integers(0, 2, (4, 20)), 100, axis=1)   # runs of 100 draws
    assert effective_sample_size(sticky) < 300                       # of 8000 draws
    stuck = np.zeros((2, 100, 2))
    stuck[1] = 1                                                 # each chain constant
    assert list(split_rhat(stuck)) == [np.inf, np.inf]
    assert split_rhat(np.zeros((2, 100, 1)))[0] == 1.0           # never varies


def test_chains_that_disagree_are_not_converged():
    from baltazar_drake.affordances.samplers import ChainResult, edge_diagnostics
    edges = np.zeros((2, 2))
    one = ChainResult(edges, [(0, 1)] * 100, (0, 1), 0.0, 0.5, 100, 100)
    other = ChainResult(edges + 1, [(0, 0)] * 100, (0, 0), 0.0, 0.5, 100, 100)
    d = edge_diagnostics([one, other], 2)
    assert d["max_edge_rhat"] == np.inf and d["varying_edges"] == 1
    assert d["max_edge_disagreement_between_chains"] == 1.0


def test_mcmc_respects_constraints_and_seed():
    data = small_problem()
    c = Constraints(5, frozenset({0, 1}), forbidden=frozenset({(2, 3)}),
                    required=frozenset({(0, 4)}), max_indegree=2)
    a = mcmc_posterior(data, c, samples=2000, burn_in=100, seed=4)
    b = mcmc_posterior(data, c, samples=2000, burn_in=100, seed=4)
    assert a.graphs == b.graphs and np.array_equal(a.weights, b.weights)
    for g in a.graphs:
        assert c.admits(g)
        assert g[0] == 0 and g[1] == 0                  # roots get no parents
    assert a.edge_probabilities[2, 3] == 0 and a.edge_probabilities[0, 4] == pytest.approx(1)


def test_real_trials_colour_gets_no_edge(real_trials):
    post = exact_posterior(real_trials, Constraints.for_data(real_trials))
    color = real_trials.index("Color")
    assert max(post.edge_probabilities[color].max(),
               post.edge_probabilities[:, color].max()) < 0.05


def test_recovers_a_known_network_from_its_own_data():
    truth = playground_network()
    true_graph = tuple(sum(1 << p for p in ps) for ps in truth.parents)
    distances = []
    for n in (300, 5000):
        data = playground_trials(n, seed=2)
        post = exact_posterior(data, Constraints.for_data(data))
        distances.append(structural_hamming_distance(post.map_graph, true_graph))
    # SHD reported by the assertion message; it shrinks with data and is small at 5000 rows.
    assert distances[1] <= 2 and distances[1] < distances[0], f"SHD at 300, 5000 rows: {distances}"


def test_greedy_search_reaches_a_local_optimum():
    """No single legal add, delete or reverse improves the graph greedy search returns."""
    from baltazar_drake.affordances.structure import _Neighbourhood
    data = small_problem()
    c = Constraints.for_data(data)
    graph, score = greedy_search(data, c, seed=1, restarts=3)
    scorer = BDeuScorer(data)
    assert c.admits(graph) and score == pytest.approx(scorer.structure(graph))
    neighbours = list(_Neighbourhood(c).neighbours(graph))
    assert neighbours and all(scorer.structure(g) <= score + 1e-9 for g in neighbours)


def test_sampled_posterior_weights_by_frequency_and_maps_the_best_score():
    """Sampled structures are weighted by how often they were visited; the MAP is the sampled
    structure of highest score, even when a worse one was visited more often."""
    from baltazar_drake.affordances.structure import _posterior_from_samples
    data = small_problem()
    scorer = BDeuScorer(data)
    good, bad = (0, 0, 1, 4, 2), (0, 0, 0, 0, 0)         # R0 -> E2 -> E3, R1 -> E4; empty
    assert scorer.structure(good) > scorer.structure(bad)
    post = _posterior_from_samples("mcmc", [bad, good, bad], scorer, 5, {})
    assert post.graphs == [bad, good] and post.weights.tolist() == [2 / 3, 1 / 3]
    assert post.map_graph == good
    assert post.edge_probabilities[0, 2] == pytest.approx(1 / 3)


def test_model_averaging_gives_a_dag_of_probable_edges():
    data = small_problem()
    post = exact_posterior(data, Constraints.for_data(data))
    g = post.chosen("average")
    assert is_acyclic(g)
    for i, j in graph_edges(g):
        assert post.edge_probabilities[i, j] >= 0.5
    with pytest.raises(BaltazarError, match="unknown structure choice"):
        post.chosen("median")


def test_bad_constraints_and_settings():
    with pytest.raises(BaltazarError, match="impossible"):
        Constraints(3, frozenset({1}), required=frozenset({(0, 1)}))
    with pytest.raises(BaltazarError, match="cycle"):
        Constraints(3, required=frozenset({(0, 1), (1, 0)}))
    data = small_problem()
    with pytest.raises(BaltazarError, match="samples >= 1"):
        mcmc_posterior(data, Constraints.for_data(data), samples=0)
    with pytest.raises(BaltazarError, match="exact enumeration needs"):
        exact_posterior(Dataset(tuple(Variable(f"X{i}", ("a", "b")) for i in range(7)),
                                np.zeros((5, 7), dtype=int) + np.arange(5)[:, None] % 2),
                        Constraints(7))


def test_parallel_chains_equal_serial_chains():
    data = small_problem()
    c = Constraints.for_data(data)
    serial = mcmc_posterior(data, c, samples=1000, burn_in=100, chains=2, seed=9)
    parallel = mcmc_posterior(data, c, samples=1000, burn_in=100, chains=2, seed=9, workers=2)
    assert serial.graphs == parallel.graphs
    np.testing.assert_array_equal(serial.edge_probabilities, parallel.edge_probabilities)


def test_hamming_distance_counts_a_reversed_edge_once():
    chain = (0, 0b001, 0b010)                       # 0 -> 1 -> 2
    assert structural_hamming_distance(chain, chain) == 0
    assert structural_hamming_distance(chain, (0b010, 0, 0b010)) == 1       # 1 -> 0
    assert structural_hamming_distance(chain, (0, 0b001, 0)) == 1           # 1 -> 2 gone
    assert structural_hamming_distance(chain, (0b100, 0b001, 0b010)) == 1   # 2 -> 0 added
    assert structural_hamming_distance(chain, (0b010, 0b100, 0)) == 2       # both reversed


def test_shd_of_named_edges_counts_the_skeleton_and_the_orientations():
    asia = [("asia", "tub"), ("smoke", "lung"), ("smoke", "bronc"), ("tub", "either"),
            ("lung", "either"), ("either", "xray"), ("either", "dysp"), ("bronc", "dysp")]
    learned = [e for e in asia if e not in (("asia", "tub"), ("bronc", "dysp"))]
    learned += [("smoke", "xray"), ("dysp", "bronc")]
    assert shd(asia, learned) == (2, 3)
    assert shd(asia, asia) == (0, 0)
    with pytest.raises(BaltazarError, match="both directions"):
        shd(asia, [("a", "b"), ("b", "a")])
