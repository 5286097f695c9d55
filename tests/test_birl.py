"""BIRL: the likelihood and the Metropolis-Hastings acceptance against direct computation, the
sampler against the exact posterior of a tiny MDP, and recovery of an optimal policy."""

import itertools

import numpy as np
import pytest

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.birl import birl, birl_batch, log_acceptance, log_likelihood
from baltazar_drake.imitation.mdp import (Demonstration, grid_world, optimal_actions,
                                          policy_iteration, value_iteration)
from test_mdp import two_state_mdp


def test_likelihood_is_the_product_of_softmaxes():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(4, 3))
    pairs = [(0, 1), (0, 1), (2, 0), (3, 2)]
    counts = np.zeros((4, 3))
    for x, a in pairs:
        counts[x, a] += 1
    eta = 2.5
    direct = np.prod([np.exp(eta * q[x, a]) / np.exp(eta * q[x]).sum() for x, a in pairs])
    assert log_likelihood(q, counts, eta) == pytest.approx(np.log(direct), rel=1e-12)
    # Batched over leading axes, and stable where exp(η Q) overflows.
    both = log_likelihood(np.stack([q, 1000 * q]), np.stack([counts, counts]), eta)
    assert both[0] == pytest.approx(np.log(direct)) and np.isfinite(both[1])


def test_acceptance_is_the_likelihood_ratio_capped_at_one():
    """log min(1, L'/L) per chain: the sampler accepts where log u is below it."""
    current = np.array([-3.0, -1.0, -1.0, -np.inf])
    proposed = np.array([-1.0, -3.0, -1.0, -2.0])
    np.testing.assert_array_equal(log_acceptance(current, proposed), [0.0, -2.0, 0.0, 0.0])
    assert np.exp(log_acceptance(-1.0, -3.0)) == pytest.approx(np.exp(-2.0))


def test_sampler_matches_the_exact_posterior():
    """On a 3 x 3 reward grid the posterior can be enumerated; PolicyWalk's posterior mean must
    match it (a wrong acceptance rule, or a proposal that is not symmetric at the edges of the
    grid, shifts it)."""
    mdp = two_state_mdp()
    demo = Demonstration.from_pairs(mdp, [("s0", "go"), ("s0", "go"), ("s1", "stay")])
    eta, grid = 1.5, (-1.0, 0.0, 1.0)
    counts = demo.counts(mdp)
    rewards = np.array(list(itertools.product(grid, grid)))
    log_post = np.array([log_likelihood(policy_iteration(mdp, r).q, counts, eta)
                         for r in rewards])
    post = np.exp(log_post - log_post.max())
    post /= post.sum()
    exact_mean = post @ rewards
    result = birl(mdp, demo, eta=eta, steps=20_000, seed=5, chains=4, r_max=1.0, delta=1.0,
                  burn_in=500)
    np.testing.assert_allclose(result.mean_reward, exact_mean, atol=0.03)
    # The MAP is the grid's most probable reward.
    assert result.map_log_likelihood == pytest.approx(log_post.max())
    assert 0.0 < result.acceptance_rate < 1.0
    # Every kept sample has one action per state: frequencies over the kept samples sum to 1.
    np.testing.assert_allclose(result.action_frequency.sum(axis=1), 1.0, atol=1e-12)


def test_map_is_the_best_reward_of_all_chains():
    """Short chains on a big grid find different bests; the MAP is the best of them (chain 0
    runs the same walk alone), and its likelihood is that of the MAP reward."""
    mdp = grid_world()
    demo = Demonstration.from_pairs(mdp, [("00", "E"), ("01", "S"), ("11", "S")])
    pooled = birl(mdp, demo, steps=40, seed=0, chains=4)
    first = birl(mdp, demo, steps=40, seed=0, chains=1)
    assert pooled.map_log_likelihood > first.map_log_likelihood
    for r in (pooled, first):
        q = policy_iteration(mdp, r.map_reward).q
        assert log_likelihood(q, demo.counts(mdp), 5.0) == pytest.approx(r.map_log_likelihood)


def test_birl_recovers_the_optimal_policy_from_its_demonstration():
    mdp = grid_world()
    true_reward = np.zeros(mdp.n_states)
    true_reward[-1] = 1.0
    truth = value_iteration(mdp, true_reward)
    good = optimal_actions(truth.q)
    demo = Demonstration(np.arange(mdp.n_states - 1), truth.policy[:-1])
    result = birl(mdp, demo, eta=5.0, steps=3000, seed=0)
    for policy in (result.mean_policy, result.map_policy):
        assert all(policy[x] in good[x] for x in range(mdp.n_states - 1))
    assert result.confidence[:-1].min() > 0.5
    # PolicyWalk redoes policy iteration only when the policy stops being greedy.
    assert 0 < result.policy_iterations < result.steps * result.chains


def test_seeded_and_independent_of_the_batch():
    mdp = grid_world()
    demo = Demonstration.from_pairs(mdp, [("00", "E"), ("01", "S"), ("11", "S")])
    other = Demonstration.from_pairs(mdp, [("00", "S")])
    a = birl(mdp, demo, steps=400, seed=7)
    b = birl(mdp, demo, steps=400, seed=7)
    c = birl(mdp, demo, steps=400, seed=8)
    np.testing.assert_array_equal(a.mean_reward, b.mean_reward)
    assert not np.array_equal(a.mean_reward, c.mean_reward)
    batched = birl_batch(mdp, [other, demo], [1, 7], steps=400)[1]
    np.testing.assert_array_equal(batched.mean_reward, a.mean_reward)
    np.testing.assert_array_equal(batched.map_reward, a.map_reward)


def test_the_defaults_are_the_documented_settings():
    """birl without settings is seed 0, 4 chains of 5000 steps, a fifth of them burn-in,
    eta 5 on the grid [-1, 1] in steps of 0.1."""
    mdp = two_state_mdp()
    demo = Demonstration.from_pairs(mdp, [("s0", "go"), ("s1", "stay")])
    default = birl(mdp, demo)
    explicit = birl(mdp, demo, eta=5.0, steps=5000, seed=0, chains=4, r_max=1.0, delta=0.1,
                    burn_in=1000)
    assert (default.chains, default.steps) == (4, 5000)
    np.testing.assert_array_equal(default.sample_rewards, explicit.sample_rewards)
    np.testing.assert_array_equal(default.mean_reward, explicit.mean_reward)


def test_a_chain_is_thinned_to_at_most_500_draws():
    """500 steps after burn-in are all kept (the draws are then the chain itself: their mean
    is the posterior mean, their policies the action frequencies); 501 keep every second."""
    mdp = two_state_mdp()
    demo = Demonstration.from_pairs(mdp, [("s0", "go"), ("s1", "stay")])
    every = birl(mdp, demo, steps=500, burn_in=0, chains=1, seed=2)
    assert every.sample_rewards.shape == every.sample_policies.shape == (500, 2)
    np.testing.assert_allclose(every.sample_rewards.mean(axis=0), every.mean_reward)
    frequency = (every.sample_policies[:, :, None] == np.arange(2)).mean(axis=0)
    np.testing.assert_allclose(frequency, every.action_frequency)
    assert len(birl(mdp, demo, steps=501, burn_in=0, chains=1, seed=2).sample_rewards) == 251


def test_result_as_json():
    mdp = two_state_mdp()
    result = birl(mdp, Demonstration.from_pairs(mdp, [("s0", "go")]), steps=200)
    out = result.to_json(mdp)
    assert set(out["policy"]) == {"s0", "s1"} and out["policy"]["s0"] == "go"
    assert set(out["reward"]) == {"s0", "s1"}
    assert all(0.0 <= c <= 1.0 for c in out["confidence"].values())
    text = result.format(mdp)
    assert "s0" in text and "go" in text and "acceptance" in text


@pytest.mark.parametrize("kwargs, message", [
    ({"delta": 0.3}, "reward grid"),
    ({"r_max": -1.0}, "reward grid"),
    ({"eta": 0.0}, "eta > 0"),
    ({"steps": 0}, "steps >= 1"),
    ({"chains": 0}, "chains >= 1"),
    ({"steps": 10, "burn_in": 10}, "burn_in"),
])
def test_bad_settings(kwargs, message):
    mdp = two_state_mdp()
    with pytest.raises(BaltazarError, match=message):
        birl(mdp, Demonstration.from_pairs(mdp, [("s0", "go")]), **kwargs)


def test_empty_demonstration():
    mdp = two_state_mdp()
    empty = Demonstration(np.array([], dtype=np.int64), np.array([], dtype=np.int64))
    with pytest.raises(BaltazarError, match="empty"):
        birl(mdp, empty)
