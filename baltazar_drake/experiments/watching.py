"""Watching others (§5.2.3, learning by observation): the demonstrator grasps, taps and
touches random objects while Baltazar watches with its own eyes, and each demonstration
becomes a row of the raw trial table (design.md, "File contracts") with the action and
the contact empty: Baltazar cannot tell which motor command someone else used, nor feel
their touch. The object's descriptors and the velocities are what its eyes measured
(the glove's and the object's image tracks over the demonstrator's window); the height
is the λ the demonstrator used.

The demonstrations run on the demonstration scene (models/scenarios/demonstration.yaml)
without an affordance model, on the executor, with exploration's table writer: rows are
appended as they finish, a killed run resumes, and the same seed gives the same file
whatever the number of workers. What the demonstrator does in trial t (object, place,
action, λ) comes from `trial_seed(seed, t)` only (`draw_watched`): so an evaluation can
recover the unseen action of any row.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments.demonstration import (DemonstrationConfig, draw_demonstration,
                                                      make_config, run_demonstration)
from baltazar_drake.experiments.exploration import (ExplorationSettings, TrialSpec,
                                                    fill_trial_table, ground_truth,
                                                    load_exploration_settings, run_provenance)
from baltazar_drake.experiments.workers import worker_scene
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.effects import EFFECT_NAMES
from baltazar_drake.trials import failed_row, trial_seed

UNSEEN_COLUMNS = ("action", "contact")       # empty in every watched row


@dataclasses.dataclass
class WatchConfig:
    """What the watching workers build (the demonstration scene, no model) and what the
    demonstrator draws from: exploration's actions, λ ranges and objects (picklable)."""

    scene: DemonstrationConfig
    settings: ExplorationSettings
    names: tuple                          # the objects to draw from
    scenario_name: str = "demonstration.yaml"

    def key(self) -> str:
        return self.scene.key()

    def build(self, meshcat=None):
        return self.scene.build(meshcat)


def make_watch_config(scenario_path=None) -> WatchConfig:
    """The demonstration scene of `scenario_path` (default demonstration.yaml) without a
    model, and the playground's exploration settings (models/scenarios/playground.yaml):
    the demonstrator acts as Baltazar does when it explores."""
    from systems.scenario import DEMONSTRATION_SCENARIO, expand_objects, load_scenario
    path = Path(scenario_path) if scenario_path else DEMONSTRATION_SCENARIO
    settings = load_exploration_settings()
    settings.check()
    scene = make_config(None, scenario_path=path, lambda_range=settings.lambda_range,
                        timeout=settings.timeout)
    pool = [s.name for s in expand_objects(load_scenario(data=scene.scenario_yaml))]
    unknown = [n for n in settings.objects if n not in pool]
    if unknown:
        raise BaltazarError(f"{path}: the exploration's objects {unknown} are not in the "
                            f"scene's pool {pool}")
    return WatchConfig(scene, settings, tuple(settings.objects or pool), path.name)


def draw_watched(config: WatchConfig, run_seed: int, trial: int) -> TrialSpec:
    """What the demonstrator does in trial `trial` of run `run_seed`, from
    `trial_seed(run_seed, trial)` only: the action uniformly among the settings' actions
    (a stream of its own), then the object, place and λ (in the action's range) as
    `draw_demonstration` draws them."""
    settings = config.settings
    rng = np.random.default_rng([trial_seed(run_seed, trial), 1])
    action = settings.actions[int(rng.integers(len(settings.actions)))]
    heights = settings.action_lambda_ranges.get(action, settings.lambda_range)
    return draw_demonstration(config.names, run_seed, trial, action, heights)


def watched_row(spec: TrialSpec, seen: dict, truth: dict) -> dict:
    """The raw-table row of one demonstration from what Baltazar saw (`run_demonstration`):
    the action and the contact empty; a failed row (its reason) when it saw too little."""
    if seen["status"] != "ok":
        return failed_row(spec.trial, spec.seed, seen["status"], "", spec.height, truth)
    row = {"trial": spec.trial, "seed": spec.seed, "status": "ok", "action": "",
           "height": spec.height, **{c: seen["features"][c] for c in DESCRIPTOR_NAMES},
           **{c: seen["effects"][c] for c in EFFECT_NAMES}, **truth}
    row["contact"] = math.nan
    return row


def watch_trial(item) -> dict:
    """Executor job: item = (trial, run_seed, WatchConfig)."""
    trial, run_seed, config = item
    diagram = worker_scene(config)
    spec = draw_watched(config, run_seed, trial)
    cpu = time.process_time()
    seen = run_demonstration(diagram, spec, config.scene.timeout)
    return {"row": watched_row(spec, seen, ground_truth(diagram.station, spec.object)),
            "action": spec.action, "sim_time": seen.get("sim_time", 0.0),
            "wall_time": seen["wall_time"], "cpu_time": time.process_time() - cpu}


def watch(trials: int, seed: int, workers: int, out, resume: bool = False, scheduler=None,
          scenario_path=None, progress: bool = True) -> dict:
    """`baltazar watch`: the demonstrator acts, Baltazar watches, the rows go to a table.

        baltazar watch --trials N --seed S --workers W --out WATCHED.csv [--resume]
            [--scheduler ADDR] [--scenario YAML]

    Args:
        trials: The number of demonstrations, at least 1.
        seed: The run seed; each demonstration draws its object, place, action and λ
            from it and its index (`draw_watched`).
        workers: Local processes (at least one is used).
        out: The raw trial table to write (CSV), appended as demonstrations end.
        resume: Keep the finished rows of an interrupted `out` and run the others.
        scheduler: A Dask scheduler address; None: local processes.
        scenario_path: The demonstration scene's YAML; None: demonstration.yaml.
        progress: A progress bar on stderr.

    Returns:
        The summary `--json` prints: rows by status, the ok rows by the demonstrated
        (unseen) action, timings of the demonstrations run now, paths, seed, trials.

    Raises:
        BaltazarError: `trials` < 1; `out` exists without `resume`, or was made with
            other settings than this run's.
    """
    if int(trials) < 1:
        raise BaltazarError(f"--trials must be >= 1, got {trials}")
    trials, seed = int(trials), int(seed)
    config = make_watch_config(scenario_path)
    provenance = run_provenance("baltazar-drake/watching", config.scenario_name,
                                config.scene.scenario_yaml, seed, trials, config.settings,
                                config.scene.params)
    provenance["unseen_columns"] = list(UNSEEN_COLUMNS)
    summary = fill_trial_table(watch_trial, config, provenance, Path(out), resume,
                               max(1, int(workers or 1)), scheduler, None, progress, "watch")
    actions = watched_actions(out, seed, config)
    summary["ok_by_action"] = {a: actions.count(a) for a in config.settings.actions}
    return summary


def watched_actions(table, seed: int, config: WatchConfig = None) -> list[str]:
    """The action the demonstrator did in each ok row of a watched table, in row order:
    not in the table, recovered from the row's trial index (`draw_watched`), for
    evaluating recognition on rows whose action Baltazar never saw.

    Args:
        table: The watched table (`watch`'s CSV).
        seed: The run seed it was watched with.
        config: The run's WatchConfig; None: `make_watch_config()`.

    Returns:
        One action name per ok row.
    """
    import csv
    config = config or make_watch_config()
    with Path(table).open(newline="") as f:
        return [draw_watched(config, seed, int(r["trial"])).action
                for r in csv.DictReader(f) if r["status"] == "ok"]


# ------------------------------------------------------------------------- learning from it
def learning_by_observation(own, watched, held_out, settings, n_own: int,
                            watched_truth=None, workers: int = 1, scheduler=None,
                            progress: bool = True) -> dict:
    """Three learners from the same discretization: the first `n_own` own trials; those
    and the watched rows (action and contact unobserved: learned by structural EM); and
    as many own trials as the two together (when `own` has them). Each is scored on the
    first `n_own` own trials by leave-one-out action recognition (with and without
    contact: the other rows stay in every fold), by the log-likelihood of the held-out
    own table, by its edge probabilities, and (given the demonstrator's actions) by how
    often it recognises the action of a watched row from what Baltazar saw.

    Args:
        own: Baltazar's own trials (Dataset, fully observed), in trial order.
        watched: The watched rows (Dataset of the same variables, action and contact -1).
        held_out: Own trials none of the learners sees (Dataset, fully observed).
        settings: How each learner learns (LearnSettings: the catalogue's roots).
        n_own: The own trials of the first two learners.
        watched_truth: The action the demonstrator did in each watched row
            (`watched_actions`); None: not scored.
        workers, scheduler, progress: The leave-one-out folds' executor.

    Returns:
        {"learners": {name: {...}}, "n_own", "n_watched", "n_held_out"}: per learner its
        rows, leave-one-out accuracies, held-out log-likelihood (total and per row), the
        watched rows' recognition (None without `watched_truth`), the edges with
        probability > 0 and the EM report when it had unobserved cells.
    """
    from baltazar_drake.affordances.em import Completions
    from baltazar_drake.affordances.evaluation import leave_one_out_each
    from baltazar_drake.affordances.model import learn
    from baltazar_drake.affordances.observation import recognise
    from baltazar_drake.affordances.variables import Dataset

    def stacked(*tables):
        return Dataset(own.variables, np.vstack([t.codes for t in tables]), "+".join(
            t.source for t in tables))

    n_own = min(int(n_own), own.n_rows)
    first = own.rows(np.arange(n_own))
    learners = {f"own {n_own}": first,
                f"own {n_own} + watched {watched.n_rows}": stacked(first, watched)}
    n_same = n_own + watched.n_rows
    if own.n_rows >= n_same and watched.n_rows:
        learners[f"own {n_same}"] = own.rows(np.arange(n_same))
    action = own.variables[own.index("Action")]
    truth = None if watched_truth is None else np.array(
        [action.states.index(a) for a in watched_truth])
    out = {}
    for name, data in learners.items():
        model = learn(data, settings)
        with_contact, without_contact = leave_one_out_each(
            data, [(), ("Contact",)], "Action", settings, workers, scheduler, progress,
            rows=range(n_own))
        log_lik = Completions(held_out).e_step(model.network)[1]
        out[name] = {"rows": data.n_rows, "watched_rows": int((data.codes < 0).any(1).sum()),
                     "loo_with_contact": with_contact["accuracy"],
                     "loo_without_contact": without_contact["accuracy"],
                     "held_out_log_likelihood": log_lik,
                     "held_out_log_likelihood_per_row": log_lik / held_out.n_rows,
                     "watched_recognition": None if truth is None or not watched.n_rows
                     else float(np.mean(recognise(model.network, watched) == truth)),
                     "edges": {f"{e['from']}->{e['to']}": e["probability"]
                               for e in model.edge_list()},
                     "structure": model.structure_edges(),
                     "em": model.posterior.diagnostics.get("em")}
    return {"learners": out, "n_own": n_own, "n_watched": watched.n_rows,
            "n_held_out": held_out.n_rows}
