"""The recycling game of §5.5.3 (Fig. 5.13, Fig. 5.15) as one closed-loop Diagram: Baltazar
plays a task policy with its own eyes and hand, and an external agent takes away the big
balls it touches.

    game = MakeRecyclingDiagram(load_scenario(RECYCLING_SCENARIO), policy, spec,
                                discretizer, kinds)       # kinds: kind -> object names
    context = game.CreateDefaultContext()                 # a fresh game
    game.set_up(context, {"box_1": ("left", -12.0)})      # object -> (slot, yaw)
    Simulator(game, context).AdvanceTo(...)               # until "status" is not playing

A grasped box is carried into the bin, a tapped small ball rolls off the table, a
touched big ball is carried away by the agent. The referee judges from outside.
"""

import copy
import dataclasses
import typing

import numpy as np

from pydrake.systems.framework import DiagramBuilder

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.taskspec import TaskSpec
from systems.external_agent import AgentParams, BigBallRemover
from systems.loop import AddBaltazarLoop, LoopDiagram
from systems.playground import PlaygroundParams, load_playground_params
from systems.policy_block import PolicySystem
from systems.referee import BIN_MODEL
from systems.scenario import EYES, RECYCLING_SCENARIO, load_settings
from systems.station import MakeBaltazarStation

REMOVED_KIND = "big_ball"    # the kind the external agent takes away once touched


@dataclasses.dataclass
class RecyclingParams:
    """What the game is tuned with (plain values: it pickles to workers); the game's are
    recycling.yaml's `recycling:` section (`load_recycling_params`)."""

    playground: PlaygroundParams = dataclasses.field(default_factory=PlaygroundParams)
    # The hand point (world offsets from the bin's origin, the centre of its bottom) where a
    # grasp opens the hand: 2 cm from the centre towards the table, 30 cm above the rim.
    carry_above_bin: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.02, 0.90])
    agent: AgentParams = dataclasses.field(default_factory=AgentParams)
    settle_sec: float = 0.5          # PolicySystem: the scene unchanged this long
    # PolicySystem: and no slot object moving faster in the image (px/s; still objects
    # read a few px/s, a tapped or carried ball hundreds).
    still_speed: float = 20.0
    radius: float = 0.06             # PolicySystem: an object within this of a slot
    max_steps: int = 6               # PolicySystem: actions per game at most


def load_recycling_params(path=RECYCLING_SCENARIO) -> RecyclingParams:
    """The game's settings of a scenario file: its `recycling:` section, over the
    playground's loop (`load_playground_params`)."""
    return load_settings(path, "recycling", RecyclingParams,
                         RecyclingParams(playground=load_playground_params()))


def carry_posture(station, p_W) -> np.ndarray:
    """Arm joint angles (ARM_JOINTS) putting the hand point at world point `p_W` with the
    hand pointing down (the servo's convention), nearest the home posture: inverse
    kinematics on the robot-only plant, solved once when the game is built."""
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve
    from systems.sensors import (HAND_FRAME, HAND_POINT, arm_indices, make_robot_plant,
                                 robot_base_pose)
    plant = make_robot_plant(robot_base_pose(station))
    q_index, _ = arm_indices(plant)
    home = station.initial_positions("arm")
    q0 = plant.GetPositions(plant.CreateDefaultContext())
    q0[q_index] = home
    ik = InverseKinematics(plant)
    q = ik.q()
    hand = plant.GetFrameByName(HAND_FRAME)
    p_W = np.asarray(p_W, float).reshape(3)
    ik.AddPositionConstraint(hand, HAND_POINT, plant.world_frame(), p_W - 0.005, p_W + 0.005)
    ik.AddAngleBetweenVectorsConstraint(hand, [0, 0, 1], plant.world_frame(), [0, 0, 1],
                                        0.0, 0.1)
    prog = ik.get_mutable_prog()
    others = [k for k in range(plant.num_positions()) if k not in set(q_index)]
    prog.AddBoundingBoxConstraint(q0[others], q0[others], q[others])
    prog.AddQuadraticErrorCost(np.eye(len(q_index)), home, q[q_index])
    prog.SetInitialGuess(q, q0)
    result = Solve(prog)
    if not result.is_success():
        raise BaltazarError(f"the hand cannot reach {np.round(p_W, 3).tolist()} pointing "
                            "down (RecyclingParams.carry_above_bin)")
    return np.asarray(result.GetSolution(q))[q_index]


def MakeRecyclingDiagram(scenario, policy: typing.Mapping, spec: TaskSpec, discretizer,
                         kinds: typing.Mapping[str, typing.Sequence[str]], meshcat=None,
                         params: RecyclingParams = None,
                         heights: typing.Mapping = None) -> "RecyclingGame":
    """Builds the recycling game's Diagram for `scenario`, playing a task policy.

    Args:
        scenario: the station's scenario (e.g. models/scenarios/recycling.yaml).
        policy: task state -> action, or a BIRL result's JSON.
        spec: the task the policy is for.
        discretizer: tells the object kinds from perception's descriptors.
        kinds: the spec's object kind -> the names of the scenario's objects of that kind
            (ground truth, for the agent and the referee).
        meshcat: a Meshcat for the station; None: none.
        params: what the game is tuned with; None: `load_recycling_params()`.
        heights: λ per action or per (action, kind), as PolicySystem takes them (e.g.
            `heights_from_model`); None: POLICY_HEIGHTS.

    Returns:
        The RecyclingGame.
    """
    return RecyclingGame(scenario, policy, spec, discretizer, kinds, meshcat, params,
                         heights)


class RecyclingGame(LoopDiagram):
    """Baltazar's loop (`AddBaltazarLoop`; its gaze rests on the slots between actions, so
    that the policy sees the slots, not a ball rolling away) commanded by the policy
    block (a grasp carries what it lifted over the bin,
    `carry_posture`), with the external agent ("agent", BigBallRemover on the
    `REMOVED_KIND` objects) in the scene. No game state: one diagram serves every game
    with a fresh context. The referee (systems.referee) judges from outside.

    Outputs  "objects" (perception's), "task_state", "status", "done", "steps" (the
             PolicySystem's), "phase" (the primitives'), "agent.mode", "agent.ball",
             "agent.removed", "left_eye.rgb", "right_eye.rgb"

    Args:
        scenario: the station's scenario; it must have the spec's slots and the objects
            `kinds` names.
        policy: task state -> action, or a BIRL result's JSON.
        spec: the task the policy is for.
        discretizer: tells the object kinds from perception's descriptors.
        kinds: the spec's object kind -> the names of the scenario's objects of that kind.
        meshcat: a Meshcat for the station; None: none.
        params: what the game is tuned with (copied); None: `load_recycling_params()`.
        heights: λ per action or per (action, kind) (see PolicySystem); None:
            POLICY_HEIGHTS.
    """

    def __init__(self, scenario, policy, spec: TaskSpec, discretizer, kinds, meshcat=None,
                 params: RecyclingParams = None, heights=None):
        super().__init__()
        self.params = params = copy.deepcopy(params or load_recycling_params())
        self.spec = spec
        self.meshcat = meshcat
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", MakeBaltazarStation(scenario, meshcat))
        missing = [s for s in spec.slots if s not in station.scenario.slots]
        if missing:
            raise BaltazarError(f"the scenario has no slot(s) {missing} of task "
                                f"{spec.name!r} (it has {sorted(station.scenario.slots)})")
        self.kinds = {k: list(kinds.get(k, ())) for k in spec.objects}
        unknown = sorted({n for names in self.kinds.values() for n in names}
                         - set(station.object_names()))
        if unknown:
            raise BaltazarError(f"the scenario has no object(s) {unknown}")
        station_context = station.CreateDefaultContext()
        self.eyes_xy = np.mean([station.camera_pose(station_context, e).translation()[:2]
                                for e in EYES], axis=0)
        plant = station.plant
        bin_origin = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), plant.GetBodyByName(
            BIN_MODEL, plant.GetModelInstanceByName(BIN_MODEL))).translation()
        self.carry_point = bin_origin + np.asarray(params.carry_above_bin, float)
        loop_params = dataclasses.replace(params.playground, primitives=dataclasses.replace(
            params.playground.primitives,
            carry_posture=list(carry_posture(station, self.carry_point))))
        workspace = np.mean([station.slot_position(s) for s in spec.slots], axis=0)
        self.loop = loop = AddBaltazarLoop(builder, station, loop_params, workspace=workspace)
        primitives = loop.primitives

        slots = {s: station.slot_position(s) for s in spec.slots}
        block = builder.AddNamedSystem("policy", PolicySystem(
            policy, spec, slots, discretizer, heights=heights, radius=params.radius,
            settle_sec=params.settle_sec, still_speed=params.still_speed,
            max_steps=params.max_steps))
        self.policy = block
        builder.Connect(loop.perception.GetOutputPort("objects"), block.GetInputPort("objects"))
        for name in ("done", "sequence"):
            builder.Connect(primitives.GetOutputPort(name), block.GetInputPort(name))
        builder.Connect(block.GetOutputPort("command"), primitives.GetInputPort("command"))
        builder.Connect(block.GetOutputPort("target_id"),
                        loop.perception.GetInputPort("target_id"))

        agent = builder.AddNamedSystem("agent", BigBallRemover.FromStation(
            station, self.kinds.get(REMOVED_KIND, ()), params.agent))
        self.agent = agent
        for port, source in (("command", block.GetOutputPort("command")),
                             ("phase", primitives.GetOutputPort("phase")),
                             ("tactile", loop.tactile.GetOutputPort("tactile")),
                             ("hand_position", loop.hand.GetOutputPort("hand_position")),
                             ("body_poses", station.GetOutputPort("body_poses")),
                             ("body_spatial_velocities",
                              station.GetOutputPort("body_spatial_velocities"))):
            builder.Connect(source, agent.GetInputPort(port))
        builder.Connect(agent.GetOutputPort("spatial_forces"),
                        station.GetInputPort("applied_spatial_force"))

        builder.ExportOutput(loop.perception.GetOutputPort("objects"), "objects")
        for name in ("task_state", "status", "done", "steps"):
            builder.ExportOutput(block.GetOutputPort(name), name)
        builder.ExportOutput(primitives.GetOutputPort("phase"), "phase")
        for name in ("mode", "ball", "removed"):
            builder.ExportOutput(agent.GetOutputPort(name), f"agent.{name}")
        for eye in EYES:
            builder.ExportOutput(station.GetOutputPort(f"{eye}.rgb"), f"{eye}.rgb")
        builder.BuildInto(self)
        self.set_name("baltazar_recycling")

    # ------------------------------------------------------------------ set-up
    def set_up(self, context, placements: typing.Mapping[str, tuple]) -> None:
        """Sets up a game in a fresh (root) context.

        Every object is parked but those of `placements`, put at rest in their slots.

        Args:
            context: a fresh root context of this diagram.
            placements: object name -> (slot, yaw_deg); yaw in degrees.
        """
        self.station.park_all_objects(context)
        for name, (slot, yaw) in placements.items():
            self.station.place_object_in_slot(context, name, slot, yaw)

    def facing_yaw_range(self, slot: str, yaw_range, reference_xy) -> tuple[float, float]:
        """The yaws that turn an object in `slot` to the eyes as it was elsewhere.

        `yaw_range` turned by the angle between `slot` and `reference_xy` as the eyes see
        them (their bearing from the eyes' midpoint at the initial posture): a box in
        `slot` then turns the same faces to the eyes as it did at `reference_xy`.

        Args:
            slot: one of the scenario's slots.
            yaw_range: (low, high) yaws an object had at `reference_xy` (degrees, table
                frame).
            reference_xy: where it had them (m, table-top frame; e.g. exploration's
                region centre).

        Returns:
            (low, high): the turned yaw range (degrees, table frame).
        """
        station = self.station
        X_WT = station.X_WT()

        def bearing(p_W):
            d = np.asarray(p_W)[:2] - self.eyes_xy
            return np.degrees(np.arctan2(d[1], d[0]))

        turn = bearing(station.slot_position(slot)) - bearing(
            X_WT @ np.array([reference_xy[0], reference_xy[1], 0.0]))
        return float(yaw_range[0] + turn), float(yaw_range[1] + turn)
