"""The chapter's imitation experiments on the recycling game (§5.5.3): Table 5.4 and Fig. 5.16.

Both take the recycling MDP (built from an affordance model by `build_task_mdp`) and return
plain data; the learned policy is the optimal policy of the posterior-mean reward, and the
MAP policy (the chapter's estimator) is reported beside it.

Reading of Table 5.4: its 15 rows are the 15 states with at least one object. The chapter
lists "(ball, ball)" twice; the row "(ball, ball) TpL, TcR" has a touch on the right, which is
the action for a big ball, so it is (ball, Ball) -- the one non-empty state otherwise missing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.birl import (DEFAULT_CHAINS, DEFAULT_ETA, DEFAULT_STEPS,
                                           BirlResult, birl_batch)
from baltazar_drake.imitation.mdp import MDP, Demonstration
from baltazar_drake.imitation.taskspec import SLOT_SEPARATOR

# The chapter's slot symbols (Table 5.4) and the recycling spec's contents.
CHAPTER_SYMBOLS = {"ϕ": "empty", "Ball": "big_ball", "ball": "small_ball", "Box": "box"}


def chapter_state(pair: str) -> str:
    """'(Ball, Box)' -> 'big_ball|box'."""
    return SLOT_SEPARATOR.join(CHAPTER_SYMBOLS[s.strip()] for s in pair.strip("() ").split(","))


@dataclass(frozen=True)
class Table54Row:
    state: str
    demo1: tuple[str, ...]      # Experiment 1: every optimal action (error free)
    learned1: tuple[str, ...]   # the chapter's learned policy
    demo2: str | None           # Experiment 2: one action, None where never demonstrated
    learned2: str


def _row(pair, demo1, learned1, demo2, learned2) -> Table54Row:
    return Table54Row(chapter_state(pair), tuple(demo1.split()), tuple(learned1.split()),
                      demo2 or None, learned2)


TABLE_5_4 = (
    _row("(ϕ, Ball)", "TcR", "TcR", "", "TcR"),
    _row("(ϕ, Box)", "GrR", "GrR", "GrR", "GrR"),
    _row("(ϕ, ball)", "TpR", "TpR", "TpR", "TpR"),
    _row("(Ball, ϕ)", "TcL", "TcL", "TcL", "TcL"),
    _row("(Ball, Ball)", "TcL TcR", "TcL TcR", "GrR", "TcL"),
    _row("(Ball, Box)", "TcL GrR", "GrR", "TcL", "TcL"),
    _row("(Ball, ball)", "TcL", "TcL", "TcL", "TcL"),
    _row("(Box, ϕ)", "GrL", "GrL", "GrL", "GrL"),
    _row("(Box, Ball)", "GrL TcR", "GrL", "GrL", "GrL"),
    _row("(Box, Box)", "GrL GrR", "GrR", "GrL", "GrL"),
    _row("(Box, ball)", "GrL", "GrL", "GrL", "GrL"),
    _row("(ball, ϕ)", "TpL", "TpL", "TpL", "TpL"),
    _row("(ball, Ball)", "TpL TcR", "TpL", "TpL", "TpL"),   # printed "(ball, ball)"
    _row("(ball, Box)", "TpL GrR", "GrR", "TpL", "TpL"),
    _row("(ball, ball)", "TpL", "TpL", "TpL", "TpL"),
)
# The task's optimal actions per state: Experiment 1's error-free demonstration.
OPTIMAL_ACTIONS = {row.state: row.demo1 for row in TABLE_5_4}
ERROR_RATES = tuple(round(0.05 * k, 2) for k in range(11))


def demo1(mdp: MDP) -> Demonstration:
    return Demonstration.from_pairs(mdp, [(r.state, a) for r in TABLE_5_4 for a in r.demo1])


def demo2(mdp: MDP) -> Demonstration:
    return Demonstration.from_pairs(mdp, [(r.state, r.demo2) for r in TABLE_5_4 if r.demo2])


def _check_states(mdp: MDP) -> None:
    missing = [s for s in OPTIMAL_ACTIONS if s not in mdp.states]
    if missing:
        raise BaltazarError(f"{mdp.source}: not the recycling game's MDP (no state(s) "
                            f"{missing[:3]}...); build it with `baltazar task recycling`")


def table_5_4(mdp: MDP, eta: float = DEFAULT_ETA, steps: int = DEFAULT_STEPS,
              chains: int = DEFAULT_CHAINS, seed: int = 0,
              demonstrations: tuple[Demonstration, Demonstration] | None = None) -> dict:
    """Both experiments of Table 5.4: per state, the demonstrations, the learned policies
    (posterior mean and MAP) and the chapter's; and the two checks the chapter makes.
    `demonstrations`: what BIRL learns Demo1 and Demo2 from, when not the chapter's pairs
    as labels (`demo1`, `demo2`), e.g. the pairs Baltazar recognised watching them; the rows'
    "demo1"/"demo2" stay the chapter's, the checks compare against them."""
    _check_states(mdp)
    demos = list(demonstrations) if demonstrations is not None else [demo1(mdp), demo2(mdp)]
    if len(demos) != 2:
        raise BaltazarError(f"Table 5.4 has two demonstrations, got {len(demos)}")
    first, second = birl_batch(mdp, demos, [(seed, 1), (seed, 2)],
                               eta=eta, steps=steps, chains=chains)
    p1, p2 = mdp.named_policy(first.mean_policy), mdp.named_policy(second.mean_policy)
    m1, m2 = mdp.named_policy(first.map_policy), mdp.named_policy(second.map_policy)
    rows = [{"state": r.state, "demo1": list(r.demo1), "learned1": p1[r.state],
             "learned1_map": m1[r.state], "chapter_learned1": list(r.learned1),
             "demo2": r.demo2, "learned2": p2[r.state], "learned2_map": m2[r.state],
             "chapter_learned2": r.learned2} for r in TABLE_5_4]
    return {
        "rows": rows,
        # Experiment 1: the robot takes one of the demonstrated actions in every state.
        "demo1_takes_demonstrated_action": all(r["learned1"] in r["demo1"] for r in rows),
        # Experiment 2: the chapter's learned column, including the undemonstrated (ϕ, Ball)
        # and the wrongly demonstrated (Ball, Ball).
        "demo2_matches_chapter": all(r["learned2"] == r["chapter_learned2"] for r in rows),
        "demo2_map_matches_chapter": all(r["learned2_map"] == r["chapter_learned2"]
                                         for r in rows),
        "confidence1": _confidence(mdp, first), "confidence2": _confidence(mdp, second),
        "settings": {"eta": eta, "steps": steps, "chains": chains, "seed": seed},
    }


def _confidence(mdp: MDP, result: BirlResult) -> dict[str, float]:
    return {s: round(float(c), 3) for s, c in zip(mdp.states, result.confidence)}


def format_table_5_4(result: dict) -> str:
    lines = [f"{'state':<24}{'Demo1':<10}{'Learned':<9}{'chapter':<10}"
             f"{'Demo2':<7}{'Learned':<9}{'chapter':<8}"]
    for r in result["rows"]:
        lines.append(f"{r['state']:<24}{','.join(r['demo1']):<10}{r['learned1']:<9}"
                     f"{','.join(r['chapter_learned1']):<10}{r['demo2'] or '-':<7}"
                     f"{r['learned2']:<9}{r['chapter_learned2']:<8}")
    lines.append(f"Demo1: a demonstrated action in every state: "
                 f"{result['demo1_takes_demonstrated_action']}; Demo2 learned column as the "
                 f"chapter's: {result['demo2_matches_chapter']} (MAP policy: "
                 f"{result['demo2_map_matches_chapter']})")
    return "\n".join(lines)


# --------------------------------------------------------------------------- Fig. 5.16

def noisy_demonstration(mdp: MDP, error_rate: float, rng: np.random.Generator,
                        policies: int = 3) -> Demonstration:
    """`policies` optimal policies drawn at random (one optimal action per state), all their
    state-action pairs (3 x 15 = 45), each action replaced by a uniformly drawn non-optimal one
    with probability `error_rate` (an action recognition error)."""
    pairs = []
    for _ in range(policies):
        for state, good in OPTIMAL_ACTIONS.items():
            action = good[rng.integers(len(good))]
            if rng.random() < error_rate:
                wrong = [a for a in mdp.actions if a not in good]
                action = wrong[rng.integers(len(wrong))]
            pairs.append((state, action))
    return Demonstration.from_pairs(mdp, pairs)


def wrong_action_share(mdp: MDP, policy: np.ndarray) -> float:
    """Share of the task's states where the policy takes a non-optimal action."""
    names = mdp.named_policy(policy)
    return float(np.mean([names[s] not in good for s, good in OPTIMAL_ACTIONS.items()]))


@dataclass(frozen=True)
class _SweepJob:
    mdp: MDP
    rate_index: int
    error_rate: float
    trials: range
    seed: int
    eta: float
    steps: int
    chains: int


def _run_sweep_job(job: _SweepJob) -> np.ndarray:
    """(trials, 2) wrong-action shares (posterior-mean policy, MAP policy): one BIRL batch."""
    demos, seeds = [], []
    for trial in job.trials:
        demo_seed, birl_seed = np.random.SeedSequence([job.seed, job.rate_index, trial]).spawn(2)
        demos.append(noisy_demonstration(job.mdp, job.error_rate, np.random.default_rng(demo_seed)))
        seeds.append(birl_seed)
    results = birl_batch(job.mdp, demos, seeds, eta=job.eta, steps=job.steps, chains=job.chains)
    return np.array([[wrong_action_share(job.mdp, r.mean_policy),
                      wrong_action_share(job.mdp, r.map_policy)] for r in results])


def figure_5_16(mdp: MDP, error_rates: Sequence[float] = ERROR_RATES, trials: int = 100,
                seed: int = 0, eta: float = DEFAULT_ETA, steps: int = DEFAULT_STEPS,
                chains: int = 2, workers: int | None = None,
                scheduler: str | None = None, batch: int = 50) -> dict:
    """Percentage of wrong actions in the learned policy against the action recognition
    error rate, `trials` noisy 45-pair demonstrations per rate. Trials run as BIRL batches
    of `batch`, spread over `workers` processes."""
    from baltazar_drake.executor import default_workers, parallel_map
    _check_states(mdp)
    jobs = [_SweepJob(mdp, k, float(rate), range(start, min(start + batch, trials)), seed, eta,
                      steps, chains)
            for k, rate in enumerate(error_rates) for start in range(0, trials, batch)]
    shares = parallel_map(_run_sweep_job, jobs,
                          workers=default_workers() if workers is None else workers,
                          scheduler=scheduler, desc="Fig. 5.16")
    per_rate = [np.concatenate([s for j, s in zip(jobs, shares) if j.rate_index == k])
                for k in range(len(error_rates))]
    result = {
        "error_rates": [float(r) for r in error_rates],
        "wrong_percent": [100 * float(s[:, 0].mean()) for s in per_rate],
        "wrong_percent_std": [100 * float(s[:, 0].std()) for s in per_rate],
        "wrong_percent_map": [100 * float(s[:, 1].mean()) for s in per_rate],
        "trials": trials,
        "settings": {"eta": eta, "steps": steps, "chains": chains, "seed": seed},
    }
    return result


def format_figure_5_16(result: dict) -> str:
    lines = ["error %   wrong % (mean reward)   std    wrong % (MAP reward)"]
    for r, w, s, m in zip(result["error_rates"], result["wrong_percent"],
                          result["wrong_percent_std"], result["wrong_percent_map"]):
        lines.append(f"{100 * r:6.0f}    {w:10.2f}              {s:6.2f}   {m:10.2f}")
    return "\n".join(lines)
