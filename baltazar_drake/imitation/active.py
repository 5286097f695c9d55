"""Active BIRL: the learner asks for a demonstration where its posterior is least sure of the
optimal action (Lopes, Melo & Montesano, "Active learning for reward estimation in inverse
reinforcement learning", ECML PKDD 2009).

The measure. `BirlResult.action_frequency[x, a]` is the posterior share of the sampled rewards
whose optimal policy takes a in x. A state's uncertainty is the entropy of that distribution,
H(x) = -Σ_a p(a | x) log p(a | x) (nats): 0 where every sampled reward agrees on the action,
log A where all actions are equally likely. It is Lopes et al.'s measure for a deterministic
optimal policy (their per-state distribution over π(x, ·) becomes one over actions), and it
comes free with the samples BIRL has drawn: asking costs a sort. The expected reduction of the
entropy would need a BIRL run for every (state, answer) pair, S x A runs per question.

Who is asked again. A state already asked (demonstrated) is asked again only when no other
state is uncertain (H > ENTROPY_TOLERANCE); among equal entropies the order is a permutation
drawn from the seed. Before any demonstration the posterior is the prior (uniform on the reward
grid): `prior_action_frequency` samples it directly, so the first question is an active one too.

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
                                           DEFAULT_STEPS, BirlResult, birl_batch)
from baltazar_drake.imitation.mdp import (MDP, Demonstration, grid_world, optimal_actions,
                                          policy_iteration, policy_iteration_batch)

STRATEGIES = ("active", "random")
ENTROPY_TOLERANCE = 1e-9      # nats; at most this is no uncertainty (and equal entropies tie)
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


def ask_states(frequency: np.ndarray, asked, k: int, seed=0,
               candidates: Sequence[int] | None = None) -> list[int]:
    """The k states whose demonstration would tell the most, most informative first.

    States are ranked by the entropy of their optimal action (`action_entropy`), highest
    first, states already asked after every uncertain state not yet asked; equal
    entropies (within ENTROPY_TOLERANCE) in the order of a permutation drawn from `seed`.

    Args:
        frequency: (S, A) posterior shares of the optimal action (a BirlResult's
            `action_frequency`, or `prior_action_frequency` before any demonstration).
        asked: The state indices already asked or demonstrated (repeats allowed).
        k: How many states to return, 0 <= k <= len(candidates).
        seed: The seed of the tie-breaking permutation (an int or a sequence of ints).
        candidates: The state indices that can be asked; None: every state.

    Returns:
        k distinct state indices.

    Raises:
        BaltazarError: k out of range.
    """
    entropy = action_entropy(frequency)
    pool = np.arange(len(entropy)) if candidates is None else np.asarray(candidates, int)
    k = check_ask_count(k, len(pool))
    rank = np.random.default_rng(seed).permutation(len(entropy))
    seen = set(int(x) for x in np.asarray(asked, dtype=int).ravel())
    level = np.round(entropy / ENTROPY_TOLERANCE) * ENTROPY_TOLERANCE
    again = np.array([x in seen or level[x] <= 0 for x in pool])
    order = np.lexsort((rank[pool], -level[pool], again))
    return [int(x) for x in pool[order[:k]]]


def prior_action_frequency(mdp: MDP, samples: int = PRIOR_SAMPLES, seed=0,
                           r_max: float = DEFAULT_R_MAX, delta: float = DEFAULT_DELTA
                           ) -> np.ndarray:
    """The optimal action's distribution per state before any demonstration: the share of
    rewards drawn uniformly from BIRL's grid whose optimal policy takes each action (ties
    keep the first action, as a BIRL chain started there does).

    Args:
        mdp: The MDP.
        samples: How many rewards to draw.
        seed: Their seed.
        r_max: The grid's bound, as BIRL's.
        delta: The grid's step, as BIRL's.

    Returns:
        (S, A) shares, rows summing to 1.
    """
    levels = int(round(2 * r_max / delta))
    rng = np.random.default_rng(seed)
    rewards = -r_max + delta * rng.integers(0, levels + 1, (int(samples), mdp.n_states))
    policies, _ = policy_iteration_batch(mdp, rewards,
                                         np.zeros(rewards.shape, dtype=np.int64))
    frequency = np.zeros((mdp.n_states, mdp.n_actions))
    np.add.at(frequency, (np.broadcast_to(np.arange(mdp.n_states), policies.shape),
                          policies), 1.0)
    return frequency / len(rewards)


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

    Active: the top state of `ask_states` on its last posterior (the prior before the
    first demonstration), the tie-breaking permutation drawn from (seed, question).
    Random: the candidates in a random order from its seed, a fresh permutation per pass.
    """

    def __init__(self, strategy: str, candidates: Sequence[int], seed: Sequence[int],
                 prior: np.ndarray | None = None):
        """
        Args:
            strategy: "active" or "random".
            candidates: The state indices it may ask.
            seed: Its seed, a sequence of ints.
            prior: (S, A) `prior_action_frequency`: needed by an active learner.
        """
        if strategy not in STRATEGIES:
            raise BaltazarError(f"unknown strategy {strategy!r}; the strategies are "
                                f"{list(STRATEGIES)}")
        if not len(candidates):
            raise BaltazarError("no state can be asked: the teacher finds every action "
                                "optimal everywhere")
        if strategy == "active" and prior is None:
            raise BaltazarError("an active learner needs the prior's action frequencies")
        self.strategy, self.candidates = strategy, [int(x) for x in candidates]
        self.seed = tuple(int(s) for s in seed)
        self.frequency = prior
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
            return ask_states(self.frequency, self.asked, 1, [*self.seed, 1, len(self.asked)],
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
        """Takes BIRL's posterior on the pairs so far.

        Args:
            result: The BirlResult.
        """
        self.frequency = result.action_frequency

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
    """

    budget: int
    error_rate: float = 0.0
    eta: float = DEFAULT_ETA
    steps: int = DEFAULT_STEPS
    chains: int = LOOP_CHAINS
    confidence: float = DEFAULT_CONFIDENCE

    def __post_init__(self):
        if int(self.budget) < 1 or not 0 <= self.error_rate <= 1 or \
                not 0 < self.confidence <= 1:
            raise BaltazarError(f"the loop needs budget >= 1, error_rate in [0, 1] and "
                                f"confidence in (0, 1] (got {self.budget}, {self.error_rate}, "
                                f"{self.confidence})")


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


def _prior(mdp: MDP, seed: int) -> np.ndarray:
    return prior_action_frequency(mdp, seed=[seed, 4])


def asking_run(mdp: MDP, teacher: Teacher, strategy: str = "active", budget: int = 30,
               error_rate: float = 0.0, seed: int = 0,
               candidates: Sequence[int] | None = None, **birl_settings) -> dict:
    """One learner asking the teacher, `budget` demonstrations.

    Args:
        mdp: The MDP.
        teacher: The Teacher (its action per state, and what is optimal).
        strategy: "active" (the most uncertain state) or "random" (a random order).
        budget: The number of demonstrations.
        error_rate: The probability of a recognition error per demonstration.
        seed: The seed of the questions, the errors and BIRL.
        candidates: The states that can be asked (and are judged); None: the teacher's.
        **birl_settings: eta, steps, chains, confidence (`LoopSettings`).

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
    learner = Learner(strategy, candidates, [seed], _prior(mdp, seed))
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
        **birl_settings: eta, steps, chains, confidence (`LoopSettings`).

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
    learners = [Learner(s, candidates, [seed, j, k], prior)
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
                         "chains": settings.chains, "confidence": settings.confidence}}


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
        **birl_settings: eta, steps, chains, confidence (`LoopSettings`).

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
