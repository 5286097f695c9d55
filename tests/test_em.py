"""Learning from tables with unobserved cells: EM for the parameters, structural EM for the
structure (§5.2.3, learning by observation)."""

import json

import numpy as np
import pandas as pd
import pytest

from baltazar_drake.affordances.em import Completions, parameter_em
from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.observation import WATCHED_UNSEEN
from baltazar_drake.affordances.synthetic import playground_network
from baltazar_drake.affordances.variables import Dataset, dataset_from_frame, load_table
from baltazar_drake.errors import BaltazarError


def watched(data: Dataset, fraction: float, seed: int, hidden=WATCHED_UNSEEN):
    """`data` with `hidden` unobserved in a random `fraction` of the rows."""
    return data.hide(hidden, np.random.default_rng(seed).random(data.n_rows) < fraction)


@pytest.fixture(scope="module")
def sampled():
    return playground_network().sample(1500, seed=4)


def test_completions_weigh_each_row_by_its_posterior(sampled):
    """The E-step's weights are P(unobserved cells | observed cells), and its likelihood
    is the product over rows of P(observed cells), as inference computes them. Contact,
    a leaf, is barren where it is unobserved: those rows count nothing in its family."""
    net = playground_network()
    data = watched(sampled, 0.5, seed=1)
    completions = Completions(data)
    completed, log_lik = completions.e_step(net)
    sums = np.bincount(completions.row, weights=completed.family_weights(data.index("Action")))
    np.testing.assert_allclose(sums, 1.0)
    contact = data.index("Contact")
    sums = np.bincount(completions.row, weights=completed.family_weights(contact))
    np.testing.assert_allclose(sums, data.codes[:, contact] >= 0)
    engine = InferenceEngine(net)
    expected = 0.0
    for r in range(data.n_rows):
        evidence = {v.name: v.states[c] for v, c in zip(data.variables, data.codes[r]) if c >= 0}
        expected += np.log(engine.probability_of_evidence(evidence))
    assert log_lik == pytest.approx(expected, rel=1e-9)


def test_em_never_decreases_the_log_posterior_and_nears_the_complete_data_fit(sampled):
    net = playground_network()
    data = watched(sampled, 0.6, seed=2)
    network, trace = parameter_em(Completions(data), net.parents, 1.0)
    assert len(trace) > 3 and np.all(np.diff(trace) >= -1e-9)
    full = BayesNet.fit(sampled, net.parents, 1.0)
    hand = data.index("HandVel")
    assert np.abs(network.cpts[hand] - full.cpts[hand]).max() < 0.08


def test_rows_that_leave_a_leaf_and_its_parent_unseen_do_not_dilute_its_cpt(sampled):
    """Contact has no children: the rows that hide it say nothing about its CPT, which is
    then the fit of the rows that show it, from the first iteration on (their Action is
    observed too), not the slow pull of imputed counts towards it."""
    net = playground_network()
    data = watched(sampled, 0.9, seed=5)
    network, trace = parameter_em(Completions(data), net.parents, 1.0)
    shown = data.rows(data.codes[:, data.index("Contact")] >= 0)
    contact = data.index("Contact")
    np.testing.assert_allclose(network.cpts[contact],
                               BayesNet.fit(shown, net.parents, 1.0).cpts[contact])


def test_a_fully_observed_table_learns_todays_model(real_trials_path):
    today = learn(load_table(real_trials_path))
    again = learn(load_table(real_trials_path, allow_missing=True))
    assert again.to_json() == today.to_json()
    assert "em" not in today.posterior.diagnostics


def test_structural_em_finds_the_actions_effects_when_the_action_is_mostly_unseen(sampled):
    data = watched(sampled, 0.7, seed=3).with_roles(["Action", "Height", "Color", "Shape",
                                                     "Size"])
    model = learn(data, LearnSettings(seed=1))
    report = model.posterior.diagnostics["em"]
    assert report["converged"] and report["unobserved_cells"] == int((data.codes < 0).sum())
    for it in report["iterations"]:
        assert np.all(np.diff(it["log_posterior"]) >= -1e-9)
    edges = {tuple(e) for e in model.structure_edges()}
    assert {("Action", "HandVel"), ("Action", "Contact")} <= edges
    assert model.to_json() == learn(data, LearnSettings(seed=1)).to_json()     # seeded


def test_unobserved_cells_that_leave_nothing_to_learn_are_refused():
    frame = pd.DataFrame({"Action": ["tap", "", "grasp"], "Contact": ["long", "?", "short"]})
    with pytest.raises(BaltazarError, match=r"row 2 \(data row\) has no observed cell"):
        dataset_from_frame(frame, "t.csv", allow_missing=True)
    frame = pd.DataFrame({"Action": ["tap", "grasp"], "Contact": ["?", ""]})
    with pytest.raises(BaltazarError, match="column 'Contact' has no observed cell"):
        dataset_from_frame(frame, "t.csv", allow_missing=True)
    with pytest.raises(BaltazarError, match="column 'Contact', row 2"):
        dataset_from_frame(frame, "t.csv")                 # elsewhere a cell is required


def test_baltazar_learn_reports_em_in_its_json(capsys, tmp_path, real_trials_path):
    from baltazar_drake.cli import main
    table = tmp_path / "watched.csv"
    frame = pd.read_csv(real_trials_path, sep="\t", dtype=str)
    frame.loc[frame.index % 3 == 0, ["Action", "Contact"]] = ""
    frame.to_csv(table, index=False)
    assert main(["learn", str(table), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    em = result["diagnostics"]["em"]
    assert em["converged"] and em["unobserved_cells"] == 2 * len(frame.index[::3])
    assert ["Action", "Contact"] in result["structure"]


def test_a_row_may_leave_exactly_the_most_completions_unobserved():
    """MAX_COMPLETIONS joint states are allowed; one binary variable more is the error."""
    from baltazar_drake.affordances.em import MAX_COMPLETIONS
    from baltazar_drake.affordances.variables import Dataset, Variable
    n = MAX_COMPLETIONS.bit_length() - 1                  # n binary variables: 2**n states
    variables = tuple(Variable(f"B{i}", ("no", "yes")) for i in range(n + 2))
    codes = np.zeros((1, n + 2), dtype=np.int64)
    codes[0, :n] = -1
    assert len(Completions(Dataset(variables, codes)).codes) == MAX_COMPLETIONS
    codes[0, n] = -1
    with pytest.raises(BaltazarError, match=r"row 1 leaves .* more than the 65536"):
        Completions(Dataset(variables, codes))
