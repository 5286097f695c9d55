"""Baltazar's closed loop, built in one place: around a BaltazarStation already in a
DiagramBuilder, `AddBaltazarLoop` adds the action systems, stereo perception, the gaze,
the effect monitor and the feature recorder, and wires them to each other.

    station = builder.AddNamedSystem("station", MakeBaltazarStation(scenario, meshcat))
    loop = AddBaltazarLoop(builder, station, load_playground_params())

Systems (named, so `diagram.GetSubsystemByName(...)` finds them): "primitives", "servo",
"tactile", "hand_tracker" (`primitives.AddActionSystems`), "perception"
(ObjectPerception on both eyes; the servo's target is its stereo estimate, never ground
truth), "gaze" (systems.gaze.Gaze), "effects" (EffectMonitor: object and hand as the
eyes see them, contact from the TactileSensor, the primitives' window) and "features"
(FeatureRecorder over the primitives' "record_features" window).

What an experiment plugs in, on the returned systems' ports: the primitives' "command",
perception's "target_id" (optional: the largest object), the gaze's "hold" (optional) and
the station's "applied_spatial_force" (optional). `LoopDiagram` is the base of the
diagrams built on it.
"""

import typing

import numpy as np

from pydrake.systems.framework import Diagram

from systems.features import FeatureRecorder
from systems.gaze import Gaze
from systems.perception import ObjectPerception
from systems.primitives import AddActionSystems
from systems.scenario import EYES


class BaltazarLoop(typing.NamedTuple):
    """The systems of Baltazar's loop, as `AddBaltazarLoop` added them to a builder.

    Attributes:
        station: the BaltazarStation the loop is built around.
        primitives: the ActionPrimitives ("primitives").
        servo: the VisualServoController ("servo").
        tactile: the TactileSensor ("tactile").
        hand: the HandTracker ("hand_tracker").
        perception: ObjectPerception on both eyes ("perception").
        gaze: the Gaze between perception and the servo ("gaze").
        effects: the EffectMonitor ("effects").
        features: the FeatureRecorder ("features").
        period: the perception (camera) period (s).
    """

    station: typing.Any            # systems.station.BaltazarStation
    primitives: typing.Any         # systems.primitives.ActionPrimitives
    servo: typing.Any
    tactile: typing.Any
    hand: typing.Any               # the HandTracker
    perception: ObjectPerception
    gaze: Gaze
    effects: typing.Any            # systems.effects.EffectMonitor
    features: FeatureRecorder
    period: float                  # s, the perception (camera) period


def AddBaltazarLoop(builder, station, params, workspace=None,
                    record_features=None) -> BaltazarLoop:
    """Adds Baltazar's loop around `station` (already in `builder`) and wires it.

    Args:
        builder: the DiagramBuilder that holds `station`.
        station: the BaltazarStation, already added to `builder`.
        params: what the loop is tuned with (a systems.playground.PlaygroundParams).
        workspace: where the gaze rests between actions (world point, m); None: on the
            target.
        record_features: the output port whose window the features are recorded over;
            None: the primitives' "record_features".

    Returns:
        The BaltazarLoop of the added systems (their free inputs are listed in the
        module docstring).
    """
    actions = AddActionSystems(builder, station, params.servo, params.primitives,
                               params.tactile_threshold)
    primitives = actions.primitives
    period = 1.0 / params.perception_hz
    perception = builder.AddNamedSystem("perception", ObjectPerception.FromCameraInfo(
        station.camera_info("left_eye"), period_sec=period, params=params.perception,
        table_z=station.X_WT().translation()[2]))
    for eye in EYES:
        for what in ("rgb", "X_WC"):
            builder.Connect(station.GetOutputPort(f"{eye}.{what}"),
                            perception.GetInputPort(f"{eye}.{what}"))
    builder.Connect(primitives.GetOutputPort("looking"), perception.GetInputPort("looking"))

    gaze = builder.AddNamedSystem("gaze", Gaze(workspace))
    builder.Connect(perception.GetOutputPort("target_position"),
                    gaze.GetInputPort("target_position"))
    for name in ("track_target", "phase"):
        builder.Connect(primitives.GetOutputPort(name), gaze.GetInputPort(name))
    for name in ("target_position", "track_target"):
        builder.Connect(gaze.GetOutputPort(name), actions.servo.GetInputPort(name))

    effects = builder.AddNamedSystem("effects", params.effect_monitor())
    for port, source in (
            ("object_image_position", perception.GetOutputPort("target_image_position")),
            ("hand_image_position", perception.GetOutputPort("hand_image_position")),
            ("contact", actions.tactile.GetOutputPort("tactile")),
            ("window", primitives.GetOutputPort("window"))):
        builder.Connect(source, effects.GetInputPort(port))

    features = builder.AddNamedSystem("features", FeatureRecorder(period))
    builder.Connect(perception.GetOutputPort("objects"), features.GetInputPort("objects"))
    builder.Connect(perception.GetOutputPort("target_image_position"),
                    features.GetInputPort("target_image_position"))
    builder.Connect(record_features or primitives.GetOutputPort("record_features"),
                    features.GetInputPort("record_features"))
    return BaltazarLoop(station, primitives, actions.servo, actions.tactile, actions.hand,
                        perception, gaze, effects, features, period)


class LoopDiagram(Diagram):
    """A Diagram built around `AddBaltazarLoop`.

    `self.loop` holds the loop's systems (and `self.station` the station); no trial
    state. A subclass builds the loop in its constructor and sets `self.loop`.
    """

    loop: BaltazarLoop

    @property
    def station(self):
        """The loop's BaltazarStation."""
        return self.loop.station

    def port_value(self, context, name: str):
        """The value of one of the diagram's output ports.

        Args:
            context: a root context of this diagram.
            name: the output port's name.

        Returns:
            The port's value (a copy for vectors: a numpy array).
        """
        value = self.GetOutputPort(name).Eval(context)
        return value.copy() if isinstance(value, np.ndarray) else value
