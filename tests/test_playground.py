"""The closed-loop playground diagram (systems/playground.py): its systems and ports,
the wiring of the loop (the servo's target comes from perception), the
FeatureRecorder alone, and the per-context hiding of parked objects.

One diagram for the module (as an exploration worker holds one), fresh contexts."""

import numpy as np
import pytest

from pydrake.geometry import Role
from pydrake.systems.framework import PortDataType

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.pipeline import HandMarker, PerceivedObject
from systems.features import FeatureRecorder, target_object
from systems.playground import (MakePlaygroundDiagram, PlaygroundParams,
                                load_playground_params)
from systems.scenario import DEFAULT_SCENARIO, HAND_HUE_DEG, load_scenario

OUTPUTS = {"objects": None, "target_position": 3, "effects": 4,
           "features": len(DESCRIPTOR_NAMES), "feature_frames": 1, "phase": 1, "done": 1,
           "record_features": 1, "window": 1, "sequence": 1, "left_eye.rgb": None,
           "right_eye.rgb": None, "left_eye.X_WC": None, "right_eye.X_WC": None}


@pytest.fixture(scope="module")
def playground():
    return MakePlaygroundDiagram(load_scenario(DEFAULT_SCENARIO))


def test_ports(playground):
    assert [playground.get_input_port(i).get_name()
            for i in range(playground.num_input_ports())] == ["command"]
    assert playground.GetInputPort("command").size() == 3
    outputs = {playground.get_output_port(i).get_name(): playground.get_output_port(i)
               for i in range(playground.num_output_ports())}
    assert set(outputs) == set(OUTPUTS)
    for name, size in OUTPUTS.items():
        if size is None:
            assert outputs[name].get_data_type() == PortDataType.kAbstractValued
        else:
            assert outputs[name].size() == size, name


def test_systems_and_the_loop(playground):
    names = {playground.GetSystems()[i].get_name()
             for i in range(len(playground.GetSystems()))}
    assert {"station", "perception", "gaze", "effects", "features", "primitives", "servo",
            "tactile", "hand_tracker"} <= names
    wires = {(dst.get_name(), playground.GetSubsystemByName(dst.get_name())
              .get_input_port(i).get_name()): (src.get_name(), playground
                                                .GetSubsystemByName(src.get_name())
                                                .get_output_port(j).get_name())
             for (dst, i), (src, j) in playground.connection_map().items()}
    # The servo closes the loop on the stereo estimate, not on ground truth, through the
    # gaze (which passes it on here: no workspace, no hold).
    assert wires[("servo", "target_position")] == ("gaze", "target_position")
    assert wires[("gaze", "target_position")] == ("perception", "target_position")
    assert wires[("servo", "track_target")] == ("gaze", "track_target")
    assert wires[("gaze", "track_target")] == ("primitives", "track_target")
    assert wires[("effects", "window")] == ("primitives", "window")
    assert wires[("effects", "object_image_position")] == ("perception",
                                                           "target_image_position")
    assert wires[("effects", "contact")] == ("tactile", "tactile")
    assert wires[("features", "record_features")] == ("primitives", "record_features")
    for eye in ("left_eye", "right_eye"):
        for what in ("rgb", "X_WC"):
            assert wires[("perception", f"{eye}.{what}")] == ("station", f"{eye}.{what}")
    # The hand is the one the eyes see (the palm's colour), as a demonstrator's glove is.
    assert wires[("effects", "hand_image_position")] == ("perception", "hand_image_position")
    assert playground.params.perception.hand == HandMarker(HAND_HUE_DEG)
    assert playground.params == load_playground_params()     # playground.yaml's `loop:`
    assert playground.loop.perception.period_sec == pytest.approx(
        1.0 / playground.params.perception_hz)


def test_a_fresh_context_is_idle_with_no_features(playground):
    context = playground.CreateDefaultContext()
    assert playground.port_value(context, "phase")[0] == 0
    assert playground.port_value(context, "done")[0] == 0
    assert np.all(np.isnan(playground.port_value(context, "features")))
    assert np.all(np.isnan(playground.port_value(context, "effects")))
    assert playground.port_value(context, "objects") == ()


def test_one_object_alone_on_the_table_hides_the_others_in_that_context_only(playground):
    station = playground.station
    name = station.find_objects(shape="box", color="blue", size="small")[0]
    context = playground.CreateDefaultContext()
    station.place_alone_on_table(context, name, [-0.13, -0.16], 10.0)
    assert station.objects_above_floor(context) == [name]
    scene_graph, plant = station.scene_graph, station.plant
    inspector = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context)).inspector()

    def perceived(obj, inspector):
        frame = plant.GetBodyFrameIdOrThrow(station.object_body(obj).index())
        return inspector.NumGeometriesForFrameWithRole(frame, Role.kPerception)

    assert perceived(name, inspector) == 1
    others = [o for o in station.object_names() if o != name]
    assert all(perceived(o, inspector) == 0 for o in others)
    # The model and a new context keep every role.
    model = scene_graph.model_inspector()
    assert all(perceived(o, model) == 1 for o in station.object_names())
    fresh = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(
        playground.CreateDefaultContext())).inspector()
    assert all(perceived(o, fresh) == 1 for o in others)


def test_params_are_checked():
    with pytest.raises(BaltazarError, match="perception_hz"):
        PlaygroundParams(perception_hz=0.0)
    with pytest.raises(BaltazarError, match="tactile_hz must be a whole multiple"):
        PlaygroundParams(tactile_hz=25.0)
    monitor = PlaygroundParams(perception_hz=10.0, tactile_hz=50.0).effect_monitor()
    assert (monitor.period_sec, monitor.contact_period_sec) == (0.1, 0.02)


# ------------------------------------------------------------------------- FeatureRecorder
def _object(track, uv, value, border=False):
    descriptors = {name: value for name in DESCRIPTOR_NAMES}
    return PerceivedObject(track, descriptors, np.zeros(3), np.asarray(uv, float),
                           np.full(2, np.nan), np.zeros(2), 100, (0, 0, 10, 10), 0.0,
                           border)


def test_target_object_is_the_one_at_the_target_image_position():
    a, b = _object(1, [10, 20], 1.0), _object(2, [50, 60], 2.0)
    assert target_object((a, b), [50, 60]) is b
    assert target_object((a, b), [np.nan, np.nan]) is None
    assert target_object((a, b), [30, 30]) is None
    assert target_object((), [10, 20]) is None


def test_feature_recorder_averages_the_target_over_the_window():
    recorder = FeatureRecorder(0.1)
    context = recorder.CreateDefaultContext()
    a, b = _object(1, [10, 20], 1.0), _object(2, [50, 60], 5.0)
    recorder.GetInputPort("objects").FixValue(context, (a, b))
    window = recorder.GetInputPort("record_features")
    target = recorder.GetInputPort("target_image_position")

    def step(open_, uv):
        window.FixValue(context, [1.0 if open_ else 0.0])
        target.FixValue(context, uv)
        recorder.ExecuteForcedEvents(context)

    def features():
        return recorder.GetOutputPort("features").Eval(context)

    step(False, [10, 20])                     # closed: nothing recorded
    assert np.all(np.isnan(features()))
    step(True, [10, 20])
    recorder.GetInputPort("objects").FixValue(context, (_object(1, [10, 20], 3.0), b))
    step(True, [10, 20])
    step(True, [np.nan, np.nan])              # target out of view: missed
    np.testing.assert_allclose(features(), 2.0)
    assert recorder.GetOutputPort("feature_frames").Eval(context)[0] == 2
    assert recorder.GetOutputPort("missed_frames").Eval(context)[0] == 1
    step(False, [10, 20])                     # closed again: kept
    np.testing.assert_allclose(features(), 2.0)
    step(True, [50, 60])                      # a new window restarts the average
    np.testing.assert_allclose(features(), 5.0)
    assert recorder.GetOutputPort("feature_frames").Eval(context)[0] == 1
    # A target cut by the image border is not described.
    recorder.GetInputPort("objects").FixValue(context, (_object(2, [50, 60], 9.0, True),))
    step(True, [50, 60])
    np.testing.assert_allclose(features(), 5.0)
    assert recorder.GetOutputPort("missed_frames").Eval(context)[0] == 1
