"""Learning by observation on a known network (affordances/observation.py): the study,
the KL it measures and the recognition it scores."""

import numpy as np
import pytest

from baltazar_drake.affordances.inference import InferenceEngine, kl_divergence
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.observation import (METRICS, SETTINGS, WATCHED_UNSEEN,
                                                    observation_study, recognise)
from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_network
from baltazar_drake.errors import BaltazarError


@pytest.fixture(scope="module")
def study():
    return observation_study(labelled=(20, 40), unlabelled=120, seeds=(0, 1))


def test_the_study_is_seeded_and_reports_every_count_and_setting(study):
    assert study == observation_study(labelled=(20, 40), unlabelled=120, seeds=(0, 1))
    assert {"labelled", "unlabelled", "seeds", "roots", "hidden", "target", "truth_edges",
            "runs", "summary", "truth_recognition"} <= study.keys()
    assert study["hidden"] == list(WATCHED_UNSEEN) and study["roots"] == list(TRUE_ROOTS)
    learned = [r for r in study["runs"] if r["setting"] != "truth"]
    assert sorted((r["seed"], r["labelled"], r["setting"]) for r in learned) == sorted(
        (s, n, setting) for s in (0, 1) for n in (20, 40) for setting in SETTINGS)
    rows = {setting: n for setting, n in zip(SETTINGS, (0, 120, 120))}
    for r in learned:
        assert r["rows"] == r["labelled"] + rows[r["setting"]]
        assert r["kl"] > 0 and 0 <= r["recognition"] <= 1
        assert r["skeleton_shd"] <= r["shd"]
        # EM runs exactly where the rows leave cells unobserved.
        assert (r["em"] is not None) == (r["setting"] == "labelled+unlabelled")
    assert len(study["summary"]) == 2 * len(SETTINGS)
    for row in study["summary"]:
        group = [r for r in learned
                 if (r["labelled"], r["setting"]) == (row["labelled"], row["setting"])]
        for metric in METRICS:
            assert row[metric] == pytest.approx(np.mean([r[metric] for r in group]))
    assert study["truth_recognition"] > 0.6
    kl = {s: [r["kl"] for r in learned if r["seed"] == s] for s in (0, 1)}
    assert not set(kl[0]) & set(kl[1])                      # each seed samples its own rows


def test_the_study_runs_the_documented_counts_by_default():
    """Without counts the study learns from 30, 60, 100 and 200 labelled rows."""
    default = observation_study(unlabelled=10, seeds=(0,))
    assert default["labelled"] == [30, 60, 100, 200]
    assert sorted({r["labelled"] for r in default["runs"] if r["setting"] != "truth"}) == \
        [30, 60, 100, 200]


def test_kl_is_zero_for_the_truth_and_positive_for_a_perturbed_network():
    truth = playground_network()
    assert kl_divergence(truth, truth) == 0
    assert kl_divergence(truth, truth, TRUE_ROOTS) == 0
    hand = truth.index("HandVel")
    cpts = list(truth.cpts)
    cpts[hand] = cpts[hand][:, ::-1]                            # fast hands for touches
    perturbed = BayesNet(truth.variables, truth.parents, tuple(cpts))
    assert kl_divergence(truth, perturbed, TRUE_ROOTS) > 0.1
    # A root's frequencies change the joint, not the effects given the roots.
    size = truth.index("Size")
    cpts = list(truth.cpts)
    cpts[size] = np.array([0.6, 0.3, 0.1])
    skewed = BayesNet(truth.variables, truth.parents, tuple(cpts))
    assert kl_divergence(truth, skewed) > 0.1
    assert kl_divergence(truth, skewed, TRUE_ROOTS) == pytest.approx(0, abs=1e-12)
    with pytest.raises(BaltazarError, match="other variables"):
        kl_divergence(truth, BayesNet(truth.variables[:2], ((), ()), truth.cpts[:2]))


def test_recognition_answers_from_the_observed_cells_only():
    truth = playground_network()
    rows = truth.sample(400, seed=3)
    actions = rows.codes[:, rows.index("Action")]
    watched = rows.hide(WATCHED_UNSEEN)
    felt = rows.hide(["Action"])                                  # touch felt: own trials
    blind, touching = recognise(truth, watched), recognise(truth, felt)
    assert (blind != touching).sum() > 20                         # hiding Contact matters
    assert np.mean(touching == actions) > np.mean(blind == actions)
    engine = InferenceEngine(truth)
    for r in np.flatnonzero(blind != touching)[:3]:
        evidence = watched.states_of(r)
        assert "Action" not in evidence and "Contact" not in evidence
        expected = int(np.argmax(engine.query(["Action"], evidence).probabilities))
        assert blind[r] == expected
    # The row's own Action cell is never evidence, even where it is observed.
    np.testing.assert_array_equal(recognise(truth, rows.hide(["Contact"])), blind)


def test_the_study_refuses_what_it_cannot_measure():
    with pytest.raises(BaltazarError, match="at least 1"):
        observation_study(labelled=(0,), unlabelled=10, seeds=(0,))
    with pytest.raises(BaltazarError, match="among the hidden"):
        observation_study(labelled=(10,), unlabelled=10, seeds=(0,), hidden=("Contact",))
    with pytest.raises(BaltazarError, match="no variable|unknown variable"):
        observation_study(labelled=(10,), unlabelled=10, seeds=(0,),
                          hidden=("Action", "Smell"))


def test_the_study_plots(study, tmp_path):
    from baltazar_drake.experiments.figures import plot_observation
    plot_observation(study, tmp_path / "observation.png")
    assert (tmp_path / "observation.png").stat().st_size > 10_000
