"""The exploration's playground (Fig. 5.6): Baltazar's loop (systems.loop) at the white
table, commanded from outside, one trial per fresh context.

    playground = MakePlaygroundDiagram(load_scenario(DEFAULT_SCENARIO), meshcat=None)
    context = playground.CreateDefaultContext()          # a fresh trial
    playground.set_up_trial(context, "box_blue_small", xy)
    playground.GetInputPort("command").FixValue(context, [GRASP, 0.04, trial])
    Simulator(playground, context).AdvanceTo(...)        # until "done"

`PlaygroundParams` tunes the loop; its defaults are the exploration's.
"""

from __future__ import annotations

import copy
import dataclasses
import typing

from pydrake.systems.framework import DiagramBuilder

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.pipeline import HandMarker, PerceptionParams
from systems.effects import EffectMonitor, whole_steps
from systems.loop import AddBaltazarLoop, LoopDiagram
from systems.primitives import PrimitiveParams
from systems.scenario import EYES, HAND_HUE_DEG, Scenario
from systems.servo import ServoParams
from systems.station import MakeBaltazarStation


def exploration_primitive_params() -> PrimitiveParams:
    """The primitives' timings for exploration: PrimitiveParams' defaults but
    - approach_timeout 2 s per stage (not 4): an unobstructed approach takes well under
      that, and a stage not converged by then is blocked (the hand on a big object, or
      a pre-action pose inside the object for a low λ): waiting longer only costs time;
    - via_height 0.12 m (not 0.08): the hand passes over the biggest objects (10 cm)
      on its way to the via point instead of knocking them over before the action;
    - approach_speed 0.3 m/s (not 0.2);
    - hand_touch wide open: the palm comes down on the object between the spread
      fingers and presses it, where the default posture lands the fingertips on the
      big boxes' tops.
    """
    return dataclasses.replace(PrimitiveParams(), approach_timeout=2.0, via_height=0.12,
                               approach_speed=0.3,
                               hand_touch=[-0.5, -0.3, -0.5, -0.3])


def exploration_servo_params() -> ServoParams:
    """The servo for exploration: ServoParams' defaults but a gain of 8/s (not 4/s),
    so that the hand's exponential approach of its goal ends in half the time, still
    without overshoot beyond the tolerance on the station."""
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


# ------------------------------------------------------------------------- diagram
def MakePlaygroundDiagram(scenario: Scenario, meshcat=None,
                          params: PlaygroundParams = None) -> "Playground":
    """The closed-loop playground Diagram for `scenario`; the station gets the Meshcat,
    when given, for live viewing and recordings."""
    return Playground(scenario, meshcat, params)


class Playground(LoopDiagram):
    """Baltazar's loop (`AddBaltazarLoop`) commanded from outside: the exploration's
    diagram. Holds its subsystems as attributes; all state is in the Context, so that a
    trial is a deterministic function of its context and command.

    Input    "command" 3           [action, λ, sequence] (systems.primitives)
    Outputs  "objects"             perception's PerceivedObject tuple (last frame)
             "target_position" 3   perception's stereo estimate of the target (m)
             "effects" 4           EFFECT_NAMES [obj_vel, hand_vel, obj_hand_vel, contact]
             "features" 22         mean target descriptors (DESCRIPTOR_NAMES), NaN before
                                   any frame was recorded
             "feature_frames" 1    frames averaged into "features"
             "phase", "done", "record_features", "window", "sequence"  the primitives'
             "<eye>.rgb", "<eye>.X_WC"  the station's (rendered only when read)
    """

    def __init__(self, scenario: Scenario, meshcat=None, params: PlaygroundParams = None):
        super().__init__()
        self.params = params = copy.deepcopy(params or PlaygroundParams())
        self.meshcat = meshcat
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", MakeBaltazarStation(scenario, meshcat))
        self.loop = loop = AddBaltazarLoop(builder, station, params)
        builder.ExportInput(loop.primitives.GetInputPort("command"), "command")
        for name in ("objects", "target_position"):
            builder.ExportOutput(loop.perception.GetOutputPort(name), name)
        builder.ExportOutput(loop.effects.GetOutputPort("effects"), "effects")
        for name in ("features", "feature_frames"):
            builder.ExportOutput(loop.features.GetOutputPort(name), name)
        for name in ("phase", "done", "record_features", "window", "sequence"):
            builder.ExportOutput(loop.primitives.GetOutputPort(name), name)
        for eye in EYES:
            for what in ("rgb", "X_WC"):
                builder.ExportOutput(station.GetOutputPort(f"{eye}.{what}"), f"{eye}.{what}")
        builder.BuildInto(self)
        self.set_name("baltazar_playground")

    def set_up_trial(self, context, name: str, xy, yaw_deg: float = 0.0) -> None:
        """In a fresh (root) `context`: every object parked but `name`, put at rest on
        the table at `xy` (table-top frame) and `yaw_deg`, the parked ones hidden from
        the eyes in this context (`station.hide_objects_from_eyes`)."""
        self.station.park_all_objects(context)
        self.station.place_object_on_table(context, name, xy, yaw_deg)
        self.station.hide_objects_from_eyes(context, keep=(name,))

    def feature_dict(self, context) -> typing.Dict[str, float]:
        """The recorded mean descriptors as {DESCRIPTOR_NAMES: value}."""
        return dict(zip(DESCRIPTOR_NAMES, self.port_value(context, "features").tolist()))
