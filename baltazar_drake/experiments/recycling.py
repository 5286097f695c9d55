"""The recycling game played in the simulation (§5.5.3, Fig. 5.13, Fig. 5.15): Baltazar
carries out a task policy (e.g. the one BIRL learned) with its own eyes and hand, from
each start state, on the game diagram of `systems.recycling`.

A game stages the start state's objects in their slots, runs the loop until the
PolicySystem is done, stalled or out of steps, and lets the referee (`systems.referee`:
ground truth, not Baltazar's perception) say where each object ended: the game is
cleared when every object is where it belongs. Where the outcome departs from the task
model (which changes only the acted slot and reads each outcome from the affordances),
the step is listed in the game's "departures" (`annotate`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
import typing
from pathlib import Path

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.jsonfile import read_json
from baltazar_drake.executor import parallel_map
from baltazar_drake.experiments.exploration import load_exploration_settings
from baltazar_drake.experiments.workers import init_worker, record_runs, worker_scene
from baltazar_drake.imitation.taskspec import EMPTY, INVALID, SLOT_SEPARATOR
from baltazar_drake.trials import trial_seed

DEFAULT_TIMEOUT = 60.0     # s of simulated time per game
LINGER_SEC = 2.0           # s simulated after the policy stops
SAMPLE_SEC = 0.05          # s between the referee's looks
SURPRISE = 0.05            # a transition the model gives less than this is a departure
AGENT = "agent"            # the place of a ball the external agent carries
RECORDED_STARTS = ("box|small_ball", "big_ball|small_ball")   # Fig. 5.15, and a touch


# ------------------------------------------------------------------------- policies
def optimal_policy(mdp, spec) -> dict[str, str]:
    """The task MDP's optimal policy for the goal of clearing the table: reward 1 in the
    cleared state, 0 elsewhere (value iteration; ties go to the first action)."""
    from baltazar_drake.imitation.mdp import value_iteration
    reward = np.zeros(mdp.n_states)
    reward[mdp.state_index(spec.cleared_state)] = 1.0
    return mdp.named_policy(value_iteration(mdp, reward).policy)


def load_policy(path, spec) -> dict[str, str]:
    """A policy file: the JSON `baltazar imitate --json` prints (its "policy") or a plain
    {state: action} mapping, checked against the task."""
    from baltazar_drake.imitation.policy_execution import check_policy
    path = Path(path)
    data = read_json(path, "policy")
    if isinstance(data, dict) and "policy" in data and not isinstance(data["policy"], dict):
        raise BaltazarError(f"{path}: \"policy\" must map task states to actions, not "
                            f"{type(data['policy']).__name__}")
    return check_policy(data, spec, str(path))


def start_states(spec) -> list[str]:
    """Every state with at least one object (the 15 of Table 5.4), in the spec's order."""
    return [s for s in spec.states if s not in (spec.cleared_state, INVALID)]


# ------------------------------------------------------------------------- config
@dataclasses.dataclass
class RecyclingConfig:
    """Everything a worker needs to build its game diagram (picklable)."""

    scenario_yaml: str
    spec_source: str                   # a packaged spec name or a YAML path
    policy: dict
    discretizer: dict                  # JSON
    kinds: dict                        # kind -> object names
    heights: tuple = ()                # ((action or (action, kind), λ), ...)
    params: typing.Any = None          # systems.recycling.RecyclingParams
    timeout: float = DEFAULT_TIMEOUT
    linger_sec: float = LINGER_SEC
    digest: str = ""

    def key(self) -> str:
        """Identifies the diagram a worker must hold for this configuration."""
        if self.digest:
            return self.digest
        from pydrake.common.yaml import yaml_dump_typed
        text = (self.scenario_yaml + self.spec_source + yaml_dump_typed(self.params)
                + json.dumps([self.policy, self.discretizer, self.kinds], sort_keys=True,
                             default=str) + repr(self.heights))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def spec(self):
        from baltazar_drake.imitation.taskspec import load_task_spec
        return load_task_spec(self.spec_source)

    def build(self, meshcat=None):
        """The game diagram this configuration plays on."""
        from systems.recycling import MakeRecyclingDiagram
        from systems.scenario import load_scenario
        return MakeRecyclingDiagram(load_scenario(data=self.scenario_yaml), self.policy,
                                    self.spec(), self.discretizer, self.kinds, meshcat,
                                    self.params, dict(self.heights))


def make_config(policy, discretizer=None, model=None, spec="recycling", scenario_path=None,
                params=None, timeout: float = DEFAULT_TIMEOUT,
                linger_sec: float = LINGER_SEC, heights=None) -> RecyclingConfig:
    """The game's configuration: `policy` (state -> action, or a BIRL result's JSON);
    `discretizer` (a Discretizer or its JSON; default: the model's); `model` (an
    AffordanceModel, optional): the λ per action and kind it prefers
    (`heights_from_model`), unless `heights` ((action, kind) -> λ, e.g. from the controller
    optimisation of Fig. 5.8b) says them; else PolicySystem's defaults."""
    from baltazar_drake.experiments.recycling_demos import kind_objects
    from baltazar_drake.imitation.taskspec import load_task_spec
    from baltazar_drake.affordances.discretize import as_discretizer
    from baltazar_drake.imitation.policy_execution import check_policy, heights_from_model
    from systems.recycling import load_recycling_params
    from systems.scenario import (RECYCLING_SCENARIO, expand_objects, load_scenario,
                                  scenario_to_yaml)
    task = load_task_spec(spec)
    policy = check_policy(policy, task, "the policy")
    if discretizer is None and model is not None:
        discretizer = model.discretizer
    if discretizer is None:
        raise BaltazarError("the game needs the discretizer Baltazar names object kinds "
                            "with: pass one, or a model that carries it")
    discretizer = as_discretizer(discretizer)
    if not timeout > 0 or not linger_sec >= 0:
        raise BaltazarError(f"timeout must be > 0 and linger_sec >= 0 s, got {timeout}, "
                            f"{linger_sec}")
    path = Path(scenario_path) if scenario_path else RECYCLING_SCENARIO
    scenario = load_scenario(path)
    kinds = kind_objects(task, {o.name: o for o in expand_objects(scenario)})
    short = {k: len(v) for k, v in kinds.items() if len(v) < len(task.slots)}
    if short:
        raise BaltazarError(f"the scenario needs {len(task.slots)} objects of each kind to "
                            f"stage any state; it has {short}")
    if heights is not None:
        heights = dict(heights)
    elif model is not None and discretizer.group("Height") is not None:
        heights = heights_from_model(model, task, discretizer)
    else:
        heights = {}
    config = RecyclingConfig(scenario_to_yaml(scenario), str(spec), policy,
                             discretizer.to_json(),
                             kinds, tuple(sorted(heights.items(), key=repr)),
                             params if params is not None else load_recycling_params(path),
                             float(timeout), float(linger_sec))
    return dataclasses.replace(config, digest=config.key())


# ------------------------------------------------------------------------- one game
def start_contents(spec, start: str) -> list[str]:
    """The kind in each slot (or EMPTY) of start state `start`, which must be one."""
    contents = start.split(SLOT_SEPARATOR)
    if start not in start_states(spec) or len(contents) != len(spec.slots):
        raise BaltazarError(f"{start!r} is not a start state of task {spec.name!r}: give "
                            f"the content of each slot {list(spec.slots)} ({EMPTY} or one "
                            f"of {list(spec.objects)}) joined by {SLOT_SEPARATOR!r}, at "
                            "least one object")
    return contents


def stage(spec, kinds: typing.Mapping, start: str, rng: np.random.Generator,
          yaw_ranges: typing.Mapping) -> dict:
    """The placements of start state `start`: object name -> (slot, yaw_deg), the yaw
    uniform in the slot's range of `yaw_ranges` (slot -> (low, high), degrees)."""
    used, placements = {}, {}
    for slot, kind in zip(spec.slots, start_contents(spec, start)):
        if kind == EMPTY:
            continue
        k = used.get(kind, 0)
        used[kind] = k + 1
        placements[kinds[kind][k]] = (slot, float(rng.uniform(*yaw_ranges[slot])))
    return placements


def belongs(kind: str, places: typing.Sequence[str]) -> bool:
    """Whether an object of `kind` that went through `places` (its last is where it ends)
    is where the recycling game wants it."""
    from systems.referee import BIN, FLOOR, LOST
    final = places[-1]
    if kind == "box":
        return final == BIN
    if kind == "small_ball":
        return FLOOR in places and BIN not in places and final in (FLOOR, LOST)
    if kind == "big_ball":
        return AGENT in places and final in (FLOOR, LOST)
    raise BaltazarError(f"the recycling referee knows no object kind {kind!r}")


def play_game(game, start: str, seed: int = 0, timeout: float = DEFAULT_TIMEOUT,
              linger_sec: float = LINGER_SEC) -> dict:
    """One game from `start` on `game` (a RecyclingGame) in a fresh context: the objects
    staged at yaws turned to each slot (`facing_yaw_range`: a box shows the eyes the faces
    it showed them in exploration, where Baltazar learned its shape categories), the loop
    run until the policy stops, then `linger_sec` more (a tapped ball lands, the agent
    puts its ball down), `timeout` s at most; the referee samples every object's place
    every `SAMPLE_SEC`. Returns cleared, the status, the trace of (perceived state, true
    state, action, next perceived state) per decision, each object's places, the steps,
    the wall and the simulated time."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus
    from systems.external_agent import CARRYING, WAITING
    from systems.policy_block import ACTING, MAX_STEPS, OBSERVING
    from systems.referee import Referee
    wall = time.perf_counter()
    spec = game.spec
    referee = Referee(game.station, spec, game.kinds, game.params.radius)
    region = game.station.scenario.table_region.center
    explored = load_exploration_settings().yaw_range_deg
    yaws = {s: game.facing_yaw_range(s, explored, region) for s in spec.slots}
    placements = stage(spec, game.kinds, start, np.random.default_rng(seed), yaws)
    kind_of = {n: k for k, names in game.kinds.items() for n in names}
    body = {n: int(game.station.objects[n].body_index) for n in placements}
    context = game.CreateDefaultContext()
    game.set_up(context, placements)
    policy_context = game.policy.GetMyContextFromRoot(context)
    places = {n: [] for n in placements}
    true_states = []
    watch = {"next": 0.0, "end": None, "stop": False}

    def look(root):
        t = root.get_time()
        agent_ball = int(game.port_value(root, "agent.ball")[0])
        carrying = int(game.port_value(root, "agent.mode")[0]) == CARRYING
        for name in placements:
            where = AGENT if carrying and agent_ball == body[name] else \
                referee.object_place(root, name)
            if not places[name] or places[name][-1] != where:
                places[name].append(where)
        decisions = game.policy.policy_state(policy_context).history
        while len(true_states) < len(decisions):
            true_states.append(referee.true_state(root, placements))
        status = game.policy.policy_state(policy_context).status
        if watch["end"] is None and status not in (OBSERVING, ACTING):
            watch["end"] = t + linger_sec
        agent_idle = int(game.port_value(root, "agent.mode")[0]) == WAITING
        watch["stop"] = watch["end"] is not None and t >= watch["end"] and agent_idle

    def monitor(root):
        if root.get_time() >= watch["next"] - 1e-9:
            watch["next"] = root.get_time() + SAMPLE_SEC
            look(root)
            if watch["stop"]:
                return EventStatus.ReachedTermination(game, "game over")
        return EventStatus.Succeeded()

    result = {"start": start, "seed": int(seed),
              "objects": {n: {"kind": kind_of[n], "slot": s} for n, (s, _) in
                          placements.items()}}
    error = None
    try:
        simulator = Simulator(game, context)
        simulator.set_monitor(monitor)
        simulator.Initialize()
        simulator.AdvanceTo(timeout)
        look(context)
    except Exception as e:  # a solver / simulator failure is a result, not a crash
        error = f"error: {type(e).__name__}: {' '.join(str(e).split())[:200]}"
    state = game.policy.policy_state(policy_context)
    for name, info in result["objects"].items():
        info["places"] = places[name] or [referee.object_place(context, name)]
        info["belongs"] = belongs(info["kind"], info["places"])
    trace = []
    history = state.history
    for k, (t, seen, action) in enumerate(history):
        step = {"t": round(float(t), 3), "state": seen,
                "true_state": true_states[k] if k < len(true_states) else None,
                "action": action}
        if action is not None:     # the next settled state (none: never carried out)
            step["next_state"] = history[k + 1][1] if k + 1 < len(history) else \
                (state.task_state if state.status == MAX_STEPS else None)
        trace.append(step)
    status = error or (state.status if state.status not in (OBSERVING, ACTING) else
                       "timeout")
    if status == "done" and state.task_state == INVALID:
        status = INVALID
    result.update(
        cleared=bool(error is None and all(o["belongs"] for o in result["objects"].values())),
        status=status, end_state=state.task_state, steps=int(state.steps), trace=trace,
        agent_removed=int(game.port_value(context, "agent.removed")[0]),
        sim_time=float(context.get_time()), wall_time=time.perf_counter() - wall)
    return result


def annotate(result: dict, mdp, spec) -> dict:
    """Adds the task model's view of each step of a game: its probability of the observed
    transition, whether the slot not acted on changed, and the game's list of departures
    (a step whose other slot changed, or whose transition the model gives below
    `SURPRISE`). In the scene a ball tapped from the right slot can brush a big ball out
    of the left one, and a touch always gets the agent to take the big ball, whatever
    Contact state it gave; the model knows neither."""
    departures = []
    for step in result["trace"]:
        after = step.get("next_state")
        if step["action"] is None or after is None:
            continue
        _, slot = spec.actions[step["action"]]
        k = spec.slots.index(slot)
        before = step["state"].split(SLOT_SEPARATOR)
        changed = after != INVALID and any(
            a != b for j, (a, b) in enumerate(zip(before, after.split(SLOT_SEPARATOR)))
            if j != k)
        step["other_slot_changed"] = bool(changed)
        p = None
        if mdp is not None:
            p = float(mdp.transitions[mdp.state_index(step["state"]),
                                      mdp.action_index(step["action"]),
                                      mdp.state_index(after)])
            step["model_probability"] = p
        if changed or (p is not None and p < SURPRISE):
            departures.append({"state": step["state"], "action": step["action"],
                               "next_state": after, "model_probability": p,
                               "other_slot_changed": bool(changed)})
    result["departures"] = departures
    return result


def game_job(item) -> dict:
    """Executor job: item = (start, seed, config)."""
    start, seed, config = item
    return play_game(worker_scene(config), start, seed, config.timeout, config.linger_sec)


# ------------------------------------------------------------------------- all games
def play_recycling(policy, discretizer=None, model=None, seed: int = 0, workers: int = 1,
                   scheduler=None, starts=None, mdp=None, record_html=None, meshcat=None,
                   progress: bool = True, config: RecyclingConfig = None,
                   heights=None) -> dict:
    """`baltazar play`: the game from every start state (default: the 15 with an object),
    the game from the k-th of `start_states` with seed `trial_seed(seed, k)`. `model` (an
    AffordanceModel) gives the λ per action and kind and, unless `mdp` is given, the task
    MDP the departures are measured against (its actions at the game's λ,
    `height_parameters`); `heights` ((action, kind) -> λ) overrides the model's λ.
    `meshcat`: a pydrake Meshcat (or True: a new one) to watch live, the games then run in
    this process; `record_html`: also replay RECORDED_STARTS (or the first start) into a
    Meshcat StaticHtml page, on `meshcat` when given. Returns the per-game results and
    `recycling_cleared` (how many were cleared)."""
    config = config or make_config(policy, discretizer, model, heights=heights)
    spec = config.spec()
    starts = list(starts) if starts is not None else start_states(spec)
    for start in starts:
        start_contents(spec, start)                                   # checks the name
    if mdp is None and model is not None:
        from baltazar_drake.imitation.taskspec import build_task_mdp
        from baltazar_drake.imitation.policy_execution import height_parameters
        mdp = build_task_mdp(spec, model.network,
                             height_parameters(spec, dict(config.heights), config.discretizer))
    workers = max(1, int(workers or 1))
    notes = []
    if meshcat is True:
        from systems.station import StartMeshcat
        meshcat = StartMeshcat()
    if meshcat is not None and (workers > 1 or scheduler):
        notes.append("live Meshcat viewing runs the games in this process: one worker")
        workers, scheduler = 1, None
    index = {s: k for k, s in enumerate(start_states(spec))}
    items = [(s, trial_seed(seed, index[s]), config) for s in starts]
    start = time.perf_counter()
    games = parallel_map(game_job, items, workers=workers, scheduler=scheduler,
                         desc=f"recycling games ({workers if not scheduler else 'dask'})",
                         initializer=init_worker,
                         initargs=(config,) if meshcat is None else (config, meshcat),
                         progress=progress)
    wall = time.perf_counter() - start
    games = [annotate(g, mdp, spec) for g in games]
    summary = {
        "recycling_cleared": sum(g["cleared"] for g in games), "games": games,
        "n": len(games), "seed": int(seed), "workers": workers if not scheduler else "dask",
        "wall_time_sec": wall,
        "sim_time_sec": sum(g["sim_time"] for g in games),
        "departures": sum(len(g["departures"]) for g in games),
        "heights": {("/".join(k) if isinstance(k, tuple) else k): v
                    for k, v in config.heights}, "notes": notes}
    if record_html:
        chosen = [(s, game_seed) for s, game_seed, _ in items
                  if s in RECORDED_STARTS] or [items[0][:2]]
        summary["recording"] = record_games(config, chosen, record_html, meshcat)
    return summary


def record_games(config: RecyclingConfig, games: typing.Sequence[tuple], html_path,
                 meshcat=None) -> dict:
    """Replays games (start, seed) one after the other on a diagram with a Meshcat and saves
    the recording as a self-contained HTML page (`Meshcat.StaticHtml`). Each game runs from
    t = 0 as in the table (the same results); its frames go `offset` later on the
    recording's timeline. Says on stderr which games it plays again and where the recording
    goes."""
    from systems.station import StartMeshcat
    print("baltazar play: playing the games from " + ", ".join(start for start, _ in games)
          + f" again to record them in {html_path}", file=sys.stderr, flush=True)
    meshcat = meshcat if meshcat is not None else StartMeshcat()
    game = config.build(meshcat)

    def run(item):
        start, seed = item
        result = play_game(game, start, seed, config.timeout, config.linger_sec)
        return ({"start": start, "seed": seed, "cleared": result["cleared"],
                 "status": result["status"]}, result["sim_time"])

    segments = record_runs(meshcat, game.station.scenario.visualization.publish_period,
                           html_path, games, run)
    return {"html": str(html_path), "segments": segments}
