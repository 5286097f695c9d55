"""Active BIRL: the learner asks for a demonstration where its posterior says one is worth the
most (after Lopes, Melo & Montesano, "Active learning for reward estimation in inverse
reinforcement learning", ECML PKDD 2009, who ask where the optimal action is least sure).

The learner's belief (`Belief`) is a set of reward draws: uniform on BIRL's grid before any
demonstration, BIRL's kept draws after (`BirlResult.sample_rewards`), each with its optimal
policy and Q-values. Two measures of what a demonstration in state x is worth
(`Belief.informativeness`):

- "loss" (the default): the expected reduction of the learned policy's wrong states. The
  learned policy is BIRL's, the posterior-mean reward's; a state counts as wrong with the
  posterior probability that its action is not optimal there. For each answer a, the
  posterior after (x, a) is the draws reweighted by BIRL's likelihood softmax(η Q(x, ·))[a]
  (importance weights: no new BIRL run), its mean reward solved for its policy; the answer's
  probability is that likelihood averaged over the draws. The measure looks at what a
  question changes in the policy the learner will act on, which is what it is judged by.
- "entropy": the entropy of the optimal action, H(x) = -Σ_a p(a | x) log p(a | x) with
  p(a | x) = `BirlResult.action_frequency[x, a]`: Lopes, Melo and Montesano's measure for a
  deterministic optimal policy. It says how unsure the learner is in x, not how much the
  answer tells about the rest of the policy: the states where most actions can be optimal
  come first, which are not the ones that fix the policy.

Who is asked again. A state already asked (demonstrated) is asked again only when no other
state is worth anything (value > VALUE_TOLERANCE); among equal values the order is a
permutation drawn from the seed. Before any demonstration the belief is the prior
(`Belief.prior`), so the first question is an active one too.

The loop (`asking_run`, `active_learning_curves`): a teacher shows its action in the asked
state, replaced with probability `error_rate` by a uniformly drawn non-optimal one (a
recognition error, as in Fig. 5.16); BIRL learns from the pairs so far and the learner asks
again, up to a budget. A random learner asks the same states in a random order (a fresh
permutation after each pass). The measurement: after how many demonstrations the learned
(posterior-mean) policy is optimal in every state that can be asked and stays so to the
budget. The first demonstration after which it is optimal is reported beside it, but it is
a poor measure alone: with few pairs most states' posterior-mean rewards are near 0 and the
policy of that mean turns with BIRL's samples, optimal after one demonstration by chance and
wrong after the next. The learner cannot know the teacher's policy; it is `confident` when
every such state's posterior share of its learned action is at least a threshold (the stop
of `baltazar teach`), also reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.birl import (DEFAULT_DELTA, DEFAULT_ETA, DEFAULT_R_MAX,
                                           DEFAULT_STEPS, BirlResult, birl_batch,
                                           shown_probability)
from baltazar_drake.imitation.mdp import (MDP, Demonstration, grid_world, optimal_actions,
                                          policy_iteration, policy_iteration_batch)

STRATEGIES = ("active", "random")
ASK_MEASURES = ("loss", "entropy")   # `Belief.informativeness`; the first is the default
VALUE_TOLERANCE = 1e-9        # at most this is nothing to learn (and equal values tie)
DEFAULT_CONFIDENCE = 0.9      # `confident`: every askable state's learned action at least this
PRIOR_SAMPLES = 2000          # rewards drawn from the prior for the first question
LOOP_CHAINS = 2               # BIRL chains per update in the loop (as `baltazar imitate`)
DEFAULT_RUNS = 5              # learners per strategy in `active_learning_curves`


# --------------------------------------------------------------------------- the question

def action_entropy(frequency: np.ndarray) -> np.ndarray:
    """The entropy of the optimal action per state under the posterior.

    Args:
        frequency: (S, A): the posterior share of the optimal action a in state x
            (`BirlResult.action_frequency`), rows summing to 1.

    Returns:
        (S,) entropies in nats, >= 0.
    """
    f = np.asarray(frequency, dtype=float)
    logs = np.log(np.where(f > 0, f, 1.0))
    return np.maximum(0.0, -(f * logs).sum(axis=1))


@dataclass(frozen=True, eq=False)
class Belief:
    """What the learner believes of the reward: draws from its posterior (the prior before
    any demonstration) with their optimal policies and Q-values, and the optimal action's
    posterior share per state.

    Attributes:
        mdp: The MDP.
        rewards: (K, S) reward draws.
        policies: (K, S) their optimal policies.
        q: (K, S, A) their Q-values.
        frequency: (S, A) the posterior share of each optimal action.
    """

    mdp: MDP
    rewards: np.ndarray
    policies: np.ndarray
    q: np.ndarray
    frequency: np.ndarray

    @staticmethod
    def prior(mdp: MDP, samples: int = PRIOR_SAMPLES, seed=0, r_max: float = DEFAULT_R_MAX,
              delta: float = DEFAULT_DELTA) -> "Belief":
        """The belief before any demonstration: rewards drawn uniformly from BIRL's grid (ties
        in their policies keep the first action, as a BIRL chain started there does).

        Args:
            mdp: The MDP.
            samples: How many rewards to draw.
            seed: Their seed.
            r_max: The grid's bound, as BIRL's.
            delta: The grid's step, as BIRL's.
        """
        levels = int(round(2 * r_max / delta))
        rng = np.random.default_rng(seed)
        rewards = -r_max + delta * rng.integers(0, levels + 1, (int(samples), mdp.n_states))
        policies, q = policy_iteration_batch(mdp, rewards,
                                             np.zeros(rewards.shape, dtype=np.int64))
        frequency = (policies[:, :, None] == np.arange(mdp.n_actions)).mean(axis=0)
        return Belief(mdp, rewards, policies, q, frequency)

    @staticmethod
    def posterior(mdp: MDP, result: BirlResult) -> "Belief":
        """The belief after a BIRL run: its kept draws (`BirlResult.sample_rewards`) and its
        action frequencies over every step after burn-in."""
        policies, q = policy_iteration_batch(mdp, result.sample_rewards,
                                             result.sample_policies)
        return Belief(mdp, result.sample_rewards, policies, q, result.action_frequency)

    def wrong_now(self, judged: Sequence[int]) -> float:
        """The expected number of `judged` states in which the learned policy (the
        posterior-mean reward's, as BIRL's) takes a non-optimal action, over the draws."""
        judged = np.asarray(judged, int)
        learned = policy_iteration(self.mdp, self.rewards.mean(axis=0)).policy
        return float(len(judged) - (self.policies[:, judged] == learned[judged]).mean(axis=0).sum())

    def expected_loss_reduction(self, judged: Sequence[int], eta: float = DEFAULT_ETA
                                ) -> np.ndarray:
        """Per state x, how many fewer of the `judged` states the learned policy is expected
        to get wrong after a demonstration in x: the wrong states now less their expectation
        over the answer a ~ P(a | x) (BIRL's likelihood, averaged over the draws), each
        answer's posterior the draws reweighted by its likelihood.

        Args:
            judged: The state indices whose actions count (those that can be asked).
            eta: BIRL's confidence in the demonstrator.

        Returns:
            (S,) expected reductions (the policy's expected wrong states, not entropies).
        """
        judged = np.asarray(judged, int)
        n_draws, n, n_a = self.q.shape
        weights = shown_probability(self.q, eta).reshape(n_draws, n * n_a)   # per (x, a)
        answer = weights.mean(axis=0)
        weights = weights / weights.sum(axis=0)
        chosen = (self.policies[:, judged, None] == np.arange(n_a)).astype(float)
        share = np.einsum("kc,kja->cja", weights, chosen)          # (S*A, J, A) after (x, a)
        learned, _ = policy_iteration_batch(self.mdp, weights.T @ self.rewards,
                                            np.zeros((n * n_a, n), dtype=np.int64))
        right = np.take_along_axis(share, learned[:, judged, None], axis=2)[..., 0].sum(axis=1)
        expected = (answer * (len(judged) - right)).reshape(n, n_a).sum(axis=1)
        return self.wrong_now(judged) - expected

    def informativeness(self, measure: str, judged: Sequence[int],
                        eta: float = DEFAULT_ETA) -> np.ndarray:
        """Per state, what a demonstration there is worth under `measure` ("loss": the
        expected reduction of the learned policy's wrong states, `expected_loss_reduction`;
        "entropy": the entropy of the optimal action, `action_entropy`). Higher is more
        informative; 0 or less, nothing to learn.

        Raises:
            BaltazarError: An unknown measure.
        """
        if measure == "loss":
            return self.expected_loss_reduction(judged, eta)
        if measure == "entropy":
            return action_entropy(self.frequency)
        raise BaltazarError(f"unknown measure {measure!r}; the measures are {list(ASK_MEASURES)}")


def check_ask_count(k: int, n: int, what: str = "K") -> int:
    """K, the number of states to ask for, checked against the n that can be asked.

    Args:
        k: The number asked for.
        n: How many states can be asked.
        what: Its name in the message (e.g. the command's option).

    Returns:
        k as an int.

    Raises:
        BaltazarError: k is negative or more than n.
    """
    if not 0 <= int(k) <= n:
        raise BaltazarError(f"cannot ask for {k} states ({what}): give 0 to {n}, the "
                            "number of states that can be asked")
    return int(k)


def ask_states(value: np.ndarray, asked, k: int, seed=0,
               candidates: Sequence[int] | None = None) -> list[int]:
    """The k states whose demonstration would tell the most, most informative first.

    States are ranked by `value` (`Belief.informativeness`), highest first, states already
    asked after every informative state not yet asked; equal values (within
    VALUE_TOLERANCE) in the order of a permutation drawn from `seed`.

    Args:
        value: (S,) what a demonstration in each state is worth; 0 or less: nothing.
        asked: The state indices already asked or demonstrated (repeats allowed).
        k: How many states to return, 0 <= k <= len(candidates).
        seed: The seed of the tie-breaking permutation (an int or a sequence of ints).
        candidates: The state indices that can be asked; None: every state.

    Returns:
        k distinct state indices.

    Raises:
        BaltazarError: k out of range.
    """
    value = np.asarray(value, dtype=float)
    pool = np.arange(len(value)) if candidates is None else np.asarray(candidates, int)
    k = check_ask_count(k, len(pool))
    rank = np.random.default_rng(seed).permutation(len(value))
    seen = set(int(x) for x in np.asarray(asked, dtype=int).ravel())
    level = np.round(value / VALUE_TOLERANCE) * VALUE_TOLERANCE
    again = np.array([x in seen or level[x] <= 0 for x in pool])
    order = np.lexsort((rank[pool], -level[pool], again))
    return [int(x) for x in pool[order[:k]]]


def confident(result: BirlResult, states: Sequence[int],
              threshold: float = DEFAULT_CONFIDENCE) -> bool:
    """Whether the learner may stop asking: in every state of `states`, the posterior share of
    its learned action (`BirlResult.confidence`) is at least `threshold`.

    Args:
        result: The last BIRL result.
        states: The state indices that can be asked.
        threshold: The share required, in (0, 1].

    Returns:
        True when confident.
    """
    return bool(np.all(result.confidence[np.asarray(states, int)] >= threshold))


# --------------------------------------------------------------------------- the teacher

@dataclass(frozen=True, eq=False)
class Teacher:
    """What the demonstrator shows, and which actions are optimal.

    Attributes:
        policy: (S,) the action index the teacher shows in each state.
        optimal: (S, A) booleans: the optimal actions of each state (the shown one among
            them); a state where every action is optimal needs no demonstration.
    """

    policy: np.ndarray
    optimal: np.ndarray

    @staticmethod
    def from_actions(mdp: MDP, actions: Mapping[str, str | Sequence[str]]) -> "Teacher":
        """A teacher from state names to its optimal action or actions.

        Args:
            mdp: The MDP the names are of.
            actions: state -> action (a policy file's mapping) or a sequence of optimal
                actions (e.g. the chapter's `OPTIMAL_ACTIONS`); the teacher shows the first.
                In a state not listed every action is optimal.

        Returns:
            The Teacher.

        Raises:
            BaltazarError: An unknown state or action.
        """
        policy = np.zeros(mdp.n_states, dtype=np.int64)
        optimal = np.ones((mdp.n_states, mdp.n_actions), dtype=bool)
        for state, good in actions.items():
            good = [good] if isinstance(good, str) else list(good)
            if not good:
                raise BaltazarError(f"the teacher lists no action for state {state!r}")
            x = mdp.state_index(state)
            indices = [mdp.action_index(a) for a in good]
            policy[x] = indices[0]
            optimal[x] = False
            optimal[x, indices] = True
        return Teacher(policy, optimal)

    @property
    def candidates(self) -> list[int]:
        """The states where a demonstration matters: some action is not optimal."""
        return [int(x) for x in np.flatnonzero(~self.optimal.all(axis=1))]

    def shows(self, state: int, rng: np.random.Generator, error_rate: float = 0.0) -> int:
        """The action seen in `state`: the teacher's, or with probability `error_rate` a
        uniformly drawn non-optimal one (a recognition error).

        Args:
            state: The state index.
            rng: The generator of the errors.
            error_rate: The probability of an error, in [0, 1].

        Returns:
            An action index.
        """
        wrong = np.flatnonzero(~self.optimal[state])
        if rng.random() < error_rate and wrong.size:
            return int(wrong[rng.integers(wrong.size)])
        return int(self.policy[state])

    def wrong_states(self, policy: np.ndarray, states: Sequence[int]) -> int:
        """How many of `states` the policy takes a non-optimal action in.

        Args:
            policy: (S,) action indices.
            states: The state indices judged.

        Returns:
            The count.
        """
        states = np.asarray(states, int)
        return int(np.sum(~self.optimal[states, np.asarray(policy)[states]]))


# --------------------------------------------------------------------------- one learner

class Learner:
    """One learner's questions and the pairs it was shown.

    Active: the top state of `ask_states` under `measure` on its last belief (the prior
    before the first demonstration), the tie-breaking permutation drawn from (seed,
    question). Random: the candidates in a random order from its seed, a fresh permutation
    per pass.
    """

    def __init__(self, strategy: str, candidates: Sequence[int], seed: Sequence[int],
                 prior: Belief | None = None, measure: str = ASK_MEASURES[0],
                 eta: float = DEFAULT_ETA):
        """
        Args:
            strategy: "active" or "random".
            candidates: The state indices it may ask (and whose actions count).
            seed: Its seed, a sequence of ints.
            prior: `Belief.prior`: needed by an active learner.
            measure: What a question is worth, one of ASK_MEASURES.
            eta: BIRL's confidence in the demonstrator (the "loss" measure's likelihood).
        """
        if strategy not in STRATEGIES:
            raise BaltazarError(f"unknown strategy {strategy!r}; the strategies are "
                                f"{list(STRATEGIES)}")
        if not len(candidates):
            raise BaltazarError("no state can be asked: the teacher finds every action "
                                "optimal everywhere")
        if strategy == "active" and prior is None:
            raise BaltazarError("an active learner needs the prior belief")
        if measure not in ASK_MEASURES:
            raise BaltazarError(f"unknown measure {measure!r}; the measures are "
                                f"{list(ASK_MEASURES)}")
        self.strategy, self.candidates = strategy, [int(x) for x in candidates]
        self.seed = tuple(int(s) for s in seed)
        self.belief, self.measure, self.eta = prior, measure, float(eta)
        self.asked: list[int] = []
        self.pairs: list[tuple[int, int]] = []
        self._order: list[int] = []
        self._shuffle = np.random.default_rng([*self.seed, 0])

    def next_states(self, n: int = 1) -> list[int]:
        """The next states it asks: one for an active learner (the next depends on the
        answer), up to `n` for a random one.

        Args:
            n: How many a random learner gives, >= 1.

        Returns:
            State indices, the first asked first.
        """
        if self.strategy == "active":
            value = self.belief.informativeness(self.measure, self.candidates, self.eta)
            return ask_states(value, self.asked, 1, [*self.seed, 1, len(self.asked)],
                              self.candidates)
        while len(self._order) < len(self.asked) + n:
            self._order += [self.candidates[k]
                            for k in self._shuffle.permutation(len(self.candidates))]
        return self._order[len(self.asked):len(self.asked) + n]

    def tell(self, asked: int, pair: tuple[int, int] | None) -> None:
        """Records a question and its answer.

        Args:
            asked: The state asked.
            pair: (state, action) seen, or None when the demonstration gave no pair.
        """
        self.asked.append(int(asked))
        if pair is not None:
            self.pairs.append((int(pair[0]), int(pair[1])))

    def update(self, result: BirlResult) -> None:
        """Takes BIRL's posterior on the pairs so far (an active learner's next belief).

        Args:
            result: The BirlResult.
        """
        if self.belief is not None:
            self.belief = Belief.posterior(self.belief.mdp, result)

    def birl_seed(self) -> list[int]:
        """The seed of BIRL on the pairs after the current question."""
        return [*self.seed, 2, len(self.asked)]

    @property
    def demonstration(self) -> Demonstration:
        """The pairs shown so far, as a Demonstration."""
        pairs = np.array(self.pairs, dtype=np.int64).reshape(-1, 2)
        return Demonstration(pairs[:, 0], pairs[:, 1])


# --------------------------------------------------------------------------- the loop

@dataclass(frozen=True)
class LoopSettings:
    """The loop's settings.

    Attributes:
        budget: The most demonstrations per learner.
        error_rate: The probability that a shown action is replaced by a non-optimal one.
        eta: BIRL's confidence in the demonstrator.
        steps: PolicyWalk steps per chain, per update.
        chains: Chains per update.
        confidence: The threshold of `confident`.
        measure: An active learner's measure, one of ASK_MEASURES.
    """

    budget: int
    error_rate: float = 0.0
    eta: float = DEFAULT_ETA
    steps: int = DEFAULT_STEPS
    chains: int = LOOP_CHAINS
    confidence: float = DEFAULT_CONFIDENCE
    measure: str = ASK_MEASURES[0]

    def __post_init__(self):
        if int(self.budget) < 1 or not 0 <= self.error_rate <= 1 or \
                not 0 < self.confidence <= 1:
            raise BaltazarError(f"the loop needs budget >= 1, error_rate in [0, 1] and "
                                f"confidence in (0, 1] (got {self.budget}, {self.error_rate}, "
                                f"{self.confidence})")
        if self.measure not in ASK_MEASURES:
            raise BaltazarError(f"unknown measure {self.measure!r}; the measures are "
                                f"{list(ASK_MEASURES)}")


def _lockstep(mdp: MDP, teacher: Teacher, learners: Sequence[Learner],
              settings: LoopSettings) -> list[dict]:
    """Every learner asks, is shown and learns, one demonstration at a time up to the
    budget, their BIRL updates in one batch."""
    states = learners[0].candidates
    noise = [np.random.default_rng([*lr.seed, 3]) for lr in learners]
    records = [{"strategy": lr.strategy, "seed": list(lr.seed), "steps": []}
               for lr in learners]
    for _ in range(settings.budget):
        for learner, rng, record in zip(learners, noise, records):
            x = learner.next_states()[0]
            a = teacher.shows(x, rng, settings.error_rate)
            learner.tell(x, (x, a))
            record["steps"].append({"state": mdp.states[x], "shown": mdp.actions[a],
                                    "error": bool(not teacher.optimal[x, a])})
        results = birl_batch(mdp, [lr.demonstration for lr in learners],
                             [lr.birl_seed() for lr in learners], eta=settings.eta,
                             steps=settings.steps, chains=settings.chains)
        for learner, result, record in zip(learners, results, records):
            learner.update(result)
            record["steps"][-1].update(
                wrong_states=teacher.wrong_states(result.mean_policy, states),
                confident=confident(result, states, settings.confidence),
                entropy=float(action_entropy(result.action_frequency)[states].sum()))
            record["policy"] = mdp.named_policy(result.mean_policy)
    for record in records:
        record.update(loop_measures(record["steps"]))
    return records


def loop_measures(steps: Sequence[dict]) -> dict:
    """The measures of MEASURES on one learner's steps.

    Args:
        steps: Per demonstration its "wrong_states" and "confident" after it.

    Returns:
        "demonstrations_to_optimal" (after how many the policy is optimal and stays so to
        the last step), "first_optimal" and "confident_at" (the first at which it is
        optimal, confident); None: never within the steps.
    """
    wrong = [s["wrong_states"] > 0 for s in steps]
    last_wrong = max((n for n, w in enumerate(wrong, start=1) if w), default=0)
    return {"demonstrations_to_optimal": last_wrong + 1 if last_wrong < len(steps) else None,
            "first_optimal": next((n for n, w in enumerate(wrong, start=1) if not w), None),
            "confident_at": next((n for n, s in enumerate(steps, start=1) if s["confident"]),
                                 None)}


def _prior(mdp: MDP, seed: int) -> Belief:
    return Belief.prior(mdp, seed=[seed, 4])


def asking_run(mdp: MDP, teacher: Teacher, strategy: str = "active", budget: int = 30,
               error_rate: float = 0.0, seed: int = 0,
               candidates: Sequence[int] | None = None, **birl_settings) -> dict:
    """One learner asking the teacher, `budget` demonstrations.

    Args:
        mdp: The MDP.
        teacher: The Teacher (its action per state, and what is optimal).
        strategy: "active" (the most informative state) or "random" (a random order).
        budget: The number of demonstrations.
        error_rate: The probability of a recognition error per demonstration.
        seed: The seed of the questions, the errors and BIRL.
        candidates: The states that can be asked (and are judged); None: the teacher's.
        **birl_settings: eta, steps, chains, confidence, measure (`LoopSettings`).

    Returns:
        A JSON-able dict: "steps" (per demonstration the state asked, the action shown,
        whether it was an error, the learned policy's wrong states after it, whether the
        learner was confident and the entropy summed over the askable states);
        "demonstrations_to_optimal" (after how many the
        learned policy is optimal and stays so to the budget), "first_optimal" and
        "confident_at" (None: not within the budget); the last "policy"; "strategy",
        "seed".
    """
    settings = LoopSettings(budget, error_rate, **birl_settings)
    candidates = teacher.candidates if candidates is None else list(candidates)
    learner = Learner(strategy, candidates, [seed], _prior(mdp, seed), settings.measure,
                      settings.eta)
    return _lockstep(mdp, teacher, [learner], settings)[0]


MEASURES = ("demonstrations_to_optimal", "first_optimal", "confident_at")


def _summary(records: list[dict]) -> dict:
    out = {}
    for measure in MEASURES:
        reached = [r[measure] for r in records]
        median = float(np.median([np.inf if n is None else n for n in reached]))
        out[measure] = {"values": reached, "median": median if np.isfinite(median) else None,
                        "reached": sum(n is not None for n in reached)}
    def per_step(key):
        return np.array([[s[key] for s in r["steps"]] for r in records], dtype=float)

    wrong = per_step("wrong_states")
    out.update(mean_wrong_states=wrong.mean(axis=0).tolist(),
               share_optimal=(wrong == 0).mean(axis=0).tolist(),
               mean_entropy=per_step("entropy").mean(axis=0).tolist(), runs=records)
    return out


def _ratio(active, random):
    return active / random if active is not None and random else None


def active_learning_curves(mdp: MDP, teacher: Teacher, budget: int | None = None,
                           error_rate: float = 0.0, runs: int = DEFAULT_RUNS,
                           random_orders: int = DEFAULT_RUNS, seed: int = 0,
                           candidates: Sequence[int] | None = None, **birl_settings) -> dict:
    """Active against random questions: `runs` active learners and `random_orders` random
    ones (each its own seed), all run in lockstep to the budget (one BIRL batch per
    demonstration).

    Args:
        mdp: The MDP.
        teacher: The Teacher.
        budget: The demonstrations per learner; None: two per askable state.
        error_rate: The probability of a recognition error per demonstration.
        runs: Active learners (they differ in BIRL's samples, ties and errors).
        random_orders: Random learners.
        seed: The seed everything is drawn from.
        candidates: The states that can be asked and are judged; None: the teacher's.
        **birl_settings: eta, steps, chains, confidence, measure (`LoopSettings`).

    Returns:
        A JSON-able dict: per strategy ("active", "random") and per measure of MEASURES
        (the demonstrations until the learned policy is optimal and stays so to the budget;
        until it is first optimal; until the learner is confident) the learners' "values"
        (None: not within the budget), their "median" (None when more than half did not get
        there) and how many "reached" it; per number of demonstrations the
        "mean_wrong_states", the "share_optimal" and the "mean_entropy" (summed over the
        askable states); the "runs". Then "ratio" (active's
        median over random's, demonstrations to optimal), "goal_met" (ratio <= 0.5), the
        "ratios" of every measure, the "candidates" and the "settings".
    """
    candidates = teacher.candidates if candidates is None else list(candidates)
    budget = 2 * len(candidates) if budget is None else int(budget)
    settings = LoopSettings(budget, error_rate, **birl_settings)
    if int(runs) < 1 or int(random_orders) < 1:
        raise BaltazarError(f"need runs >= 1 and random_orders >= 1, got {runs}, "
                            f"{random_orders}")
    prior = _prior(mdp, seed)
    learners = [Learner(s, candidates, [seed, j, k], prior, settings.measure, settings.eta)
                for j, (s, n) in enumerate((("active", runs), ("random", random_orders)))
                for k in range(int(n))]
    records = _lockstep(mdp, teacher, learners, settings)
    active, random = _summary(records[:int(runs)]), _summary(records[int(runs):])
    ratios = {m: _ratio(active[m]["median"], random[m]["median"]) for m in MEASURES}
    ratio = ratios["demonstrations_to_optimal"]
    return {"active": active, "random": random, "ratio": ratio,
            "goal_met": ratio is not None and ratio <= 0.5, "ratios": ratios,
            "candidates": [mdp.states[x] for x in candidates],
            "settings": {"budget": budget, "error_rate": error_rate, "runs": int(runs),
                         "random_orders": int(random_orders), "seed": seed,
                         "eta": settings.eta, "steps": settings.steps,
                         "chains": settings.chains, "confidence": settings.confidence,
                         "measure": settings.measure}}


# --------------------------------------------------------------------------- the measurements

GRID_SIZE = 4
GRID_TRAPS = ("11",)          # cells of reward -1 on the way to the far corner
ERROR_RATES = (0.0, 0.15)     # as Fig. 5.16's 15%


def teacher_from_reward(mdp: MDP, reward: np.ndarray) -> Teacher:
    """The teacher that knows the reward: every action within tolerance of the best is
    optimal (`optimal_actions`); it shows the first of them.

    Args:
        mdp: The MDP.
        reward: The true reward per state, (S,).

    Returns:
        The Teacher.
    """
    good = optimal_actions(policy_iteration(mdp, reward).q)
    return Teacher.from_actions(mdp, {s: [mdp.actions[a] for a in g]
                                      for s, g in zip(mdp.states, good)})


def grid_task(size: int = GRID_SIZE, traps: Sequence[str] = GRID_TRAPS
              ) -> tuple[MDP, Teacher]:
    """The small grid of the measurements: `grid_world(size)`, reward 1 in the far
    (absorbing) corner, -1 in the trap cells, 0 elsewhere, and its teacher.

    Args:
        size: Cells per side.
        traps: The trap cells' state names ("ij").

    Returns:
        (the MDP, the Teacher).
    """
    mdp = grid_world(size)
    reward = np.zeros(mdp.n_states)
    reward[-1] = 1.0
    for cell in traps:
        reward[mdp.state_index(cell)] = -1.0
    return mdp, teacher_from_reward(mdp, reward)


def recycling_task(network) -> tuple[MDP, Teacher]:
    """The recycling game from an affordance network, and the chapter's teacher: the
    optimal actions of Table 5.4's error-free Demo1 (`chapter.OPTIMAL_ACTIONS`, the truth
    Fig. 5.16 scores against), showing the first listed.

    Args:
        network: The affordance BayesNet (e.g. `learn(...).network`).

    Returns:
        (the MDP, the Teacher).
    """
    from baltazar_drake.imitation.chapter import OPTIMAL_ACTIONS
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    mdp = build_task_mdp(load_task_spec("recycling"), network)
    return mdp, Teacher.from_actions(mdp, OPTIMAL_ACTIONS)


def active_learning_experiments(network, error_rates: Sequence[float] = ERROR_RATES,
                                runs: int = DEFAULT_RUNS, random_orders: int = DEFAULT_RUNS,
                                seed: int = 0, budget: int | None = None,
                                **birl_settings) -> dict:
    """`active_learning_curves` on the recycling game from `network` (the chapter's
    teacher) and on the small grid (`grid_task`), at each recognition error rate.

    Args:
        network: The affordance BayesNet the recycling MDP is built from.
        error_rates: The recognition error rates.
        runs: Active learners per case.
        random_orders: Random learners per case.
        seed: The seed of every case.
        budget: Demonstrations per learner; None: two per askable state.
        **birl_settings: eta, steps, chains, confidence, measure (`LoopSettings`).

    Returns:
        A JSON-able dict {"recycling": {rate: curves}, "grid": {rate: curves}}, rates as
        strings ("0.0", "0.15"), each with its "seconds".
    """
    import time
    out = {}
    for name, (mdp, teacher) in (("recycling", recycling_task(network)),
                                 ("grid", grid_task())):
        out[name] = {}
        for rate in error_rates:
            start = time.perf_counter()
            curves = active_learning_curves(mdp, teacher, budget, float(rate), runs,
                                            random_orders, seed, **birl_settings)
            curves["seconds"] = time.perf_counter() - start
            out[name][str(float(rate))] = curves
    return out
