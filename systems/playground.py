"""The exploration's playground (Fig. 5.6): Baltazar's loop (systems.loop) at the white
table, commanded from outside, one trial per fresh context.

    playground = MakePlaygroundDiagram(load_scenario(DEFAULT_SCENARIO), meshcat=None)
    context = playground.CreateDefaultContext()          # a fresh trial
    playground.station.place_alone_on_table(context, "box_blue_small", xy)
    playground.GetInputPort("command").FixValue(context, [GRASP, 0.04, trial])
    Simulator(playground, context).AdvanceTo(...)        # until "done"

`PlaygroundParams` tunes the loop; the playground's are the `loop:` section of
playground.yaml (`load_playground_params`).
"""

import copy
import dataclasses
import typing

from pydrake.systems.framework import DiagramBuilder

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.pipeline import PerceptionParams
from systems.effects import EffectMonitor, whole_steps
from systems.loop import AddBaltazarLoop, LoopDiagram
from systems.primitives import PrimitiveParams
from systems.scenario import DEFAULT_SCENARIO, EYES, Scenario, load_settings
from systems.servo import ServoParams
from systems.station import MakeBaltazarStation


@dataclasses.dataclass
class PlaygroundParams:
    """What the closed loop is tuned with (plain values, so it pickles to workers).

    A scene's are its scenario file's `loop:` section (`load_playground_params`); the
    values are checked on construction (`check`).

    Attributes:
        perception_hz: the perception rate (Hz): ObjectPerception's frames, the
            FeatureRecorder's and the EffectMonitor's image samples.
        tactile_hz: the rate the EffectMonitor samples touch at (Hz).
        tactile_threshold: the TactileSensor's threshold (N).
        servo: the VisualServoController's parameters.
        primitives: the ActionPrimitives' parameters.
        perception: ObjectPerception's parameters.
    """

    perception_hz: float = 10.0
    tactile_hz: float = 100.0             # a whole multiple of perception_hz
    tactile_threshold: float = 0.05
    servo: ServoParams = dataclasses.field(default_factory=ServoParams)
    primitives: PrimitiveParams = dataclasses.field(default_factory=PrimitiveParams)
    perception: PerceptionParams = dataclasses.field(default_factory=PerceptionParams)

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        """Raises BaltazarError unless perception_hz > 0 and tactile_hz is a whole
        multiple of it."""
        if not self.perception_hz > 0:
            raise BaltazarError(f"perception_hz must be > 0, got {self.perception_hz}")
        if whole_steps(self.tactile_hz, self.perception_hz) is None:
            raise BaltazarError(f"tactile_hz must be a whole multiple of perception_hz "
                                f"({self.perception_hz}), got {self.tactile_hz}")

    def effect_monitor(self) -> EffectMonitor:
        """An EffectMonitor sampling images at perception_hz and touch at tactile_hz."""
        return EffectMonitor(1.0 / self.perception_hz,
                             contact_period_sec=1.0 / self.tactile_hz)


def load_playground_params(path=DEFAULT_SCENARIO) -> PlaygroundParams:
    """The loop's settings of a scenario file: its `loop:` section over the playground's.

    Args:
        path: the scenario file (default: DEFAULT_SCENARIO, the playground).

    Returns:
        The checked PlaygroundParams.
    """
    return load_settings(path, "loop", PlaygroundParams)


# ------------------------------------------------------------------------- diagram
def MakePlaygroundDiagram(scenario: Scenario, meshcat=None,
                          params: PlaygroundParams = None) -> "Playground":
    """Builds the closed-loop playground Diagram for `scenario`.

    Args:
        scenario: the station's scenario (e.g. `load_scenario(DEFAULT_SCENARIO)`).
        meshcat: a Meshcat for the station, for live viewing and recordings; None: none.
        params: what the loop is tuned with; None: `load_playground_params()`.

    Returns:
        The Playground.
    """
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

    Args:
        scenario: the station's scenario.
        meshcat: a Meshcat for the station (see `MakePlaygroundDiagram`); None: none.
        params: what the loop is tuned with (copied); None: `load_playground_params()`.
    """

    def __init__(self, scenario: Scenario, meshcat=None, params: PlaygroundParams = None):
        super().__init__()
        self.params = params = copy.deepcopy(params or load_playground_params())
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

    def feature_dict(self, context) -> typing.Dict[str, float]:
        """The recorded mean descriptors of the target.

        Args:
            context: a root context of this diagram.

        Returns:
            Descriptor name (DESCRIPTOR_NAMES) -> its mean; NaN before any frame.
        """
        return dict(zip(DESCRIPTOR_NAMES, self.port_value(context, "features").tolist()))
