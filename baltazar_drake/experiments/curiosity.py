"""Curious against random exploration: learning curves (issue 20, the design's "active
exploration: random's quality in <= half the trials").

In a world given as a network (`world_learning_curves`): each strategy explores it with
each seed; after every `step` trials the network is learned from the rows so far (`learn`,
the world's roots, the world's declared states) and scored by its KL divergence to the
world, averaged over the roots' settings (`world.kl_to_world`). In the simulated
playground (`playground_learning_curves`): by action recognition and the log-likelihood of
a held-out table. `match_trials` says how many trials the active strategy needs to reach
random's mean quality at each length. `curiosity_curves` runs them all (the report
stage's call; `figures.plot_curiosity` draws its result).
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


def benchmark_worlds() -> dict[str, World]:
    """The worlds the curves are measured in: the chapter's playground network (its roots
    Action, Height, Color, Shape, Size: 720 settings) and a 10-variable network,
    `random_network(10, seed=10, n_roots=3)` (bench_structure.py's network of that size).

    Returns:
        Name -> World.
    """
    from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_network, random_network
    ten = random_network(10, seed=10, n_roots=3)
    return {"chapter network": World(playground_network(), TRUE_ROOTS),
            "10-variable network": World(ten, tuple(v.name for v in ten.variables
                                                    if v.role.interventional))}


def curiosity_curves(out_dir=None, held_out=None, discretizer=None,
                     seeds: Sequence[int] = (0, 1, 2), world_trials: int = 200,
                     playground_trials: int = 100,
                     playground_seeds: Sequence[int] | None = None,
                     playground_points: Sequence[int] | None = None,
                     settings: CuriositySettings | None = None, workers: int = 2,
                     progress: bool = True) -> dict:
    """Every learning curve of curious against random exploration: in the
    `benchmark_worlds`, and in the playground when a held-out table is given.

    Args:
        out_dir: Where the playground runs' tables go (needed with `held_out`).
        held_out: The playground's held-out raw table (a random exploration of another
            seed), or None: no playground curves.
        discretizer: The playground's Discretizer (or its JSON file), e.g. fitted on the
            held-out table.
        seeds: The runs' seeds (each strategy runs each, in every world).
        world_trials: The trials of each run in a world given as a network.
        playground_trials: The trials of each playground run.
        playground_seeds: The playground runs' seeds; None: `seeds`.
        playground_points: The numbers of trials the playground learners are scored at;
            None: `playground_learning_curves`'s.
        settings: The active strategy's settings; None: the defaults.
        workers: Processes for the runs.
        progress: Progress bars on stderr.

    Returns:
        JSON-able {"worlds": {name: `world_learning_curves`}, "playground":
        `playground_learning_curves` or None}: what `figures.plot_curiosity` draws.
    """
    result = {"worlds": {name: world_learning_curves(world, world_trials, seeds, 10, settings,
                                                     workers=workers, progress=progress)
                         for name, world in benchmark_worlds().items()},
              "playground": None}
    if held_out is not None:
        result["playground"] = playground_learning_curves(
            out_dir, held_out, discretizer, playground_trials,
            seeds if playground_seeds is None else playground_seeds,
            **({} if playground_points is None else {"points": playground_points}),
            settings=settings, workers=workers, progress=progress)
    return result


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


# --------------------------------------------------------------------------- playground

@dataclass(frozen=True)
class _PlaygroundRun:
    strategy: str
    seed: int
    trials: int
    table: str
    discretizer: str
    settings: CuriositySettings | None


def _playground_run(run: _PlaygroundRun) -> dict:
    """One exploration of the playground (resumed if its table is there)."""
    from baltazar_drake.experiments.exploration import explore
    active = run.strategy == "active"
    return explore(run.trials, run.seed, 1 if active else 2, run.table, resume=True,
                   progress=False, strategy=run.strategy,
                   discretizer=run.discretizer if active else None,
                   curiosity=run.settings)


def _scores(table: str, discretizer, held_out: Dataset, points: Sequence[int], seed: int,
            roots: Sequence[str], workers: int) -> dict:
    """A table's learners after its first n trials, for each n of `points`: leave-one-out
    recognition of Action on their own rows, recognition of Action on the held-out rows,
    and the held-out rows' log-likelihood (of the effects given the roots, and joint)."""
    from baltazar_drake.affordances.discretize import read_raw_table
    from baltazar_drake.affordances.evaluation import leave_one_out
    from baltazar_drake.affordances.inference import InferenceEngine
    from baltazar_drake.affordances.world import log_conditional
    frame = read_raw_table(table)
    trial = frame["trial"].astype(int)
    settings = LearnSettings(roots=tuple(roots), seed=seed)
    action = held_out.index("Action")
    others = [n for n in held_out.names if n != "Action"]
    free = [i for i, n in enumerate(held_out.names) if n not in roots]
    column = lambda v: held_out.codes[:, v]
    out = {"ok_rows": [], "loo": [], "held_out_recognition": [],
           "held_out_conditional_log_likelihood": [], "held_out_log_likelihood": []}
    for n in points:
        data = discretizer.transform(frame[trial < n].reset_index(drop=True), str(table))
        data = Dataset(held_out.variables, data.codes, data.source)
        network = learn(data, settings).network
        posterior = InferenceEngine(network).query_batch(
            ["Action"], others, held_out.select(others).codes)
        out["ok_rows"].append(data.n_rows)
        out["loo"].append(leave_one_out(data, "Action", settings=settings, workers=workers,
                                        progress=False)["accuracy"] if data.n_rows >= 3
                          else None)
        out["held_out_recognition"].append(
            float((posterior.argmax(axis=1) == held_out.codes[:, action]).mean()))
        out["held_out_conditional_log_likelihood"].append(
            float(np.sum(log_conditional(network, free, column))))
        out["held_out_log_likelihood"].append(
            float(np.sum(log_conditional(network, range(len(held_out.names)), column))))
    return out


def playground_learning_curves(out_dir, held_out, discretizer, trials: int = 100,
                               seeds: Sequence[int] = (0, 1, 2),
                               points: Sequence[int] = (10, 20, 30, 50, 75, 100),
                               settings: CuriositySettings | None = None, workers: int = 2,
                               progress: bool = True) -> dict:
    """Curious against random exploration in the simulated playground.

    Each strategy explores `trials` trials with each seed (the tables `out_dir /
    {random,active}-{seed}.csv`, resumed when there; the active runs two at a time, each
    in its process, the random ones on two workers each). After the first n trials of
    each (n in `points`), the network learned from their ok rows (the catalogue's roots,
    the discretizer's states) is scored by leave-one-out recognition of Action on those
    rows (the chapter's), by recognition of Action on the held-out rows, and by the
    held-out rows' log-likelihood (of the effects given the action, λ and features, and
    of the whole row).

    Args:
        out_dir: Where the runs' tables go.
        held_out: The held-out raw table (a random exploration with another seed).
        discretizer: The Discretizer (or its JSON file) of the states: the active runs'
            and the learners'.
        trials: The trials of each run.
        seeds: The runs' seeds.
        points: The numbers of trials the learners are scored at.
        settings: The active strategy's settings; None: the defaults.
        workers: Processes for the runs and the leave-one-out folds.
        progress: A progress bar on stderr.

    Returns:
        JSON-able: "points", "seeds", "held_out_rows", per strategy under "runs" each
        seed's scores (`ok_rows`, `loo`, `held_out_recognition`,
        `held_out_conditional_log_likelihood`, `held_out_log_likelihood`, and the run's
        summary timings), under "mean" their means per point, and "match" per score
        (`match_trials` on its negation: trials active needs to reach random's mean).
    """
    from pathlib import Path
    from baltazar_drake.affordances.discretize import as_discretizer, read_raw_table
    from baltazar_drake.affordances.variables import default_roots
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    disc = as_discretizer(discretizer)
    disc_path = out_dir / "discretizer.json"
    disc.save(disc_path)
    held = disc.transform(read_raw_table(held_out), str(held_out))
    roots = default_roots(held.names)
    held = held.with_roles(roots)
    jobs = [_PlaygroundRun(strategy, int(seed), int(trials),
                           str(out_dir / f"{strategy}-{seed}.csv"), str(disc_path), settings)
            for strategy in STRATEGIES for seed in seeds]
    summaries = []
    for strategy in STRATEGIES:      # the random runs use both workers, the active two runs
        mine = [j for j in jobs if j.strategy == strategy]
        summaries += parallel_map(_playground_run, mine, workers if strategy == "active"
                                  else 1, desc=f"playground {strategy}", progress=progress)
    out = {"points": [int(n) for n in points], "seeds": [int(s) for s in seeds],
           "trials": int(trials), "held_out_rows": held.n_rows, "held_out": str(held_out),
           "runs": {}, "mean": {}, "match": {}}
    for job, summary in zip(jobs, summaries):
        scores = _scores(job.table, disc, held, points, job.seed, roots, workers)
        scores["summary"] = {k: summary.get(k) for k in (
            "ok", "failed", "wall_sec", "median_trial_wall_sec", "perceive_ms_median",
            "choice_cpu_ms_median", "relearn_sec")}
        out["runs"].setdefault(job.strategy, []).append(scores)
    keys = ("loo", "held_out_recognition", "held_out_conditional_log_likelihood",
            "held_out_log_likelihood")
    for strategy, runs in out["runs"].items():
        out["mean"][strategy] = {k: np.mean([[np.nan if v is None else v for v in r[k]]
                                             for r in runs], axis=0).tolist() for k in keys}
    for k in keys:        # higher is better: match the negated curves
        out["match"][k] = match_trials(points, [-v for v in out["mean"]["random"][k]],
                                       [-v for v in out["mean"]["active"][k]])
    return out
