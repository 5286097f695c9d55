"""Whole-diagram tests of the actions (Fig. 5.6): station + ActionPrimitives +
VisualServoController + TactileSensor + HandTracker, one action on one object each.

The servo's target comes from the object's true position (a small adapter reading the
station's "body_poses"), except in the last test, where ObjectPerception triangulates
it from the two eye cameras and an EffectMonitor summarises the effects. One diagram
per module, reused across tests with a fresh context each (as exploration does). How fast
the trials run: benchmarks/bench_actions.py.
"""

import time

import numpy as np
import pytest

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from systems.objects import object_half_height
from systems.primitives import (ACT, ACTIONS, DONE, GRASP_HOLD, PHASE_NAMES,
                                AddActionSystems)
from systems.scenario import EYES, ObjectPool, ObjectSpec, Scenario
from systems.station import MakeBaltazarStation

TABLE_Z = 0.70
WHERE = [-0.13, -0.16]      # table frame: the centre of the exploration region
OBJECTS = [("box", "small"), ("ball", "small"), ("ball", "big")]
SAMPLE = 0.02               # s between log samples


class TrueTargetPosition(LeafSystem):
    """Test adapter standing in for perception: the world position of the body whose
    index is on the "body_index" input, from the station's "body_poses"."""

    def __init__(self):
        LeafSystem.__init__(self)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._index = self.DeclareVectorInputPort("body_index", 1)
        self.DeclareVectorOutputPort("target_position", 3, self._calc)

    def _calc(self, context, output):
        index = int(self._index.Eval(context)[0])
        output.SetFromVector(self._poses.Eval(context)[index].translation())


def make_scenario():
    return Scenario(objects=[ObjectSpec(name=f"{shape}_{size}", shape=shape, color="blue",
                                        size=size) for shape, size in OBJECTS],
                    object_pool=ObjectPool())


class Loop:
    """A diagram around one station, its systems, and a trial runner."""

    def __init__(self, perception: bool = False):
        self.station = station = MakeBaltazarStation(make_scenario())
        builder = DiagramBuilder()
        builder.AddNamedSystem("station", station)
        self.systems = AddActionSystems(builder, station)
        self.perception = self.effects = None
        if perception:
            from systems.effects import EffectMonitor
            from systems.perception import ObjectPerception
            fps = station.scenario.cameras["left_eye"].fps
            self.perception = builder.AddNamedSystem(
                "perception", ObjectPerception.FromCameraInfo(
                    station.camera_info("left_eye"), period_sec=1.0 / fps))
            for eye in EYES:
                for what in ("rgb", "X_WC"):
                    builder.Connect(station.GetOutputPort(f"{eye}.{what}"),
                                    self.perception.GetInputPort(f"{eye}.{what}"))
            target = self.perception.GetOutputPort("target_position")
            self.effects = builder.AddNamedSystem("effects", EffectMonitor(1.0 / fps))
            for port, source in (
                    ("object_image_position",
                     self.perception.GetOutputPort("target_image_position")),
                    ("hand_image_position",
                     self.systems.hand.GetOutputPort("left_eye.hand_image_position")),
                    ("contact", self.systems.tactile.GetOutputPort("tactile")),
                    ("window", self.systems.primitives.GetOutputPort("window"))):
                builder.Connect(source, self.effects.GetInputPort(port))
        else:
            truth = builder.AddNamedSystem("truth", TrueTargetPosition())
            builder.Connect(station.GetOutputPort("body_poses"),
                            truth.GetInputPort("body_poses"))
            builder.ExportInput(truth.GetInputPort("body_index"), "object")
            target = truth.GetOutputPort("target_position")
        builder.Connect(target, self.systems.servo.GetInputPort("target_position"))
        builder.Connect(self.systems.primitives.GetOutputPort("track_target"),
                        self.systems.servo.GetInputPort("track_target"))
        builder.ExportInput(self.systems.primitives.GetInputPort("command"), "command")
        self.diagram = builder.Build()
        self.last_timing = None     # (wall s, simulated s) of the last trial

    def trial(self, name, action, lam, render=False, until=20.0):
        """Runs one action on object `name` at WHERE in a fresh context; returns the
        log (one row per SAMPLE) and the context (its wall and simulated time:
        `last_timing`)."""
        station, diagram = self.station, self.diagram
        context = diagram.CreateDefaultContext()
        station.place_object_on_table(context, name, WHERE)
        if self.perception is None:
            diagram.GetInputPort("object").FixValue(
                context, [int(station.object_body(name).index())])
        diagram.GetInputPort("command").FixValue(context, [ACTIONS[action], lam, 1])
        simulator = Simulator(diagram, context)
        simulator.Initialize()
        primitives, tactile = self.systems.primitives, self.systems.tactile
        pc = primitives.GetMyContextFromRoot(context)
        tc = tactile.GetMyContextFromRoot(context)
        plant, body = station.plant, station.object_body(name)
        rgb = [station.GetOutputPort(f"{eye}.rgb") for eye in EYES]
        sc = station.GetMyContextFromRoot(context)
        log = []
        start = time.perf_counter()
        next_frame = 0.0
        while context.get_time() < until:
            simulator.AdvanceTo(context.get_time() + SAMPLE)
            if render and context.get_time() >= next_frame - 1e-9:
                for port in rgb:           # both eyes at 15 Hz, as perception would
                    port.Eval(sc)
                next_frame += 1.0 / 15
            plant_context = plant.GetMyContextFromRoot(context)
            log.append(dict(
                t=context.get_time(), phase=int(primitives.GetOutputPort("phase").Eval(pc)[0]),
                stage=int(primitives.GetOutputPort("stage").Eval(pc)[0]),
                p=plant.EvalBodyPoseInWorld(plant_context, body).translation().copy(),
                speed=np.linalg.norm(plant.EvalBodySpatialVelocityInWorld(
                    plant_context, body).translational()),
                tactile=tactile.GetOutputPort("tactile").Eval(tc)[0],
                force=tactile.GetOutputPort("contact_force").Eval(tc)[0]))
            if primitives.GetOutputPort("done").Eval(pc)[0] == 1:
                break
        self.last_timing = (time.perf_counter() - start, context.get_time())
        return log, context


@pytest.fixture(scope="module")
def loop():
    return Loop()


def rows(log, phase, stage=None):
    return [r for r in log if r["phase"] == phase and (stage is None or r["stage"] == stage)]


def test_grasp_lifts_a_small_box_with_long_contact(loop):
    log, _ = loop.trial("box_small", "grasp", 0.02)
    assert log[-1]["phase"] == DONE
    z0 = TABLE_Z + object_half_height("box", "small")
    act = rows(log, ACT)
    assert max(r["p"][2] for r in act) > z0 + 0.05, "the box was not lifted"
    assert sum(r["tactile"] for r in act) * SAMPLE > 1.0          # s: closed, lifted, held
    held = rows(log, ACT, GRASP_HOLD)
    assert held and all(r["tactile"] == 1 and r["p"][2] > z0 + 0.04 for r in held)
    # Released in Return: back on the table, not far from where it was.
    end = log[-1]["p"]
    assert end[2] == pytest.approx(z0, abs=0.01)


def test_tap_sends_a_small_ball_off_fast_with_little_contact(loop):
    log, _ = loop.trial("ball_small", "tap", 0.0)
    assert log[-1]["phase"] == DONE
    act = rows(log, ACT)
    z0 = TABLE_Z + object_half_height("ball", "small")
    on_table = [r for r in log if r["phase"] >= ACT and abs(r["p"][2] - z0) < 0.005]
    assert max(r["speed"] for r in on_table) > 0.3        # rolling, not falling
    assert np.mean([r["tactile"] for r in act]) < 0.2
    start = loop.station.X_WT() @ np.array([*WHERE, 0.0])
    assert np.linalg.norm(log[-1]["p"][:2] - start[:2]) > 0.15   # it went away


@pytest.mark.parametrize("name", ["ball_small", "box_small"])
def test_touch_gives_contact_and_little_object_motion(loop, name):
    log, _ = loop.trial(name, "touch", 0.05)
    assert log[-1]["phase"] == DONE
    act = rows(log, ACT)
    assert sum(r["tactile"] for r in act) * SAMPLE > 0.3          # s of contact
    if name == "ball_small":
        # Nudged: it rolls on slowly (no rolling resistance), far slower than a tap.
        assert max(r["speed"] for r in log) < 0.1
    else:
        # The box is tipped a few millimetres by the fingers and falls back flat when
        # the hand lifts off (a short speed peak), and stays where it was.
        p0 = log[0]["p"]
        assert max(np.linalg.norm(r["p"] - p0) for r in log) < 0.02
        assert np.linalg.norm(log[-1]["p"] - p0) < 0.01


def test_grasp_of_the_big_ball_fails(loop):
    log, _ = loop.trial("ball_big", "grasp", 0.02)
    assert log[-1]["phase"] == DONE
    z0 = TABLE_Z + object_half_height("ball", "big")
    held = rows(log, ACT, GRASP_HOLD)
    assert held
    # Not held up at the end of the lift: not raised, or not in the hand.
    assert not all(r["tactile"] == 1 and r["p"][2] > z0 + 0.03 for r in held)


def test_one_diagram_many_trials_fresh_contexts_are_deterministic(loop):
    """The same trial twice gives the same result; another trial in between changes
    nothing (no state outside the context)."""
    first, _ = loop.trial("ball_small", "touch", 0.03)
    loop.trial("box_small", "tap", 0.02)
    again, _ = loop.trial("ball_small", "touch", 0.03)
    assert len(first) == len(again)
    assert np.allclose(first[-1]["p"], again[-1]["p"], atol=1e-9)
    assert [r["phase"] for r in first] == [r["phase"] for r in again]


def test_a_grasp_with_cameras_rendering(loop):
    """An action with both eyes rendering at 15 Hz (ground-truth target); its cost:
    benchmarks/bench_actions.py."""
    log, _ = loop.trial("box_small", "grasp", 0.02, render=True)
    assert log[-1]["phase"] == DONE


def test_grasp_with_stereo_perception_in_the_loop():
    """The servo closes the loop on ObjectPerception's stereo estimate; the
    EffectMonitor records the Act..Observe window."""
    loop = Loop(perception=True)
    log, context = loop.trial("box_small", "grasp", 0.02)
    assert log[-1]["phase"] == DONE, PHASE_NAMES[log[-1]["phase"]]
    z0 = TABLE_Z + object_half_height("box", "small")
    assert max(r["p"][2] for r in rows(log, ACT)) > z0 + 0.04
    effects = loop.effects.GetOutputPort("effects").Eval(
        loop.effects.GetMyContextFromRoot(context))
    names = loop.effects.effect_names
    contact = effects[list(names).index("contact")]
    assert np.isfinite(contact) and contact > 0.5, dict(zip(names, effects))
