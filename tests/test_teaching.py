"""`baltazar teach` in the simulation (baltazar_drake/experiments/teaching.py): Baltazar asks
for a state, the demonstrator performs the teacher's action there, Baltazar recognises it and
BIRL learns; teach.json and policy.json as written.

The affordance model is test_demonstration's small synthetic one (see test_recycling_demos)."""

import json

import pytest

import test_demonstration

from baltazar_drake.experiments.recycling import load_policy, start_states
from baltazar_drake.experiments.teaching import format_teach, teach
from baltazar_drake.imitation.active import Belief, ask_states
from baltazar_drake.imitation.chapter import OPTIMAL_ACTIONS
from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec

pytestmark = pytest.mark.slow          # whole-diagram tests
model = test_demonstration.model       # its synthetic model fixture


def test_two_questions_asked_shown_recognised_and_learned(model, tmp_path):
    spec = load_task_spec("recycling")
    mdp = build_task_mdp(spec, model.network)
    out = tmp_path / "t"
    teacher = {s: good[0] for s, good in OPTIMAL_ACTIONS.items()}
    result = teach(model, teacher, out, budget=2, seed=1, birl_steps=400, progress=False)
    assert json.loads(json.dumps(result)) == json.loads((out / "teach.json").read_text())
    written = json.loads((out / "teach.json").read_text())
    assert written["strategy"] == "active" and "teach_json" in written
    steps = written["steps"]
    assert len(steps) == 2 and written["demonstrations"] == 2
    assert written["stopped"] == "budget"          # two demonstrations cannot make it sure
    # The first question: the start state the prior says is worth the most (ties by the seed).
    starts = [mdp.state_index(s) for s in start_states(spec)]
    first = ask_states(Belief.prior(mdp, seed=[1, 4]).informativeness("loss", starts), [], 1,
                       [1, 1, 0], starts)
    assert steps[0]["asked"] == mdp.states[first[0]]
    assert steps[1]["asked"] != steps[0]["asked"]                 # asked once so far
    for step in steps:
        assert step["shown"] == teacher[step["asked"]]
        assert step["asked"] in start_states(spec)
        for key in ("perceived_state", "recognised", "status"):
            assert key in step
    learned = [s for s in steps if "policy" in s]
    assert learned and written["pairs"] == sum(s["recognised"] is not None for s in steps)
    for step in learned:
        assert set(step["policy"]) == set(mdp.states) and set(step["entropy"]) == \
            set(mdp.states)
        assert all(v >= 0 for v in step["entropy"].values())
    assert written["policy"] == learned[-1]["policy"]
    saved = json.loads((out / "policy.json").read_text())
    assert saved["policy"] == written["policy"]
    assert load_policy(out / "policy.json", spec) == written["policy"]     # `play` reads it
    text = format_teach(result)
    assert steps[0]["asked"] in text and "stopped (budget) after 2 demonstrations" in text

