"""Learning by observation (§5.2.3): watched trials against own trials on the known
playground network, and the cost of EM.

Study (`affordances.observation.observation_study`): per seed, labelled rows (own trials,
every cell observed) and unlabelled rows (watched trials: Action and Contact unobserved,
every other cell observed) sampled from `playground_network()`; `learn` with the chapter's
roots (Action, Height, Color, Shape, Size; exact posterior, MAP structure; structural EM
where cells are unobserved) from the labelled rows alone, from them and the unlabelled
rows, and from the same rows all labelled (a reference). Per labelled count and setting,
means over the seeds of: the KL of the effects given the roots, truth || learned, exact;
the skeleton SHD to the truth's 10 edges; the accuracy of argmax P(Action | observed
cells) on the unlabelled rows. The goals: with the unlabelled rows the structure is
closer to the truth (mean skeleton SHD lower) and recognition no worse (the mean paired
difference, with unlabelled rows less without, not below -2 standard errors of it).

Speed: parameter EM (`em.parameter_em`, from its default start) on 300 rows of the
playground network with Action and Contact unobserved in half of them, per structure
(the truth's, the roots-only graph), median of repeats, and `learn` (structural EM) on the
same rows; structural EM (`learn`, partition MCMC, 2 chains x 5000 samples) on 1500 rows
of a 10-variable `random_network` (3 roots) with a tenth of the other cells unobserved,
wall time with 1 and 2 workers (the chains' processes). Goals: parameter EM well under a
second per structure; structural EM under a minute on 2 cores.

Why recognition gains little (seeds 0-5; 100 labelled rows and as many unlabelled ones
as the study, sampled anew): the recognition of the parameters EM fits on labelled
+ unlabelled rows and of those fitted on the labelled rows alone, on the structure
learned from the labelled rows (and whether structural EM keeps it) and on the truth's.

Writes benchmarks/results/observation.json and observation.png, prints tables.

    python benchmarks/bench_observation.py            (10 seeds, 2 workers: ~2 min here)
    python benchmarks/bench_observation.py --quick    (3 seeds, smaller sizes)
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from baltazar_drake.affordances.em import Completions, parameter_em
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.observation import (SETTINGS, WATCHED_UNSEEN, observation_study,
                                                    recognise)
from baltazar_drake.affordances.structure import shd
from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_network, random_network
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.experiments.figures import plot_observation
from baltazar_drake.jsonfile import write_json

RESULTS = Path(__file__).parent / "results"
REPEATS = 5
DIAGNOSIS_LABELLED = 100        # labelled rows of the parameters-on-structures check


def paired_differences(study: dict) -> list[dict]:
    """Per labelled count, over the seeds, the differences with unlabelled rows less without
    of skeleton SHD, KL and recognition: their mean, standard error ("_se") and the seeds
    where the unlabelled rows did better and worse (lower SHD and KL, higher recognition);
    and the verdicts on the goals."""
    out = []
    for n in study["labelled"]:
        by_seed = {}
        for r in study["runs"]:
            if r["labelled"] == n:
                by_seed.setdefault(r["seed"], {})[r["setting"]] = r
        row = {"labelled": n}
        for metric, sign in (("skeleton_shd", -1), ("kl", -1), ("recognition", 1)):
            d = [s["labelled+unlabelled"][metric] - s["labelled"][metric]
                 for s in by_seed.values()]
            row[metric] = statistics.fmean(d)
            row[f"{metric}_se"] = statistics.stdev(d) / len(d) ** 0.5 if len(d) > 1 else 0.0
            row[f"{metric}_seeds_better"] = sum(sign * x > 0 for x in d)
            row[f"{metric}_seeds_worse"] = sum(sign * x < 0 for x in d)
        row["structure_closer"] = row["skeleton_shd"] < 0
        row["recognition_no_worse"] = row["recognition"] >= -2 * row["recognition_se"]
        out.append(row)
    return out


def parameter_em_speed(rows: int, seed: int) -> dict:
    """Parameter EM per structure, and structural EM, on `rows` playground rows with
    Action and Contact unobserved in half of them."""
    truth = playground_network()
    data = truth.sample(rows, seed)
    data = data.hide(WATCHED_UNSEEN, np.random.default_rng(seed + 1).random(rows) < 0.5)
    t = time.perf_counter()
    completions = Completions(data)
    build = time.perf_counter() - t
    structures = {"truth": truth.parents, "roots only": [()] * len(truth.variables)}
    out = {"rows": rows, "hidden_rows": int((data.codes < 0).any(axis=1).sum()),
           "completions": len(completions.codes), "completions_seconds": build,
           "structures": []}
    for name, parents in structures.items():
        times = []
        for _ in range(REPEATS):
            t = time.perf_counter()
            _, trace = parameter_em(completions, parents, 1.0)
            times.append(time.perf_counter() - t)
        out["structures"].append({"structure": name, "edges": sum(map(len, parents)),
                                  "median_seconds": statistics.median(times),
                                  "iterations": len(trace)})
    t = time.perf_counter()
    model = learn(data, LearnSettings(seed=seed, roots=TRUE_ROOTS))
    em = model.posterior.diagnostics["em"]
    out["structural_em"] = {"seconds": time.perf_counter() - t,
                            "structures": len(em["iterations"]),
                            "converged": em["converged"]}
    return out


def structural_em_speed(rows: int, variables: int, seed: int, workers: int) -> dict:
    """`learn` (structural EM) on `rows` rows of a random network, a tenth of the
    non-root cells unobserved, with `workers` processes for the MCMC chains."""
    net = random_network(variables, seed=seed, n_roots=3)
    data = net.sample(rows, seed + 1)
    rng = np.random.default_rng(seed + 2)
    for v in net.variables:
        if not v.role.interventional:
            data = data.hide([v.name], rng.random(rows) < 0.1)
    t = time.perf_counter()
    model = learn(data, LearnSettings(seed=seed), workers=workers)
    seconds = time.perf_counter() - t
    em = model.posterior.diagnostics["em"]
    skeleton, oriented = shd(net.edges, model.network.edges)
    return {"variables": variables, "rows": rows, "seed": seed, "workers": workers,
            "unobserved_cells": em["unobserved_cells"], "method": model.posterior.method,
            "seconds": seconds, "structures": len(em["iterations"]),
            "converged": em["converged"], "true_edges": len(net.edges),
            "skeleton_shd": skeleton, "shd": oriented}


def parameters_on_structures(labelled: int, unlabelled: int, seeds) -> list[dict]:
    """Recognition on the unlabelled rows of the parameters fitted by EM on labelled +
    unlabelled rows and of those fitted on the labelled rows alone, on the structure
    learned from the labelled rows and on the truth's."""
    truth = playground_network()
    settings = LearnSettings(roots=TRUE_ROOTS)
    out = []
    for seed in seeds:
        own = truth.sample(labelled, 2 * seed)
        shown = truth.sample(unlabelled, 2 * seed + 1)
        watched = shown.hide(WATCHED_UNSEEN)
        actions = shown.codes[:, shown.index("Action")]
        both = Dataset(own.variables, np.vstack([own.codes, watched.codes]))
        completions = Completions(both)
        learned = learn(own, replace(settings, seed=seed)).network.parents
        row = {"seed": seed, "learned_structure_kept": learn(
            both, replace(settings, seed=seed)).network.parents == learned}
        for name, parents in (("learned", learned), ("truth", truth.parents)):
            for fit, net in (("em", parameter_em(completions, parents, 1.0)[0]),
                             ("labelled", BayesNet.fit(own, parents))):
                row[f"{name}_structure_{fit}"] = float(np.mean(recognise(net, watched)
                                                               == actions))
        out.append(row)
    return out


def study_lines(study: dict, verdicts: list[dict]) -> list[str]:
    lines = [f"| labelled | {' | '.join(SETTINGS)} | with - without unlabelled (± s.e.) |",
             "|---|---|---|---|---|"]
    for v in verdicts:
        cells = []
        for setting in SETTINGS:
            s = next(r for r in study["summary"]
                     if r["labelled"] == v["labelled"] and r["setting"] == setting)
            cells.append(f"SHD {s['skeleton_shd']:.1f}, KL {s['kl']:.3f}, "
                         f"rec. {s['recognition']:.3f}")
        lines.append(f"| {v['labelled']} | {' | '.join(cells)} | SHD "
                     f"{v['skeleton_shd']:+.1f} ± {v['skeleton_shd_se']:.1f}, KL "
                     f"{v['kl']:+.3f} ± {v['kl_se']:.3f}, rec. {v['recognition']:+.3f} ± "
                     f"{v['recognition_se']:.3f} |")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--labelled", default="30,60,100,200",
                    help="labelled row counts (default: %(default)s)")
    ap.add_argument("--unlabelled", type=int, default=1000,
                    help="unlabelled rows (default: %(default)s)")
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (default: %(default)s)")
    ap.add_argument("--workers", type=int, default=2,
                    help="processes for the study's seeds (default: %(default)s)")
    ap.add_argument("--quick", action="store_true",
                    help="3 seeds, labelled 30,100, 300 unlabelled rows")
    ap.add_argument("--out", default=str(RESULTS / "observation.json"),
                    help="the JSON to write; the plot goes beside it (default: %(default)s)")
    args = ap.parse_args()
    if args.quick:
        args.labelled, args.unlabelled, args.seeds = "30,100", 300, 3
    labelled = [int(n) for n in args.labelled.split(",")]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)

    print("== parameter EM, 300 rows of the playground network, Action and Contact "
          "unobserved in half ==")
    em_speed = parameter_em_speed(300, seed=0)
    for s in em_speed["structures"]:
        print(f"{s['structure']:>12} ({s['edges']} edges): median "
              f"{s['median_seconds'] * 1e3:.1f} ms, {s['iterations']} iterations")
    sem = em_speed["structural_em"]
    print(f"{'completions':>12}: {em_speed['completions']} rows in "
          f"{em_speed['completions_seconds'] * 1e3:.1f} ms; structural EM (learn) "
          f"{sem['seconds']:.2f} s over {sem['structures']} structures")

    print("\n== structural EM, 1500 rows of a 10-variable random network, 3 roots, a tenth "
          "of the other cells unobserved ==")
    sem_speed = [structural_em_speed(1500, 10, seed, workers)
                 for seed in (0, 1) for workers in (1, 2)]
    print(f"{'seed':>4} {'workers':>7} {'method':>10} {'seconds':>8} {'structures':>10} "
          f"{'converged':>9} {'skel SHD':>8}")
    for s in sem_speed:
        print(f"{s['seed']:>4} {s['workers']:>7} {s['method']:>10} {s['seconds']:>8.2f} "
              f"{s['structures']:>10} {str(s['converged']):>9} "
              f"{s['skeleton_shd']:>4} / {s['true_edges']}")

    print(f"\n== study: labelled {labelled}, {args.unlabelled} unlabelled rows "
          f"({', '.join(WATCHED_UNSEEN)} unobserved), seeds 0-{args.seeds - 1} ==")
    t = time.perf_counter()
    study = observation_study(labelled, args.unlabelled, range(args.seeds),
                              workers=args.workers, progress=True)
    study_seconds = time.perf_counter() - t
    verdicts = paired_differences(study)
    print("\n".join(study_lines(study, verdicts)))
    print(f"the truth recognises {study['truth_recognition']:.3f}; {study_seconds:.0f} s "
          f"on {args.workers} workers")

    print(f"\n== recognition by parameters and structure: {DIAGNOSIS_LABELLED} labelled, "
          f"{args.unlabelled} unlabelled rows, seeds 0-5 ==")
    diagnosis = parameters_on_structures(DIAGNOSIS_LABELLED, args.unlabelled, range(6))
    print(f"{'seed':>4} {'SEM keeps it':>12} | labelled rows' structure: {'EM':>5} "
          f"{'fit':>5} | truth's structure: {'EM':>5} {'fit':>5}")
    for d in diagnosis:
        print(f"{d['seed']:>4} {str(d['learned_structure_kept']):>12} | {'':25}"
              f"{d['learned_structure_em']:.3f} {d['learned_structure_labelled']:.3f} | "
              f"{'':19}{d['truth_structure_em']:.3f} {d['truth_structure_labelled']:.3f}")

    goals = {
        "structure_closer_at_every_count": all(v["structure_closer"] for v in verdicts),
        "recognition_no_worse_at_every_count": all(v["recognition_no_worse"]
                                                   for v in verdicts),
        "parameter_em_under_a_second": all(s["median_seconds"] < 1.0
                                           for s in em_speed["structures"]),
        "structural_em_under_a_minute": all(s["seconds"] < 60 for s in sem_speed
                                            if s["workers"] == 2)}
    print("\ngoals: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in goals.items()))
    write_json(out, {"study": study, "paired_differences": verdicts,
                     "study_seconds": study_seconds, "study_workers": args.workers,
                     "parameter_em": em_speed, "structural_em": sem_speed,
                     "parameters_on_structures": diagnosis, "goals": goals})
    plot_observation(study, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
