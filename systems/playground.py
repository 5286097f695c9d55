"""The closed loop of the design (design.md, "The closed loop"): the Baltazar station
with its stereo perception, its senses, the visual servo and the action primitives, as
one Diagram that runs a whole Fig. 5.6 trial from a command.

    playground = MakePlaygroundDiagram(load_scenario(DEFAULT_SCENARIO), meshcat=None)
    context = playground.CreateDefaultContext()          # a fresh trial
    playground.station.place_object_on_table(context, "box_blue_small", xy)
    playground.GetInputPort("command").FixValue(context, [GRASP, 0.04, trial])
    Simulator(playground, context).AdvanceTo(...)        # until "done"

Systems (named, so `playground.GetSubsystemByName(...)` finds them):
  "station"      BaltazarStation (systems/station.py)
  "perception"   ObjectPerception on both eyes' colour images and poses, at
                 `params.perception_hz`; it tells Baltazar's hand by the palm's violet
                 (`baltazar_perception_params`): not an object, its "hand_image_position"
  "hand_tracker", "tactile", "servo", "primitives"   the action loop of
                 `primitives.AddActionSystems`; the servo's "target_position" is
                 PERCEPTION's "target_position" (the stereo estimate, never ground
                 truth)
  "effects"      EffectMonitor (`PlaygroundParams.effect_monitor`): images at the
                 perception rate, object = perception's "target_image_position", hand =
                 perception's "hand_image_position" (the hand as seen, as a
                 demonstrator's glove is; the same frame, so the object-hand velocity has
                 no lag between them); contact = the TactileSensor, at `tactile_hz`;
                 window = the primitives'
  "features"     FeatureRecorder: the mean of the target's descriptors over the
                 primitives' "record_features" window (Fig. 5.6: the Init ->
                 Approach transition, hand away from the object)

Ports of the playground
  input   "command" 3          [action, λ, sequence] (see systems.primitives)
  outputs "objects"            perception's PerceivedObject tuple (last frame)
          "target_position" 3  perception's stereo estimate of the target (m)
          "effects" 4          [obj_vel, hand_vel, obj_hand_vel, contact]
                               (perception.effects.EFFECT_NAMES)
          "features" 22        mean target descriptors (DESCRIPTOR_NAMES), NaN
                               before any frame was recorded
          "feature_frames" 1   frames averaged into "features"
          "phase", "done", "record_features", "window", "sequence"   1 each, the
                               primitives' outputs of the same names
          "left_eye.rgb", "right_eye.rgb", "left_eye.X_WC", "right_eye.X_WC"
                               the station's images and camera poses (for
                               recordings and figures; rendered only when read)

All state is in the Context (the systems' own discrete / abstract states), so one
diagram serves every trial with a fresh context, and a trial is a deterministic
function of its context and command.

Perception rate. The cameras render on demand, so the perception rate is the camera
rate, and it is a large share of a trial's cost (two software-GL renders, ~8 ms each,
and two segmentations, ~1.5 ms each, per frame). `PlaygroundParams.perception_hz`
defaults to 10 Hz, chosen by measuring 12 trials at 10 and 15 Hz: the same phase
durations and outcomes, effect descriptors within ~10-20% of each other (contact
within one frame), and 15 Hz costs 22% more wall time (1.7x against 2.05x
realtime). At 10 Hz the 0.3 s feature window holds 3 frames and a tap's effect window
(~0.75 s, the shortest) 7. Touch is sampled at 100 Hz (`tactile_hz`): a tap strikes a
ball for 20-80 ms. It costs 2.4% of a trial's CPU time (1.721 against 1.681 s with touch
sampled with the frames: `python benchmarks/bench_exploration.py --tactile-peer`).
"""

from __future__ import annotations

import copy
import dataclasses
import typing

import numpy as np

from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.pipeline import HandMarker, PerceptionParams
from systems.effects import EffectMonitor, whole_steps
from systems.perception import ObjectPerception
from systems.primitives import ActionSystems, AddActionSystems, PrimitiveParams
from systems.scenario import EYES, HAND_HUE_DEG, Scenario
from systems.servo import ServoParams
from systems.station import BaltazarStation, MakeBaltazarStation


def exploration_primitive_params() -> PrimitiveParams:
    """The primitives' timings for exploration: PrimitiveParams' defaults but
    - approach_timeout 2 s per stage (not 4): an unobstructed approach takes 1-1.5 s
      in all (via stage ~1 s, pre-action stage ~0.3 s); a stage that has not
      converged by 2 s is blocked (the hand on a big object, or a pre-action pose
      inside the object for a low λ) and waiting longer only costs time;
    - via_height 0.12 m (not 0.08): the hand passes over the biggest objects (10 cm)
      on its way to the via point instead of knocking them over before the action;
    - approach_speed 0.3 m/s (not 0.2);
    - hand_touch wide open ([-0.5, -0.3, -0.5, -0.3], not [-0.3, 0, -0.3, 0]): the
      palm's pad comes down on the object between the spread fingers and presses it,
      where the default posture lands the fingertips on the big boxes' tops (measured
      when only the pads were tactile, on the 10 sizes x shapes at λ = 3 cm: pad
      contact on 7 of them, against 6); the smallest objects fit between the spread
      fingers untouched.
    """
    return dataclasses.replace(PrimitiveParams(), approach_timeout=2.0, via_height=0.12,
                               approach_speed=0.3,
                               hand_touch=[-0.5, -0.3, -0.5, -0.3])


def exploration_servo_params() -> ServoParams:
    """The servo for exploration: ServoParams' defaults but a gain of 8/s (not 4/s),
    so that the hand's exponential approach of its goal ends in half the time (a
    stage converges on a 1 cm tolerance 0.3 s sooner); measured stable on the
    station (no overshoot beyond the tolerance, same grasp / tap / touch outcomes)."""
    return dataclasses.replace(ServoParams(), gain=8.0)


def baltazar_perception_params() -> PerceptionParams:
    """PerceptionParams' defaults, told the colour of Baltazar's palm: its hand is not an
    object, and its effects follow the hand as the eyes see it, as they follow a
    demonstrator's glove (the same measurement of the same effects, whoever acts)."""
    return PerceptionParams(hand=HandMarker(HAND_HUE_DEG))


@dataclasses.dataclass
class PlaygroundParams:
    """What the closed loop is tuned with (plain values, so it pickles to workers)."""

    perception_hz: float = 10.0
    tactile_hz: float = 100.0             # a whole multiple of perception_hz
    tactile_threshold: float = 0.05
    servo: ServoParams = dataclasses.field(default_factory=exploration_servo_params)
    primitives: PrimitiveParams = dataclasses.field(
        default_factory=exploration_primitive_params)
    perception: PerceptionParams = dataclasses.field(default_factory=baltazar_perception_params)

    def __post_init__(self):
        if not self.perception_hz > 0:
            raise BaltazarError(f"perception_hz must be > 0, got {self.perception_hz}")
        if whole_steps(self.tactile_hz, self.perception_hz) is None:
            raise BaltazarError(f"tactile_hz must be a whole multiple of perception_hz "
                                f"({self.perception_hz}), got {self.tactile_hz}")

    def effect_monitor(self) -> EffectMonitor:
        """An EffectMonitor sampling images at perception_hz and touch at tactile_hz."""
        return EffectMonitor(1.0 / self.perception_hz,
                             contact_period_sec=1.0 / self.tactile_hz)


# ------------------------------------------------------------------------- features
@dataclasses.dataclass(frozen=True, eq=False)
class FeatureSums:
    """Running sum of the target's descriptors over the record window."""

    total: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(len(DESCRIPTOR_NAMES)))
    frames: int = 0           # frames averaged
    missed: int = 0           # frames of the window without a usable view of the target
    open: bool = False        # the window was open at the last sample


def target_object(objects, target_uv):
    """The PerceivedObject that perception chose as its target: the one whose left-eye
    centroid is the target's image position; None when the target is not in view."""
    target_uv = np.asarray(target_uv, float)
    if not objects or not np.all(np.isfinite(target_uv)):
        return None
    distances = [float(np.linalg.norm(o.uv_left - target_uv)) for o in objects]
    k = int(np.argmin(distances))
    return objects[k] if distances[k] < 1e-6 else None


class FeatureRecorder(LeafSystem):
    """Averages the target's descriptors over the "record_features" window.

    Inputs  "objects" (abstract PerceivedObject tuple), "target_image_position" 2,
            "record_features" 1 (> 0.5 while features are recorded)
    Outputs "features" 22 (DESCRIPTOR_NAMES; NaN before the first frame),
            "feature_frames" 1, "missed_frames" 1
    State: one abstract FeatureSums, updated periodically at the perception period
    (one sample per perception frame) and by a forced update. A frame counts when the
    target is in view and does not touch the image border (its shape would be cut);
    the sums restart when a window opens after a closed one (a new trial on a reused
    context is still expected to start from a fresh context).
    """

    def __init__(self, period_sec: float):
        LeafSystem.__init__(self)
        if not period_sec > 0:
            raise BaltazarError(f"FeatureRecorder: period_sec must be > 0, got {period_sec}")
        self._period = float(period_sec)
        self._objects = self.DeclareAbstractInputPort("objects", AbstractValue.Make(()))
        self._target_uv = self.DeclareVectorInputPort("target_image_position", 2)
        self._record = self.DeclareVectorInputPort("record_features", 1)
        self._state = self.DeclareAbstractState(Value[object](FeatureSums()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)
        ticket = {self.abstract_state_ticket(self._state)}
        n = len(DESCRIPTOR_NAMES)
        self.DeclareVectorOutputPort("features", n, self._calc_features,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "feature_frames", 1, lambda context, output: output.SetAtIndex(
                0, float(self.sums(context).frames)), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "missed_frames", 1, lambda context, output: output.SetAtIndex(
                0, float(self.sums(context).missed)), prerequisites_of_calc=ticket)

    def sums(self, context) -> FeatureSums:
        return context.get_abstract_state(self._state).get_value()

    def _update(self, context, state):
        sums = self.sums(context)
        is_open = (self._record.HasValue(context)
                   and float(self._record.Eval(context)[0]) > 0.5)
        if not is_open:
            if sums.open:
                state.get_mutable_abstract_state(self._state).set_value(
                    dataclasses.replace(sums, open=False))
            return
        if not sums.open:
            sums = FeatureSums(open=True)
        target = target_object(self._objects.Eval(context),
                               self._target_uv.Eval(context))
        if target is None or target.touches_border:
            sums = dataclasses.replace(sums, missed=sums.missed + 1)
        else:
            x = np.array([target.descriptors[name] for name in DESCRIPTOR_NAMES])
            sums = dataclasses.replace(sums, total=sums.total + x, frames=sums.frames + 1)
        state.get_mutable_abstract_state(self._state).set_value(sums)

    def _calc_features(self, context, output):
        sums = self.sums(context)
        if sums.frames == 0:
            output.SetFromVector(np.full(len(DESCRIPTOR_NAMES), np.nan))
        else:
            output.SetFromVector(sums.total / sums.frames)


# ------------------------------------------------------------------------- diagram
def AddPerception(builder, station, actions, period_sec: float, perception_params=None):
    """ObjectPerception on both eyes, told where Baltazar's hand is, steering the servo to
    the perceived target: the one wiring of vision into the action loop."""
    perception = builder.AddNamedSystem("perception", ObjectPerception.FromCameraInfo(
        station.camera_info("left_eye"), period_sec=period_sec, params=perception_params,
        table_z=station.X_WT().translation()[2]))
    for eye in EYES:
        for what in ("rgb", "X_WC"):
            builder.Connect(station.GetOutputPort(f"{eye}.{what}"),
                            perception.GetInputPort(f"{eye}.{what}"))
    builder.Connect(actions.primitives.GetOutputPort("looking"),
                    perception.GetInputPort("looking"))
    builder.Connect(perception.GetOutputPort("target_position"),
                    actions.servo.GetInputPort("target_position"))
    return perception


def MakePlaygroundDiagram(scenario: Scenario, meshcat=None,
                          params: PlaygroundParams = None) -> "Playground":
    """The closed-loop playground Diagram for `scenario` (see the module docstring);
    the station gets the Meshcat, when given, for live viewing and recordings."""
    return Playground(scenario, meshcat, params)


class Playground(Diagram):
    """The closed-loop Diagram; holds its subsystems as attributes (no trial state)."""

    station: BaltazarStation
    perception: ObjectPerception
    effects: EffectMonitor
    features: FeatureRecorder
    actions: ActionSystems

    def __init__(self, scenario: Scenario, meshcat=None, params: PlaygroundParams = None):
        super().__init__()
        self.params = params = copy.deepcopy(params or PlaygroundParams())
        self.meshcat = meshcat
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", MakeBaltazarStation(scenario, meshcat))
        self.station = station
        actions = AddActionSystems(builder, station, params.servo, params.primitives,
                                   params.tactile_threshold)
        self.actions = actions
        period = 1.0 / params.perception_hz
        self.period = period

        perception = AddPerception(builder, station, actions, period, params.perception)
        self.perception = perception

        effects = builder.AddNamedSystem("effects", params.effect_monitor())
        for port, source in (
                ("object_image_position", perception.GetOutputPort("target_image_position")),
                ("hand_image_position", perception.GetOutputPort("hand_image_position")),
                ("contact", actions.tactile.GetOutputPort("tactile")),
                ("window", actions.primitives.GetOutputPort("window"))):
            builder.Connect(source, effects.GetInputPort(port))
        self.effects = effects

        features = builder.AddNamedSystem("features", FeatureRecorder(period))
        builder.Connect(perception.GetOutputPort("objects"), features.GetInputPort("objects"))
        builder.Connect(perception.GetOutputPort("target_image_position"),
                        features.GetInputPort("target_image_position"))
        builder.Connect(actions.primitives.GetOutputPort("record_features"),
                        features.GetInputPort("record_features"))
        self.features = features

        builder.ExportInput(actions.primitives.GetInputPort("command"), "command")
        builder.ExportOutput(perception.GetOutputPort("objects"), "objects")
        builder.ExportOutput(perception.GetOutputPort("target_position"), "target_position")
        builder.ExportOutput(effects.GetOutputPort("effects"), "effects")
        builder.ExportOutput(features.GetOutputPort("features"), "features")
        builder.ExportOutput(features.GetOutputPort("feature_frames"), "feature_frames")
        for name in ("phase", "done", "record_features", "window", "sequence"):
            builder.ExportOutput(actions.primitives.GetOutputPort(name), name)
        for eye in EYES:
            for what in ("rgb", "X_WC"):
                builder.ExportOutput(station.GetOutputPort(f"{eye}.{what}"), f"{eye}.{what}")
        builder.BuildInto(self)
        self.set_name("baltazar_playground")

    def set_up_trial(self, context, name: str, xy, yaw_deg: float = 0.0) -> None:
        """In a fresh (root) `context`: every object parked but `name`, put at rest on
        the table at `xy` (table-top frame) and `yaw_deg`; the parked objects are then
        taken out of the cameras' render engines *in this context*
        (`hide_parked_objects`)."""
        self.station.park_all_objects(context)
        self.station.place_object_on_table(context, name, xy, yaw_deg)
        self.hide_parked_objects(context, keep=(name,))

    def hide_parked_objects(self, context, keep=()) -> None:
        """Removes the perception role of every object but `keep` in this (root)
        context's SceneGraph: parked objects are out of the eyes' view anyway, but each
        perception geometry costs a render-engine pose update at every physics step
        and a little at every render (measured: the 40-object pool's physics runs at
        ~4.6x realtime with them, ~5.6x without). The model keeps the roles: a new
        context has them all again."""
        from pydrake.geometry import Role
        plant, scene_graph = self.station.plant, self.station.scene_graph
        sg_context = scene_graph.GetMyMutableContextFromRoot(context)
        inspector = scene_graph.model_inspector()
        source = plant.get_source_id()
        for other in self.station.object_names():
            if other in keep:
                continue
            body = self.station.object_body(other)
            frame = plant.GetBodyFrameIdOrThrow(body.index())
            for gid in inspector.GetGeometries(frame, Role.kPerception):
                scene_graph.RemoveRole(sg_context, source, gid, Role.kPerception)

    @property
    def primitives(self):
        return self.actions.primitives

    def port_value(self, context, name: str):
        """An output port of the playground in its (root) context (a copy for vectors)."""
        value = self.GetOutputPort(name).Eval(context)
        return value.copy() if isinstance(value, np.ndarray) else value

    def feature_dict(self, context) -> typing.Dict[str, float]:
        """The recorded mean descriptors as {DESCRIPTOR_NAMES: value}."""
        return dict(zip(DESCRIPTOR_NAMES, self.port_value(context, "features").tolist()))
