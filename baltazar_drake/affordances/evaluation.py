"""Evaluation of the affordance engine (§5.5.1.2-3): leave-one-out action recognition that
relearns the structure in every fold, and the convergence of the marginal likelihood of the
whole data under structures learned from random subsets of growing length (Fig. 5.10)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from baltazar_drake.affordances.bdeu import BDeuScorer
from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map


@dataclass(frozen=True)
class _Fold:
    data: Dataset
    row: int
    target: int
    evidence: tuple[int, ...]
    settings: LearnSettings


def _loo_fold(fold: _Fold) -> tuple[int, list[float]]:
    """Learn on every row but one, then predict the held-out row's target."""
    data = fold.data
    train = data.rows(np.delete(np.arange(data.n_rows), fold.row))
    model = learn(train, fold.settings)
    held_out = data.codes[fold.row]
    names = data.names
    dist = InferenceEngine(model.network).query(
        [names[fold.target]],
        evidence={names[i]: data.variables[i].states[held_out[i]] for i in fold.evidence})
    return int(np.argmax(dist.probabilities)), dist.probabilities.tolist()


def leave_one_out(data: Dataset, target: str = "Action", hide: Sequence[str] = (),
                  settings: LearnSettings | None = None, workers: int | None = 1,
                  scheduler: str | None = None, progress: bool = True) -> dict:
    """Recognition of `target` from every variable not hidden, structure relearned per fold.

    Each fold learns on every row but one, with the same settings and seed, and predicts the
    held-out row's target as the most probable state given its other variables.

    Args:
        data: The discrete trials, at least 3 rows.
        target: The variable to recognise.
        hide: Variables not given as evidence (e.g. Contact).
        settings: How each fold learns; None: the defaults of LearnSettings.
        workers: Local processes for the folds; 1 or None runs them in this process.
        scheduler: A Dask scheduler address to run the folds on instead; None for none.
        progress: A progress bar on stderr.

    Returns:
        A dict: "target", "hidden", "n" (rows), "accuracy", "per_state_accuracy" (state ->
        accuracy, None for a state no row has), "states" and "confusion" (rows: true
        state, columns: predicted, in the order of "states").

    Raises:
        BaltazarError: The target is also hidden; fewer than 3 rows; an unknown variable;
            a fold cannot be learned (`learn`).
    """
    settings = settings or LearnSettings()
    t = data.index(target)
    hidden = {data.index(h) for h in hide}
    if t in hidden:
        raise BaltazarError(f"the target {target!r} cannot also be hidden")
    if data.n_rows < 3:
        raise BaltazarError(f"{data.source}: leave-one-out needs at least 3 rows, the table "
                            f"has {data.n_rows}")
    evidence = tuple(i for i in range(len(data.variables)) if i != t and i not in hidden)
    # Folds differ in one row only: every fold uses the same seed, so differences are data.
    folds = [_Fold(data, r, t, evidence, settings) for r in range(data.n_rows)]
    out = parallel_map(_loo_fold, folds, workers, scheduler, desc=f"LOO {target}",
                       progress=progress)
    predicted = np.array([p for p, _ in out])
    truth = data.codes[:, t]
    states = data.variables[t].states
    confusion = np.zeros((len(states), len(states)), dtype=int)
    np.add.at(confusion, (truth, predicted), 1)
    per_state = {s: (float(confusion[k, k] / confusion[k].sum()) if confusion[k].sum() else None)
                 for k, s in enumerate(states)}
    return {"target": target, "hidden": list(hide), "n": int(data.n_rows),
            "accuracy": float((predicted == truth).mean()),
            "per_state_accuracy": per_state, "states": list(states),
            "confusion": confusion.tolist()}


@dataclass(frozen=True)
class _Subset:
    data: Dataset
    rows: tuple[int, ...]
    settings: LearnSettings


def _subset_likelihood(job: _Subset) -> float:
    model = learn(job.data.rows(list(job.rows)), job.settings)
    parents = [sum(1 << p for p in ps) for ps in model.network.parents]
    return BDeuScorer(job.data, job.settings.ess).structure(parents)


def convergence(data: Dataset, lengths: Sequence[int] | None = None, repeats: int = 100,
                settings: LearnSettings | None = None, seed: int = 0,
                workers: int | None = 1, scheduler: str | None = None,
                progress: bool = True) -> dict:
    """For each length, `repeats` random subsets; the structure learned on each subset is
    scored by the BDeu marginal likelihood of the whole data set (Fig. 5.10)."""
    settings = settings or LearnSettings()
    n = data.n_rows
    lengths = list(lengths) if lengths else list(range(10, n + 1, max(10, n // 10)))
    bad = [L for L in lengths if not 1 < L <= n]
    if bad:
        raise BaltazarError(f"subset lengths {bad} are outside 2..{n} (the table has {n} rows)")
    if repeats < 1:
        raise BaltazarError(f"repeats must be >= 1, got {repeats}")
    rng = np.random.default_rng(seed)
    jobs = [_Subset(data, tuple(int(r) for r in rng.choice(n, size=L, replace=False)),
                    replace(settings, seed=int(rng.integers(2 ** 31))))
            for L in lengths for _ in range(repeats)]
    scores = np.array(parallel_map(_subset_likelihood, jobs, workers, scheduler,
                                   desc="convergence", progress=progress)
                      ).reshape(len(lengths), repeats)
    return {"lengths": lengths, "repeats": repeats,
            "mean_log_likelihood": scores.mean(axis=1).tolist(),
            "variance_log_likelihood": scores.var(axis=1).tolist(),
            "log_likelihoods": scores.tolist()}
