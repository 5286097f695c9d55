"""Table 5.4's demonstrations watched in the simulation (§5.3.3, §5.5.3): the demonstrator
plays the recycling game's Demo1 and Demo2 step by step, and Baltazar turns what it sees
into the demonstration BIRL learns the task from.

Each (state, intended action) pair of the chapter's demonstrations (`imitation.chapter`
`demo1`, `demo2`) is one step on the demonstration scene with the recycling objects
(models/scenarios/recycling_demonstration.yaml), in a fresh context: Baltazar names the
state from its own perception (`SceneReader`), watches the demonstrator act on the object
in the action's slot and recognises the action. BIRL learns from the recognised pairs,
beside the same BIRL on the chapter's pairs (what recognition costs, apart from what the
MDP does). Step k draws from `trial_seed(seed, k)`: the result is the same on any workers.
"""

from __future__ import annotations

import dataclasses
import time
import typing
from pathlib import Path

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map, worker_cached
from baltazar_drake.experiments.demonstration import (
    DemonstrationConfig, make_config, summarize_recognition, watch_demonstration)
from baltazar_drake.experiments.exploration import load_exploration_settings
from baltazar_drake.experiments.workers import init_worker, worker_scene
from baltazar_drake.imitation.birl import DEFAULT_CHAINS, DEFAULT_ETA, DEFAULT_STEPS
from baltazar_drake.trials import trial_seed

DEMOS = ("demo1", "demo2")
DEFAULT_LOOK_SEC = 1.5          # s Baltazar looks at the scene before the demonstration
SCENARIO_NAME = "recycling_demonstration.yaml"
TRUTH_FEATURES = ("Shape", "Size", "Color")     # what an object kind may be defined by


@dataclasses.dataclass(frozen=True)
class DemoStep:
    """One demonstrated pair and how it is staged (all drawn from its seed)."""

    demo: str
    step: int                   # position in its demonstration
    index: int                  # over both demonstrations (the seed's index)
    seed: int
    state: str                  # the true task state, e.g. "box|small_ball"
    action: str                 # the intended task action, e.g. "GrL"
    placements: tuple           # ((object, slot, yaw_deg), ...) of the state's objects
    slot: str                   # the slot acted on
    object: str                 # the object acted on
    net_action: str             # the demonstrator's action (grasp, tap, touch)
    height: float               # its λ (m)


# ------------------------------------------------------------------------- staging
def kind_objects(spec, objects: typing.Mapping) -> dict[str, list[str]]:
    """Spec object kind -> the station's objects of that kind, in the scenario's order: an
    object is of a kind when its true Shape, Size and Color (systems.objects' catalogue
    names) agree with every feature the kind is defined by."""
    out = {}
    for kind, features in spec.objects.items():
        unknown = [v for v in features if v not in TRUTH_FEATURES]
        if unknown:
            raise BaltazarError(f"{spec.source}: object kind {kind!r} is defined by {unknown}:"
                                f" a scene can be staged only from {list(TRUTH_FEATURES)}")
        out[kind] = [name for name, o in objects.items()
                     if all(dict(Shape=o.shape, Size=o.size, Color=o.color)[v] == s
                            for v, s in features.items())]
    return out


def stage_step(spec, by_kind: typing.Mapping, demo: str, step: int, index: int, seed: int,
               state: str, action: str, lambda_range: tuple, yaw_range_deg: tuple) -> DemoStep:
    """One demonstrated pair staged: the state's objects of each kind in their slots (the
    kinds' objects of `kind_objects` in turn), their yaws and the action's λ drawn from
    `seed`.

    Args:
        spec: The recycling TaskSpec.
        by_kind: `kind_objects`: kind -> the station's objects of that kind.
        demo: The demonstration's name, for the step and messages.
        step: The step's position in its demonstration.
        index: Its index over the run (the seed's).
        seed: Its seed.
        state: The true task state.
        action: The task action the demonstrator performs.
        lambda_range: The range λ is drawn from (m).
        yaw_range_deg: The range the objects' yaws are drawn from (degrees).

    Returns:
        The DemoStep.

    Raises:
        BaltazarError: The scene has too few objects of a kind, or the action's slot is
            empty in the state.
    """
    from baltazar_drake.imitation.taskspec import EMPTY, SLOT_SEPARATOR
    rng = np.random.default_rng(seed)
    placements, used = [], {}
    for slot, kind in zip(spec.slots, state.split(SLOT_SEPARATOR)):
        if kind == EMPTY:
            continue
        k = used.get(kind, 0)
        if k >= len(by_kind[kind]):
            raise BaltazarError(f"state {state!r} needs {k + 1} object(s) of kind "
                                f"{kind!r}; the scenario has {by_kind[kind]}")
        used[kind] = k + 1
        placements.append((by_kind[kind][k], slot, float(rng.uniform(*yaw_range_deg))))
    net_action, slot = spec.actions[action]
    acted = next((name for name, s, _ in placements if s == slot), None)
    if acted is None:
        raise BaltazarError(f"{demo} step {step}: {action} acts on the {slot} slot, "
                            f"empty in state {state!r}")
    return DemoStep(demo, step, index, seed, state, action, tuple(placements), slot, acted,
                    net_action, float(rng.uniform(*lambda_range)))


def draw_steps(spec, mdp, objects: typing.Mapping, seed: int, lambda_range: tuple,
               yaw_range_deg: tuple, limit: int | None = None) -> list[DemoStep]:
    """The steps of Demo1 then Demo2 (`limit`: only the first steps of each); step k of
    the whole sequence (Demo1's 21, then Demo2's) draws from `trial_seed(seed, k)`, with or
    without a limit."""
    from baltazar_drake.imitation.chapter import demo1, demo2
    by_kind = kind_objects(spec, objects)
    steps, offset = [], 0
    for demo, make in zip(DEMOS, (demo1, demo2)):
        d = make(mdp)
        pairs = [(mdp.states[int(x)], mdp.actions[int(a)]) for x, a in zip(d.states, d.actions)]
        for step, (state, action) in enumerate(pairs[:limit]):
            index = offset + step
            steps.append(stage_step(spec, by_kind, demo, step, index, trial_seed(seed, index),
                                    state, action, lambda_range, yaw_range_deg))
        offset += len(pairs)
    return steps


# ------------------------------------------------------------------------- one step
def worker_reader(diagram, config: DemonstrationConfig):
    """This worker's SceneReader: the recycling spec's kinds on the block's discretizer,
    the station's slots."""
    from baltazar_drake.imitation.taskspec import load_task_spec
    from baltazar_drake.imitation.policy_execution import SceneReader

    def build():
        spec = load_task_spec("recycling")
        slots = {s: diagram.station.slot_position(s) for s in spec.slots}
        return SceneReader(spec, slots, diagram.affordances.coder.discretizer,
                           owner="Baltazar's view of the recycling game")
    return worker_cached("recycling_demos.reader", config.key(), build)


def task_actions(spec, net) -> dict[tuple[str, str], str]:
    """(network action state, slot) -> task action."""
    names = spec.names
    return {(names.state(net, spec.action_variable, a), slot): name
            for name, (a, slot) in spec.actions.items()}


def run_step(diagram, reader, step: DemoStep, timeout: float,
             look_sec: float = DEFAULT_LOOK_SEC) -> dict:
    """One step in a fresh context: the state's objects put in their slots (at the yaws
    drawn by `draw_steps`); Baltazar looks for `look_sec` and names the state; it is told
    which object to attend to (the perceived one in the action's slot, as the chapter's
    robot attends to the demonstrated object) and watches the demonstrator act on it
    (`watch_demonstration`); the recognised action on that slot is the task action
    (grasp on left -> GrL). Returns what was staged, perceived and recognised; a watch
    that failed, an acted slot seen empty (`slot_empty`) or an error (`error: ...`)
    gives no pair and counts as not recognised."""
    from pydrake.systems.analysis import Simulator
    start = time.perf_counter()
    spec = reader.spec
    row = {"demo": step.demo, "step": step.step, "index": step.index, "seed": step.seed,
           "true_state": step.state, "true_action": step.action,
           "placements": {slot: name for name, slot, _ in step.placements},
           "yaw_deg": {name: yaw for name, _, yaw in step.placements},
           "slot": step.slot, "object": step.object, "action": step.net_action,
           "height": step.height}
    try:
        context = diagram.CreateDefaultContext()
        diagram.set_up(context, {name: (slot, yaw) for name, slot, yaw in step.placements})
        simulator = Simulator(diagram, context)
        simulator.Initialize()
        simulator.AdvanceTo(look_sec)
        scene = reader.scene(diagram.port_value(context, "objects"))
        row.update(perceived_state=scene.state, perceived_contents=list(scene.contents))
        target = scene.objects[spec.slots.index(step.slot)]
        if target is None:
            row["status"] = "slot_empty"
        else:
            diagram.GetInputPort("requested_target").FixValue(context,
                                                              [float(target.track_id)])
            seen = watch_demonstration(diagram, context, step.object, step.net_action,
                                       step.height, timeout)
            row.update(seen)
            if "recognised" in seen:
                actions = task_actions(spec, diagram.affordances.engine.net)
                row["recognised_action"] = actions.get((seen["recognised"], step.slot))
    except Exception as e:   # a solver / simulator failure is a result, not a crash
        row["status"] = f"error: {type(e).__name__}: {' '.join(str(e).split())[:200]}"
    row["wall_time"] = time.perf_counter() - start
    return row


def step_job(item) -> dict:
    """Executor job: item = (DemoStep, config, look_sec)."""
    step, config, look_sec = item
    diagram = worker_scene(config)
    return run_step(diagram, worker_reader(diagram, config), step, config.timeout, look_sec)


def recognised_pairs(rows: typing.Sequence[dict]) -> list[tuple[str, str]]:
    """(perceived state, recognised task action) of the rows that gave one, in order."""
    return [(r["perceived_state"], r["recognised_action"]) for r in rows
            if r.get("status") == "ok" and r.get("recognised_action")]


# ------------------------------------------------------------------------- all of it
def output_folder(out_dir, contents: str) -> Path | None:
    """The output folder, made if missing.

    Args:
        out_dir: Its path, or None (nothing is written).
        contents: What goes in it, for the message.

    Returns:
        It as a Path, or None.

    Raises:
        BaltazarError: It is a file.
    """
    if out_dir is None:
        return None
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BaltazarError(f"{out}: not a folder (the output folder for {contents})")
    out.mkdir(parents=True, exist_ok=True)
    return out


def recycling_demonstrations(model, discretizer=None, out_dir=None, seed: int = 0,
                             workers: int = 1, scheduler=None, limit: int | None = None,
                             look_sec: float = DEFAULT_LOOK_SEC, eta: float = DEFAULT_ETA,
                             birl_steps: int = DEFAULT_STEPS, chains: int = DEFAULT_CHAINS,
                             progress: bool = True, config: DemonstrationConfig = None,
                             mdp=None) -> dict:
    """Demo1 and Demo2 of Table 5.4 watched in the simulation and learned by BIRL.
    `model`: the AffordanceModel learned from Baltazar's exploration; `mdp`:
    the task MDP BIRL learns on (default: built from the model, λ averaged over);
    `discretizer`: its Discretizer (or JSON) when the model does not carry one; `out_dir`:
    where demo1.csv and demo2.csv (the recognised demonstrations) go; `limit`: only the
    first steps of each demonstration (a quick check). Returns a JSON-able dict: per demo
    its steps, accuracies, CSV and learned policy against the chapter's, and `table54`
    (`table_5_4` on the recognised demonstrations) and `table54_labels` (on the chapter's)."""
    from baltazar_drake.imitation.chapter import table_5_4
    from baltazar_drake.imitation.mdp import Demonstration, save_demonstration
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    from systems.scenario import SCENARIOS_DIR
    if limit is not None and int(limit) < 1:
        raise BaltazarError(f"limit must be >= 1 step per demonstration, got {limit}")
    if not look_sec > 0:
        raise BaltazarError(f"look_sec must be > 0 s, got {look_sec}")
    config = config or make_config(model, discretizer, SCENARIOS_DIR / SCENARIO_NAME)
    spec = load_task_spec("recycling")
    if mdp is None:
        mdp = build_task_mdp(spec, config.model.network)
    # BIRL on the chapter's pairs first: it is reported beside the recognised ones, and bad
    # BIRL settings fail here rather than after the simulation.
    labels = table_5_4(mdp, eta, birl_steps, chains, seed)
    # Build this process's diagram and reader first: bad inputs (a discretizer without the
    # kinds' variables, ...) fail here, in one line, before any worker starts.
    diagram = worker_scene(config)
    worker_reader(diagram, config)
    yaw_range = load_exploration_settings().yaw_range_deg
    steps = draw_steps(spec, mdp, diagram.station.objects, seed, config.lambda_range,
                       yaw_range, limit)
    out = output_folder(out_dir, "demo1.csv, demo2.csv")

    start = time.perf_counter()
    rows = parallel_map(step_job, [(s, config, float(look_sec)) for s in steps],
                        workers=workers, scheduler=scheduler, desc="demonstrated steps",
                        initializer=init_worker, initargs=(config,), progress=progress)
    wall = time.perf_counter() - start

    result, demos = {}, []
    for demo in DEMOS:
        mine = [r for r in rows if r["demo"] == demo]
        pairs = recognised_pairs(mine)
        if not pairs:
            failed = sorted({r.get("status", "?") for r in mine})
            raise BaltazarError(f"{demo}: no step gave a recognised pair (statuses "
                                f"{failed}); BIRL needs at least one")
        recognised = Demonstration.from_pairs(mdp, pairs)
        demos.append(recognised)
        entry = {"steps": mine, "n_steps": len(mine), "n_pairs": len(pairs),
                 **_accuracies(mine), "recognition": _recognition(mine)}
        if out is not None:
            path = out / f"{demo}.csv"
            save_demonstration(path, mdp, recognised)
            entry["csv"] = str(path)
        result[demo] = entry
    table = table_5_4(mdp, eta, birl_steps, chains, seed, demonstrations=tuple(demos))
    for k, demo in enumerate(DEMOS, start=1):
        result[demo]["policy"] = _policy_rows(table, labels, k, result[demo]["steps"])
        result[demo].update(_policy_summary(result[demo]["policy"]))
    result.update(
        table54=table, table54_labels=labels,
        wall_time_sec=wall, workers=workers,
        wall_time_per_step=float(np.mean([r["wall_time"] for r in rows])),
        settings={"seed": seed, "limit": limit, "look_sec": look_sec,
                  "lambda_range": list(config.lambda_range), "timeout": config.timeout,
                  "yaw_range_deg": list(yaw_range), "eta": eta,
                  "birl_steps": birl_steps, "chains": chains})
    return result


def _accuracies(rows: typing.Sequence[dict]) -> dict:
    """Shares of the demonstrated steps (a failed step counts as wrong)."""
    n = len(rows)

    def share(ok):
        return sum(1 for r in rows if r.get("status") == "ok" and ok(r)) / n if n else float("nan")

    return {"state_accuracy": share(lambda r: r.get("perceived_state") == r["true_state"]),
            "action_accuracy": share(lambda r: r.get("recognised_action") == r["true_action"]),
            "pair_accuracy": share(lambda r: r.get("perceived_state") == r["true_state"]
                                   and r.get("recognised_action") == r["true_action"])}


def _recognition(rows: typing.Sequence[dict]) -> dict:
    """summarize_recognition's per-action accuracy and confusion on these steps (without
    its copy of the rows)."""
    summary = summarize_recognition(rows)
    return {k: summary[k] for k in ("demonstrator_recognition", "accuracy", "confusion",
                                    "n", "n_ok", "failed")}


def _policy_rows(table: dict, labels: dict, k: int, steps: typing.Sequence[dict]) -> list:
    """Per state of Table 5.4: the chapter's demonstration and learned action, what Baltazar
    recognised in that state (perceived state = it), and what BIRL learned from it and from
    the chapter's pairs as labels."""
    shown = {}
    for state, action in recognised_pairs(steps):
        shown.setdefault(state, []).append(action)
    rows = []
    for r, l in zip(table["rows"], labels["rows"]):
        demo = r[f"demo{k}"]
        rows.append({"state": r["state"],
                     "chapter_demo": list(demo) if isinstance(demo, list) else demo,
                     "recognised_demo": shown.get(r["state"], []),
                     "learned": r[f"learned{k}"], "learned_map": r[f"learned{k}_map"],
                     "learned_from_labels": l[f"learned{k}"],
                     "chapter_learned": r[f"chapter_learned{k}"],
                     "optimal": list(r["demo1"])})
    return rows


def _policy_summary(rows: typing.Sequence[dict]) -> dict:
    """How many of the 15 states the learned policy gets as the chapter (its learned action,
    or one of them) and optimal (an action of the error-free Demo1)."""
    def chapter(r):
        c = r["chapter_learned"]
        return r["learned"] in c if isinstance(c, list) else r["learned"] == c
    return {"states": len(rows),
            "as_chapter": sum(chapter(r) for r in rows),
            "optimal_states": sum(r["learned"] in r["optimal"] for r in rows),
            "optimal_states_from_labels": sum(r["learned_from_labels"] in r["optimal"]
                                              for r in rows)}


def format_recycling_demonstrations(result: dict) -> str:
    """Per step what Baltazar perceived and recognised, then per state the policies."""
    lines = []
    for demo in DEMOS:
        entry = result[demo]
        states = next((list(r["posterior"]) for r in entry["steps"] if "posterior" in r), [])
        lines.append(f"{demo}: {entry['n_pairs']}/{entry['n_steps']} steps recognised; "
                     f"state {100 * entry['state_accuracy']:.0f}%, action "
                     f"{100 * entry['action_accuracy']:.0f}%, both "
                     f"{100 * entry['pair_accuracy']:.0f}%")
        lines.append(f"  {'true state':<22}{'perceived':<22}{'true':<6}{'recog.':<8}"
                     f"{'posterior ' + ' '.join(states):<31}status")
        for r in entry["steps"]:
            posterior = " ".join(f"{p:.2f}" for p in r.get("posterior", {}).values())
            lines.append(f"  {r['true_state']:<22}{r.get('perceived_state', '-'):<22}"
                         f"{r['true_action']:<6}{r.get('recognised_action') or '-':<8}"
                         f"{posterior:<31}{r['status']}")
        lines.append(f"  {'state':<22}{'chapter demo':<14}{'recognised':<14}{'learned':<9}"
                     f"{'from labels':<13}chapter")
        for r in entry["policy"]:
            demo_text = (",".join(r["chapter_demo"]) if isinstance(r["chapter_demo"], list)
                         else r["chapter_demo"] or "-")
            chapter = (",".join(r["chapter_learned"]) if isinstance(r["chapter_learned"], list)
                       else r["chapter_learned"])
            lines.append(f"  {r['state']:<22}{demo_text:<14}"
                         f"{','.join(r['recognised_demo']) or '-':<14}{r['learned']:<9}"
                         f"{r['learned_from_labels']:<13}{chapter}")
        lines.append(f"  learned as the chapter in {entry['as_chapter']}/{entry['states']} "
                     f"states; optimal in {entry['optimal_states']} (from labels: "
                     f"{entry['optimal_states_from_labels']})")
        if "csv" in entry:
            lines.append(f"  recognised demonstration: {entry['csv']}")
    lines.append(f"{result['wall_time_sec']:.0f} s for the steps on {result['workers']} "
                 f"worker(s), {result['wall_time_per_step']:.1f} s per step")
    return "\n".join(lines)
