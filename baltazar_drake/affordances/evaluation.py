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
    evidence: tuple[tuple[int, ...], ...]      # one set of evidence variables per answer
    settings: LearnSettings


def _loo_fold(fold: _Fold) -> list[list[float]]:
    """Learn on every row but one, then the held-out row's target distribution given
    each evidence set (its observed cells among them)."""
    data = fold.data
    train = data.rows(np.delete(np.arange(data.n_rows), fold.row))
    engine = InferenceEngine(learn(train, fold.settings).network)
    held_out = data.codes[fold.row]
    names = data.names
    return [engine.query([names[fold.target]], evidence={
                names[i]: data.variables[i].states[held_out[i]] for i in evidence
                if held_out[i] >= 0}).probabilities.tolist()
            for evidence in fold.evidence]


def leave_one_out(data: Dataset, target: str = "Action", hide: Sequence[str] = (),
                  settings: LearnSettings | None = None, workers: int | None = 1,
                  scheduler: str | None = None, progress: bool = True,
                  rows: Sequence[int] | None = None) -> dict:
    """Recognition of `target` from every variable not hidden, structure relearned per fold.

    Each fold learns on every row but one, with the same settings and seed, and predicts the
    held-out row's target as the most probable state given its other observed variables.
    With unobserved cells (watched rows) each fold learns by EM (`learn`).

    Args:
        data: The discrete trials, at least 3 rows.
        target: The variable to recognise.
        hide: Variables not given as evidence (e.g. Contact).
        settings: How each fold learns; None: the defaults of LearnSettings.
        workers: Local processes for the folds; 1 or None runs them in this process.
        scheduler: A Dask scheduler address to run the folds on instead; None for none.
        progress: A progress bar on stderr.
        rows: The rows held out in turn (e.g. own trials among watched ones); None: every
            row whose target is observed.

    Returns:
        A dict: "target", "hidden", "n" (rows held out), "accuracy",
        "per_state_accuracy" (state -> accuracy, None for a state no row has), "states"
        and "confusion" (rows: true state, columns: predicted, in the order of "states").

    Raises:
        BaltazarError: The target is also hidden; fewer than 3 rows; an unknown variable;
            a held-out row that is not in the table or whose target is unobserved; a fold
            cannot be learned (`learn`).
    """
    return leave_one_out_each(data, [hide], target, settings, workers, scheduler, progress,
                              rows)[0]


def leave_one_out_each(data: Dataset, hides: Sequence[Sequence[str]],
                       target: str = "Action", settings: LearnSettings | None = None,
                       workers: int | None = 1, scheduler: str | None = None,
                       progress: bool = True, rows: Sequence[int] | None = None
                       ) -> list[dict]:
    """`leave_one_out` for several sets of hidden variables at once (e.g. with and without
    Contact): each fold learns once and answers for every set.

    Args:
        data: As `leave_one_out`.
        hides: One set of hidden variables per result.
        target, settings, workers, scheduler, progress, rows: As `leave_one_out`.

    Returns:
        One `leave_one_out` dict per set of `hides`, in order.

    Raises:
        BaltazarError: As `leave_one_out`.
    """
    settings = settings or LearnSettings()
    t = data.index(target)
    hidden = [{data.index(h) for h in hide} for hide in hides]
    if any(t in h for h in hidden):
        raise BaltazarError(f"the target {target!r} cannot also be hidden")
    if data.n_rows < 3:
        raise BaltazarError(f"{data.source}: leave-one-out needs at least 3 rows, the table "
                            f"has {data.n_rows}")
    labelled = np.flatnonzero(data.codes[:, t] >= 0)
    held = labelled if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
    bad = [int(r) for r in held if not (0 <= r < data.n_rows and data.codes[r, t] >= 0)]
    if bad or not len(held):
        raise BaltazarError(f"{data.source}: leave-one-out holds out rows whose {target} is "
                            f"observed; " + (f"row {bad[0]} is not one" if bad else "none is"))
    evidence = tuple(tuple(i for i in range(len(data.variables)) if i != t and i not in h)
                     for h in hidden)
    # Folds differ in one row only: every fold uses the same seed, so differences are data.
    folds = [_Fold(data, int(r), t, evidence, settings) for r in held]
    answers = parallel_map(_loo_fold, folds, workers, scheduler, desc=f"LOO {target}",
                           progress=progress)
    truth = data.codes[held, t]
    states = data.variables[t].states
    results = []
    for k, hide in enumerate(hides):
        predicted = np.array([int(np.argmax(a[k])) for a in answers])
        confusion = np.zeros((len(states), len(states)), dtype=int)
        np.add.at(confusion, (truth, predicted), 1)
        per_state = {s: (float(confusion[j, j] / confusion[j].sum()) if confusion[j].sum()
                         else None) for j, s in enumerate(states)}
        results.append({"target": target, "hidden": list(hide), "n": len(held),
                        "accuracy": float((predicted == truth).mean()),
                        "per_state_accuracy": per_state, "states": list(states),
                        "confusion": confusion.tolist()})
    return results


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
