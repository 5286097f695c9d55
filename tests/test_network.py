import numpy as np
import pytest

from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.synthetic import playground_network, playground_trials
from baltazar_drake.affordances.reference import PUBLISHED_EDGES as PUBLISHED
from baltazar_drake.errors import BaltazarError



def test_online_update_equals_refit():
    data = playground_trials(400, seed=1)
    parents = playground_network().parents
    first, rest = data.rows(range(150)), data.rows(range(150, 400))
    online = BayesNet.fit(first, parents).update(rest)
    refit = BayesNet.fit(data, parents)
    for a, b in zip(online.cpts, refit.cpts):
        np.testing.assert_allclose(a, b, atol=1e-12)
    assert online.n_trials == 400


def test_dirichlet_posterior_mean_by_hand(real_trials):
    net = BayesNet.from_edges(real_trials, PUBLISHED)
    c = real_trials.codes
    a, hv = real_trials.index("Action"), real_trials.index("HandVel")
    n_grasp = (c[:, a] == 0).sum()
    n_grasp_fast = ((c[:, a] == 0) & (c[:, hv] == 1)).sum()
    alpha = 1.0 / (3 * 2)                             # ESS / (q r)
    expected = (n_grasp_fast + alpha) / (n_grasp + 2 * alpha)
    assert net.cpts[hv][0, 1] == pytest.approx(expected)


def test_pgmpy_model_has_the_same_cpds(real_trials):
    net = BayesNet.from_edges(real_trials, PUBLISHED)
    model = net.to_pgmpy()
    cpd = model.get_cpds("Contact")
    assert set(cpd.variables[1:]) == {"Action", "Shape", "ObjHandVel"}
    assert sorted(model.edges()) == sorted(PUBLISHED)


def test_sampling_reproduces_the_cpts():
    net = playground_network()
    data = net.sample(20000, seed=3)
    assert np.array_equal(data.codes, net.sample(20000, seed=3).codes)
    hv, a = data.index("HandVel"), data.index("Action")
    tapped = data.codes[data.codes[:, a] == 1, hv]
    np.testing.assert_allclose(np.bincount(tapped, minlength=3) / tapped.size,
                               net.cpts[hv][1], atol=0.02)


def test_a_cycle_is_named_by_the_variables_on_it():
    from baltazar_drake.affordances.network import find_cycle, topological_order
    parents = [[1], [0], [0]]               # 0 <-> 1, and 2 a child of 0
    with pytest.raises(BaltazarError, match=r"cycle among variables \[0, 1, 2\]"):
        topological_order(parents)
    with pytest.raises(BaltazarError, match=r"cycle among variables \[0, 1\]$"):
        topological_order([[1], [0], []])
    assert find_cycle(parents) == [0, 1, 0]
    assert find_cycle([[], [0], [1]]) is None


def test_bad_structures():
    data = playground_trials(50)
    with pytest.raises(BaltazarError, match="cycle"):
        BayesNet.from_edges(data, [("ObjVel", "Contact"), ("Contact", "ObjVel")])
    with pytest.raises(BaltazarError, match="no variable"):
        BayesNet.from_edges(data, [("Nope", "Contact")])
    with pytest.raises(BaltazarError, match="not learned from data"):
        playground_network().update(data)


def test_a_bad_cpd_entry_is_named_as_a_probability_or_a_count():
    from baltazar_drake.affordances.network import check_cpd
    from baltazar_drake.affordances.variables import Variable
    variables = (Variable("A", ("a0", "a1")), Variable("B", ("b0", "b1")))
    with pytest.raises(BaltazarError, match=r"CPD of B: probability -0.5 of .* is negative"):
        check_cpd(variables, 1, (0,), [[1.5, -0.5], [0.5, 0.5]])
    with pytest.raises(BaltazarError, match=r"CPD of B: count -1 of .* is negative"):
        check_cpd(variables, 1, (0,), [[3, -1], [2, 2]], kind="counts")
