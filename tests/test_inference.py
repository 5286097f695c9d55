"""Exact inference: every path (joint, tabulated elimination, elimination per query) against
pgmpy VariableElimination and against each other."""

import numpy as np
import pytest

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.synthetic import random_network
from baltazar_drake.affordances.variables import Variable
from baltazar_drake.errors import BaltazarError


def pgmpy_query(oracle, targets, evidence):
    """pgmpy's answer as an array over `targets` in the order asked."""
    factor = oracle.query(list(targets), evidence=dict(evidence) or None, show_progress=False)
    return np.transpose(factor.values, [factor.variables.index(t) for t in targets])


def random_query(net: BayesNet, rng, n_targets: int):
    """Random targets and evidence (a random subset of the rest, states from a sampled trial)."""
    names = net.names
    chosen = rng.permutation(len(names))
    targets = [names[i] for i in chosen[:n_targets]]
    rest = chosen[n_targets:]
    trial = net.sample(1, int(rng.integers(1 << 30))).states_of(0)
    evidence = {names[i]: trial[names[i]] for i in rest[:rng.integers(0, len(rest) + 1)]}
    return targets, evidence


def all_paths(net: BayesNet):
    """The joint path, elimination tabulated per kind, and elimination per query."""
    return (InferenceEngine(net), InferenceEngine(net, joint_limit=0),
            InferenceEngine(net, joint_limit=0, tabulate_rows=0))


def test_random_networks_match_pgmpy_on_all_paths():
    from pgmpy.inference import VariableElimination
    rng = np.random.default_rng(0)
    for seed in range(10):
        net = random_network(5 + seed % 5, seed)
        engines = all_paths(net)
        assert [engine.uses_joint for engine in engines] == [True, False, False]
        oracle = VariableElimination(net.to_pgmpy())
        for n_targets in (1, 1, 2, 3):
            targets, evidence = random_query(net, rng, n_targets)
            expected = pgmpy_query(oracle, targets, evidence)
            for engine in engines:
                answer = engine.query(targets, evidence)
                assert answer.names == targets
                np.testing.assert_allclose(answer.probabilities, expected, atol=1e-9)


def test_probability_of_evidence_matches_pgmpy():
    from pgmpy.inference import VariableElimination
    rng = np.random.default_rng(1)
    net = random_network(7, 3)
    oracle = VariableElimination(net.to_pgmpy())
    for engine in all_paths(net):
        assert engine.probability_of_evidence({}) == pytest.approx(1.0)
    for _ in range(4):
        _, evidence = random_query(net, rng, 0)
        if not evidence:
            continue
        names = list(evidence)
        joint = pgmpy_query(oracle, names, {})
        expected = joint[tuple(net.variables[net.index(n)].code(s) for n, s in evidence.items())]
        for engine in all_paths(net):
            assert engine.probability_of_evidence(evidence) == pytest.approx(expected, abs=1e-12)


def with_virtual_child(net: BayesNet, name: str, likelihood: np.ndarray) -> BayesNet:
    """`net` plus a binary child `V_<name>` whose P(yes | x) is proportional to the likelihood:
    observing it "yes" is the textbook meaning of soft (virtual) evidence on `name`."""
    p_yes = likelihood / likelihood.max()
    child = Variable(f"V_{name}", ("yes", "no"))
    cpt = np.stack([p_yes, 1 - p_yes], axis=-1)
    return BayesNet(net.variables + (child,), net.parents + ((net.index(name),),),
                    net.cpts + (cpt,))


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_soft_evidence_equals_observed_virtual_child(seed):
    rng = np.random.default_rng(seed)
    net = random_network(7, seed)
    targets, evidence = random_query(net, rng, 2)
    soft_names = [n for n in net.names if n not in evidence][-1:] + [targets[0]]
    soft = {n: rng.random(net.variables[net.index(n)].cardinality) + 0.05 for n in soft_names}
    augmented = net
    for n, likelihood in soft.items():
        augmented = with_virtual_child(augmented, n, likelihood)
    observed = {**evidence, **{f"V_{n}": "yes" for n in soft}}
    expected = InferenceEngine(augmented).query(targets, observed).probabilities
    for engine in all_paths(net):
        answer = engine.query(targets, evidence, soft_evidence=soft)
        np.testing.assert_allclose(answer.probabilities, expected, atol=1e-12)


def test_soft_evidence_as_mapping_leaves_missing_states_at_zero():
    net = random_network(5, 7)
    x = net.variables[0]
    as_mapping = {x.states[0]: 0.3}
    as_vector = np.zeros(x.cardinality)
    as_vector[0] = 0.3
    for engine in all_paths(net):
        a = engine.query([net.names[1]], soft_evidence={x.name: as_mapping})
        b = engine.query([net.names[1]], soft_evidence={x.name: as_vector})
        np.testing.assert_allclose(a.probabilities, b.probabilities, atol=1e-15)
        assert engine.query([x.name], soft_evidence={x.name: as_mapping}).prob(x.states[0]) == \
            pytest.approx(1.0)


def test_batch_equals_single_queries_on_all_paths():
    rng = np.random.default_rng(8)
    net = random_network(8, 8)
    data = net.sample(40, 9)
    targets = [net.names[0], net.names[3]]
    evidence_names = [net.names[i] for i in (1, 5, 6, 7)]
    codes = data.select(evidence_names).codes
    for engine in all_paths(net):
        batch = engine.query_batch(targets, evidence_names, codes)
        assert batch.shape == (40, *(net.variables[net.index(t)].cardinality for t in targets))
        for r in rng.choice(40, 10, replace=False):
            evidence = {n: net.variables[net.index(n)].states[c]
                        for n, c in zip(evidence_names, codes[r])}
            np.testing.assert_allclose(batch[r], engine.query(targets, evidence).probabilities,
                                       atol=1e-14)
        no_evidence = engine.query_batch(targets, [], np.zeros((3, 0), dtype=int))
        np.testing.assert_allclose(no_evidence, np.broadcast_to(
            engine.query(targets).probabilities, no_evidence.shape))


def test_batches_in_chunks_equal_one_batch(monkeypatch):
    from baltazar_drake.affordances import inference
    net = random_network(9, 17)
    names = net.names[2:6]
    codes = net.sample(30, 18).select(names).codes
    whole = InferenceEngine(net, joint_limit=0, tabulate_rows=0)
    monkeypatch.setattr(inference, "_ELIMINATION_BUDGET", 1)   # one row per chunk
    chunked = InferenceEngine(net, joint_limit=0, tabulate_rows=0)
    np.testing.assert_allclose(chunked.query_batch(net.names[:2], names, codes),
                               whole.query_batch(net.names[:2], names, codes), atol=1e-14)


def test_elimination_path_equals_joint_path_on_a_medium_network():
    rng = np.random.default_rng(10)
    net = random_network(13, 11, max_states=3)
    joint, *eliminations = all_paths(net)
    assert joint.uses_joint
    names = net.names[4:]
    codes = net.sample(25, 12).select(names).codes
    for n_targets in (1, 2, 1, 3, 1, 2):
        targets, evidence = random_query(net, rng, n_targets)
        expected = joint.query(targets, evidence).probabilities
        for elimination in eliminations:
            np.testing.assert_allclose(elimination.query(targets, evidence).probabilities,
                                       expected, atol=1e-12)
    for elimination in eliminations:
        np.testing.assert_allclose(elimination.query_batch(net.names[:2], names, codes),
                                   joint.query_batch(net.names[:2], names, codes), atol=1e-12)


def disconnected_network(zero: bool) -> BayesNet:
    """Two components (A -> B, C -> D) and an isolated node E; with `zero`, D = d1 is
    impossible when C = c0."""
    v = [Variable(n, (f"{n.lower()}0", f"{n.lower()}1")) for n in "ABCDE"]
    d_given_c = [[1.0, 0.0], [0.4, 0.6]] if zero else [[0.7, 0.3], [0.4, 0.6]]
    cpts = (np.array([0.3, 0.7]), np.array([[0.9, 0.1], [0.2, 0.8]]), np.array([0.5, 0.5]),
            np.array(d_given_c), np.array([0.25, 0.75]))
    return BayesNet(tuple(v), ((), (0,), (), (2,), ()), cpts)


def test_isolated_nodes_and_disconnected_components():
    from pgmpy.inference import VariableElimination
    net = disconnected_network(zero=False)
    oracle = VariableElimination(net.to_pgmpy())
    for engine in all_paths(net):
        np.testing.assert_allclose(engine.query(["E"]).probabilities, [0.25, 0.75])
        np.testing.assert_allclose(engine.query(["E"], {"B": "b1", "D": "d0"}).probabilities,
                                   [0.25, 0.75])
        for targets, evidence in ((["A", "E"], {"B": "b1"}), (["A", "C"], {"D": "d1"}),
                                  (["B"], {"E": "e0", "C": "c1"})):
            np.testing.assert_allclose(engine.query(targets, evidence).probabilities,
                                       pgmpy_query(oracle, targets, evidence), atol=1e-12)
        assert engine.probability_of_evidence({"B": "b1", "E": "e1"}) == \
            pytest.approx((0.3 * 0.1 + 0.7 * 0.8) * 0.75)


def test_impossible_evidence_in_another_component_is_still_an_error():
    net = disconnected_network(zero=True)
    for engine in all_paths(net):
        with pytest.raises(BaltazarError, match=r"'C': 'c0', 'D': 'd1'.*probability zero"):
            engine.query(["A"], {"C": "c0", "D": "d1"})
        assert engine.probability_of_evidence({"C": "c0", "D": "d1"}) == 0.0
        np.testing.assert_allclose(engine.query(["A"], {"D": "d1"}).probabilities, [0.3, 0.7])


def test_zero_entries_cpts_match_pgmpy():
    from pgmpy.inference import VariableElimination
    rng = np.random.default_rng(13)
    net = random_network(8, 14, zero_fraction=0.3)
    oracle = VariableElimination(net.to_pgmpy())
    for _ in range(4):
        targets, evidence = random_query(net, rng, 2)
        expected = pgmpy_query(oracle, targets, evidence)
        for engine in all_paths(net):
            np.testing.assert_allclose(engine.query(targets, evidence).probabilities, expected,
                                       atol=1e-9)


def test_thirty_variables_use_elimination_and_match_pgmpy():
    from pgmpy.inference import VariableElimination
    rng = np.random.default_rng(15)
    net = random_network(30, 16, max_parents=2, max_states=3)
    engines = InferenceEngine(net), InferenceEngine(net, tabulate_rows=0)
    assert not any(engine.uses_joint for engine in engines)
    oracle = VariableElimination(net.to_pgmpy())
    for n_targets in (1, 2, 1):
        targets, evidence = random_query(net, rng, n_targets)
        expected = pgmpy_query(oracle, targets, evidence)
        for engine in engines:
            np.testing.assert_allclose(engine.query(targets, evidence).probabilities,
                                       expected, atol=1e-9)


def test_distribution_views():
    net = disconnected_network(zero=False)
    engine = InferenceEngine(net)
    answer = engine.query(["A", "B"])
    assert answer.to_dict() == pytest.approx({"a0,b0": 0.27, "a0,b1": 0.03, "a1,b0": 0.14,
                                              "a1,b1": 0.56})
    assert answer.prob("a1", "b0") == pytest.approx(0.14)
    assert answer.argmax() == ("a1", "b1")
    assert answer.marginal("B").to_dict() == pytest.approx({"b0": 0.41, "b1": 0.59})
    assert engine.query("A").to_dict() == pytest.approx({"a0": 0.3, "a1": 0.7})
    with pytest.raises(ValueError):
        answer.probabilities[0, 0] = 1.0   # answers share the cached table: read-only
    with pytest.raises(BaltazarError, match="not a variable of this distribution"):
        answer.marginal("C")
    with pytest.raises(BaltazarError, match="one state for each"):
        answer.prob("a1")


@pytest.mark.parametrize("path", range(3))
def test_errors_name_what_is_wrong(path):
    engine = all_paths(disconnected_network(zero=True))[path]
    cases = [
        (lambda: engine.query(["Z"]), r"unknown variable 'Z'.*\['A', 'B'"),
        (lambda: engine.query(["A"], {"Q": "q0"}), "unknown variable 'Q'"),
        (lambda: engine.query(["A"], {"B": "b7"}), r"unknown state 'b7'.*\['b0', 'b1'\]"),
        (lambda: engine.query(["A"], {"A": "a0"}), r"\['A'\] cannot be both target and evidence"),
        (lambda: engine.query(["A", "A"]), "given more than once"),
        (lambda: engine.query(["A"], {"C": "c0", "D": "d1"}), "probability zero"),
        (lambda: engine.query(["A"], soft_evidence={"B": [0.5]}), "needs 2 likelihoods"),
        (lambda: engine.query(["A"], soft_evidence={"B": [0.5, -0.1]}), "non-negative"),
        (lambda: engine.query(["A"], soft_evidence={"B": [0.0, 0.0]}), "not all zero"),
        (lambda: engine.query(["A"], soft_evidence={"B": {"bx": 1.0}}), "unknown state 'bx'"),
        (lambda: engine.query(["A"], soft_evidence={"B": {"b0": "x"}}), "must be numbers"),
        (lambda: engine.query(["A"], {"B": "b0"}, {"B": [1, 2]}), "both hard and soft"),
        (lambda: engine.query(["C"], {"D": "d0"}, {"Z": [1, 2]}), "unknown variable 'Z'"),
        (lambda: engine.query_batch(["A"], ["B"], np.array([[0], [2]])),
         r"row 1: code 2 for 'B' is outside 0..1"),
        (lambda: engine.query_batch(["A"], ["B", "E"], np.array([[0], [1]])), r"shape \(M, 2\)"),
        (lambda: engine.query_batch(["A"], ["B"], np.array([[0.5]])), "integer array"),
        (lambda: engine.query_batch(["A"], ["C", "D"], np.array([[1, 1], [0, 1]])),
         r"row 1: the evidence \{'C': 'c0', 'D': 'd1'\} has probability zero"),
    ]
    for call, message in cases:
        with pytest.raises(BaltazarError, match=message):
            call()
