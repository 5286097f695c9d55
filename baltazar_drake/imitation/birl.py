"""Bayesian inverse reinforcement learning (§5.3.2; Ramachandran & Amir 2007, PolicyWalk).

The likelihood of a demonstration H under a reward r is Π_i softmax(η Q_r(x_i, ·))[a_i]. The
posterior over rewards on the grid {-Rmax, -Rmax + δ, ..., Rmax}^X (uniform prior) is sampled
by a random walk that moves one state's reward by ±δ; a move off the grid is rejected, so
the proposal is symmetric and the Metropolis-Hastings acceptance is min(1, L(r')/L(r)).

PolicyWalk's saving: a chain keeps the optimal policy π of its current reward. For a proposal
r', Q^π_{r'} is linear in r' (Q = r + γ P (I - γ P_π)^-1 r), so it costs one matrix product
with a matrix cached per policy; only when π is no longer greedy for r' is policy iteration
redone, warm-started from π.

Chains run in lockstep as one batch (B chains: several per demonstration, and many
demonstrations at once in the Fig. 5.16 sweep), so that each step is a handful of numpy
operations on (B, S, A) arrays. Each chain draws from its own generator: its trajectory does
not depend on the rest of the batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.mdp import (MDP, Demonstration, bellman_system, greedy,
                                          policy_iteration, policy_iteration_batch)

DEFAULT_ETA = 5.0
DEFAULT_STEPS = 5000
DEFAULT_CHAINS = 4
DEFAULT_R_MAX = 1.0
DEFAULT_DELTA = 0.1
KEPT_SAMPLES = 500       # at most this many rewards kept per result, evenly spaced


def _log_softmax(scaled: np.ndarray) -> np.ndarray:
    top = scaled.max(axis=-1, keepdims=True)
    return scaled - top - np.log(np.exp(scaled - top).sum(axis=-1, keepdims=True))


def shown_probability(q: np.ndarray, eta: float) -> np.ndarray:
    """softmax(η Q(x, ·)) over the last axis: the probability that the demonstrator shows
    each action in x, under the reward whose Q-values are q (the likelihood's model)."""
    return np.exp(_log_softmax(eta * np.asarray(q)))


def log_likelihood(q: np.ndarray, counts: np.ndarray, eta: float) -> np.ndarray:
    """log L_r(H) = Σ_{x,a} n[x,a] (η Q(x,a) - log Σ_b e^{η Q(x,b)}), over trailing (S, A)."""
    return np.sum(counts * _log_softmax(eta * q), axis=(-2, -1))


def log_acceptance(log_lik_current, log_lik_proposed) -> np.ndarray:
    """Metropolis-Hastings with a symmetric proposal and a uniform prior: log min(1, L'/L),
    elementwise. The sampler accepts where log u < log_acceptance, u ~ U[0, 1)."""
    return np.minimum(0.0, np.subtract(log_lik_proposed, log_lik_current))


@dataclass(frozen=True)
class BirlResult:
    """The posterior over rewards, summarised. The learned policy is the posterior-mean reward's
    (robust where many rewards explain the demonstration equally well); the MAP reward, the
    chapter's estimator, is kept beside it.

    Attributes:
        mean_reward: The posterior mean reward per state, over the samples after burn-in.
        mean_policy: π of the posterior-mean reward, action indices: the learned policy.
        map_reward: The most probable reward visited, per state.
        map_policy: π of the MAP reward, action indices.
        map_log_likelihood: The log-likelihood of the demonstration under the MAP reward.
        action_frequency: (S, A): the share of samples whose policy takes a in x.
        acceptance_rate: The share of proposals accepted, over all chains.
        policy_iterations: How often a policy had to be recomputed.
        steps: PolicyWalk steps per chain.
        chains: The number of chains pooled.
        sample_rewards: (K, S): rewards the chains visited after burn-in, evenly spaced
            (at most KEPT_SAMPLES, more than half as many when there are): draws from the
            posterior, for what-if questions (`imitation.active.Belief`).
        sample_policies: (K, S): their optimal policies.
    """

    mean_reward: np.ndarray       # posterior mean over the samples after burn-in
    mean_policy: np.ndarray       # π of the posterior-mean reward: the learned policy
    map_reward: np.ndarray        # the most probable reward visited
    map_policy: np.ndarray        # π of the MAP reward
    map_log_likelihood: float
    action_frequency: np.ndarray  # (S, A): share of samples whose policy takes a in x
    acceptance_rate: float
    policy_iterations: int        # how often a policy had to be recomputed
    steps: int                    # per chain
    chains: int
    sample_rewards: np.ndarray    # (K, S) posterior draws after burn-in
    sample_policies: np.ndarray   # (K, S) their optimal policies

    @property
    def confidence(self) -> np.ndarray:
        """Per state: the posterior share of rewards whose policy takes the learned action."""
        return self.action_frequency[np.arange(len(self.mean_policy)), self.mean_policy]

    def to_json(self, mdp: MDP) -> dict:
        """What `baltazar imitate --json` prints: `policy` and `reward` are the learned ones.

        Args:
            mdp: The MDP the result is for (its names label the states and actions).

        Returns:
            A JSON-ready dict: "policy", "reward" and "confidence" per state name, the MAP's
            "map_policy", "map_reward" and "map_log_likelihood", and the sampler's
            "acceptance_rate", "policy_iterations", "steps" and "chains".
        """
        def per_state(values):
            return {s: float(v) for s, v in zip(mdp.states, values)}

        return {"policy": mdp.named_policy(self.mean_policy),
                "reward": per_state(self.mean_reward),
                "confidence": per_state(self.confidence),
                "map_policy": mdp.named_policy(self.map_policy),
                "map_reward": per_state(self.map_reward),
                "map_log_likelihood": self.map_log_likelihood,
                "acceptance_rate": self.acceptance_rate,
                "policy_iterations": self.policy_iterations,
                "steps": self.steps, "chains": self.chains}

    def format(self, mdp: MDP) -> str:
        """One line per state: the learned action, its posterior share, the reward, the MAP's.

        Args:
            mdp: The MDP the result is for.

        Returns:
            The table as text, with a closing line on the sampler.
        """
        width = max(len(s) for s in mdp.states) + 2
        lines = [f"{'state':<{width}}{'action':<8}{'conf.':>6}{'reward':>8}   MAP action"]
        for x, state in enumerate(mdp.states):
            lines.append(f"{state:<{width}}{mdp.actions[self.mean_policy[x]]:<8}"
                         f"{self.confidence[x]:6.2f}{self.mean_reward[x]:8.2f}   "
                         f"{mdp.actions[self.map_policy[x]]}")
        lines.append(f"{self.chains} chains x {self.steps} steps, acceptance "
                     f"{self.acceptance_rate:.2f}, policy iteration redone "
                     f"{self.policy_iterations} times")
        return "\n".join(lines)


# --------------------------------------------------------------------------- batched pieces

def _gain(mdp: MDP, policies: np.ndarray) -> np.ndarray:
    """(B, S*A, S) maps G with Q^π_r = r + G r for each policy: γ P (I - γ P_π)^-1."""
    p = mdp.continuation.reshape(mdp.n_states * mdp.n_actions, mdp.n_states)
    return mdp.gamma * (p @ np.linalg.inv(bellman_system(mdp, policies)))


def _q(gain: np.ndarray, rewards: np.ndarray, n_actions: int) -> np.ndarray:
    b, n = rewards.shape
    return rewards[:, :, None] + (gain @ rewards[:, :, None]).reshape(b, n, n_actions)


def _seed_sequence(seed) -> np.random.SeedSequence:
    """A fresh SeedSequence (spawning from the caller's own would change it between calls)."""
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key)
    return np.random.SeedSequence(seed)


def _check(r_max: float, delta: float, eta: float, steps: int, chains: int, burn_in: int
           ) -> int:
    levels = 2 * r_max / delta
    if not (r_max > 0 and delta > 0 and abs(levels - round(levels)) < 1e-9):
        raise BaltazarError(f"reward grid: r_max = {r_max} and delta = {delta} must be positive "
                            "with 2 r_max a whole number of steps delta")
    if not eta > 0 or steps < 1 or chains < 1:
        raise BaltazarError(f"BIRL needs eta > 0, steps >= 1 and chains >= 1 (got eta = {eta}, "
                            f"steps = {steps}, chains = {chains})")
    if not 0 <= burn_in < steps:
        raise BaltazarError(f"burn_in = {burn_in} must lie in [0, steps = {steps})")
    return int(round(levels))


def birl_batch(mdp: MDP, demos: Sequence[Demonstration], seeds: Sequence,
               eta: float = DEFAULT_ETA, steps: int = DEFAULT_STEPS,
               chains: int = DEFAULT_CHAINS, r_max: float = DEFAULT_R_MAX,
               delta: float = DEFAULT_DELTA, burn_in: int | None = None) -> list[BirlResult]:
    """BIRL for several demonstrations at once, `chains` PolicyWalk chains each (pooled);
    `seeds[k]` (an int, a tuple of ints or a SeedSequence) makes demonstration k's result
    reproducible on its own. `burn_in` (per chain) defaults to a fifth of the steps."""
    burn_in = steps // 5 if burn_in is None else burn_in
    n_levels = _check(r_max, delta, eta, steps, chains, burn_in)
    if len(demos) != len(seeds):
        raise BaltazarError(f"{len(demos)} demonstrations but {len(seeds)} seeds")
    for k, demo in enumerate(demos):
        if len(demo) == 0:
            raise BaltazarError(f"demonstration {k} is empty: BIRL needs at least one "
                                "state-action pair")
    n, n_a = mdp.n_states, mdp.n_actions
    counts = np.repeat(np.stack([d.counts(mdp) for d in demos]), chains, axis=0)   # (B, S, A)
    rngs = [np.random.default_rng(s) for seed in seeds for s in _seed_sequence(seed).spawn(chains)]
    b = len(rngs)
    level = np.stack([g.integers(0, n_levels + 1, n) for g in rngs])
    coords = np.stack([g.integers(0, n, steps) for g in rngs])
    moves = np.stack([g.choice(np.array([-1, 1]), steps) for g in rngs])
    log_u = np.log(np.stack([g.random(steps) for g in rngs]))

    reward = -r_max + delta * level
    policy, q = policy_iteration_batch(mdp, reward, np.zeros((b, n), dtype=np.int64))
    gain = _gain(mdp, policy)
    log_lik = log_likelihood(q, counts, eta)
    best_ll, best_reward, best_policy = log_lik.copy(), reward.copy(), policy.copy()

    chain = np.arange(b)
    accepted = np.zeros(b, dtype=np.int64)
    recomputed = np.zeros(b, dtype=np.int64)
    reward_sum = np.zeros((b, n))
    frequency = np.zeros((b * n, n_a))
    flat_rows = np.arange(b * n)
    every = -(-chains * (steps - burn_in) // KEPT_SAMPLES)      # ceil: at most KEPT_SAMPLES
    kept_rewards, kept_policies = [], []
    for t in range(steps):
        i = coords[:, t]
        target = level[chain, i] + moves[:, t]
        inside = (target >= 0) & (target <= n_levels)
        proposal = reward.copy()
        proposal[chain, i] = np.where(inside, -r_max + delta * target, reward[chain, i])
        q_new = _q(gain, proposal, n_a)
        new_policy = policy
        stale = np.flatnonzero(inside & np.any(greedy(q_new, policy) != policy, axis=1))
        if stale.size:
            recomputed[stale] += 1
            new_policy = policy.copy()
            new_policy[stale], q_new[stale] = policy_iteration_batch(
                mdp, proposal[stale], policy[stale])
        ll_new = log_likelihood(q_new, counts, eta)
        accept = inside & (log_u[:, t] < log_acceptance(log_lik, ll_new))
        if accept.any():
            accepted += accept
            level[chain[accept], i[accept]] = target[accept]
            reward[accept], log_lik[accept] = proposal[accept], ll_new[accept]
            moved = np.flatnonzero(accept & np.any(new_policy != policy, axis=1))
            if moved.size:
                policy[moved] = new_policy[moved]
                gain[moved] = _gain(mdp, policy[moved])
            better = accept & (log_lik > best_ll)
            best_ll[better], best_reward[better] = log_lik[better], reward[better]
            best_policy[better] = policy[better]
        if t >= burn_in:
            reward_sum += reward
            frequency[flat_rows, policy.ravel()] += 1.0
            if (t - burn_in) % every == 0:
                kept_rewards.append(reward.copy())
                kept_policies.append(policy.copy())

    kept = chains * (steps - burn_in)
    frequency = frequency.reshape(len(demos), chains * n, n_a)
    kept_rewards, kept_policies = np.stack(kept_rewards, 1), np.stack(kept_policies, 1)
    results = []
    for k in range(len(demos)):
        block = slice(k * chains, (k + 1) * chains)
        top = k * chains + int(np.argmax(best_ll[block]))
        mean_reward = reward_sum[block].sum(axis=0) / kept
        results.append(BirlResult(
            mean_reward=mean_reward, mean_policy=policy_iteration(mdp, mean_reward).policy,
            map_reward=best_reward[top], map_policy=best_policy[top],
            map_log_likelihood=float(best_ll[top]),
            action_frequency=frequency[k].reshape(chains, n, n_a).sum(axis=0) / kept,
            acceptance_rate=float(accepted[block].sum()) / (chains * steps),
            policy_iterations=int(recomputed[block].sum()), steps=steps, chains=chains,
            sample_rewards=kept_rewards[block].reshape(-1, n),
            sample_policies=kept_policies[block].reshape(-1, n)))
    return results


def birl(mdp: MDP, demo: Demonstration, eta: float = DEFAULT_ETA, steps: int = DEFAULT_STEPS,
         seed: int = 0, chains: int = DEFAULT_CHAINS, r_max: float = DEFAULT_R_MAX,
         delta: float = DEFAULT_DELTA, burn_in: int | None = None) -> BirlResult:
    """The reward and policy that a demonstration suggests (§5.3.2), from `chains` PolicyWalk
    chains of `steps` steps started at uniformly drawn grid rewards.

    Args:
        mdp: The task's MDP.
        demo: The demonstration, at least one state-action pair.
        eta: The confidence in the demonstrator: η of the likelihood softmax(η Q_r).
        steps: PolicyWalk steps per chain.
        seed: The random seed; each chain's generator is spawned from it.
        chains: The number of chains, pooled.
        r_max: The reward grid's bound: rewards lie in [-r_max, r_max].
        delta: The grid's step; 2 r_max must be a whole number of steps.
        burn_in: Steps per chain left out of the summaries; None: a fifth of `steps`.

    Returns:
        The BirlResult: the learned (posterior-mean) and MAP rewards and policies.

    Raises:
        BaltazarError: A grid that is not as above; eta <= 0, steps < 1 or chains < 1;
            burn_in outside [0, steps); an empty demonstration.
    """
    return birl_batch(mdp, [demo], [seed], eta, steps, chains, r_max, delta, burn_in)[0]
