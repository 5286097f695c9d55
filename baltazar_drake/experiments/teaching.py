"""`baltazar teach`: Baltazar asks the demonstrator for the recycling states whose
demonstration it expects to tell it the most, in the simulation (active BIRL,
`imitation.active`).

Each question is one step of the demonstration scene of `recycling_demos` (a `DemoStep` staged
by `stage_step`, run by `run_step` in a fresh context): the asked state's objects are put in
their slots, the demonstrator performs the teacher's action for that state, and Baltazar
names the state from its own perception and recognises the action through its affordances
from what it sees (no contact). The pair joins the demonstration, BIRL learns from all the
pairs so far, and Baltazar asks again, until it is confident (`imitation.active.confident`:
in every start state the posterior share of its learned action is at least `confidence`) or
the budget is spent. A step that gives no pair (a failed watch) still spends the budget; the
state asked counts as asked.

The states that can be asked are the 15 start states (a scene with at least one object).
Step k draws its staging from `trial_seed(seed, k)` and BIRL from the learner's seed: a run
is the same on any number of workers. An active learner asks one state at a time (the next
depends on the answer); a random one knows its order, so `workers` simulate its next steps
in parallel, and BIRL still runs after each step in turn.
"""

from __future__ import annotations

import sys
import time
import typing

from baltazar_drake.errors import BaltazarError
from baltazar_drake.executor import parallel_map
from baltazar_drake.experiments.demonstration import make_config
from baltazar_drake.experiments.exploration import load_exploration_settings
from baltazar_drake.experiments.recycling_demos import (
    DEFAULT_LOOK_SEC, SCENARIO_NAME, kind_objects, output_folder, recognised_pairs, run_step,
    stage_step, step_job, worker_reader)
from baltazar_drake.experiments.workers import init_worker, record_runs, worker_scene
from baltazar_drake.imitation.active import (ASK_MEASURES, DEFAULT_CONFIDENCE, LOOP_CHAINS,
                                             Belief, Learner, Teacher, action_entropy,
                                             confident)
from baltazar_drake.imitation.birl import DEFAULT_ETA, DEFAULT_STEPS, birl
from baltazar_drake.trials import trial_seed

DEFAULT_BUDGET = 20            # demonstrations
RECORDED_STEPS = 2             # steps simulated again for --record
DEMO_NAME = "teach"            # the DemoSteps' demonstration name


def teach(model, teacher, out_dir=None, budget: int = DEFAULT_BUDGET,
          strategy: str = "active", seed: int = 0, confidence: float = DEFAULT_CONFIDENCE,
          measure: str = ASK_MEASURES[0],
          discretizer=None, workers: int = 1, look_sec: float = DEFAULT_LOOK_SEC,
          eta: float = DEFAULT_ETA, birl_steps: int = DEFAULT_STEPS, chains: int = LOOP_CHAINS,
          record_html=None, meshcat=None, progress: bool = True, config=None) -> dict:
    """Baltazar learns the recycling task by asking the demonstrator (module docstring).

    Args:
        model: The AffordanceModel of Baltazar's exploration (recognition and the task MDP).
        teacher: The demonstrator's policy: state -> action, or what `baltazar imitate
            --json` prints (its "policy").
        out_dir: Where teach.json and policy.json go; None: nowhere.
        budget: The most demonstrations.
        strategy: "active" (the most informative state next) or "random" (a random order).
        measure: What makes a state informative to an active learner, one of ASK_MEASURES
            (`imitation.active.Belief.informativeness`).
        seed: The run's seed (staging, questions, BIRL).
        confidence: The share of the learned action every start state needs to stop.
        discretizer: The Discretizer (or JSON) when the model carries none.
        workers: Processes that simulate a random learner's next steps.
        look_sec: How long Baltazar looks at the scene before the demonstration (s).
        eta: BIRL's confidence in the demonstrator.
        birl_steps: PolicyWalk steps per chain, per update.
        chains: BIRL chains per update.
        record_html: Also simulate the first RECORDED_STEPS steps again into a Meshcat
            recording (a self-contained HTML page) here.
        meshcat: A pydrake Meshcat to watch live (the steps then run in this process) and
            to record on; None: none (a new one when recording).
        progress: Show a progress bar.
        config: A DemonstrationConfig to reuse (default: made from the model).

    Returns:
        A JSON-able dict: "steps" (per demonstration the state "asked", the teacher's
        action "shown", the "perceived_state", the action "recognised", the "status", the
        learned "policy", the per-state "entropy" and "confidence" after it, "confident",
        and "wrong_states" against the teacher), the final "policy", "stopped"
        ("confident" or "budget"), "demonstrations", "pairs", "wrong_states", the files
        written and the "settings".

    Raises:
        BaltazarError: A bad teacher, budget or strategy, or no step gave a pair.
    """
    from baltazar_drake.experiments.recycling import start_states
    from baltazar_drake.imitation.policy_execution import check_policy
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    from systems.scenario import SCENARIOS_DIR
    if int(budget) < 1 or not 0 < confidence <= 1 or not look_sec > 0:
        raise BaltazarError(f"teach needs budget >= 1, confidence in (0, 1] and look_sec > "
                            f"0 (got {budget}, {confidence}, {look_sec})")
    config = config or make_config(model, discretizer, SCENARIOS_DIR / SCENARIO_NAME)
    spec = load_task_spec("recycling")
    mdp = build_task_mdp(spec, config.model.network)
    policy = check_policy(teacher, spec, "the teacher's policy")
    teacher = Teacher.from_actions(mdp, policy)
    starts = [mdp.state_index(s) for s in start_states(spec)]
    learner = Learner(strategy, starts, [seed], Belief.prior(mdp, seed=[seed, 4]), measure,
                      eta)
    out = output_folder(out_dir, "teach.json, policy.json")
    if meshcat is not None:
        workers = 1                                    # live viewing: in this process
    diagram = worker_scene(config, meshcat)
    worker_reader(diagram, config)                     # bad inputs fail here, in one line
    by_kind = kind_objects(spec, diagram.station.objects)
    yaw_range = load_exploration_settings().yaw_range_deg

    def staged(k: int, x: int):
        return stage_step(spec, by_kind, DEMO_NAME, k, k, trial_seed(seed, k), mdp.states[x],
                          policy[mdp.states[x]], config.lambda_range, yaw_range)

    start = time.perf_counter()
    steps, result, staged_steps, sure = [], None, [], False
    while len(learner.asked) < budget and not sure:
        asked = learner.next_states(workers)[:budget - len(learner.asked)]
        batch = [staged(len(learner.asked) + j, x) for j, x in enumerate(asked)]
        rows = parallel_map(step_job, [(s, config, float(look_sec)) for s in batch],
                            workers=workers, desc=f"teach, step {len(learner.asked) + 1}",
                            initializer=init_worker, progress=progress,
                            initargs=(config,) if meshcat is None else (config, meshcat))
        for x, step, row in zip(asked, batch, rows):
            pairs = recognised_pairs([row])
            learner.tell(x, (mdp.state_index(pairs[0][0]), mdp.action_index(pairs[0][1]))
                         if pairs else None)
            staged_steps.append(step)
            if pairs:
                result = birl(mdp, learner.demonstration, eta=eta, steps=birl_steps,
                              seed=learner.birl_seed(), chains=chains)
                learner.update(result)
            sure = result is not None and confident(result, starts, confidence)
            steps.append(_step_record(mdp, teacher, starts, sure, step, row, result))
            if sure:
                break
    if result is None:
        failed = sorted({s["status"] for s in steps})
        raise BaltazarError(f"no demonstration gave a recognised pair in {len(steps)} "
                            f"step(s) (statuses {failed}); BIRL needs at least one")
    summary = {
        "steps": steps, "policy": mdp.named_policy(result.mean_policy),
        "stopped": "confident" if sure else "budget",
        "demonstrations": len(steps), "pairs": len(learner.pairs),
        "wrong_states": teacher.wrong_states(result.mean_policy, starts),
        "strategy": strategy, "wall_time_sec": time.perf_counter() - start,
        "settings": {"seed": seed, "budget": int(budget), "confidence": confidence,
                     "measure": measure, "look_sec": look_sec, "eta": eta, "birl_steps": birl_steps,
                     "chains": chains, "workers": workers,
                     "lambda_range": list(config.lambda_range),
                     "yaw_range_deg": list(yaw_range)}}
    if record_html:
        summary["recording"] = record_steps(config, staged_steps[:RECORDED_STEPS],
                                            record_html, look_sec, meshcat)
    if out is not None:
        from baltazar_drake.jsonfile import write_json
        summary["teach_json"], summary["policy_json"] = (str(out / "teach.json"),
                                                         str(out / "policy.json"))
        write_json(out / "policy.json", result.to_json(mdp))
        write_json(out / "teach.json", summary)
    return summary


def _step_record(mdp, teacher: Teacher, starts: typing.Sequence[int], sure: bool,
                 step, row: dict, result) -> dict:
    """One step of teach.json: the question, what was shown and recognised, and the
    posterior after it (None before any pair)."""
    record = {"step": step.index, "asked": step.state, "shown": step.action,
              "perceived_state": row.get("perceived_state"),
              "recognised": row.get("recognised_action"), "status": row.get("status"),
              "recognition_posterior": row.get("posterior"), "height": step.height}
    if result is not None:
        per_state = dict(zip(mdp.states, action_entropy(result.action_frequency).tolist()))
        record.update(policy=mdp.named_policy(result.mean_policy), entropy=per_state,
                      confidence=dict(zip(mdp.states, result.confidence.tolist())),
                      min_confidence=float(result.confidence[list(starts)].min()),
                      confident=sure,
                      wrong_states=teacher.wrong_states(result.mean_policy, starts))
    return record


def record_steps(config, steps: typing.Sequence, html_path, look_sec: float = DEFAULT_LOOK_SEC,
                 meshcat=None) -> dict:
    """Simulates steps again, one after the other, on a diagram with a Meshcat, and saves
    the recording (`record_runs`). Says on stderr which steps it simulates again.

    Args:
        config: The DemonstrationConfig of the run.
        steps: The DemoSteps to show.
        html_path: The HTML page to write.
        look_sec: As in the run.
        meshcat: The Meshcat to record on; None: a new one.

    Returns:
        {"html": the page, "segments": per step its state, action, status and times}.
    """
    from systems.station import StartMeshcat
    print("baltazar teach: simulating the demonstrations of " + ", ".join(
        f"{s.state} ({s.action})" for s in steps) + f" again to record them in {html_path}",
        file=sys.stderr, flush=True)
    meshcat = meshcat if meshcat is not None else StartMeshcat()
    diagram = config.build(meshcat)
    reader = worker_reader(diagram, config)

    def run(step):
        row = run_step(diagram, reader, step, config.timeout, look_sec)
        return ({"state": step.state, "action": step.action, "status": row.get("status"),
                 "recognised": row.get("recognised_action")}, row.get("sim_time", look_sec))

    segments = record_runs(meshcat, diagram.station.scenario.visualization.publish_period,
                           html_path, steps, run)
    return {"html": str(html_path), "segments": segments}


def format_teach(result: dict) -> str:
    """`baltazar teach` as text: one line per question, then the learned policy.

    Args:
        result: What `teach` returns.

    Returns:
        The text.
    """
    lines = [f"{'step':<5}{'asked':<22}{'shown':<7}{'perceived':<22}{'recog.':<8}"
             f"{'wrong':>6}{'min conf.':>10}  status"]
    for s in result["steps"]:
        conf = s.get("min_confidence", float("nan"))
        lines.append(f"{s['step']:<5}{s['asked']:<22}{s['shown']:<7}"
                     f"{s['perceived_state'] or '-':<22}{s['recognised'] or '-':<8}"
                     f"{s.get('wrong_states', '-'):>6}{conf:10.2f}  {s['status']}")
    lines.append(f"{result['strategy']} questions: stopped ({result['stopped']}) after "
                 f"{result['demonstrations']} demonstrations, {result['pairs']} pairs; the "
                 f"learned policy differs from the teacher's in {result['wrong_states']} of "
                 f"the start states")
    lines.append("policy: " + ", ".join(f"{s} {a}" for s, a in result["policy"].items()))
    for key in ("teach_json", "policy_json"):
        if key in result:
            lines.append(f"written: {result[key]}")
    if result.get("recording"):
        lines.append(f"recording: {result['recording']['html']}")
    return "\n".join(lines)
