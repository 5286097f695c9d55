"""Watching a demonstrator (§5.3.3, §5.5.2, §5.5.3): action recognition from the effects
Baltazar sees, and the interaction games of Fig. 5.12 played in the simulation.

Both run on the demonstration scene of `systems.demonstrator`
(models/scenarios/demonstration.yaml): the demonstrator acts across the table while
Baltazar watches through its own eyes. The effects are measured over the demonstrator's
window with contact unobserved (Baltazar cannot feel someone else's touch), and the
AffordanceNetwork block recognises the action from them and the object's features.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
import typing
from pathlib import Path

import numpy as np

from baltazar_drake.affordances.variables import ACTION_NAMES
from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map
from baltazar_drake.experiments.exploration import TrialSpec, load_exploration_settings
from baltazar_drake.experiments.workers import init_worker, worker_scene
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.effects import EFFECT_NAMES
from baltazar_drake.trials import trial_seed

DEFAULT_TIMEOUT = 20.0                 # s of simulated time per demonstration
# Where demonstrations are placed (table-top frame): x, y centre, half extents, yaw. The
# left part of the exploration region: the demonstrator's hand never meets Baltazar's
# resting hand (on the table's right), and its tap swipes away from it.
DEMO_REGION = {"center": (-0.13, -0.10), "half_extents": (0.05, 0.04), "yaw_deg": 45.0}
# A game's goal: the two effects the chapter names for its demonstrations ("high velocity
# and medium hand-object distance"); not the hand's own velocity (a goal about the object).
GOAL_EFFECTS = ("ObjVel", "ObjHandVel")
# λ (m) of Baltazar's own action in a Fig. 5.12 game when the network prefers no height for it.
GAME_HEIGHTS = {"grasp": 0.03, "tap": 0.01, "touch": 0.04}
GAME_SLOTS = {1: ("middle",), 2: ("right", "left"), 3: ("right", "middle", "left")}
MIDDLE_SLOT = (-0.13, -0.155)


# ------------------------------------------------------------------------- config
@dataclasses.dataclass
class DemonstrationConfig:
    """Everything a worker needs to build its diagram (picklable)."""

    scenario_yaml: str
    model: typing.Any                      # AffordanceModel; None: watch only
    discretizer: typing.Any = None         # its JSON dict, when the model has none
    params: typing.Any = None              # systems.demonstrator.DemonstrationParams
    lambda_range: tuple = ()               # m (make_config: the exploration's range)
    timeout: float = DEFAULT_TIMEOUT
    objects: tuple = ()                    # object names to draw from; () = all
    digest: str = ""                       # of the above (make_config fills it)

    def key(self) -> str:
        """Identifies the diagram a worker must hold for this configuration."""
        if self.digest:
            return self.digest
        import json
        from pydrake.common.yaml import yaml_dump_typed
        model = None if self.model is None else self.model.to_json()
        text = (self.scenario_yaml + yaml_dump_typed(self.params)
                + json.dumps(model, sort_keys=True, default=str)
                + json.dumps(self.discretizer, sort_keys=True, default=str))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def build(self, meshcat=None):
        """The demonstration scene this configuration runs on."""
        from systems.demonstrator import MakeDemonstrationDiagram
        from systems.scenario import load_scenario
        return MakeDemonstrationDiagram(load_scenario(data=self.scenario_yaml), self.model,
                                        self.discretizer, meshcat, self.params)


def make_config(model, discretizer=None, scenario_path=None, params=None,
                lambda_range=None, timeout: float = DEFAULT_TIMEOUT,
                objects=()) -> DemonstrationConfig:
    from systems.demonstrator import load_demonstration_params
    from systems.scenario import DEMONSTRATION_SCENARIO, load_scenario, scenario_to_yaml
    from baltazar_drake.affordances.discretize import Discretizer
    from baltazar_drake.affordances.model import AffordanceModel
    if model is not None and not isinstance(model, AffordanceModel):
        raise BaltazarError(f"the affordance model must be an AffordanceModel (learn() or "
                            f"AffordanceModel.load()), not {type(model).__name__}")
    if isinstance(discretizer, Discretizer):
        discretizer = discretizer.to_json()
    if model is not None and discretizer is None and model.discretizer is None:
        raise BaltazarError("the model carries no discretizer: pass the discretizer its "
                            "discrete table was made with")
    path = Path(scenario_path) if scenario_path else DEMONSTRATION_SCENARIO
    if lambda_range is None:
        lambda_range = load_exploration_settings().lambda_range
    low, high = (float(v) for v in lambda_range)
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise BaltazarError(f"lambda_range must be two heights low <= high, got {lambda_range}")
    if not timeout > 0:
        raise BaltazarError(f"timeout must be > 0 s, got {timeout}")
    config = DemonstrationConfig(scenario_to_yaml(load_scenario(path)), model, discretizer,
                                 params if params is not None
                                 else load_demonstration_params(path),
                                 (low, high), float(timeout), tuple(objects))
    return dataclasses.replace(config, digest=config.key())


# ------------------------------------------------------------------------- one demonstration
def draw_demonstration(names: typing.Sequence[str], run_seed: int, index: int,
                       action: str, lambda_range) -> TrialSpec:
    """The demonstration's object (one of `names`), place and λ, from
    `trial_seed(run_seed, index)` only."""
    seed = trial_seed(run_seed, index)
    rng = np.random.default_rng(seed)
    names = list(names)
    name = names[int(rng.integers(len(names)))]
    centre, half = np.asarray(DEMO_REGION["center"]), np.asarray(DEMO_REGION["half_extents"])
    xy = centre + rng.uniform(-1, 1, 2) * half
    yaw = float(rng.uniform(-1, 1) * DEMO_REGION["yaw_deg"])
    height = float(rng.uniform(*lambda_range))
    return TrialSpec(index, seed, name, tuple(float(v) for v in xy), yaw, action, height)


def _simulate_until(diagram, context, done_port: str, timeout: float):
    """Advances a simulator on `context` until the output `done_port` is 1 (returns
    True) or `timeout` s more of simulated time (False)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus
    simulator = Simulator(diagram, context)
    port = diagram.GetOutputPort(done_port)
    flag = {"done": False}

    def monitor(root_context):
        if port.Eval(root_context)[0] > 0.5:
            flag["done"] = True
            return EventStatus.ReachedTermination(diagram, "done")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(context.get_time() + timeout)
    return flag["done"], simulator


def watch_demonstration(diagram, context, name: str, action: str, height: float,
                        timeout: float = DEFAULT_TIMEOUT, sequence: float = 1.0) -> dict:
    """The demonstrator does `action`(height) on object `name` (already on the table in
    `context`) while Baltazar watches; returns what Baltazar saw and (when the diagram
    has an affordance block) recognised."""
    from systems.primitives import ACTIONS
    block = diagram.affordances
    diagram.GetInputPort("demonstrator.command").FixValue(
        context, [ACTIONS[action], height, sequence])
    diagram.GetInputPort("demonstrator.object").FixValue(
        context, [int(diagram.station.object_body(name).index())])
    done, _ = _simulate_until(diagram, context, "demonstrator.done", timeout)
    effects = diagram.port_value(context, "demo_effects")
    features = diagram.port_value(context, "features")
    frames = int(diagram.port_value(context, "feature_frames")[0])
    status = "ok"
    if not done:
        status = "timeout"
    elif frames < 1:
        status = "not_seen"
    elif not np.all(np.isfinite(effects[:3])):
        status = "nan_effects"
    out = {"status": status, "effects": dict(zip(EFFECT_NAMES, effects.tolist())),
           "features": dict(zip(DESCRIPTOR_NAMES, features.tolist())),
           "feature_frames": frames, "sim_time": context.get_time()}
    if frames >= 1 and block is not None:
        posterior = diagram.port_value(context, "action_posterior")
        out["posterior"] = dict(zip(block.action_states, map(float, posterior)))
        out["recognised"] = block.action_states[int(np.argmax(posterior))]
        values = {**out["features"], **{k: v for k, v in out["effects"].items()
                                         if math.isfinite(v)}}
        out["states"] = block.coder.code(values)
    return out


def run_demonstration(diagram, spec: TrialSpec, timeout: float = DEFAULT_TIMEOUT) -> dict:
    """One demonstration in a fresh context: its spec, what was seen and recognised."""
    start = time.perf_counter()
    row = {"index": spec.trial, "seed": spec.seed, "object": spec.object, "xy": spec.xy,
           "yaw_deg": spec.yaw_deg, "action": spec.action, "height": spec.height}
    obj = diagram.station.objects[spec.object]
    row.update(true_shape=obj.shape, true_color=obj.color, true_size=obj.size)
    context = diagram.CreateDefaultContext()
    try:
        diagram.set_up(context, {spec.object: (spec.xy, spec.yaw_deg)})
        row.update(watch_demonstration(diagram, context, spec.object, spec.action,
                                       spec.height, timeout, float(spec.trial)))
    except Exception as e:   # a solver / simulator failure is a result, not a crash
        row["status"] = f"error: {type(e).__name__}: {' '.join(str(e).split())[:200]}"
    row["wall_time"] = time.perf_counter() - start
    return row


def demonstration_job(item) -> dict:
    """Executor job: item = (TrialSpec, config)."""
    spec, config = item
    return run_demonstration(worker_scene(config), spec, config.timeout)


# ------------------------------------------------------------------------- recognition
def demonstrator_recognition(model, discretizer=None, n_per_action: int = 20,
                             seed: int = 0, workers: int = 1, scheduler=None,
                             scenario_path=None, params=None, progress: bool = True,
                             config: DemonstrationConfig = None) -> dict:
    """Recognition of the demonstrator's actions from the effects Baltazar sees:
    `n_per_action` demonstrations of each action, each on a random object at a random
    place of `DEMO_REGION` with a random λ (drawn from `trial_seed(seed, k)`), run on the
    executor. `model`: the AffordanceModel learned from Baltazar's own exploration;
    `discretizer`: its Discretizer (or JSON), when the model does not carry it.

    Returns the per-action accuracy (key `demonstrator_recognition`), the overall one,
    the confusion matrix, the failures by reason and one row per demonstration. A
    demonstration whose object was never seen (`not_seen`) or whose effects are
    undefined (`nan_effects`: object or hand in fewer than three frames of the window)
    is a failure, not scored."""
    if int(n_per_action) < 1:
        raise BaltazarError(f"n_per_action must be >= 1, got {n_per_action}")
    config = config or make_config(model, discretizer, scenario_path, params)
    from systems.scenario import expand_objects, load_scenario
    names = list(config.objects) or [s.name for s in expand_objects(
        load_scenario(data=config.scenario_yaml))]
    specs = [draw_demonstration(names, seed, k, ACTION_NAMES[k % len(ACTION_NAMES)],
                                config.lambda_range)
             for k in range(int(n_per_action) * len(ACTION_NAMES))]
    start = time.perf_counter()
    rows = parallel_map(demonstration_job, [(s, config) for s in specs], workers=workers,
                        scheduler=scheduler, desc="demonstrations", initializer=init_worker,
                        initargs=(config,), progress=progress)
    wall = time.perf_counter() - start
    return summarize_recognition(rows, wall, workers)


def summarize_recognition(rows: typing.Sequence[dict], wall: float = float("nan"),
                          workers: int = 1) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    states = sorted({a for r in ok for a in r["posterior"]}) or list(ACTION_NAMES)
    confusion = {a: {b: 0 for b in states} for a in ACTION_NAMES}
    for r in ok:
        confusion[r["action"]][r["recognised"]] += 1
    accuracy = {}
    for a in ACTION_NAMES:
        n = sum(confusion[a].values())
        accuracy[a] = confusion[a].get(a, 0) / n if n else float("nan")
    failed = {}
    for r in rows:
        if r["status"] != "ok":
            failed[r["status"]] = failed.get(r["status"], 0) + 1
    per_demo = [r["wall_time"] for r in rows]
    return {
        "demonstrator_recognition": accuracy,
        "accuracy": (sum(r["recognised"] == r["action"] for r in ok) / len(ok)
                     if ok else float("nan")),
        "confusion": confusion,
        "n": len(rows), "n_ok": len(ok), "failed": failed,
        "wall_time_sec": wall, "workers": workers,
        "wall_time_per_demonstration": float(np.mean(per_demo)) if per_demo else float("nan"),
        "sim_time_per_demonstration": (float(np.mean([r["sim_time"] for r in rows
                                                      if "sim_time" in r]))
                                       if any("sim_time" in r for r in rows)
                                       else float("nan")),
        "demonstrations": list(rows),
    }


# ------------------------------------------------------------------------- games
@dataclasses.dataclass(frozen=True)
class GameSpec:
    name: str
    demo_object: str
    demo_action: str
    demo_height: float
    candidates: tuple
    match_shape: bool = False


def fig_5_12_games() -> tuple[GameSpec, ...]:
    """Fig. 5.12: (a) tap on a small ball, one object; (b) the same demonstration, two
    objects (Table 5.3: a big blue ball, a small yellow box); (c) a grasp on a small
    (blue) box, three objects: a big yellow ball, a small yellow ball, a small blue box;
    (d) as (c) with the demonstrated shape in the goal."""
    tap = dict(demo_object="ball_yellow_small", demo_action="tap", demo_height=0.01)
    grasp = dict(demo_object="box_blue_small", demo_action="grasp", demo_height=0.03)
    three = ("ball_yellow_big", "ball_yellow_small", "box_blue_small")
    return (GameSpec("a", candidates=("ball_green1_small",), **tap),
            GameSpec("b", candidates=("ball_blue_big", "box_yellow_small"), **tap),
            GameSpec("c", candidates=three, **grasp),
            GameSpec("d", candidates=three, match_shape=True, **grasp))


def _slot_xy(station, slot: str):
    if slot == "middle":
        return MIDDLE_SLOT
    return tuple(station.scenario.slots[slot])


def _best_height(block, action: str, features: dict, goal: dict) -> float:
    """The λ (centre of a Height bin) that makes the goal most likely for this action and
    object, from the network (the chapter's controller optimisation); a default per
    action (`GAME_HEIGHTS`) when the network or the discretizer has no Height, or when
    the goal does not depend on it (every bin equally good)."""
    engine = block.engine
    net = engine.net
    group = block.coder.groups.get("Height")
    if "Height" not in net.names or group is None or not hasattr(group, "edges"):
        return GAME_HEIGHTS[action]
    states = net.variables[net.index("Height")].states
    p = np.array([engine.query(list(goal), {"Action": action, **features, "Height": h})
                  .prob(*goal.values()) for h in states])
    if not np.ptp(p) > 1e-9 * max(float(p.max()), 1e-300):
        return GAME_HEIGHTS[action]
    best = int(np.argmax(p))
    edges = np.asarray(group.edges, float)
    return float(0.5 * (edges[best] + edges[best + 1]))


def play_game(diagram, game: GameSpec, goal_effects=GOAL_EFFECTS,
              timeout: float = DEFAULT_TIMEOUT, look_sec: float = 1.5) -> dict:
    """One game of Fig. 5.12 on `diagram` (two fresh contexts: the demonstration, then
    Baltazar's choice and action)."""
    from systems.primitives import ACTIONS
    station, block = diagram.station, diagram.affordances
    start = time.perf_counter()
    result = {"game": game.name, "candidates": list(game.candidates),
              "match_shape": game.match_shape}
    # 1. The demonstration, alone on the table.
    context = diagram.CreateDefaultContext()
    diagram.set_up(context, {game.demo_object: (DEMO_REGION["center"], 0.0)})
    seen = watch_demonstration(diagram, context, game.demo_object, game.demo_action,
                               game.demo_height, timeout)
    result["demonstration"] = {"object": game.demo_object, "action": game.demo_action,
                               "height": game.demo_height, **seen}
    states = seen.get("states", {})
    goal = {n: states[n] for n in goal_effects if n in states}
    if game.match_shape and "Shape" in states:
        goal["Shape"] = states["Shape"]
    result["goal"] = dict(goal)
    if seen["status"] != "ok" or not any(n in goal for n in goal_effects):
        result.update(status=f"demonstration {seen['status']}", reproduced=False)
        return result

    # 2. Baltazar looks at the objects on the table and chooses.
    context = diagram.CreateDefaultContext()
    slots = GAME_SLOTS[len(game.candidates)]
    placements = {name: (_slot_xy(station, slot), 0.0)
                  for name, slot in zip(game.candidates, slots)}
    diagram.set_up(context, placements)
    diagram.GetInputPort("goal_effects").FixValue(context, goal)
    from pydrake.systems.analysis import Simulator
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(look_sec)
    objects = diagram.port_value(context, "objects")
    choice = diagram.port_value(context, "best_choice")
    # Which perceived object is which (for the report only): nearest true position.
    labels = []
    for o in objects:
        if not o.has_position:
            labels.append(f"unknown (track {o.track_id})")
            continue
        d = {n: float(np.linalg.norm(station.object_pose(context, n).translation() - o.p_W))
             for n in placements}
        labels.append(min(d, key=d.get))
    result["perceived"] = labels
    if not choice:
        result.update(status="no choice", reproduced=False)
        return result
    table = {labels[k]: {a: float(p) for a, p in zip(choice.actions, row)}
             for k, row in zip(choice.objects, choice.probabilities)}
    chosen = objects[choice.best_object]
    features = block.coder.code(dict(chosen.descriptors), block.feature_names)
    height = _best_height(block, choice.best_action, features,
                          {n: s for n, s in goal.items() if n in block.effect_names})
    result.update(table=table, choice={
        "object": labels[choice.best_object], "action": choice.best_action,
        "height": height, "probability": choice.best_probability,
        "object_states": features})

    # 3. The others off the table; Baltazar does it.
    for name in placements:
        if name != labels[choice.best_object]:
            station.park_object(context, name)
    diagram.GetInputPort("requested_target").FixValue(context, [float(chosen.track_id)])
    diagram.GetInputPort("command").FixValue(
        context, [ACTIONS[choice.best_action], height, 1.0])
    done, _ = _simulate_until(diagram, context, "done", 2 * timeout)
    own = diagram.port_value(context, "own_effects")
    own_effects = dict(zip(EFFECT_NAMES, own.tolist()))
    own_states = block.coder.code({k: v for k, v in own_effects.items() if math.isfinite(v)},
                                  block.effect_names)
    wanted = {n: s for n, s in goal.items() if n in goal_effects}
    result.update(status="ok" if done else "timeout", own_effects=own_effects,
                  own_states=own_states,
                  reproduced=bool(done and all(own_states.get(n) == s
                                               for n, s in wanted.items())),
                  wall_time=time.perf_counter() - start)
    return result


def game_job(item) -> dict:
    game, goal_effects, config = item
    diagram = worker_scene(config)
    try:
        return play_game(diagram, game, goal_effects, config.timeout)
    except Exception as e:
        return {"game": game.name, "status": f"error: {type(e).__name__}: "
                                             f"{' '.join(str(e).split())[:200]}",
                "reproduced": False}


def interaction_games_in_simulation(model, discretizer=None, games=None,
                                    goal_effects=GOAL_EFFECTS, workers: int = 1,
                                    scheduler=None, scenario_path=None, params=None,
                                    progress: bool = True,
                                    config: DemonstrationConfig = None) -> dict:
    """Fig. 5.12 (a)-(d) in the simulation: the demonstrator taps a small ball (a, b) or
    grasps a small box (c, d); Baltazar takes the effect states it saw as the goal
    (`GOAL_EFFECTS`; in (d) also the object's Shape), chooses the action and object with
    the block's "best_choice" (Table 5.3) and the λ that makes the goal most likely, and
    does it with its own primitives, the other objects parked first so that the effects
    are the chosen object's alone. Returns {"games": [...]} with, per game, the
    probability table (object -> action -> P(goal)), the choice, and whether Baltazar's
    own action reproduced the demonstrated effect states."""
    config = config or make_config(model, discretizer, scenario_path, params)
    games = tuple(games) if games is not None else fig_5_12_games()
    start = time.perf_counter()
    results = parallel_map(game_job, [(g, tuple(goal_effects), config) for g in games],
                           workers=workers, scheduler=scheduler, desc="games",
                           initializer=init_worker, initargs=(config,), progress=progress)
    return {"games": results, "wall_time_sec": time.perf_counter() - start}
