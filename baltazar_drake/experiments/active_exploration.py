"""Curious exploration of the playground (`baltazar explore --strategy active`).

Before trial t the experimenter puts `table_objects` distinct objects of the pool on the
table, each at a place and yaw drawn as a random trial draws them, all from
`trial_seed(seed, t)` (`draw_scene`). Baltazar looks at each where it lies (one stereo frame
of its own perception, `perceive_object`; the simulation shows it one object at a time) and
names its features with the exploration's discretizer. The candidates are every object it
saw x every action x every λ bin of the discretizer's Height grid whose centre lies in the
action's λ range (`candidates`); it chooses the one of largest expected information gain
(`affordances.curiosity`) and acts on that object alone at its place, with λ the bin's
centre: the trial is `run_trial`'s, its row the raw table's. The row, coded by the same
discretizer, updates the model (failed trials teach nothing), and the structure is
relearned every K rows.

A choice depends on the seed and the rows before it only, so the trials run one after the
other in this process, and a resumed run rebuilds the model from the rows it keeps (a
prefix of the trials) and goes on: the same seed and discretizer give the same table.
"""

from __future__ import annotations

import csv
import hashlib
import json
import statistics
import time

import numpy as np

from baltazar_drake.affordances.curiosity import Curiosity, CuriositySettings
from baltazar_drake.affordances.discretize import as_discretizer
from baltazar_drake.affordances.state_coder import StateCoder
from baltazar_drake.affordances.variables import Variable, catalogue_role, default_roots
from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments.exploration import (TrialSpec, draw_place, ground_truth,
                                                    provenance, run_trial, summarize)
from baltazar_drake.trials import TrialTableWriter, failed_row, sidecar_path, trial_seed

FEATURES = ("Color", "Shape", "Size")


def draw_scene(station, run_seed: int, trial: int, settings) -> list[tuple]:
    """The objects on the table for an active trial, from `trial_seed(run_seed, trial)`:
    `settings.table_objects` distinct ones of the settings' objects (default: the pool),
    each with a place and yaw (`exploration.draw_place`).

    Args:
        station: the BaltazarStation.
        run_seed: the run's seed.
        trial: the trial's index.
        settings: the ExplorationSettings.

    Returns:
        [(object name, xy (m), yaw (degrees)), ...].
    """
    rng = np.random.default_rng(trial_seed(run_seed, trial))
    names = settings.objects or station.object_names()
    chosen = rng.choice(len(names), size=min(settings.table_objects, len(names)),
                        replace=False)
    return [(names[int(k)],) + draw_place(station, rng, settings) for k in chosen]


def perceive_object(playground, name: str, xy, yaw_deg: float) -> dict | None:
    """What Baltazar's eyes make of an object where it lies, before it acts: one frame of
    the loop's ObjectPerception in a fresh context (robot at its initial posture).

    Args:
        playground: the exploration's diagram.
        name: the object.
        xy: its place in the table-top frame (m).
        yaw_deg: its yaw (degrees).

    Returns:
        The largest perceived object's descriptors (DESCRIPTOR_NAMES -> value), or None
        when it is not seen.
    """
    context = playground.CreateDefaultContext()
    playground.station.place_alone_on_table(context, name, xy, yaw_deg)
    perception = playground.loop.perception
    perception.ExecuteForcedEvents(perception.GetMyMutableContextFromRoot(context))
    objects = playground.port_value(context, "objects")
    if not objects:
        return None
    return dict(max(objects, key=lambda o: o.descriptors["size"]).descriptors)


class ActiveExplorer:
    """Baltazar's curiosity in the playground: the discretizer's variables, its model
    (a Curiosity over them, the catalogue's roots), and how trials become candidates and
    rows become states.

    Args:
        discretizer: the Discretizer (or its JSON or file) whose states it reasons in; it
            must make Action and Height.
        settings: the ExplorationSettings (actions, λ ranges, objects).
        curiosity: the CuriositySettings; None: the defaults.
        seed: the run's seed.

    Raises:
        BaltazarError: a discretizer without Action or Height.
    """

    def __init__(self, discretizer, settings, curiosity: CuriositySettings | None, seed: int):
        self.discretizer = as_discretizer(discretizer)
        names = [v.name for v in self.discretizer.variables]
        missing = [n for n in ("Action", "Height") if n not in names]
        if missing:
            raise BaltazarError(f"the discretizer has no {missing[0]}: active exploration "
                                "chooses the action and λ among its states")
        self.roots = default_roots(names)
        self.variables = tuple(Variable(v.name, v.states, catalogue_role(v.name))
                               if v.name in self.roots else v
                               for v in self.discretizer.variables)
        self.settings = settings
        self.features = [n for n in FEATURES if n in self.roots]
        self.coder = StateCoder(self.discretizer, names)
        self.model = Curiosity(self.variables, self.roots, curiosity, seed)

    def observe(self, row: dict) -> None:
        """Adds a raw table row (ok rows only; a failed trial teaches nothing)."""
        if row["status"] != "ok":
            return
        states = self.coder.code({**row, "Action": row["action"]})
        self.model.observe([v.code(states[v.name]) for v in self.variables])

    def candidates(self, seen: list) -> tuple[np.ndarray, list]:
        """The trial's candidates: every seen object x action x λ bin.

        Args:
            seen: [(object name, xy, yaw, descriptors or None), ...].

        Returns:
            (root codes (C, R) in the model's root order, [(object index, action, λ)]).
        """
        grid = self.discretizer.group("Height")
        centres = (grid.edges[:-1] + grid.edges[1:]) / 2
        index = {v.name: v for v in self.variables}
        codes, choices = [], []
        for k, (_, _, _, descriptors) in enumerate(seen):
            if descriptors is None:
                continue
            states = self.coder.code(descriptors, self.features)
            if len(states) < len(self.features):
                continue
            for action in self.settings.actions:
                low, high = self.settings.lambda_range_of(action)
                bins = [(h, float(c)) for h, c in enumerate(centres) if low <= c <= high]
                if not bins:
                    middle = (low + high) / 2
                    bins = [(grid.code([middle]), middle)]
                for h, height in bins:
                    states.update(Action=action, Height=grid.variable.states[h])
                    codes.append([index[r].code(states[r]) for r in self.roots])
                    choices.append((k, action, height))
        return np.array(codes, dtype=np.int64).reshape(-1, len(self.roots)), choices

    def provenance(self) -> dict:
        """What a resumed run must share beyond a random run's: the discretizer, the
        objects per trial and the curiosity's settings."""
        text = json.dumps(self.discretizer.to_json(), sort_keys=True)
        return {"table_objects": self.settings.table_objects,
                "discretizer_sha256": hashlib.sha256(text.encode()).hexdigest()[:16],
                "curiosity": self.model.settings.to_json()}


def explore_actively(config, trials: int, seed: int, out, discretizer,
                     curiosity: CuriositySettings | None = None, resume: bool = False,
                     meshcat=None, progress: bool = True) -> dict:
    """`baltazar explore --strategy active --discretizer D.json`: the module docstring's
    trials, one after the other in this process, appended to the raw table `out`.

    Args:
        config: the ExplorationConfig (scenario, settings, loop).
        trials: the number of trials.
        seed: the run's seed.
        out: the raw trial table (CSV).
        discretizer: the Discretizer (or its JSON or file) the choices reason in.
        curiosity: the CuriositySettings; None: the defaults.
        resume: keep the trials of an interrupted `out` (a prefix) and go on.
        meshcat: a Meshcat to watch the trials in; None: none.
        progress: a progress bar on stderr.

    Returns:
        `exploration.summarize`'s counts and timings with the run's paths, and the
        choices' timings: perceiving the candidates and choosing (ms, median).

    Raises:
        BaltazarError: a discretizer without Action or Height; `out` made by another run;
            kept rows that are not the first trials.
    """
    from tqdm import tqdm
    from baltazar_drake.experiments.workers import worker_scene
    explorer = ActiveExplorer(discretizer, config.settings, curiosity, seed)
    playground = worker_scene(config, meshcat)
    station = playground.station
    made = {**provenance(config, seed, trials), "strategy": "active",
            "active": explorer.provenance()}
    writer = TrialTableWriter(out, made, resume=resume)
    kept = sorted(writer.done)
    if kept != list(range(len(kept))):
        writer.close(sort=False)
        raise BaltazarError(f"{out}: cannot resume an active exploration from trials "
                            f"{kept[:5]}...: it keeps the first trials only")
    if kept:
        with open(out, newline="") as f:
            rows = sorted(csv.DictReader(f), key=lambda r: int(r["trial"]))
        for row in rows:
            explorer.observe(row)
    stats, perceiving, choosing = [], [], []
    start = time.perf_counter()
    try:
        for t in tqdm(range(len(kept), trials), desc="explore (active)", leave=False,
                      disable=not progress, mininterval=0.5):
            began = time.perf_counter()
            seen = [(name, xy, yaw, perceive_object(playground, name, xy, yaw))
                    for name, xy, yaw in draw_scene(station, seed, t, config.settings)]
            perceiving.append(time.perf_counter() - began)
            codes, choices = explorer.candidates(seen)
            if not choices:      # no object seen: nothing to choose from, nor to act on
                writer.append(failed_row(t, trial_seed(seed, t), "not_seen",
                                         truth=ground_truth(station, seen[0][0])))
                continue
            began = time.process_time()
            k = explorer.model.choose(codes, np.random.default_rng([seed, t, 0]))
            choosing.append(time.process_time() - began)
            index, action, height = choices[k]
            name, xy, yaw, _ = seen[index]
            spec = TrialSpec(t, trial_seed(seed, t), name, xy, yaw, action, height)
            result = run_trial(playground, spec, config.settings.timeout)
            writer.append(result.row)
            explorer.observe(result.row)
            stats.append({"row": result.row, "sim_time": result.sim_time,
                          "wall_time": result.wall_time, "cpu_time": result.cpu_time,
                          "frames": result.frames})
    except BaseException:
        writer.close(sort=False)
        raise
    writer.close(sort=True)
    summary = summarize(out, stats, time.perf_counter() - start)
    summary.update(out=str(out), sidecar=str(sidecar_path(out)), seed=seed, trials=trials,
                   resumed=len(kept), ran=trials - len(kept), workers=1, strategy="active",
                   perceive_ms_median=1e3 * statistics.median(perceiving) if perceiving
                   else None,
                   choice_cpu_ms_median=1e3 * statistics.median(choosing) if choosing
                   else None,
                   relearn_sec=sum(explorer.model.relearn_seconds))
    return summary
