"""Learning by observation (§5.2.3) on a known network: do watched trials help?

A robot's own trials are labelled: every cell observed. Watching someone else gives
unlabelled rows: the eyes cannot tell the action and cannot feel the other's touch, so
Action and Contact are unobserved (`WATCHED_UNSEEN`), every other cell observed. The
study samples both kinds of rows from a known network and learns with `learn` (the
chapter's roots; structural EM where cells are unobserved) from the labelled rows alone,
from the labelled and the unlabelled rows, and, for reference, from the same rows all
labelled (the unlabelled rows with their hidden cells shown). Each learned network is
compared with the truth:

- KL: the KL divergence of the effects given the roots, averaged over the root settings
  under the truth, sum_x p(x) log p(effects | roots) / q(effects | roots), computed
  exactly from the two joints (`inference.kl_divergence`: the playground's joint has
  58320 entries, so enumeration is exact and cheap, where sampling would add noise).
  Conditional, because the roots are what the robot sets or is shown: their frequencies
  are the experiment's design, not what the network models, and the joint KL would credit
  the unlabelled rows for the frequencies of the object features they also show;
- skeleton SHD (and oriented SHD) to the truth's structure (`structure.shd`);
- recognition: on the unlabelled rows, the argmax of P(Action | the row's observed cells)
  (`queries.query_table`) against the action that was sampled.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from baltazar_drake.affordances.inference import kl_divergence
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.queries import query_table
from baltazar_drake.affordances.structure import shd
from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_network
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map

WATCHED_UNSEEN = ("Action", "Contact")   # what watching someone else leaves unobserved
# What each run learns from: the labelled rows; those and the unlabelled rows; and the
# same rows with the unlabelled rows' hidden cells shown (a reference: all labelled).
SETTINGS = ("labelled", "labelled+unlabelled", "all labelled")
METRICS = ("kl", "skeleton_shd", "shd", "recognition")


def recognise(network: BayesNet, data: Dataset, target: str = "Action") -> np.ndarray:
    """The most probable state of `target` in each row, given the row's observed cells
    (the target's own cell left out).

    Args:
        network: The network to ask.
        data: The rows; code -1 marks an unobserved cell.
        target: The variable to recognise.

    Returns:
        An (N,) array of the target's state codes.

    Raises:
        BaltazarError: An unknown target; a row whose evidence has probability zero.
    """
    answers = query_table(network, [target], data.to_frame(), data.source)
    return np.array([int(np.argmax(a.probabilities)) for a in answers], dtype=np.int64)


@dataclass(frozen=True)
class _SeedJob:
    truth: BayesNet
    labelled: tuple[int, ...]
    unlabelled: int
    seed: int
    hidden: tuple[str, ...]
    target: str
    settings: LearnSettings


def _stacked(a: Dataset, b: Dataset) -> Dataset:
    return Dataset(a.variables, np.vstack([a.codes, b.codes]), a.source)


def _seed_runs(job: _SeedJob) -> list[dict]:
    """Every labelled count and setting of one seed: the labelled rows are prefixes of one
    sample, the unlabelled rows another sample with `hidden` unobserved."""
    truth, roots = job.truth, job.settings.roots
    labelled_seed, unlabelled_seed = (int(s) for s in
                                      np.random.SeedSequence(job.seed).generate_state(2))
    pool = truth.sample(max(job.labelled), labelled_seed)
    shown = truth.sample(job.unlabelled, unlabelled_seed)
    watched = shown.hide(job.hidden)
    actions = shown.codes[:, shown.index(job.target)]
    settings = replace(job.settings, seed=job.seed)
    runs = []
    for n in job.labelled:
        own = pool.rows(slice(0, n))
        for setting, data in zip(SETTINGS, (own, _stacked(own, watched), _stacked(own, shown))):
            model = learn(data, settings)
            skeleton, oriented = shd(truth.edges, model.network.edges)
            em = model.posterior.diagnostics.get("em")
            runs.append({
                "seed": job.seed, "labelled": n, "setting": setting, "rows": data.n_rows,
                "kl": kl_divergence(truth, model.network, roots),
                "skeleton_shd": skeleton, "shd": oriented,
                "recognition": float(np.mean(recognise(model.network, watched, job.target)
                                             == actions)),
                "edges": model.structure_edges(),
                "em": None if em is None else {"converged": em["converged"],
                                               "structures": len(em["iterations"])}})
    runs.append({"seed": job.seed, "labelled": None, "setting": "truth",
                 "recognition": float(np.mean(recognise(truth, watched, job.target)
                                              == actions))})
    return runs


def observation_study(labelled: Sequence[int] = (30, 60, 100, 200), unlabelled: int = 1000,
                      seeds: Sequence[int] = (0, 1, 2), truth: BayesNet | None = None,
                      roots: Sequence[str] = TRUE_ROOTS,
                      hidden: Sequence[str] = WATCHED_UNSEEN, target: str = "Action",
                      settings: LearnSettings | None = None, workers: int | None = 1,
                      progress: bool = False) -> dict:
    """Distance to the truth and recognition, learning from labelled rows with and without
    unlabelled (watched) rows, over seeds (see the module docstring).

    Per seed, one sample of max(labelled) rows gives the labelled rows (each count takes
    the first rows of it, so the sets are nested) and another of `unlabelled` rows the
    unlabelled ones, with `hidden` unobserved in every row; both sample seeds derive from
    the seed, which is also the learning's seed. The same arguments give the same result
    with any number of workers.

    Args:
        labelled: The numbers of labelled rows, each at least 1.
        unlabelled: The number of unlabelled rows, at least 1.
        seeds: The seeds, one run of every count and setting each.
        truth: The known network; None: `playground_network()`.
        roots: The roots `learn` uses (the chapter's: Action, Height, Color, Shape, Size).
        hidden: The variables unobserved in the unlabelled rows; `target` among them.
        target: The variable recognised on the unlabelled rows.
        settings: How to learn (`roots` and each seed replace its own); None: the defaults.
        workers: Local processes, one seed each; 1 or None runs them in this process.
        progress: A progress bar on stderr.

    Returns:
        A dict: "labelled", "unlabelled", "seeds", "roots", "hidden", "target",
        "truth_edges" ([FROM, TO] pairs); "runs", one per seed, count and setting
        (`SETTINGS`): "seed", "labelled", "setting", "kl", "skeleton_shd", "shd",
        "recognition" (accuracy on the unlabelled rows), "edges" (the learned structure)
        and "em" (None, or "converged" and "structures": the structures structural EM
        ran parameter EM on), plus per seed a run of setting "truth" (labelled None) with
        the truth's own recognition only; "summary", per count and setting, each metric of
        `METRICS` as its mean over the seeds and "<metric>_sd" as their standard deviation
        (0 for one seed); "truth_recognition", the truth's mean recognition.

    Raises:
        BaltazarError: A count below 1; `target` not hidden or a hidden variable unknown;
            no seed; `learn`'s errors.
    """
    truth = truth or playground_network()
    labelled = tuple(int(n) for n in labelled)
    if not labelled or min(labelled) < 1 or unlabelled < 1:
        raise BaltazarError(f"labelled counts {list(labelled)} and unlabelled rows "
                            f"{unlabelled} must be at least 1")
    if target not in hidden:
        raise BaltazarError(f"the target {target!r} must be among the hidden variables "
                            f"{list(hidden)}: recognition asks for what is not seen")
    for name in hidden:
        truth.index(name)
    if not seeds:
        raise BaltazarError("the study needs at least one seed")
    settings = replace(settings or LearnSettings(), roots=tuple(roots))
    jobs = [_SeedJob(truth, labelled, int(unlabelled), int(s), tuple(hidden), target, settings)
            for s in seeds]
    runs = [r for rs in parallel_map(_seed_runs, jobs, workers, desc="observation study",
                                     progress=progress) for r in rs]
    summary = []
    for n in labelled:
        for setting in SETTINGS:
            group = [r for r in runs if r["labelled"] == n and r["setting"] == setting]
            row = {"labelled": n, "setting": setting}
            for metric in METRICS:
                values = [float(r[metric]) for r in group]
                row[metric] = statistics.fmean(values)
                row[f"{metric}_sd"] = statistics.pstdev(values)
            summary.append(row)
    return {"labelled": list(labelled), "unlabelled": int(unlabelled),
            "seeds": [int(s) for s in seeds], "roots": list(roots), "hidden": list(hidden),
            "target": target, "truth_edges": [list(e) for e in truth.edges], "runs": runs,
            "summary": summary,
            "truth_recognition": statistics.fmean(r["recognition"] for r in runs
                                                  if r["setting"] == "truth")}
