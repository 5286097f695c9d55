"""The recycling game of §5.5.3 (Fig. 5.13, Fig. 5.15) as one closed-loop Diagram: Baltazar
plays a task policy with its own eyes and hand, and an external agent takes the big balls
it touches away.

    game = MakeRecyclingDiagram(load_scenario(RECYCLING_SCENARIO), policy, spec,
                                discretizer, kinds)       # kinds: kind -> object names
    context = game.CreateDefaultContext()                 # a fresh game
    game.set_up(context, {"box_1": ("left", -12.0)})      # object -> (slot, yaw)
    Simulator(game, context).AdvanceTo(...)               # until "status" is not playing

Systems (named):
  "station"      BaltazarStation of the recycling scenario (two objects of each kind,
                 models/scenarios/recycling.yaml)
  "primitives", "servo", "tactile", "hand_tracker"   the action loop
                 (`primitives.AddActionSystems`), the grasp carrying what it lifted over
                 the bin before the hand opens (`PrimitiveParams.carry_posture`, the arm
                 posture `carry_posture` solves for the hand point at
                 `RecyclingParams.carry_above_bin`)
  "perception"   ObjectPerception steering the servo (`playground.AddPerception`); its
                 target is the object the policy acts on ("target_id")
  "policy"       PolicySystem: perceived objects -> task state -> the policy's action
  "agent"        BigBallRemover (systems/external_agent.py) on the objects of the
                 `REMOVED_KIND` kind: a touched big ball is carried off the table
  "gaze"         WorkspaceGaze between perception's "target_position" and the servo's:
                 between actions Baltazar looks at the slots, not after the object it
                 acted on (a tapped ball rolling off the table, a big ball the agent
                 carries away would take the slots out of view, and the policy would see
                 the table clear)
Which object is of which kind (`kinds`) and where a game starts are the caller's
(baltazar_drake/experiments/recycling.py stages the start states).

Physics of the three ways off the table, as the scene makes them (measured, see
baltazar_drake/experiments/recycling.py):
- grasp: the box is lifted, carried over the bin and dropped in it (the bin stands beside
  the table on the arm's side, its rim 10 cm below the table top);
- tap: the swipe goes to +y (the robot's left, `PrimitiveParams.tap_start_y/tap_end_y`)
  and a tapped small ball rolls (no rolling resistance) 0.56 m (left slot) or 0.75 m
  (right slot) to the table's left edge and falls to the floor. From the right slot the
  ball leaves at an angle (about 20° away from the robot) and passes a box or a small
  ball in the left slot, 19 cm on; a big ball there (10 cm wide) is brushed (by the
  passing ball or the hand at the end of the swipe) and, with no rolling resistance,
  rolls slowly out of its slot. The chapter's robot saw the tapped ball stay; both are
  what the task model, one slot at a time, does not know;
- touch: nothing moves; the agent carries a touched big ball past the table's far edge
  and puts it down on the floor.
A ball on the floor keeps rolling (no rolling resistance) and may roll off the floor's
edge (3 m away); `object_place` calls that "lost", after "floor".

Ports of the game
  outputs "objects" (perception's), "task_state", "status", "done" 1, "steps" 1 (the
          PolicySystem's), "phase" 1 (the primitives'), "agent.mode" 1, "agent.ball" 1,
          "agent.removed" 1, "left_eye.rgb", "right_eye.rgb"
All state is in the Context: one diagram serves every game with a fresh context.
"""

from __future__ import annotations

import copy
import dataclasses
import typing

import numpy as np

from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.taskspec import EMPTY, SLOT_SEPARATOR, TaskSpec
from systems.external_agent import AgentParams, BigBallRemover
from systems.playground import AddPerception, PlaygroundParams, exploration_primitive_params
from systems.policy_block import PolicySystem
from systems.primitives import DONE, IDLE, AddActionSystems
from systems.scenario import EYES
from systems.station import MakeBaltazarStation

REMOVED_KIND = "big_ball"    # the kind the external agent takes away once touched
BIN_MODEL, TABLE_MODEL = "bin", "table"
# Where an object is (object_place).
TABLE, AIR, BIN, FLOOR, LOST = "table", "air", "bin", "floor", "lost"
ON_TABLE_MARGIN = 0.02       # m: "on the table" = centre above the top minus this
ON_FLOOR_BELOW = 0.15        # m: "on the floor" = centre below this (the floor is z = 0)
LOST_BELOW = -0.05           # m: below the floor's surface (fell off its edge)


def recycling_primitive_params():
    """The primitives for the game: the exploration's (`exploration_primitive_params`) but
    - via_height 0.18 m (not 0.12): with two slots 19 cm apart, the way from home to the
      far (left) slot passes over the near one. Measured on the 15 start states (seed 0,
      the optimal policy of the exploration-300 model): 0.12 m cleared 13 (in big_ball|box
      the box left the right slot while the left ball was touched, in
      small_ball|small_ball the left ball was knocked out of its slot), 0.18 m all 15;
      0.25 m is too high: a tap's pre-action stage then times out above the ball and the
      swipe only pushes it;
    - lift_height 0.20 m (not 0.10): a grasp carries the box to the bin in joint space
      (open loop), whose path dips; lifted 10 cm, the carried box swept the right slot's
      box into the bin with it.
    The carry posture itself is the game's (RecyclingGame computes it from the bin)."""
    return dataclasses.replace(exploration_primitive_params(), via_height=0.18,
                               lift_height=0.20)


@dataclasses.dataclass
class RecyclingParams:
    """What the game is tuned with (plain values: it pickles to workers)."""

    playground: PlaygroundParams = dataclasses.field(
        default_factory=lambda: PlaygroundParams(primitives=recycling_primitive_params()))
    # The hand point (world offsets from the bin's origin, the centre of its bottom) where a
    # grasp opens the hand: 2 cm from the centre towards the table, 30 cm above the rim.
    carry_above_bin: list = dataclasses.field(default_factory=lambda: [0.0, 0.02, 0.90])
    agent: AgentParams = dataclasses.field(default_factory=AgentParams)
    settle_sec: float = 0.5          # PolicySystem: the scene unchanged this long
    # PolicySystem: and no slot object moving faster in the image (px/s; perceived still
    # objects measure below 2 px/s with the head still; a tapped ball or one the agent
    # carries, hundreds).
    still_speed: float = 20.0
    radius: float = 0.06             # PolicySystem: an object within this of a slot
    max_steps: int = 6               # PolicySystem: actions per game at most


def body_box(station, model: str, body: str) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned bounds (lo, hi) of a welded body's box collision geometries (the
    table's top, the bin's bottom and walls)."""
    from pydrake.geometry import Box
    plant = station.plant
    b = plant.GetBodyByName(body, plant.GetModelInstanceByName(model))
    X_WB = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), b)
    inspector = station.scene_graph.model_inspector()
    corners = []
    for gid in plant.GetCollisionGeometriesForBody(b):
        shape = inspector.GetShape(gid)
        if not isinstance(shape, Box):
            continue
        X_WG = X_WB @ inspector.GetPoseInFrame(gid)
        half = np.asarray(shape.size()) / 2
        for signs in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            corners.append(X_WG @ (signs * half))
    if not corners:
        raise BaltazarError(f"the station's {model}::{body} has no box collision geometry")
    corners = np.array(corners)
    return corners.min(axis=0), corners.max(axis=0)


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


class WorkspaceGaze(LeafSystem):
    """Where the servo's gaze (and, in its SERVO stages, the hand) goes: the perceived
    target while the primitives run an action, the task's workspace `p_W` (e.g. the middle
    of the slots) while they wait for the next one (IDLE, DONE), so that the policy sees
    the slots whenever it names the task state.

    Inputs  "target_position" 3 (ObjectPerception's), "phase" 1 (the primitives')
    Output  "target_position" 3 (for the VisualServoController); no state: a function of
            the inputs (both come from state, so there is no algebraic loop)."""

    def __init__(self, p_W, waiting_phases=(IDLE, DONE)):
        LeafSystem.__init__(self)
        self._p_W = np.asarray(p_W, float).reshape(3)
        self._waiting = tuple(int(p) for p in waiting_phases)
        self._target = self.DeclareVectorInputPort("target_position", 3)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self.DeclareVectorOutputPort("target_position", 3, self._calc)

    def _calc(self, context, output):
        waiting = int(round(float(self._phase.Eval(context)[0]))) in self._waiting
        output.SetFromVector(self._p_W if waiting else self._target.Eval(context))


def MakeRecyclingDiagram(scenario, policy: typing.Mapping, spec: TaskSpec, discretizer,
                         kinds: typing.Mapping[str, typing.Sequence[str]], meshcat=None,
                         params: RecyclingParams = None,
                         heights: typing.Mapping = None) -> "RecyclingGame":
    """The game Diagram for `scenario` (e.g. models/scenarios/recycling.yaml) playing
    `policy` (task state -> action, or a BIRL result's JSON) of task `spec`; `discretizer`
    tells the object kinds from perception's descriptors; `kinds`: the spec's object kind
    -> the names of the scenario's objects of that kind (ground truth, for the agent and
    the referee); `heights`: λ per action or per (action, kind), as PolicySystem takes
    them (e.g. `heights_from_model`)."""
    return RecyclingGame(scenario, policy, spec, discretizer, kinds, meshcat, params,
                         heights)


class RecyclingGame(Diagram):
    """The recycling game Diagram (module docstring); holds its subsystems and the scene's
    geometry as attributes, no game state."""

    def __init__(self, scenario, policy, spec: TaskSpec, discretizer, kinds, meshcat=None,
                 params: RecyclingParams = None, heights=None):
        super().__init__()
        self.params = params = copy.deepcopy(params or RecyclingParams())
        self.spec = spec
        self.meshcat = meshcat
        pp = params.playground
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", MakeBaltazarStation(scenario, meshcat))
        self.station = station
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
        self.table_box = body_box(station, TABLE_MODEL, "top")
        self.bin_box = body_box(station, BIN_MODEL, BIN_MODEL)
        bin_origin = station.plant.EvalBodyPoseInWorld(
            station.plant.CreateDefaultContext(), station.plant.GetBodyByName(
                BIN_MODEL, station.plant.GetModelInstanceByName(BIN_MODEL))).translation()
        self.carry_point = bin_origin + np.asarray(params.carry_above_bin, float)
        primitive_params = dataclasses.replace(
            pp.primitives, carry_posture=list(carry_posture(station, self.carry_point)))
        actions = AddActionSystems(builder, station, pp.servo, primitive_params,
                                   pp.tactile_threshold)
        self.actions = actions
        self.period = period = 1.0 / pp.perception_hz
        perception = AddPerception(builder, station, actions, period, pp.perception)
        self.perception = perception
        workspace = np.mean([station.slot_position(s) for s in spec.slots], axis=0)
        gaze = builder.AddNamedSystem("gaze", WorkspaceGaze(workspace))
        builder.Disconnect(perception.GetOutputPort("target_position"),
                           actions.servo.GetInputPort("target_position"))
        builder.Connect(perception.GetOutputPort("target_position"),
                        gaze.GetInputPort("target_position"))
        builder.Connect(actions.primitives.GetOutputPort("phase"), gaze.GetInputPort("phase"))
        builder.Connect(gaze.GetOutputPort("target_position"),
                        actions.servo.GetInputPort("target_position"))

        slots = {s: station.slot_position(s) for s in spec.slots}
        block = builder.AddNamedSystem("policy", PolicySystem(
            policy, spec, slots, discretizer, heights=heights, radius=params.radius,
            settle_sec=params.settle_sec, still_speed=params.still_speed,
            max_steps=params.max_steps))
        self.policy = block
        primitives = actions.primitives
        builder.Connect(perception.GetOutputPort("objects"), block.GetInputPort("objects"))
        for name in ("done", "sequence"):
            builder.Connect(primitives.GetOutputPort(name), block.GetInputPort(name))
        builder.Connect(block.GetOutputPort("command"), primitives.GetInputPort("command"))
        builder.Connect(block.GetOutputPort("target_id"), perception.GetInputPort("target_id"))

        agent = builder.AddNamedSystem("agent", BigBallRemover.FromStation(
            station, self.kinds.get(REMOVED_KIND, ()), params.agent))
        self.agent = agent
        for port, source in (("command", block.GetOutputPort("command")),
                             ("phase", primitives.GetOutputPort("phase")),
                             ("tactile", actions.tactile.GetOutputPort("tactile")),
                             ("hand_position", actions.hand.GetOutputPort("hand_position")),
                             ("body_poses", station.GetOutputPort("body_poses")),
                             ("body_spatial_velocities",
                              station.GetOutputPort("body_spatial_velocities"))):
            builder.Connect(source, agent.GetInputPort(port))
        builder.Connect(agent.GetOutputPort("spatial_forces"),
                        station.GetInputPort("applied_spatial_force"))

        builder.ExportOutput(perception.GetOutputPort("objects"), "objects")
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
        """In a fresh (root) context: every object parked but those of `placements`
        (name -> (slot, yaw_deg)), at rest in their slots."""
        self.station.park_all_objects(context)
        for name, (slot, yaw) in placements.items():
            self.station.place_object_in_slot(context, name, slot, yaw)

    def facing_yaw_range(self, slot: str, yaw_range, reference_xy) -> tuple[float, float]:
        """`yaw_range` (deg, table frame), the yaws an object had at `reference_xy` (table
        frame; e.g. exploration's region centre), turned by the angle between the two as
        the eyes see them (their bearing from the eyes' midpoint at the initial posture): a
        box in `slot` then turns the same faces to the eyes as it did there."""
        station = self.station
        X_WT = station.X_WT()

        def bearing(p_W):
            d = np.asarray(p_W)[:2] - self.eyes_xy
            return np.degrees(np.arctan2(d[1], d[0]))

        turn = bearing(station.slot_position(slot)) - bearing(
            X_WT @ np.array([reference_xy[0], reference_xy[1], 0.0]))
        return float(yaw_range[0] + turn), float(yaw_range[1] + turn)

    # ------------------------------------------------------------------ the referee
    def object_place(self, context, name: str) -> str:
        """Where object `name` is (ground truth): on (or above) the TABLE, within its
        edges; in the BIN, within its walls below its rim; on the FLOOR, near the floor's
        surface; LOST, fallen below it (off the floor's edge); in the AIR otherwise
        (carried, falling)."""
        p = self.station.object_pose(context, name).translation()
        lo, hi = self.table_box
        if (np.all(p[:2] >= lo[:2]) and np.all(p[:2] <= hi[:2])
                and p[2] > hi[2] - ON_TABLE_MARGIN):
            return TABLE
        lo, hi = self.bin_box
        if np.all(p[:2] >= lo[:2]) and np.all(p[:2] <= hi[:2]) and p[2] < hi[2]:
            return BIN
        if p[2] < LOST_BELOW:
            return LOST
        return FLOOR if p[2] < ON_FLOOR_BELOW else AIR

    def true_state(self, context, names: typing.Iterable[str]) -> str:
        """The task state the objects `names` make (ground truth): per slot, the kind of
        the nearest of them on the table within `params.radius` of its centre."""
        station = self.station
        kind_of = {n: k for k, names_ in self.kinds.items() for n in names_}
        contents = []
        for slot in self.spec.slots:
            centre = station.slot_position(slot)[:2]
            best, best_d = EMPTY, self.params.radius
            for name in names:
                p = station.object_pose(context, name).translation()
                d = float(np.linalg.norm(p[:2] - centre))
                if self.object_place(context, name) == TABLE and d <= best_d:
                    best, best_d = kind_of[name], d
            contents.append(best)
        return SLOT_SEPARATOR.join(contents)

    def port_value(self, context, name: str):
        """An output port in the (root) context (a copy for vectors)."""
        value = self.GetOutputPort(name).Eval(context)
        return value.copy() if isinstance(value, np.ndarray) else value

