"""Active BIRL (baltazar_drake/imitation/active.py): the question (entropy order, asked states
last, seeded ties, bad K), the prior, the teacher, and the loop on tiny MDPs (seeded, the
budget, and a case where asking must beat a random order)."""

import json

import numpy as np
import pytest

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.active import (
    ASK_MEASURES, Belief, Learner, Teacher, action_entropy, active_learning_curves, ask_states,
    asking_run, confident, grid_task)
from baltazar_drake.imitation.birl import KEPT_SAMPLES, birl, shown_probability
from baltazar_drake.imitation.mdp import MDP, Demonstration, grid_world

# Per state the optimal action's posterior: entropies 0, log 2, log 3 / ~0.5, ~1.04, log 2.
FREQUENCY = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [1 / 3, 1 / 3, 1 / 3],
                      [0.8, 0.2, 0.0], [0.6, 0.2, 0.2], [0.0, 0.5, 0.5]])
ENTROPY = action_entropy(FREQUENCY)


def test_entropy_of_the_optimal_action():
    np.testing.assert_allclose(action_entropy(FREQUENCY)[:3], [0.0, np.log(2), np.log(3)])
    assert action_entropy(FREQUENCY)[5] == pytest.approx(np.log(2))


def test_the_most_uncertain_states_first():
    assert ask_states(ENTROPY, [], 3) == [2, 4, 1] or ask_states(ENTROPY, [], 3) == \
        [2, 4, 5]
    order = ask_states(ENTROPY, [], 6)
    entropy = action_entropy(FREQUENCY)
    assert sorted(order) == list(range(6))
    assert all(entropy[a] >= entropy[b] - 1e-12 for a, b in zip(order, order[1:]))
    assert ask_states(ENTROPY, [], 2, candidates=[0, 1, 3]) == [1, 3]
    assert ask_states(ENTROPY, [], 0) == []


def test_asked_states_come_after_every_uncertain_one():
    """The most uncertain state, asked already, comes after the uncertain ones not asked and
    before the certain one (nothing to learn there either)."""
    order = ask_states(ENTROPY, [2, 2, 4], 6)
    assert order[:3] in ([1, 5, 3], [5, 1, 3])
    assert order[3:] == [2, 4, 0]


def test_ties_break_by_the_seed():
    flat = np.full(8, np.log(2))
    orders = {tuple(ask_states(flat, [], 8, seed=s)) for s in range(6)}
    assert len(orders) > 1 and all(sorted(o) == list(range(8)) for o in orders)
    assert ask_states(flat, [], 8, seed=3) == ask_states(flat, [], 8, seed=3)


@pytest.mark.parametrize("k", [-1, 7])
def test_bad_k(k):
    with pytest.raises(BaltazarError, match=f"cannot ask for {k} states .*give 0 to 6"):
        ask_states(ENTROPY, [], k)


def test_a_single_pair_demonstration():
    mdp = grid_world()
    demo = Demonstration.from_pairs(mdp, [("11", "S")])
    result = birl(mdp, demo, steps=500, seed=0)
    order = ask_states(action_entropy(result.action_frequency), demo.states, mdp.n_states,
                       seed=0)
    entropy = action_entropy(result.action_frequency)
    assert sorted(order) == list(range(mdp.n_states))
    uncertain = [x for x in range(mdp.n_states) if x != 4 and entropy[x] > 1e-9]
    assert set(order[:len(uncertain)]) == set(uncertain)       # "11" after them
    assert entropy[8] == 0.0 and order[-1] in (4, 8)           # the absorbing corner


def test_the_prior():
    mdp = grid_world()
    prior = Belief.prior(mdp, samples=500, seed=1)
    np.testing.assert_allclose(prior.frequency.sum(axis=1), 1.0)
    entropy = action_entropy(prior.frequency)
    assert entropy[8] == 0.0 and entropy[:8].min() > 0.5      # the corner: every action ties
    assert prior.rewards.shape == (500, 9) and set(np.round(prior.rewards.ravel(), 6)) <= \
        set(np.round(np.linspace(-1, 1, 21), 6))               # BIRL's grid
    np.testing.assert_array_equal(prior.frequency,
                                  Belief.prior(mdp, samples=500, seed=1).frequency)


def brute_force_loss_reduction(mdp, belief, judged, eta):
    """The expected reduction of the learned policy's wrong states, one (state, answer) at a
    time: reweight every draw by the answer's likelihood, solve the weighted-mean reward's
    policy, count how often the draws disagree with it."""
    from baltazar_drake.imitation.mdp import policy_iteration
    judged = list(judged)

    def wrong(weights):
        learned = policy_iteration(mdp, weights @ belief.rewards).policy
        return sum(1 - weights @ (belief.policies[:, j] == learned[j]) for j in judged)

    draws = len(belief.rewards)
    now = wrong(np.full(draws, 1 / draws))
    out = np.zeros(mdp.n_states)
    for x in range(mdp.n_states):
        for a in range(mdp.n_actions):
            lik = np.array([shown_probability(q, eta)[x, a] for q in belief.q])
            out[x] += lik.mean() * wrong(lik / lik.sum())
        out[x] = now - out[x]
    return out


def test_the_expected_loss_reduction_against_brute_force():
    mdp = grid_world()
    prior = Belief.prior(mdp, samples=200, seed=3)
    judged = range(8)
    np.testing.assert_allclose(prior.expected_loss_reduction(judged, eta=5.0),
                               brute_force_loss_reduction(mdp, prior, judged, 5.0), atol=1e-9)
    result = birl(mdp, Demonstration.from_pairs(mdp, [("00", "S"), ("11", "E")]), steps=600,
                  seed=1)
    posterior = Belief.posterior(mdp, result)
    np.testing.assert_allclose(posterior.expected_loss_reduction(judged, eta=2.0),
                               brute_force_loss_reduction(mdp, posterior, judged, 2.0),
                               atol=1e-9)


def test_a_state_where_no_action_matters_is_worth_nothing():
    """In decision_mdp only "a"'s action changes anything: asking elsewhere cannot change
    the policy (every answer is equally likely under every reward), so it is worth 0."""
    mdp = decision_mdp()
    value = Belief.prior(mdp, samples=400, seed=0).informativeness("loss", range(mdp.n_states))
    assert value[0] > 0.1
    np.testing.assert_allclose(value[1:], 0.0, atol=1e-12)
    assert ask_states(value, [], 1, seed=5) == [0]
    with pytest.raises(BaltazarError, match="unknown measure 'gain'"):
        Belief.prior(mdp, samples=10).informativeness("gain", [0])


def test_birl_keeps_evenly_spaced_draws_of_its_posterior():
    mdp = grid_world()
    result = birl(mdp, Demonstration.from_pairs(mdp, [("00", "S")]), steps=1000, seed=0,
                  chains=4)
    kept = result.sample_rewards
    assert KEPT_SAMPLES / 2 < len(kept) <= KEPT_SAMPLES and kept.shape[1] == mdp.n_states
    assert result.sample_policies.shape == kept.shape
    assert np.abs(kept).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(kept.mean(axis=0), result.mean_reward, atol=0.1)
    posterior = Belief.posterior(mdp, result)
    frequency = (posterior.policies[:, :, None] == np.arange(4)).mean(axis=0)
    np.testing.assert_allclose(frequency, result.action_frequency, atol=0.1)


def test_the_teacher():
    mdp, teacher = grid_task(size=3, traps=())
    assert teacher.candidates == list(range(8))                # not the absorbing corner
    assert teacher.optimal[0].tolist() == [False, True, True, False]     # S or E
    rng = np.random.default_rng(0)
    assert teacher.shows(0, rng) == 1                          # the first optimal: S
    assert all(teacher.shows(0, rng, 1.0) in (0, 3) for _ in range(20))
    assert teacher.wrong_states(np.zeros(9, dtype=int), range(9)) == 8   # N is never optimal
    named = Teacher.from_actions(mdp, {"00": "E", "01": ["S", "E"]})
    assert named.policy[0] == 2 and named.candidates == [0, 1]
    with pytest.raises(BaltazarError, match="unknown action 'X'"):
        Teacher.from_actions(mdp, {"00": "X"})


def test_the_grid_task_teacher_heads_for_the_far_corner_around_the_trap():
    """grid_task's reward is 1 in the far corner "33" and -1 in "11": beside the corner the
    teacher steps into it, beside the trap it steps around it."""
    mdp, teacher = grid_task()

    def good(state):
        return [mdp.actions[a] for a in np.flatnonzero(teacher.optimal[mdp.state_index(state)])]

    assert good("32") == ["E"] and good("23") == ["S"]
    assert good("01") == ["E"] and good("10") == ["S"]          # not S, E into the trap
    assert good("00") == ["S", "E"] and good("33") == list(mdp.actions)   # absorbing


def test_the_default_measure_is_the_expected_loss_reduction():
    """On the 2 x 2 grid the two measures ask different first questions (the entropy the
    corner "00", where S and E are both optimal); a learner, and the loop, that are not
    told the measure ask by the loss."""
    mdp, teacher = grid_task(size=2, traps=())
    prior = Belief.prior(mdp, seed=0)
    states = teacher.candidates
    first = {m: Learner("active", states, [0], prior, m).next_states() for m in ASK_MEASURES}
    assert first["loss"] != first["entropy"] == [0]
    assert Learner("active", states, [0], prior).next_states() == first["loss"]
    asked = {m: asking_run(mdp, teacher, budget=1, seed=0, steps=50, measure=m)["steps"][0]
             ["state"] for m in ASK_MEASURES}
    assert asked["loss"] != asked["entropy"]
    assert asking_run(mdp, teacher, budget=1, seed=0, steps=50)["steps"][0]["state"] == \
        asked["loss"]


def decision_mdp(dummies=6) -> MDP:
    """One state where the choice matters ("a": left to a good state, right to a bad
    one, both absorbing), beside absorbing states where nothing does."""
    states = ("a", "good", "bad") + tuple(f"d{k}" for k in range(dummies))
    p = np.zeros((len(states), 2, len(states)))
    p[0, 0, 1] = p[0, 1, 2] = 1.0
    for x in range(1, len(states)):
        p[x, :, x] = 1.0
    return MDP(states, ("left", "right"), p, 0.9)


def test_asking_beats_a_random_order_where_it_must():
    """Every state can be asked, but only "a" is uncertain: the active learner asks it first
    and its policy is optimal from there; a random order reaches "a" later."""
    mdp = decision_mdp()
    teacher = Teacher.from_actions(mdp, {"a": "left"})
    everything = list(range(mdp.n_states))
    result = active_learning_curves(mdp, teacher, budget=6, runs=2, random_orders=6,
                                    candidates=everything, steps=400)
    active, random = result["active"], result["random"]
    assert [r["steps"][0]["state"] for r in active["runs"]] == ["a", "a"]
    assert active["demonstrations_to_optimal"]["values"] == [1, 1]
    assert all(n is None or n >= 1 for n in random["demonstrations_to_optimal"]["values"])
    assert random["demonstrations_to_optimal"]["median"] > 1
    assert result["ratio"] < 1 and result["candidates"] == list(mdp.states)
    json.dumps(result)                                              # JSON-able


def test_half_as_many_demonstrations_meets_the_goal():
    """One learner a strategy is enough. Seed 3: the random learner's policy is optimal
    from its 2nd demonstration on, the active one's from its 1st: a ratio of exactly 0.5,
    which meets the goal (at most half as many)."""
    mdp = decision_mdp(2)
    teacher = Teacher.from_actions(mdp, {"a": "left"})
    result = active_learning_curves(mdp, teacher, budget=3, runs=1, random_orders=1,
                                    candidates=list(range(mdp.n_states)), steps=200, seed=3)
    assert result["active"]["demonstrations_to_optimal"]["values"] == [1]
    assert result["random"]["demonstrations_to_optimal"]["values"] == [2]
    assert result["ratio"] == 0.5 and result["goal_met"]
    for runs, orders in ((0, 1), (1, 0)):
        with pytest.raises(BaltazarError, match="need runs >= 1 and random_orders >= 1"):
            active_learning_curves(mdp, teacher, budget=1, runs=runs, random_orders=orders)


def test_the_loop_is_seeded_and_spends_the_budget():
    mdp, teacher = grid_task(size=3, traps=())
    a = asking_run(mdp, teacher, "random", budget=4, seed=2, steps=300)
    b = asking_run(mdp, teacher, "random", budget=4, seed=2, steps=300)
    assert a == b and len(a["steps"]) == 4
    assert len({s["state"] for s in a["steps"]}) == 4             # one pass: no repeats
    wrong = asking_run(mdp, teacher, "active", budget=3, error_rate=1.0, seed=0, steps=300)
    assert len(wrong["steps"]) == 3 and all(s["error"] for s in wrong["steps"])
    assert all(mdp.actions.index(s["shown"]) not in np.flatnonzero(
        teacher.optimal[mdp.state_index(s["state"])]) for s in wrong["steps"])
    assert wrong["demonstrations_to_optimal"] is None


def test_a_random_learner_passes_over_every_state_before_repeating():
    learner = Learner("random", [3, 5, 7], [0])
    first = learner.next_states(5)
    assert sorted(first[:3]) == [3, 5, 7] and first[3] in (3, 5, 7)
    for x in first[:2]:
        learner.tell(x, None)
    assert learner.next_states(2) == first[2:4] and len(learner.demonstration) == 0
    with pytest.raises(BaltazarError, match="strategy"):
        Learner("greedy", [0], [0])


def test_confident_is_every_state_over_the_threshold():
    mdp = grid_world()
    demo = Demonstration(np.arange(8), np.array([1, 1, 1, 1, 1, 1, 2, 2]))
    result = birl(mdp, demo, steps=1500, seed=0)
    low = float(result.confidence[:8].min())
    assert confident(result, range(8), low) and not confident(result, range(8), low + 1e-6)
