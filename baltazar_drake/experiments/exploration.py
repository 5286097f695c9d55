"""Exploration (§5.4.1, Fig. 5.6): the robot plays with random objects, one trial at a
time, and writes the raw trial table (design.md, "File contracts").

A trial, on the one closed-loop diagram of `systems.playground` with a fresh context,
draws an object, its place, an action and λ from `trial_seed(run_seed, trial)`, puts
the object alone on the table, runs Init -> Approach -> Act -> Return -> Observe, and
gives a row of descriptors, effects and ground truth (for evaluation only). `explore`
runs the trials on the executor, one diagram per worker, appends rows as they finish
and sorts the table at the end, so that the same seed gives the same file whatever
the number of workers.
"""

import dataclasses
import hashlib
import json
import math
import statistics
import sys
import time
import typing
from pathlib import Path

import numpy as np

from baltazar_drake.affordances.variables import ACTION_NAMES
from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map
from baltazar_drake.experiments.workers import init_worker, record_runs, worker_scene
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.effects import EFFECT_NAMES
from baltazar_drake.trials import (TRIAL_COLUMNS, TrialTableWriter, failed_row, pending,
                                   sidecar_path, trial_scenario, trial_seed)

TABLE_MARGIN = 0.02                    # m: "on the table" = centre above top - margin


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """What one trial does: in an exploration all of it is drawn from the trial's seed
    (`draw_trial`); from Python it can be written by hand.

    Attributes:
        trial: the trial's index in its run (the command's sequence number).
        seed: the trial's seed (`trials.trial_seed`), kept in its row.
        object: the object acted on (one of the station's `object_names()`).
        xy: where it is put, in the table-top frame (m).
        yaw_deg: its yaw about the table's normal.
        action: "grasp", "tap" or "touch".
        height: λ, the hand's height above the object's estimated centre (m).
    """

    trial: int
    seed: int
    object: str
    xy: tuple
    yaw_deg: float
    action: str
    height: float


@dataclasses.dataclass
class ExplorationSettings:
    """What the trials draw and how long one may run: a scenario file's `exploration:`
    section (`load_exploration_settings`); the ranges and the timeout have no defaults
    here, playground.yaml's section gives them."""

    lambda_range: list[float] = dataclasses.field(default_factory=list)   # m, [low, high]
    # action -> [low, high] (m): that action's λ range instead of lambda_range
    action_lambda_ranges: dict[str, list[float]] = dataclasses.field(default_factory=dict)
    yaw_range_deg: list[float] = dataclasses.field(default_factory=list)  # table frame
    timeout: float = 0.0                   # s of simulated time per trial
    objects: list[str] = dataclasses.field(default_factory=list)   # to draw from; [] = all
    # actions to draw from (Fig. 5.8b: grasps only)
    actions: list[str] = dataclasses.field(default_factory=lambda: list(ACTION_NAMES))
    # --strategy active: the objects a trial's choice is among (distinct, from `objects`)
    table_objects: int = 3

    def __post_init__(self):
        """Sequences and pairs given in code (tuples, ((action, range), ...)) as the YAML
        types, so that the typed dump (and so the cache key) is the same."""
        self.lambda_range = [float(v) for v in self.lambda_range]
        self.action_lambda_ranges = {str(a): [float(v) for v in r]
                                     for a, r in dict(self.action_lambda_ranges).items()}
        self.yaw_range_deg = [float(v) for v in self.yaw_range_deg]
        self.timeout = float(self.timeout)
        self.objects, self.actions = list(self.objects), list(self.actions)
        self.table_objects = int(self.table_objects)

    def lambda_range_of(self, action: str) -> list[float]:
        """The λ range an action is drawn from: its `action_lambda_ranges` entry, else
        `lambda_range` (m, [low, high])."""
        return self.action_lambda_ranges.get(action, self.lambda_range)

    def check(self) -> None:
        _height_range(self.lambda_range, "lambda_range")
        for a, r in self.action_lambda_ranges.items():
            _height_range(r, f"action_lambda_ranges[{a!r}]")
        if not self.timeout > 0:
            raise BaltazarError(f"timeout must be > 0 s, got {self.timeout}")
        unknown = [a for a in self.actions if a not in ACTION_NAMES]
        if unknown or not self.actions:
            raise BaltazarError(f"actions must be some of {list(ACTION_NAMES)}, got "
                                f"{self.actions}")
        unknown = [a for a in self.action_lambda_ranges if a not in ACTION_NAMES]
        if unknown:
            raise BaltazarError(f"action_lambda_ranges: {unknown[0]!r} is not an action; "
                                f"the actions are {list(ACTION_NAMES)}")
        yaw = self.yaw_range_deg
        if len(yaw) != 2 or not yaw[0] <= yaw[1]:
            raise BaltazarError(f"yaw_range_deg must be [low, high], got {yaw}")
        if self.table_objects < 1:
            raise BaltazarError(f"table_objects must be >= 1, got {self.table_objects}")


def load_exploration_settings(scenario_path=None) -> ExplorationSettings:
    """The exploration's settings of a scenario file (default: the playground): its
    `exploration:` section over the playground's."""
    from systems.scenario import DEFAULT_SCENARIO, load_settings
    return load_settings(scenario_path or DEFAULT_SCENARIO, "exploration",
                         ExplorationSettings)


@dataclasses.dataclass
class ExplorationConfig:
    """Everything a worker needs to build its diagram and run trials (picklable)."""

    scenario_yaml: str
    settings: ExplorationSettings
    scenario_name: str = "playground.yaml"
    params: typing.Any = None              # systems.playground.PlaygroundParams

    def draw(self, station, run_seed: int, trial: int) -> TrialSpec:
        """Trial `trial` of run `run_seed` under this configuration (`draw_trial`)."""
        return draw_trial(station, run_seed, trial, self.settings)

    def key(self) -> str:
        """Identifies the diagram a worker must hold for this configuration."""
        from pydrake.common.yaml import yaml_dump_typed
        text = self.scenario_yaml + yaml_dump_typed(self.params)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def build(self, meshcat=None):
        """The playground this configuration runs on."""
        from systems.playground import MakePlaygroundDiagram
        from systems.scenario import load_scenario
        return MakePlaygroundDiagram(load_scenario(data=self.scenario_yaml), meshcat,
                                     self.params)


# ------------------------------------------------------------------------- one trial
def draw_trial(station, run_seed: int, trial: int,
               settings: ExplorationSettings) -> TrialSpec:
    """The trial's object, place, action and λ, from `trial_seed(run_seed, trial)` only:
    the object uniformly among the settings' `objects` (default: the station's whole
    pool), its place uniformly in the scenario's table_region, its yaw uniformly in
    `yaw_range_deg`, the action uniformly among `actions`, λ uniformly in the action's
    range of `action_lambda_ranges`, else in `lambda_range`."""
    seed = trial_seed(run_seed, trial)
    rng = np.random.default_rng(seed)
    names = settings.objects or station.object_names()
    name = names[int(rng.integers(len(names)))]
    xy, yaw = draw_place(station, rng, settings)
    actions = settings.actions
    action = actions[int(rng.integers(len(actions)))]
    low, high = settings.lambda_range_of(action)
    height = float(rng.uniform(low, high))
    return TrialSpec(trial, seed, name, xy, yaw, action, height)


def draw_place(station, rng: np.random.Generator, settings: ExplorationSettings
               ) -> tuple[tuple[float, float], float]:
    """Where an object is put for a trial: uniformly in the scenario's table_region, its
    yaw uniformly in the settings' `yaw_range_deg`.

    Args:
        station: the BaltazarStation (its scenario's table_region).
        rng: the trial's generator (two uniforms for the place, one for the yaw).
        settings: the exploration's settings.

    Returns:
        (xy in the table-top frame (m), yaw (degrees)).
    """
    region = station.scenario.table_region
    xy = np.asarray(region.center) + rng.uniform(-1, 1, 2) * np.asarray(region.half_extents)
    yaw = rng.uniform(*settings.yaw_range_deg)
    return tuple(float(v) for v in xy), float(yaw)


def ground_truth(station, name: str) -> dict:
    from systems.objects import object_extent
    obj = station.objects[name]
    return {"true_shape": obj.shape, "true_color": obj.color,
            "true_size_m": object_extent(obj.size)}


@dataclasses.dataclass
class TrialResult:
    """A trial's row of the raw trial table and how it ran.

    Attributes:
        row: the row (`trials.TRIAL_COLUMNS`); its "status" is "ok" or why not.
        phases: each primitive phase's start (simulated s).
        sim_time: simulated seconds until the trial ended.
        wall_time: wall-clock seconds it took.
        frames: perception frames processed.
        cpu_time: CPU seconds of this process during the trial.
    """

    row: dict
    phases: dict = dataclasses.field(default_factory=dict)   # phase -> start (sim s)
    sim_time: float = 0.0
    wall_time: float = 0.0
    frames: int = 0              # perception frames processed
    cpu_time: float = 0.0        # CPU time of this process during the trial


def run_trial(playground, spec: TrialSpec, timeout: float, place: typing.Callable = None,
              start_time: float = 0.0, on_step: typing.Callable = None) -> TrialResult:
    """Runs one trial on `playground` in a fresh context: what `baltazar explore` runs.

    A trial that cannot give a row has its reason as the row's status
    (`trials.failed_row`):

    - not_seen: no usable view of the object in the record window
    - object_fell: the object was not on the table when the action started (ground
      truth, as the experimenter would check, not the robot's perception)
    - timeout: the primitives were not done after `timeout` s of simulated time
    - nan_effects: an effect descriptor is undefined (too few samples in the window)
    - error: ...: an exception of the solver or the simulator

    Args:
        playground: the diagram (`systems.MakePlaygroundDiagram`), with or without a
            Meshcat.
        spec: what the trial does.
        timeout: simulated seconds after which the trial is a timeout.
        place: `place(playground, context, spec)` puts the objects; None:
            `station.place_alone_on_table` (spec.object at spec.xy, spec.yaw_deg).
        start_time: the context's clock at the start (recordings put several trials one
            after the other on one Meshcat timeline).
        on_step: called as `on_step(root_context, phase)` after every simulator step.

    Returns:
        The TrialResult: the row (features, effects, ground truth) and timings.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus
    from systems.primitives import ACT, ACTIONS, APPROACH

    station = playground.station
    truth = ground_truth(station, spec.object)
    start = time.perf_counter()
    cpu_start = time.process_time()
    phases = {}
    context = playground.CreateDefaultContext()
    context.SetTime(start_time)

    def fail(reason, t=0.0, frames=0):
        return TrialResult(failed_row(spec.trial, spec.seed, reason, spec.action,
                                      spec.height, truth), dict(phases), t,
                           time.perf_counter() - start, frames,
                           time.process_time() - cpu_start)

    try:
        if place is None:
            station.place_alone_on_table(context, spec.object, spec.xy, spec.yaw_deg)
        else:
            place(playground, context, spec)
        playground.GetInputPort("command").FixValue(
            context, [ACTIONS[spec.action], spec.height, float(spec.trial)])
        simulator = Simulator(playground, context)
        phase_port = playground.GetOutputPort("phase")
        done_port = playground.GetOutputPort("done")
        watch = {"stop": None}

        def monitor(root_context):
            phase = int(phase_port.Eval(root_context)[0])
            phases.setdefault(phase, root_context.get_time() - start_time)
            if on_step is not None:
                on_step(root_context, phase)
            if done_port.Eval(root_context)[0] > 0.5:
                watch["stop"] = "done"
            elif phase >= APPROACH and watch.get("checked") is None:
                watch["checked"] = True
                if playground.port_value(root_context, "feature_frames")[0] < 1:
                    watch["stop"] = "not_seen"
            if phase >= ACT and watch.get("on_table") is None:
                z = station.object_pose(root_context, spec.object).translation()[2]
                watch["on_table"] = z > station.X_WT().translation()[2] - TABLE_MARGIN
                if not watch["on_table"]:
                    watch["stop"] = "object_fell"
            if watch["stop"] is not None:
                return EventStatus.ReachedTermination(playground, watch["stop"])
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
        simulator.Initialize()
        simulator.AdvanceTo(start_time + timeout)
    except Exception as e:  # a solver / simulator failure is a result, not a crash
        message = " ".join(str(e).split())[:200]
        return fail(f"error: {type(e).__name__}: {message}",
                    context.get_time() - start_time)
    t = context.get_time() - start_time
    frames = int(playground.loop.perception.perception_state(
        playground.loop.perception.GetMyContextFromRoot(context)).frames)
    if watch["stop"] is None:
        return fail("timeout", t, frames)
    if watch["stop"] != "done":
        return fail(watch["stop"], t, frames)
    effects = playground.port_value(context, "effects")
    if not np.all(np.isfinite(effects)):
        return fail("nan_effects", t, frames)
    row = {"trial": spec.trial, "seed": spec.seed, "status": "ok", "action": spec.action,
           "height": spec.height}
    row.update(playground.feature_dict(context))
    row.update(zip(EFFECT_NAMES, effects.tolist()))
    row.update(truth)
    return TrialResult(row, dict(phases), t, time.perf_counter() - start, frames,
                       time.process_time() - cpu_start)


# ------------------------------------------------------------------------- workers
def explore_trial(item) -> dict:
    """One trial on this worker's diagram: item = (trial, run_seed, config). Returns a
    dict with the row and timings (picklable)."""
    trial, run_seed, config = item
    playground = worker_scene(config)
    spec = config.draw(playground.station, run_seed, trial)
    result = run_trial(playground, spec, config.settings.timeout)
    return {"row": result.row, "sim_time": result.sim_time, "wall_time": result.wall_time,
            "cpu_time": result.cpu_time, "frames": result.frames, "phases": result.phases}


# ------------------------------------------------------------------------- exploration
def make_config(scenario_path=None, params=None, **settings) -> ExplorationConfig:
    """The exploration configuration of a scenario file (default: the playground): its
    loop (`params`, default `load_playground_params`) and its exploration settings with
    the fields `settings` gives instead (ExplorationSettings'; e.g. actions=["grasp"])."""
    from systems.playground import load_playground_params
    from systems.scenario import DEFAULT_SCENARIO, load_scenario, scenario_to_yaml
    path = Path(scenario_path) if scenario_path else DEFAULT_SCENARIO
    chosen = dataclasses.replace(load_exploration_settings(path), **settings)
    chosen.check()
    return ExplorationConfig(scenario_to_yaml(load_scenario(path)), chosen, path.name,
                             params if params is not None else load_playground_params(path))


def _height_range(value, name: str) -> None:
    if not (len(value) == 2 and all(map(math.isfinite, value)) and value[0] < value[1]):
        raise BaltazarError(f"{name} must be two finite heights low < high (m), got {value}")


def run_provenance(kind: str, scenario_name: str, scenario_yaml: str, seed: int,
                   trials: int, settings: ExplorationSettings, params) -> dict:
    """The sidecar of a table of trials run on a scenario (exploration's, watching's): what
    a resumed run must share (`TrialTableWriter`) and the versions it ran with."""
    from importlib import metadata
    from baltazar_drake import __version__ as version

    def installed(package):
        try:
            return metadata.version(package)
        except metadata.PackageNotFoundError:
            return "unknown"

    digest = hashlib.sha256(trial_scenario(scenario_yaml).encode()).hexdigest()[:16]
    return {
        "kind": kind, "seed": int(seed), "trials": int(trials),
        "scenario": f"{scenario_name}@sha256:{digest}",
        "scenario_yaml": scenario_yaml,
        "lambda_range_m": list(settings.lambda_range),
        "action_lambda_ranges_m": {a: list(r)
                                   for a, r in settings.action_lambda_ranges.items()},
        "yaw_range_deg": list(settings.yaw_range_deg), "timeout_sec": settings.timeout,
        "objects": list(settings.objects) or "all", "actions": list(settings.actions),
        "params": json.loads(json.dumps(dataclasses.asdict(params), default=repr)),
        "versions": {"drake": installed("drake"),
                     "numpy": np.__version__, "baltazar_drake": version,
                     "python": sys.version.split()[0]},
        "columns": list(TRIAL_COLUMNS),
    }


def provenance(config: ExplorationConfig, seed: int, trials: int) -> dict:
    return run_provenance("baltazar-drake/exploration", config.scenario_name,
                          config.scenario_yaml, seed, trials, config.settings, config.params)


def explore(trials: int, seed: int, workers: int, out, resume: bool = False,
            meshcat=None, scheduler=None, scenario_path=None, record_html=None,
            progress: bool = True, config: ExplorationConfig = None,
            strategy: str = "random", discretizer=None, curiosity=None) -> dict:
    """`baltazar explore`: runs exploration trials in simulation and writes the raw table.

    Runs `trials` exploration trials (indices 0..trials-1) of run seed `seed` on `workers`
    local processes (or the Dask cluster at `scheduler`) and writes the raw trial table
    `out` (CSV) and its provenance sidecar `out`.json. The command

        baltazar explore --trials N --seed S --workers W --out RAW.csv [--resume]
            [--meshcat] [--scheduler ADDR] [--record HTML] [--scenario YAML]

    is

        explore(N, S, W, RAW.csv, resume=--resume, meshcat=True if --meshcat else None,
                scheduler=ADDR or None, scenario_path=YAML or None,
                record_html=HTML or None, progress=True)

    Args:
        trials: The number of trials, at least 1.
        seed: The run seed; each trial draws its object, place, action and λ from it and
            its index.
        workers: The local processes that run the trials (at least one is used).
        out: The raw trial table to write (CSV), appended as trials end.
        resume: Keep the finished trials of an interrupted `out` and run the others.
        meshcat: A pydrake Meshcat (or True: a new one) for live viewing; the trials then
            run in this process (one worker: one simulation to show). None: no viewing.
        scheduler: A Dask scheduler address to run the trials on; None: local processes.
        scenario_path: The scenario YAML; None: the playground's
            (models/scenarios/playground.yaml).
        record_html: Also replay the first trial of each action into a Meshcat recording
            saved as a self-contained HTML page (Meshcat.StaticHtml) at this path, with
            PNGs of the eyes' views and their segmentation beside it (on `meshcat` when
            given, so that no second server starts). None: no recording.
        progress: A progress bar on stderr.
        config: Advanced: an ExplorationConfig; None: `make_config(scenario_path)`.
        strategy: "random" (each trial drawn from its seed: `draw_trial`) or "active"
            (`active_exploration`: the object among several, the action and λ of largest
            expected information gain; the trials run in this process, one after the
            other).
        discretizer: "active": the Discretizer (or its JSON file) whose states the
            choices reason in.
        curiosity: "active": the CuriositySettings; None: the defaults.

    Returns:
        The summary printed by `--json` (`format_summary` gives its text), a dict: rows by
        status and by action, timings of the trials run now, the paths, seed, trials,
        how many were resumed and run, notes, and the recording with `record_html`.

    Raises:
        BaltazarError: `trials` < 1; `out` exists without `resume`, or was made with
            other settings than this run's; an unknown strategy; "active" without a
            discretizer, or with `scheduler` or `record_html`.
    """
    from baltazar_drake.affordances.curiosity import check_strategy
    if int(trials) < 1:
        raise BaltazarError(f"--trials must be >= 1, got {trials}")
    trials, seed = int(trials), int(seed)
    workers = max(1, int(workers or 1))
    check_strategy(strategy)
    notes = []
    if strategy == "active":
        if discretizer is None:
            raise BaltazarError("--strategy active in the playground needs --discretizer "
                                "D.json: the states its choices reason in (`baltazar "
                                "discretize --model` of an exploration)")
        if scheduler or record_html:
            raise BaltazarError(f"--{'scheduler' if scheduler else 'record'} is not for "
                                "--strategy active: its trials run one after the other here")
    config = config or make_config(scenario_path)
    if meshcat is True:
        from systems.station import StartMeshcat
        meshcat = StartMeshcat()
    if meshcat is not None and (workers > 1 or scheduler):
        notes.append("live Meshcat viewing runs the trials in this process: ran with one "
                     f"worker instead of {workers if not scheduler else 'the cluster'}")
        print(f"baltazar explore: {notes[-1]}", file=sys.stderr)
        workers, scheduler = 1, None
    out = Path(out)
    if strategy == "active":
        from baltazar_drake.experiments.active_exploration import explore_actively
        if workers > 1:
            notes.append("active exploration chooses each trial from the rows before it: "
                         f"ran its trials one after the other, not on {workers} workers")
        summary = explore_actively(config, trials, seed, out, discretizer, curiosity,
                                   resume, meshcat, progress)
        summary["notes"] = notes
        return summary
    summary = fill_trial_table(explore_trial, config, provenance(config, seed, trials), out,
                               resume, workers, scheduler, meshcat, progress, "explore")
    summary["notes"] = notes
    if record_html:
        summary["recording"] = record_trials(config, seed, trials, record_html, meshcat,
                                             table=out)
    return summary


def fill_trial_table(job, config, provenance: dict, out: Path, resume: bool, workers: int,
                     scheduler, meshcat, progress: bool, desc: str) -> dict:
    """Runs `job((trial, seed, config))` on the executor for every trial of the run
    (`provenance` gives its seed and number of trials) not already in `out`, appends each
    row as it finishes, and sorts the table at the end (a failure keeps the rows so far
    for --resume). Returns `summarize`'s counts and timings with the run's paths."""
    seed, trials = provenance["seed"], provenance["trials"]
    writer = TrialTableWriter(out, provenance, resume=resume)
    todo = pending(range(trials), writer.done)
    stats = []

    def on_result(index, result):
        writer.append(result["row"])
        stats.append(result)

    start = time.perf_counter()
    try:
        parallel_map(job, [(t, seed, config) for t in todo], workers=workers,
                     scheduler=scheduler, desc=f"{desc} ({workers if not scheduler else 'dask'})",
                     on_result=on_result, initializer=init_worker,
                     initargs=(config,) if meshcat is None else (config, meshcat),
                     progress=progress)
    except BaseException:
        writer.close(sort=False)       # the rows so far stay; --resume continues
        raise
    writer.close(sort=True)
    summary = summarize(out, stats, time.perf_counter() - start)
    summary.update(out=str(out), sidecar=str(sidecar_path(out)), seed=seed, trials=trials,
                   resumed=trials - len(todo), ran=len(todo),
                   workers=workers if not scheduler else "dask")
    return summary


def format_summary(summary: dict) -> str:
    """The human-readable text of `baltazar explore` (without --json)."""
    lines = [f"{summary['rows']} trials in {summary['out']} ({summary['ran']} run now, "
             f"{summary['resumed']} kept from before; workers: {summary['workers']})",
             f"  ok {summary['ok']}, failed {summary['failed']} "
             f"({100 * summary['failure_rate']:.1f}%)"
             + ("" if not summary["failed"] else ": " + ", ".join(
                 f"{k} {v}" for k, v in summary["status"].items() if k != "ok")),
             "  ok by action: " + ", ".join(f"{a} {n}" for a, n in
                                            summary["ok_by_action"].items())]
    if summary.get("ran"):
        lines.append(f"  {summary['wall_sec']:.0f} s wall ({summary['trials_per_minute']:.0f} "
                     f"trials/min), median {summary['median_trial_wall_sec']:.2f} s per "
                     f"trial, {summary['realtime_rate']:.2f}x realtime per worker")
    if summary.get("strategy") == "active" and summary.get("choice_cpu_ms_median"):
        lines.append(f"  active: perceiving a trial's objects {summary['perceive_ms_median']:.0f}"
                     f" ms, choosing {summary['choice_cpu_ms_median']:.1f} ms CPU (medians); "
                     f"relearning the structure {summary['relearn_sec']:.1f} s in all")
    lines += [f"  note: {n}" for n in summary.get("notes", [])]
    if summary.get("recording"):
        rec = summary["recording"]
        lines.append(f"  recording: {rec['html']} ({len(rec['segments'])} trials); camera "
                     f"views: {', '.join(rec['camera_views'])}")
    lines.append(f"  provenance: {summary['sidecar']}")
    return "\n".join(lines)


def summarize(out, stats, wall: float) -> dict:
    """Counts by status and action from the table; timings of the trials run now."""
    import csv
    with Path(out).open(newline="") as f:
        rows = list(csv.DictReader(f))
    status = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    ok = status.get("ok", 0)
    by_action = {a: sum(1 for r in rows if r["action"] == a and r["status"] == "ok")
                 for a in ACTION_NAMES}
    acted = [s.get("action", s["row"]["action"]) for s in stats]    # watched: unseen in rows
    result = {"rows": len(rows), "ok": ok, "failed": len(rows) - ok,
              "failure_rate": (len(rows) - ok) / len(rows) if rows else 0.0,
              "status": status, "ok_by_action": by_action, "wall_sec": wall}
    if stats:
        sim = sum(s["sim_time"] for s in stats)
        work = sum(s["wall_time"] for s in stats)
        cpu = sum(s.get("cpu_time", 0.0) for s in stats)
        result.update(
            sim_sec=sim, trial_wall_sec=work, realtime_rate=sim / work if work else None,
            # CPU seconds of the trials: independent of other load on the machine;
            # cpu_share < 1 says the trials waited for a core (other processes).
            trial_cpu_sec=cpu, cpu_share=cpu / work if work else None,
            median_trial_wall_sec=statistics.median(s["wall_time"] for s in stats),
            median_trial_wall_sec_by_action={
                a: statistics.median(v) for a in ACTION_NAMES
                if (v := [s["wall_time"] for s, b in zip(stats, acted) if b == a])},
            trials_per_minute=60 * len(stats) / wall if wall > 0 else None)
    return result


# ------------------------------------------------------------------------- recordings
def recorded_trials(run_seed: int, trials: int, station, config: ExplorationConfig,
                    per_action: int = 1) -> list:
    """The first `per_action` trial(s) of each action among 0..trials-1 (their specs)."""
    chosen, count = [], {a: 0 for a in ACTION_NAMES}
    for trial in range(trials):
        spec = config.draw(station, run_seed, trial)
        if count[spec.action] < per_action:
            count[spec.action] += 1
            chosen.append(spec)
        if all(c >= per_action for c in count.values()):
            break
    return chosen


def record_trials(config: ExplorationConfig, run_seed: int, trials: int, html_path,
                  meshcat=None, per_action: int = 1, table=None) -> dict:
    """Replays the first trial of each action (of this run seed) on a diagram with a
    Meshcat, one after the other on the recording's timeline, and saves the Meshcat
    recording as a self-contained HTML page (`Meshcat.StaticHtml`, it plays in any
    browser without a server). Beside it, `<html stem>-<trial>-<action>.png`: the two
    eyes' views at the feature window, in the act and at the end, with the
    perception's segmentation overlaid (`save_camera_views`).

    The replays are the same trials as in the table (same seed, same diagram
    structure, each from t = 0; the Meshcat only publishes), so their rows are the
    table's rows: they are compared when `table` (its path) is given. Says on stderr which
    trials it simulates again and where the recording goes."""
    from systems.station import StartMeshcat
    meshcat = meshcat if meshcat is not None else StartMeshcat()
    playground = config.build(meshcat)
    specs = recorded_trials(run_seed, trials, playground.station, config, per_action)
    print("baltazar explore: simulating trials " + ", ".join(
        f"{s.trial} ({s.action})" for s in specs) + f" again to record them in {html_path}",
        file=sys.stderr, flush=True)
    html_path = Path(html_path)
    rows, figures = [], []

    def run(spec):
        grabber = CameraGrabber(playground)
        result = run_trial(playground, spec, config.settings.timeout, on_step=grabber)
        rows.append(result.row)
        png = html_path.with_name(f"{html_path.stem}-{spec.trial}-{spec.action}.png")
        save_camera_views(playground.params.perception, grabber.frames, spec, png)
        figures.append(str(png))
        return ({"trial": spec.trial, "action": spec.action, "object": spec.object,
                 "height": spec.height, "status": result.row["status"]}, result.sim_time)

    segments = record_runs(meshcat, playground.station.scenario.visualization.publish_period,
                           html_path, specs, run)
    summary = {"html": str(html_path), "segments": segments, "camera_views": figures}
    if table is not None:
        summary["matches_table"] = _compare_rows(rows, table)
    return summary


def _compare_rows(rows, table) -> dict:
    """Largest difference between replayed rows and the same trials of a table."""
    import csv
    with Path(table).open(newline="") as f:
        by_trial = {int(r["trial"]): r for r in csv.DictReader(f)}
    worst, same_status = 0.0, True
    for row in rows:
        other = by_trial.get(int(row["trial"]))
        if other is None:
            continue
        same_status &= other["status"] == row["status"]
        for column in DESCRIPTOR_NAMES + EFFECT_NAMES:
            a, b = row[column], float(other[column]) if other[column] else math.nan
            if math.isfinite(a) and math.isfinite(b):
                worst = max(worst, abs(a - b) / max(1.0, abs(b)))
    return {"same_status": bool(same_status), "max_relative_difference": worst}


class CameraGrabber:
    """An `on_step` hook keeping both eyes' images (and the objects perceived) at three
    moments of a trial: the feature window (Init settle), 0.4 s into the Act, and the
    start of Observe."""

    MOMENTS = (("features", "record", 0.15), ("act", "act", 0.4), ("observe", "observe", 0.0))

    def __init__(self, playground):
        self.playground = playground
        self.frames = {}
        self._start = {}

    def __call__(self, context, phase):
        from systems.primitives import ACT, OBSERVE
        t = context.get_time()
        marks = {"act": phase == ACT, "observe": phase == OBSERVE,
                 "record": self.playground.port_value(context, "record_features")[0] > 0.5}
        for name, mark, delay in self.MOMENTS:
            if name in self.frames or not marks[mark]:
                continue
            start = self._start.setdefault(name, t)
            if t >= start + delay - 1e-9:
                self.frames[name] = {
                    "t": t,
                    "images": {eye: np.array(self.playground.GetOutputPort(f"{eye}.rgb")
                                             .Eval(context).data[..., :3])
                               for eye in ("left_eye", "right_eye")},
                    "objects": self.playground.port_value(context, "objects")}


def save_camera_views(perception, frames: dict, spec: TrialSpec, path):
    """A figure of the eyes' views with the segmentation of `perception.segmentation`
    (`perception`: the PerceptionParams the trial ran with) overlaid: each blob's contour,
    centroid and bounding box, and a label with its shape descriptors and size (or that it
    is Baltazar's hand), placed by `_place_labels` inside the panel, off the blobs and
    the other labels. Returns the (saved) figure."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from baltazar_drake.perception.descriptors import blob_descriptors
    from baltazar_drake.perception.segmentation import segment
    names = [n for n, _, _ in CameraGrabber.MOMENTS if n in frames]
    fig = Figure(figsize=(9, 2.9 * max(1, len(names))), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)                # measured and saved with Agg
    axes = np.atleast_2d(fig.subplots(max(1, len(names)), 2, squeeze=False))
    labels = []
    for row, name in enumerate(names):
        frame = frames[name]
        for col, eye in enumerate(("left_eye", "right_eye")):
            ax = axes[row, col]
            image = frame["images"][eye]
            ax.imshow(image)
            blobs = segment(image, perception.segmentation, perception.coarse)
            for blob in blobs:
                contour = blob.contour
                ax.plot(contour[:, 0], contour[:, 1], ".", color="red", markersize=1.2)
                r0, c0, r1, c1 = blob.bbox
                ax.add_patch(matplotlib.patches.Rectangle(
                    (c0 - 0.5, r0 - 0.5), c1 - c0, r1 - r0, fill=False, color="cyan",
                    linewidth=0.8))
                ax.plot(*blob.centroid, "+", color="white", markersize=8)
                if perception.hand is not None and perception.hand.marks(blob):
                    label, colour = "Baltazar's hand", "violet"
                else:
                    d = blob_descriptors(blob)
                    label, colour = (f"round {d['roundness']:.2f} · compact "
                                     f"{d['compactness']:.2f} · {d['size']:.0f} px"), "yellow"
                labels.append((ax, blob.bbox, ax.text(
                    c0, r0, label, color=colour, fontsize=7, ha="left", va="bottom",
                    in_layout=False,
                    bbox=dict(boxstyle="square,pad=0.2", fc=(0, 0, 0, 0.5), ec="none"))))
            ax.set_title(f"{eye} at {name} (t = {frame['t']:.2f} s): {len(blobs)} blob(s)",
                         fontsize=8)
            ax.set_axis_off()
    fig.suptitle(f"trial {spec.trial}: {spec.action}(λ = {spec.height:.3f} m) on "
                 f"{spec.object}", fontsize=10)
    fig.draw_without_rendering()        # the layout, which the labels are placed in
    fig.set_layout_engine("none")
    _place_labels(labels, fig.canvas.get_renderer())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return fig


def _place_labels(labels, renderer, gap: float = 2.0) -> None:
    """Moves each (axes, blob bbox (row0, col0, row1, col1), text) label, in order, to the
    first place inside its panel that covers no blob and no label placed before it: just
    above its blob, just below, else the nearest free height of the panel, at the blob's
    left edge pulled inside the panel. Measured in the figure's pixels (the text with its
    background box); `gap` is in pixels."""
    from matplotlib.transforms import Bbox
    blobs = [Bbox(ax.transData.transform([(c0 - 0.5, r1 - 0.5), (c1 - 0.5, r0 - 0.5)]))
             for ax, (r0, c0, r1, c1), _ in labels]
    taken = list(blobs)
    for (ax, _, text), blob in zip(labels, blobs):
        panel = ax.get_window_extent(renderer)
        text.update_bbox_position_size(renderer)
        box = text.get_bbox_patch().get_window_extent(renderer)
        w, h = box.width, box.height
        x = min(max(blob.x0, panel.x0), panel.x1 - w)
        heights = np.arange(panel.y0, panel.y1 - h + 1e-9, h / 4)
        preferred = [blob.y1 + gap, blob.y0 - gap - h]
        candidates = [y for y in preferred if panel.y0 <= y <= panel.y1 - h] + sorted(
            heights, key=lambda y: abs(y - preferred[0])) or preferred
        y = next((y for y in candidates
                  if not any(Bbox.from_bounds(x, y, w, h).overlaps(b) for b in taken)),
                 candidates[0])
        taken.append(Bbox.from_bounds(x, y, w, h))
        anchor = text.get_transform().transform(text.get_position())
        text.set_position(ax.transData.inverted().transform(
            anchor + (x - box.x0, y - box.y0)))
