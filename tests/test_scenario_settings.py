"""The scenes' settings in their scenario files (systems.scenario.load_settings): each
section read into its dataclasses with the values the runs use, bad values refused in one
line naming the file, the key and the value, the Scenario's dump unchanged by them, cache
keys from their typed dump, and a table explored before the settings moved to the YAML
still resuming."""

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import pytest
from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load

from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments import demonstration as dm
from baltazar_drake.experiments import recycling as rc
from baltazar_drake.experiments.exploration import (ExplorationSettings,
                                                    load_exploration_settings, make_config,
                                                    provenance)
from baltazar_drake.perception.pipeline import HandMarker, PerceptionParams
from baltazar_drake.trials import TrialTableWriter, sidecar_path
from systems.demonstrator import (DemonstrationParams, DemonstratorParams,
                                  load_demonstration_params)
from systems.playground import PlaygroundParams, load_playground_params
from systems.primitives import PrimitiveParams
from systems.recycling import RecyclingParams, load_recycling_params
from systems.scenario import (HAND_HUE_DEG, SCENARIOS_DIR, SETTINGS_SECTIONS, load_scenario,
                              load_settings, scenario_to_yaml)
from systems.servo import ServoParams

BEFORE = Path(__file__).parent / "data" / "explored-before-settings"   # 2 trials, seed 0

# The exploration's loop as the code built it before it moved to playground.yaml.
EXPLORATION_LOOP = PlaygroundParams(
    servo=ServoParams(gain=8.0),
    primitives=PrimitiveParams(approach_timeout=2.0, via_height=0.12, approach_speed=0.3,
                               hand_touch=[-0.5, -0.3, -0.5, -0.3]),
    perception=PerceptionParams(hand=HandMarker(HAND_HUE_DEG)))


def test_the_sections_load_the_values_the_runs_use():
    assert load_playground_params() == EXPLORATION_LOOP
    recycling = load_recycling_params()
    assert recycling == RecyclingParams(playground=dataclasses.replace(
        EXPLORATION_LOOP, primitives=dataclasses.replace(
            EXPLORATION_LOOP.primitives, via_height=0.18, lift_height=0.20)))
    for name in ("demonstration.yaml", "recycling_demonstration.yaml"):
        demonstration = load_demonstration_params(SCENARIOS_DIR / name)
        assert demonstration == DemonstrationParams(playground=EXPLORATION_LOOP)
        assert demonstration.demonstrator == DemonstratorParams()
        assert demonstration.observed_effects == ["ObjVel", "HandVel", "ObjHandVel"]
    assert load_exploration_settings() == ExplorationSettings(
        lambda_range=[0.0, 0.08], action_lambda_ranges={"grasp": [0.0, 0.04]},
        yaw_range_deg=[-30.0, 0.0], timeout=25.0, objects=[],
        actions=["grasp", "tap", "touch"])


def test_a_scene_names_only_what_it_changes(tmp_path):
    """A file without a section has the playground's; a section's values go over them."""
    path = tmp_path / "mine.yaml"
    path.write_text("random_seed: 3\n")
    assert load_playground_params(path) == EXPLORATION_LOOP
    assert load_exploration_settings(path) == load_exploration_settings()
    path.write_text("loop: {servo: {gain: 6.0}}\nexploration: {timeout: 9.0}\n")
    assert load_playground_params(path) == dataclasses.replace(
        EXPLORATION_LOOP, servo=ServoParams(gain=6.0))
    assert load_exploration_settings(path).timeout == 9.0
    assert load_exploration_settings(path).lambda_range == [0.0, 0.08]
    assert load_scenario(path).random_seed == 0          # the settings are not the Scenario's


@pytest.mark.parametrize("yaml, key, message", [
    ("loop: {servo: {gain: fast}}", "loop.servo.gain: 'fast'", "could not convert"),
    ("loop: {primitives: {via_heigth: 0.1}}", "loop.primitives.via_heigth: 0.1", "unknown"),
    ("loop: {perception: {hand: {hue_deg: [1, 2]}}}", "loop.perception.hand.hue_deg: [1, 2]",
     "non-scalar"),
    ("loop: {tactile_hz: 25.0}", "loop.tactile_hz", "multiple of perception_hz"),
    ("recycling: {playground: {perception_hz: 0}}", "recycling.playground.perception_hz",
     "must be > 0, got 0.0"),
    ("exploration: {timeout: 0}", "exploration.timeout", "must be > 0 s, got 0.0"),
    ("exploration: {action_lambda_ranges: {jump: [0.0, 0.01]}}",
     "exploration.action_lambda_ranges", "'jump' is not an action"),
    ("exploration: {lambda_range: [0.1, 0.0]}", "exploration.lambda_range",
     "low < high (m), got [0.1, 0.0]"),
])
def test_a_bad_value_is_refused_in_one_line(tmp_path, yaml, key, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml + "\n")
    section = yaml.split(":")[0]
    schema = {"loop": PlaygroundParams, "recycling": RecyclingParams,
              "exploration": ExplorationSettings}[section]
    with pytest.raises(BaltazarError) as raised:
        load_settings(path, section, schema)
    text = str(raised.value)
    assert text.startswith(f"scenario {str(path.resolve())!r}: {key}"), text
    assert message in text and "\n" not in text


def test_the_scenario_dump_is_the_station_alone():
    """The settings sections leave the Scenario, and so the provenance's dump, unchanged."""
    for path in sorted(SCENARIOS_DIR.glob("*.yaml")):
        document = yaml_load(filename=str(path))
        assert set(SETTINGS_SECTIONS) & set(document), path.name
        station = {k: v for k, v in document.items() if k not in SETTINGS_SECTIONS}
        assert (scenario_to_yaml(load_scenario(path))
                == scenario_to_yaml(load_scenario(data=yaml_dump(station)))), path.name


def test_cache_keys_hash_the_typed_settings():
    """The same settings typed alike give the same key, whatever their Python form (a
    tuple where the YAML has a list); another value, another key."""
    config = make_config()
    expected = hashlib.sha256((config.scenario_yaml + yaml_dump_typed(config.params))
                              .encode()).hexdigest()[:16]
    assert config.key() == expected
    as_tuple = dataclasses.replace(config.params, primitives=dataclasses.replace(
        config.params.primitives, hand_touch=tuple(config.params.primitives.hand_touch)))
    assert repr(as_tuple) != repr(config.params)
    assert dataclasses.replace(config, params=as_tuple).key() == config.key()
    slower = dataclasses.replace(config.params, servo=ServoParams(gain=4.0))
    assert dataclasses.replace(config, params=slower).key() != config.key()

    class Model:
        def to_json(self):
            return {"model": 1}

    demo = dm.DemonstrationConfig("scene", Model(), params=load_demonstration_params())
    game = rc.RecyclingConfig("scene", "recycling", {}, {}, {}, params=load_recycling_params())
    for c in (demo, game):
        listed = dataclasses.replace(c.params, playground=as_tuple)
        assert dataclasses.replace(c, params=listed).key() == dataclasses.replace(
            c, params=dataclasses.replace(c.params, playground=config.params)).key()


def test_a_table_explored_before_still_resumes(tmp_path):
    """The table and sidecar `explore(2, 0, 1, ...)` wrote with the settings in code: this
    code's provenance is the same but for the versions, and the run resumes."""
    table = tmp_path / "raw.csv"
    shutil.copy(BEFORE / "raw.csv", table)
    shutil.copy(BEFORE / "raw.csv.json", sidecar_path(table))
    before = json.loads(sidecar_path(table).read_text())
    now = provenance(make_config(), 0, 2)
    assert {k: v for k, v in now.items() if k != "versions"} == {
        k: v for k, v in before.items() if k != "versions"}
    writer = TrialTableWriter(table, now, resume=True)
    writer.close()
    assert writer.done == {0, 1}
    assert table.read_text() == (BEFORE / "raw.csv").read_text()


def test_make_config_takes_the_files_settings_but_those_given():
    assert make_config().params == EXPLORATION_LOOP
    assert make_config(actions=("grasp",), action_lambda_ranges=()).settings == (
        dataclasses.replace(load_exploration_settings(), actions=["grasp"],
                            action_lambda_ranges={}))
