import numpy as np
import pytest

from baltazar_drake.affordances.bdeu import BDeuScorer
from baltazar_drake.affordances.synthetic import playground_trials
from baltazar_drake.affordances.variables import Dataset, Variable
from baltazar_drake.errors import BaltazarError


def random_dataset(rng, n_vars=6, n_rows=200):
    cards = rng.integers(2, 5, size=n_vars)
    variables = tuple(Variable(f"V{i}", tuple(f"s{k}" for k in range(c)))
                      for i, c in enumerate(cards))
    return Dataset(variables, np.column_stack([rng.integers(0, c, n_rows) for c in cards]))


@pytest.mark.parametrize("ess", [1.0, 10.0])
def test_family_scores_match_pgmpy_bdeu(ess):
    from pgmpy.structure_score import BDeu
    rng = np.random.default_rng(7)
    data = random_dataset(rng)
    peer = BDeu(data.to_frame(), equivalent_sample_size=ess)
    ours = BDeuScorer(data, ess)
    for _ in range(25):
        child = int(rng.integers(6))
        others = [i for i in range(6) if i != child]
        parents = sorted(rng.choice(others, size=int(rng.integers(0, 4)), replace=False))
        mask = sum(1 << int(p) for p in parents)
        expected = peer.local_score(data.names[child], tuple(data.names[p] for p in parents))
        assert ours.family(child, mask) == pytest.approx(expected, rel=1e-10, abs=1e-9)


def test_scores_are_cached_and_structure_is_the_sum():
    data = random_dataset(np.random.default_rng(1))
    s = BDeuScorer(data)
    graph = (0, 1, 0b11, 0, 0b100, 0)
    total = s.structure(graph)
    assert total == pytest.approx(sum(s.family(i, m) for i, m in enumerate(graph)))
    assert s.cache_size == 6
    s.structure(graph)
    assert s.cache_size == 6


@pytest.mark.parametrize("ess", [0, -1.0, float("inf"), float("nan"), 10 ** 400, True, "1"])
def test_bad_equivalent_sample_size(ess):
    """network.check_ess: a finite number > 0 (ess = inf made every family score NaN)."""
    with pytest.raises(BaltazarError, match="equivalent sample size.*finite number > 0"):
        BDeuScorer(random_dataset(np.random.default_rng(0)), ess=ess)


def test_many_parent_configurations_are_counted_alike(monkeypatch):
    """Past DIRECT_COUNT_LIMIT configurations the counts go through np.unique: the same
    scores as one bincount over every configuration."""
    from baltazar_drake.affordances import bdeu
    data = playground_trials(300, seed=5)
    direct = [BDeuScorer(data).family(j, m) for j, m in ((5, 0b111), (8, 0b11111), (6, 0))]
    monkeypatch.setattr(bdeu, "DIRECT_COUNT_LIMIT", 0)
    unique = [BDeuScorer(data).family(j, m) for j, m in ((5, 0b111), (8, 0b11111), (6, 0))]
    np.testing.assert_allclose(unique, direct, rtol=1e-12)
