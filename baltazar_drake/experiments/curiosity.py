"""Curious against random exploration: learning curves (issue 20, the design's "active
exploration: random's quality in <= half the trials").

In a world given as a network (`world_learning_curves`): each strategy explores it with
each seed; after every `step` trials the network is learned from the rows so far (`learn`,
the world's roots, the world's declared states) and scored by its KL divergence to the
world, averaged over the roots' settings (`world.kl_to_world`). `match_trials` says how
many trials the active strategy needs to reach random's mean quality at each length.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from baltazar_drake.affordances.curiosity import STRATEGIES, CuriositySettings
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.affordances.world import World, explorer_model, kl_to_world, world_trials
from baltazar_drake.executor import parallel_map


@dataclass(frozen=True)
class _WorldRun:
    world: World
    strategy: str
    seed: int
    points: tuple[int, ...]
    settings: CuriositySettings
    learn: LearnSettings


def _world_run(run: _WorldRun) -> dict:
    """One strategy's exploration of the world with one seed, scored at every point."""
    model = explorer_model(run.world, run.strategy, run.seed, run.settings)
    rows, choice = [], []
    for _, row, seconds in world_trials(run.world, run.strategy, run.seed, max(run.points),
                                        model):
        rows.append(row)
        choice.append(seconds)
    codes = np.array(rows)
    settings = replace(run.learn, roots=run.world.roots, seed=run.seed)
    kl = [kl_to_world(run.world, learn(Dataset(run.world.variables, codes[:n]),
                                       settings).network) for n in run.points]
    return {"strategy": run.strategy, "seed": run.seed, "kl": kl,
            "choice_ms_median": 1e3 * statistics.median(choice),
            "choice_ms_max": 1e3 * max(choice),
            "relearn_sec": sum(model.relearn_seconds) if model is not None else 0.0,
            "relearns": len(model.relearn_seconds) if model is not None else 0}


def world_learning_curves(world: World, trials: int = 200, seeds: Sequence[int] = (0, 1, 2),
                          step: int = 10, settings: CuriositySettings | None = None,
                          learn_settings: LearnSettings | None = None, workers: int = 1,
                          progress: bool = True) -> dict:
    """KL to the world of the network learned after every `step` trials, for each strategy
    and seed.

    Args:
        world: The world explored.
        trials: The trials of each run.
        seeds: The runs' seeds (each strategy runs each).
        step: The learning curve's spacing (trials).
        settings: The active strategy's settings; None: CuriositySettings().
        learn_settings: How the scored networks are learned (roots: the world's); None:
            LearnSettings().
        workers: Processes for the runs.
        progress: A progress bar on stderr.

    Returns:
        JSON-able: "points" (trials), "seeds", per strategy under "kl" the curves of every
        seed and under "mean_kl" their mean; "ratio_at_end" (active's mean KL over
        random's at the last point), "match" (`match_trials`), and per strategy its
        choice times (ms: the median over runs of each run's median, the largest) and
        relearning time.
    """
    points = tuple(range(step, trials + 1, step))
    settings = settings or CuriositySettings()
    jobs = [_WorldRun(world, strategy, int(seed), points, settings,
                      learn_settings or LearnSettings())
            for strategy in STRATEGIES for seed in seeds]
    runs = parallel_map(_world_run, jobs, workers, desc="curiosity runs", progress=progress)
    out = {"points": list(points), "seeds": [int(s) for s in seeds], "roots": list(world.roots),
           "variables": len(world.network.names), "kl": {}, "mean_kl": {}, "timing": {}}
    for strategy in STRATEGIES:
        mine = [r for r in runs if r["strategy"] == strategy]
        out["kl"][strategy] = [r["kl"] for r in mine]
        out["mean_kl"][strategy] = np.mean([r["kl"] for r in mine], axis=0).tolist()
        out["timing"][strategy] = {
            "choice_ms_median": statistics.median(r["choice_ms_median"] for r in mine),
            "choice_ms_max": max(r["choice_ms_max"] for r in mine),
            "relearn_sec_per_run": statistics.mean(r["relearn_sec"] for r in mine),
            "relearns_per_run": mine[0]["relearns"]}
    out["ratio_at_end"] = out["mean_kl"]["active"][-1] / out["mean_kl"]["random"][-1]
    out["match"] = match_trials(points, out["mean_kl"]["random"], out["mean_kl"]["active"])
    return out


def match_trials(points: Sequence[int], reference: Sequence[float],
                 other: Sequence[float]) -> list[dict]:
    """For each length N, the trials `other` needs to reach `reference`'s value at N (a
    loss: lower is better), linearly interpolated between points; None when it does not
    within the points.

    Args:
        points: The lengths (increasing).
        reference: The reference curve (random's), one value per point.
        other: The compared curve (active's).

    Returns:
        [{"trials": N, "needed": N' or None, "fraction": N' / N or None}, ...].
    """
    out = []
    for n, target in zip(points, reference):
        needed = None
        for k, value in enumerate(other):
            if value <= target:
                if k == 0:
                    needed = float(points[0])
                else:
                    a, b = other[k - 1], value
                    frac = (a - target) / (a - b) if a != b else 1.0
                    needed = float(points[k - 1] + frac * (points[k] - points[k - 1]))
                break
        out.append({"trials": int(n), "needed": needed,
                    "fraction": None if needed is None else needed / n})
    return out
