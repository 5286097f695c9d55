"""Table 5.4's demonstrations watched in the simulation
(baltazar_drake/experiments/recycling_demos.py): the steps staged from the chapter's pairs,
one step perceived and recognised end to end, and the recognised demonstration CSV in the
MDP's names.

The affordance model is test_demonstration's small synthetic one: its discretizer's
scales are not the simulation's, so it names a big ball a small one, but it tells a small
ball from a box and a tap (the only fast object) from the rest; the end-to-end step is
such an easy case. One diagram for the module (the executor's worker diagram)."""

import json

import pytest

from test_demonstration import model  # noqa: F401  (the module's synthetic model fixture)

from baltazar_drake.cli import main
from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments import demonstration as dm
from baltazar_drake.experiments import recycling_demos as rd
from baltazar_drake.experiments.exploration import load_exploration_settings
from baltazar_drake.experiments.workers import worker_scene
from baltazar_drake.imitation.chapter import demo1, demo2
from baltazar_drake.imitation.mdp import load_demonstration
from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
from systems.scenario import RECYCLING_SCENARIO, SCENARIOS_DIR, load_scenario

pytestmark = pytest.mark.slow          # whole-diagram tests
YAWS = load_exploration_settings().yaw_range_deg    # as recycling_demonstrations draws


@pytest.fixture(scope="module")
def spec():
    return load_task_spec("recycling")


@pytest.fixture(scope="module")
def mdp(spec, model):  # noqa: F811
    return build_task_mdp(spec, model.network)


@pytest.fixture(scope="module")
def config(model):  # noqa: F811
    return dm.make_config(model, None, SCENARIOS_DIR / rd.SCENARIO_NAME)


@pytest.fixture(scope="module")
def diagram(config):
    return worker_scene(config)


@pytest.fixture(scope="module")
def steps(spec, mdp, diagram, config):
    return rd.draw_steps(spec, mdp, diagram.station.objects, 0, config.lambda_range, YAWS)


def test_the_scenario_holds_the_recycling_objects():
    mine = load_scenario(SCENARIOS_DIR / rd.SCENARIO_NAME)
    game = load_scenario(RECYCLING_SCENARIO)
    def objects(s):
        return [(o.name, o.shape, o.color, o.size) for o in s.objects]
    assert objects(mine) == objects(game)
    assert all(o.parked for o in mine.objects) and not mine.object_pool.shapes
    assert mine.slots == game.slots


def test_steps_are_the_chapters_pairs_staged(spec, mdp, steps, diagram, config):
    for demo, make in (("demo1", demo1), ("demo2", demo2)):
        d = make(mdp)
        pairs = [(mdp.states[x], mdp.actions[a]) for x, a in zip(d.states, d.actions)]
        mine = [s for s in steps if s.demo == demo]
        assert [(s.state, s.action) for s in mine] == pairs
    assert [s.index for s in steps] == list(range(21 + 14))
    objects = diagram.station.objects
    for s in steps:
        contents = dict(zip(spec.slots, s.state.split("|")))
        placed = {slot: name for name, slot, _ in s.placements}
        assert set(placed) == {k for k, v in contents.items() if v != "empty"}
        assert len(set(placed.values())) == len(placed)        # two of a kind: two objects
        for slot, name in placed.items():
            features = spec.objects[contents[slot]]
            assert (objects[name].shape, objects[name].size) == (features["Shape"],
                                                                 features["Size"])
        assert s.object == placed[s.slot]
        assert spec.actions[s.action] == (s.net_action, s.slot)
        assert config.lambda_range[0] <= s.height <= config.lambda_range[1]
    again = rd.draw_steps(spec, mdp, objects, 0, config.lambda_range, YAWS, limit=2)
    assert again == [s for s in steps if s.step < 2]              # seeded per step
    with pytest.raises(BaltazarError, match="needs 2 object"):
        one_box = {k: v for k, v in objects.items() if k != "box_2"}
        rd.draw_steps(spec, mdp, one_box, 0, config.lambda_range, YAWS)


def test_one_step_perceived_and_recognised(steps, diagram, config):
    """A tap on the small ball in the left slot, a box in the right one."""
    step = next(s for s in steps if s.demo == "demo1" and s.state == "small_ball|box")
    assert step.action == "TpL"
    row = rd.run_step(diagram, rd.worker_reader(diagram, config), step, config.timeout)
    assert row["status"] == "ok", row["status"]
    assert row["perceived_state"] == "small_ball|box"
    assert row["recognised"] == "tap" and row["recognised_action"] == "TpL"
    assert row["posterior"]["tap"] == max(row["posterior"].values())
    assert rd.recognised_pairs([row]) == [("small_ball|box", "TpL")]


def test_the_recognised_demonstration_csv(model, mdp, config, tmp_path):  # noqa: F811
    result = rd.recycling_demonstrations(model, out_dir=tmp_path, limit=1, workers=1,
                                         birl_steps=300, chains=1, progress=False,
                                         config=config)
    json.dumps(result)                                            # JSON-able
    for demo in rd.DEMOS:
        entry = result[demo]
        path = tmp_path / f"{demo}.csv"
        assert entry["csv"] == str(path)
        assert path.read_text().splitlines()[0] == "state,action"
        loaded = load_demonstration(path, mdp)                     # the MDP's names
        pairs = [(mdp.states[x], mdp.actions[a]) for x, a in zip(loaded.states,
                                                                  loaded.actions)]
        assert pairs == rd.recognised_pairs(entry["steps"]) and entry["n_pairs"] == 1
        step = entry["steps"][0]
        for key in ("true_state", "perceived_state", "true_action", "recognised_action",
                    "posterior"):
            assert key in step
        assert len(entry["policy"]) == 15
        assert {r["learned"] for r in entry["policy"]} <= set(mdp.actions)
    assert len(result["table54"]["rows"]) == 15


def test_cli_bad_input_is_one_clear_line(capsys, tmp_path):
    code = main(["imitate-demos", "--model", str(tmp_path / "none.json"), "--out",
                 str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "none.json" in err and "Traceback" not in err
