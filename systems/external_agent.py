"""The external agent of the recycling game (§5.5.3): "every time a large ball is touched,
it is removed from the table by an external agent".

BigBallRemover is that agent, a person across the table who watches the robot: after
Baltazar's touch on a big ball, once the hand is out of the way, it carries the ball past
the table's far edge and puts it down on the floor. The carrying is physical (applied
forces along a min-jerk path) rather than parking the ball: the robot's eyes see the ball
go, as they would see a person take it, and nothing in the scene jumps between two steps.
"""

import dataclasses
import math
import typing

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from baltazar_drake.errors import BaltazarError
from systems.applied_forces import min_jerk, spatial_force
from systems.primitives import ACT, TOUCH

WAITING, NOTED, CARRYING = 0, 1, 2

# Layout of the discrete state.
_MODE, _BALL, _T0 = 0, 1, 2
_P0 = slice(3, 6)
_REMOVED = 6
_STATE_SIZE = 7


@dataclasses.dataclass
class AgentParams:
    """Where and how fast the agent carries a ball (world frame, metres, seconds)."""

    period: float = 0.01
    reach: float = 0.06          # m: the hand point within radius + reach of the ball
    hand_clearance: float = 0.10     # m: the hand point this far from the ball's surface
    lift: float = 0.15           # m above the ball's start
    lift_sec: float = 0.5
    away_x: float = 1.10         # m, world x where the ball is put down (beyond the table)
    carry_sec: float = 1.0
    floor_clearance: float = 0.005   # m, ball bottom above the floor when let go
    lower_sec: float = 1.0
    kp: float = 400.0            # 1/s², per unit mass
    kd: float = 40.0             # 1/s, per unit mass
    max_acceleration: float = 30.0   # m/s², PD part


class Ball(typing.NamedTuple):
    """What the agent knows of a big ball (it is a person: it knows the objects)."""

    body_index: int
    radius: float
    mass: float


class BigBallRemover(LeafSystem):
    """The external agent that takes touched big balls away.

    A touch (not a grasp or a tap: the chapter's agent reacts to a touch) whose tactile
    signal is up with the hand on a big ball gets the ball noted; once the primitives are
    past ACT and the hand is `hand_clearance` from it, the agent lifts it by `lift`,
    carries it to `away_x` and lets go of it at rest `floor_clearance` above the floor,
    while the arm is still on its way home, so that the robot sees the ball leave.
    Carrying: a PD on the ball's centre along a min-jerk path, plus gravity compensation.

    Inputs   "command" 3, "phase" 1  the primitives' (systems.primitives)
             "tactile" 1             the TactileSensor's (> 0.5: contact)
             "hand_position" 3       the HandTracker's
             "body_poses", "body_spatial_velocities"  the station's
    Outputs  "spatial_forces"        (abstract) ExternallyAppliedSpatialForce list
             "mode" 1                WAITING 0, NOTED 1, CARRYING 2
             "ball" 1                BodyIndex of the ball noted or carried, -1 if none
             "removed" 1             how many balls it has carried away
    State: [mode, ball, carry start time, ball start position (3), removed], a periodic
    (`period`) and a forced discrete update.

    Args:
        balls: the big balls it removes.
        gravity: the world's gravity vector (m/s²).
        floor_z: the world height of the floor's surface (m).
        params: where and how fast it carries a ball (copied); None: `AgentParams()`.
    """

    def __init__(self, balls: typing.Sequence[Ball], gravity, floor_z: float = 0.0,
                 params: AgentParams = None):
        LeafSystem.__init__(self)
        self._p = p = dataclasses.replace(params or AgentParams())
        if not p.period > 0 or min(p.lift_sec, p.carry_sec, p.lower_sec) <= 0:
            raise BaltazarError("AgentParams: period and the segment durations must be > 0")
        self._balls = {int(b.body_index): Ball(int(b.body_index), float(b.radius),
                                               float(b.mass)) for b in balls}
        self._gravity = np.asarray(gravity, float).reshape(3)
        self._floor_z = float(floor_z)

        self._command = self.DeclareVectorInputPort("command", 3)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self._tactile = self.DeclareVectorInputPort("tactile", 1)
        self._hand = self.DeclareVectorInputPort("hand_position", 3)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))

        x0 = np.full(_STATE_SIZE, np.nan)
        x0[[_MODE, _BALL, _REMOVED]] = [WAITING, -1, 0]
        self._xd = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(p.period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)

        state = {self.discrete_state_ticket(self._xd)}
        for name, k in (("mode", _MODE), ("ball", _BALL), ("removed", _REMOVED)):
            self.DeclareVectorOutputPort(
                name, 1, lambda context, output, k=k: output.SetAtIndex(
                    0, self._state(context)[k]), prerequisites_of_calc=state)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_forces,
            prerequisites_of_calc=state | {self.time_ticket(), self._poses.ticket(),
                                           self._velocities.ticket()})

    @staticmethod
    def FromStation(station, names: typing.Iterable[str],
                    params: AgentParams = None) -> "BigBallRemover":
        """An agent for some of a station's objects.

        The floor is the world's z = 0 (models/playground/floor.sdf).

        Args:
            station: the BaltazarStation the balls are in.
            names: the objects it removes (the recycling game's big balls).
            params: as the constructor's; None: `AgentParams()`.

        Returns:
            The BigBallRemover.
        """
        from systems.objects import object_extent, object_mass
        balls = []
        for name in names:
            o = station.objects[name]
            balls.append(Ball(int(o.body_index), object_extent(o.size) / 2,
                              object_mass(o.shape, o.size)))
        return BigBallRemover(balls, station.plant.gravity_field().gravity_vector(),
                              params=params)

    # ------------------------------------------------------------------ state
    @property
    def params(self) -> AgentParams:
        return dataclasses.replace(self._p)

    @property
    def balls(self) -> dict[int, Ball]:
        return dict(self._balls)

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._xd).get_value()

    def mode(self, context) -> int:
        """What the agent is doing.

        Args:
            context: a context of this system.

        Returns:
            WAITING 0, NOTED 1 or CARRYING 2.
        """
        return int(self._state(context)[_MODE])

    def removed(self, context) -> int:
        """How many balls the agent has carried away.

        Args:
            context: a context of this system.

        Returns:
            The number of balls removed so far.
        """
        return int(self._state(context)[_REMOVED])

    def _scalar(self, port, context) -> float:
        if not port.HasValue(context):
            raise BaltazarError(f"BigBallRemover: input port {port.get_name()!r} is not "
                                "connected")
        return float(port.Eval(context)[0])

    def _hand_distance(self, context, index: int) -> float:
        """Distance from the robot's hand point to the surface of ball `index`."""
        hand = np.asarray(self._hand.Eval(context), float)
        if not np.all(np.isfinite(hand)):
            return math.inf
        p = self._poses.Eval(context)[index].translation()
        return float(np.linalg.norm(p - hand)) - self._balls[index].radius

    def _touched_ball(self, context) -> int:
        """The big ball under the robot's hand, -1 when none is within reach."""
        d = {i: self._hand_distance(context, i) for i in self._balls}
        near = [i for i in d if d[i] <= self._p.reach]
        return min(near, key=d.get) if near else -1

    def _update(self, context, discrete_state):
        x = self._state(context).copy()
        mode = int(x[_MODE])
        t = context.get_time()
        if mode == WAITING:
            touching = (int(round(self._scalar(self._command, context))) == TOUCH
                        and int(round(self._scalar(self._phase, context))) == ACT
                        and self._scalar(self._tactile, context) > 0.5)
            ball = self._touched_ball(context) if touching else -1
            if ball < 0:
                return
            x[_MODE], x[_BALL] = NOTED, ball
        elif mode == NOTED:
            if (int(round(self._scalar(self._phase, context))) == ACT
                    or self._hand_distance(context, int(x[_BALL])) < self._p.hand_clearance):
                return
            x[_MODE], x[_T0] = CARRYING, t
            x[_P0] = self._poses.Eval(context)[int(x[_BALL])].translation()
        elif mode == CARRYING:
            if t - x[_T0] < self.carry_duration() - 1e-9:
                return
            x[_MODE], x[_BALL], x[_T0], x[_P0] = WAITING, -1, np.nan, np.nan
            x[_REMOVED] += 1
        discrete_state.set_value(self._xd, x)

    # ------------------------------------------------------------------ the carry
    def carry_duration(self) -> float:
        """How long one carry takes: up, across, down (s)."""
        p = self._p
        return p.lift_sec + p.carry_sec + p.lower_sec

    def waypoints(self, p0, radius: float) -> list[tuple[np.ndarray, float]]:
        """The carry of a ball from its start: up, across, down.

        Args:
            p0: the ball centre's start position in world (m).
            radius: the ball's radius (m).

        Returns:
            (point, duration) of each segment: its end point (world, m) and its length (s).
        """
        p = self._p
        up = np.asarray(p0, float) + [0.0, 0.0, p.lift]
        across = np.array([p.away_x, up[1], up[2]])
        down = np.array([p.away_x, up[1], self._floor_z + radius + p.floor_clearance])
        return [(up, p.lift_sec), (across, p.carry_sec), (down, p.lower_sec)]

    def reference(self, context):
        """Where the carried ball should be at the context's time.

        Args:
            context: a context of this system.

        Returns:
            (position, velocity, acceleration) of the ball's centre, desired (world); None
            when the agent carries nothing.
        """
        x = self._state(context)
        if int(x[_MODE]) != CARRYING:
            return None
        tau = context.get_time() - x[_T0]
        start = np.array(x[_P0], float)
        ball = self._balls[int(x[_BALL])]
        for goal, duration in self.waypoints(start, ball.radius):
            if tau < duration:
                s, ds, dds = min_jerk(tau / duration)
                d = goal - start
                return start + s * d, ds / duration * d, dds / duration ** 2 * d
            tau -= duration
            start = goal
        return start, np.zeros(3), np.zeros(3)

    def _calc_forces(self, context, output):
        ref = self.reference(context)
        if ref is None:
            output.set_value([])
            return
        p = self._p
        index = int(self._state(context)[_BALL])
        ball = self._balls[index]
        X_WB = self._poses.Eval(context)[index]
        V_WB = self._velocities.Eval(context)[index]
        p_d, v_d, a_d = ref
        a = p.kp * (p_d - X_WB.translation()) + p.kd * (v_d - V_WB.translational())
        norm = float(np.linalg.norm(a))
        if norm > p.max_acceleration:
            a *= p.max_acceleration / norm
        f = ball.mass * (a + a_d - self._gravity)
        output.set_value([spatial_force(index, np.zeros(3), np.zeros(3), f)])
