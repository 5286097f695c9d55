"""VisualServoController: the chapter's generic controller Θ̇ = m(Θ*, y, λ, ψ) (§5.4.1)
as a Drake LeafSystem. It brings the hand to a pose given relative to the target object
that perception estimates (closing the loop on the camera estimate), moves the arm to a
joint posture open loop, or holds it; and it keeps both eyes on the target.

Θ* is the target's estimate plus the hand offset the primitives ask (λ), y the arm's
joint state, ψ the robot's kinematics (a robot-only MultibodyPlant). A proportional hand
velocity, with the hand kept pointing down, goes through Drake's
DoDifferentialInverseKinematics into joint velocities within the joint limits, and these
are integrated into the joint command.
"""

import dataclasses
import math

import numpy as np

from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (DifferentialInverseKinematicsParameters,
                                                  DifferentialInverseKinematicsStatus,
                                                  DoDifferentialInverseKinematics)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem, ValueProducer

from baltazar_drake.errors import BaltazarError
from systems.scenario import ARM_JOINTS, HEAD_JOINTS, RobotConfig
from systems.sensors import (HAND_FRAME, HAND_POINT, ROBOT_BASE, arm_indices,
                             make_robot_plant, robot_base_pose)

HOLD, POSTURE, SERVO = 0, 1, 2
MODES = {"hold": HOLD, "posture": POSTURE, "servo": SERVO}

N_ARM = len(ARM_JOINTS)
N_HEAD = len(HEAD_JOINTS)
# Layout of the discrete state.
_Q = slice(0, N_ARM)
_HEAD = slice(N_ARM, N_ARM + N_HEAD)
_TARGET = slice(N_ARM + N_HEAD, N_ARM + N_HEAD + 3)
_HAND_ERROR = N_ARM + N_HEAD + 3
_POSTURE_ERROR = _HAND_ERROR + 1
_STATE_SIZE = _POSTURE_ERROR + 1


@dataclasses.dataclass
class ServoParams:
    period: float = 0.01            # s, update period (100 Hz)
    gain: float = 4.0               # 1/s, hand position error -> hand velocity
    rotation_gain: float = 4.0      # 1/s, hand tilt error -> angular velocity
    hand_speed: float = 0.15        # m/s, default hand speed limit in SERVO
    posture_speed: float = 1.2      # rad/s, fastest joint in POSTURE
    head_speed: float = 3.0         # rad/s, fastest head joint
    centering_gain: float = 1.0     # 1/s, pull towards the nominal posture (free yaw)
    min_hand_z: float = 0.73        # m, lowest world z of the servo goal (table + 3 cm)
    leash: float = 0.25             # rad, |arm command - measured| at most


class GazeGeometry:
    """Neck pan / tilt and eye vergences that put both eyes' optical axes through a
    point, solved in closed form on Baltazar's head: a pan axis (base z), a tilt axis
    (y) above it, and two eyes verging about their own z, symmetric about the head's
    mid-plane, whose optical axes (+x of the eye link) pass through their rotation axes.
    The numbers are read from the robot plant; another head structure raises."""

    def __init__(self, plant, X_WB: RigidTransform = None):
        def joint(name):
            return plant.GetJointByName(name)

        def offset(name):
            X = joint(name).frame_on_parent().GetFixedPoseInBodyFrame()
            if not X.rotation().IsNearlyIdentity(1e-9):
                raise BaltazarError(f"GazeGeometry: joint {name} is rotated on its parent")
            return X.translation()

        def check(ok, what):
            if not ok:
                raise BaltazarError(f"GazeGeometry: unexpected head structure ({what})")

        pan, tilt, left, right = (joint(n) for n in HEAD_JOINTS)
        check(pan.parent_body().name() == ROBOT_BASE, "neck_pan on the torso")
        check(np.allclose(pan.revolute_axis(), [0, 0, 1]), "pan about z")
        check(np.allclose(tilt.revolute_axis(), [0, 1, 0]), "tilt about y")
        check(np.allclose(left.revolute_axis(), [0, 0, -1])
              and np.allclose(right.revolute_axis(), [0, 0, 1]), "vergence about z")
        self._X_WB = RigidTransform() if X_WB is None else RigidTransform(X_WB)
        self._p_pan = offset(HEAD_JOINTS[0])
        p_tilt = offset(HEAD_JOINTS[1])
        check(np.allclose(p_tilt[:2], 0), "tilt axis above the pan axis")
        self._h_tilt = p_tilt[2]
        p_left, p_right = offset(HEAD_JOINTS[2]), offset(HEAD_JOINTS[3])
        check(np.allclose(p_left, p_right * [1, -1, 1]) and p_left[1] > 0,
              "eyes symmetric about the head's mid-plane")
        self._eye = p_left   # (forward a, half baseline b, height c) in the head frame
        for eye in ("left_eye", "right_eye"):
            X_EC = plant.GetFrameByName(f"{eye}_camera").GetFixedPoseInBodyFrame()
            check(np.allclose(X_EC.translation()[1:], 0)
                  and np.allclose(X_EC.rotation().col(2), [1, 0, 0]),
                  "optical axis along the eye's x through its centre")
        self._lower = np.array([joint(n).position_lower_limits()[0] for n in HEAD_JOINTS])
        self._upper = np.array([joint(n).position_upper_limits()[0] for n in HEAD_JOINTS])

    def angles(self, p_W) -> np.ndarray:
        """[neck_pan, neck_tilt, left_vergence, right_vergence] looking at world point
        p_W (clipped to the joint limits); NaN when p_W is not finite or too close."""
        p_W = np.asarray(p_W, float).reshape(3)
        if not np.all(np.isfinite(p_W)):
            return np.full(N_HEAD, np.nan)
        p = self._X_WB.inverse() @ p_W - self._p_pan      # in the pan joint's frame
        a, b, c = self._eye
        pan = math.atan2(p[1], p[0])
        r = math.hypot(p[0], p[1])
        h = p[2] - self._h_tilt
        rho = math.hypot(r, h)
        if rho <= abs(c) + 1e-6:
            return np.full(N_HEAD, np.nan)
        # Tilt so that the target lies in the plane of the eyes' optical axes (z = c
        # in the head frame): rho sin(tilt + phi) = c, phi = atan2(h, r).
        tilt = math.asin(c / rho) - math.atan2(h, r)
        x_head = math.cos(tilt) * r - math.sin(tilt) * h
        vergence = math.atan2(b, x_head - a)
        q = np.array([pan, tilt, vergence, vergence])
        return np.clip(q, self._lower, self._upper)


class VisualServoController(LeafSystem):
    """Visual servoing of the hand on the target estimate, and gaze.

    Inputs (optional ones, unconnected, take the default in brackets)
      "arm.state" 12           [q; v] over ARM_JOINTS (the station's)
      "target_position" 3      world estimate of the target (m), NaN unknown [unknown]
      "servo_mode" 1           HOLD 0, POSTURE 1 (to "arm_posture", open loop), SERVO 2
                               (hand point to target + "hand_target_offset") [HOLD]
      "hand_target_offset" 3   desired hand point minus target, world (m) [0]
      "hand_speed" 1           hand speed limit in SERVO (m/s) [ServoParams.hand_speed]
      "arm_posture" 6          joint goal in POSTURE (rad) [the home posture]
      "track_target" 1         > 0.5 the target follows the estimate, else it stays
                               latched (e.g. while the hand occludes the object) [1]
    Outputs (all from the state)
      "arm.position" 6         the integrated joint command, to the station
      "head.position" 4        both eyes' optical axes on the target (rate limited)
      "hand_error" 1           |Θ* - hand point| from the measured arm (m); NaN unless
                               SERVO with a known target
      "posture_error" 1        max |q - arm_posture| (rad)
      "target" 3               the (latched) target used, NaN if none
    State: [arm command (6), head command (4), latched target (3), hand error, posture
    error], a periodic (`params.period`) and a forced update; initialised to the
    measured arm posture, so the arm does not jump at the start. The robot plant's
    contexts are cache entries. Safety: the goal's height is clamped to `min_hand_z` and
    the command kept within `leash` of the measured posture (no wind-up when blocked).

    Args:
        params: gains, speed limits, period and safety limits (copied); None:
            `ServoParams()`.
        X_WB: world pose of the robot's base; None: the world origin.
        home_arm: the nominal arm posture (rad, ARM_JOINTS order): the joint centring's
            and the default "arm_posture"; None: RobotConfig's initial posture.
        home_head: the head command before any target is known (rad, HEAD_JOINTS order);
            None: RobotConfig's initial posture.
    """

    def __init__(self, params: ServoParams = None, X_WB: RigidTransform = None,
                 home_arm=None, home_head=None):
        LeafSystem.__init__(self)
        self._params = p = dataclasses.replace(params or ServoParams())
        if not p.period > 0:
            raise BaltazarError(f"ServoParams.period must be > 0, got {p.period}")
        robot = RobotConfig()
        self._home_arm = np.asarray(robot.initial_arm if home_arm is None else home_arm,
                                    float).reshape(N_ARM)
        self._home_head = np.asarray(robot.initial_head if home_head is None else
                                     home_head, float).reshape(N_HEAD)

        self._plant = plant = make_robot_plant(X_WB)
        self._gaze = GazeGeometry(plant, X_WB)
        self._hand = plant.GetFrameByName(HAND_FRAME)
        self._q_index, self._v_index = arm_indices(plant)
        joints = [plant.GetJointByName(n) for n in ARM_JOINTS]
        self._lower = np.array([j.position_lower_limits()[0] for j in joints])
        self._upper = np.array([j.position_upper_limits()[0] for j in joints])
        v_max = np.array([j.velocity_upper_limits()[0] for j in joints])
        head = [plant.GetJointByName(n) for n in HEAD_JOINTS]
        self._head_lower = np.array([j.position_lower_limits()[0] for j in head])
        self._head_upper = np.array([j.position_upper_limits()[0] for j in head])

        # Differential IK problem data (constant): limits, time step, joint centring.
        ik = DifferentialInverseKinematicsParameters(N_ARM, N_ARM)
        ik.set_time_step(p.period)
        ik.set_joint_position_limits((self._lower, self._upper))
        ik.set_joint_velocity_limits((-v_max, v_max))
        ik.set_nominal_joint_position(self._home_arm)
        ik.set_joint_centering_gain(p.centering_gain * np.eye(N_ARM))
        self._ik = ik

        # Ports.
        self._arm_state = self.DeclareVectorInputPort("arm.state", 2 * N_ARM)
        self._target = self.DeclareVectorInputPort("target_position", 3)
        self._mode = self.DeclareVectorInputPort("servo_mode", 1)
        self._offset = self.DeclareVectorInputPort("hand_target_offset", 3)
        self._speed = self.DeclareVectorInputPort("hand_speed", 1)
        self._posture = self.DeclareVectorInputPort("arm_posture", N_ARM)
        self._track = self.DeclareVectorInputPort("track_target", 1)

        x0 = np.concatenate([self._home_arm, self._home_head, np.full(3, np.nan),
                             [np.nan, np.nan]])
        self._xd = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(p.period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

        # Robot-plant contexts at the commanded and at the measured arm posture.
        plant_context = plant.CreateDefaultContext()
        self._commanded = self.DeclareCacheEntry(
            "kinematics at the arm command", ValueProducer(
                allocate=lambda: Value[object](plant_context.Clone()),
                calc=lambda context, value: self._set_arm(
                    value.get_mutable_value(),
                    context.get_discrete_state(self._xd).get_value()[_Q])),
            prerequisites_of_calc={self.discrete_state_ticket(self._xd)})
        self._measured = self.DeclareCacheEntry(
            "kinematics at the measured arm", ValueProducer(
                allocate=lambda: Value[object](plant_context.Clone()),
                calc=lambda context, value: self._set_arm(
                    value.get_mutable_value(), self._arm_state.Eval(context)[:N_ARM])),
            prerequisites_of_calc={self._arm_state.ticket()})

        state = {self.discrete_state_ticket(self._xd)}
        for name, size, part in (("arm.position", N_ARM, _Q),
                                 ("head.position", N_HEAD, _HEAD),
                                 ("hand_error", 1, slice(_HAND_ERROR, _HAND_ERROR + 1)),
                                 ("posture_error", 1,
                                  slice(_POSTURE_ERROR, _POSTURE_ERROR + 1)),
                                 ("target", 3, _TARGET)):
            self.DeclareVectorOutputPort(
                name, size,
                lambda context, output, part=part: output.SetFromVector(
                    context.get_discrete_state(self._xd).get_value()[part]),
                prerequisites_of_calc=state)

    @staticmethod
    def FromStation(station, params: ServoParams = None) -> "VisualServoController":
        """A servo for a BaltazarStation: its robot's base pose and home posture.

        Args:
            station: the BaltazarStation whose arm and head the servo commands.
            params: as the constructor's; None: `ServoParams()`.

        Returns:
            The VisualServoController.
        """
        params = dataclasses.replace(params or ServoParams())
        return VisualServoController(params, robot_base_pose(station),
                                     station.initial_positions("arm"),
                                     station.initial_positions("head"))

    # ------------------------------------------------------------------ helpers
    @property
    def params(self) -> ServoParams:
        return dataclasses.replace(self._params)

    @property
    def home_arm(self) -> np.ndarray:
        return self._home_arm.copy()

    @property
    def robot_plant(self):
        """The robot-only plant the servo's kinematics use."""
        return self._plant

    def gaze_angles(self, p_W) -> np.ndarray:
        """Head command looking at a world point (see GazeGeometry.angles).

        Args:
            p_W: the point in world (m).

        Returns:
            [neck_pan, neck_tilt, left_vergence, right_vergence] (rad), clipped to the
            joint limits; NaN when p_W is not finite or too close.
        """
        return self._gaze.angles(p_W)

    def hand_point(self, q_arm) -> np.ndarray:
        """World position of the hand point at an arm posture.

        Args:
            q_arm: arm joint positions (rad, ARM_JOINTS order).

        Returns:
            The hand point (HAND_POINT) in world (m).
        """
        plant_context = self._plant.CreateDefaultContext()
        self._set_arm(plant_context, q_arm)
        return self._hand_position(plant_context)

    def _set_arm(self, plant_context, q_arm):
        q = self._plant.GetPositions(plant_context)
        q[self._q_index] = q_arm
        self._plant.SetPositions(plant_context, q)

    def _hand_position(self, plant_context) -> np.ndarray:
        return self._plant.CalcPointsPositions(plant_context, self._hand, HAND_POINT,
                                               self._plant.world_frame()).reshape(3)

    def _input(self, port, context, default):
        if not port.HasValue(context):
            return np.asarray(default, float)
        return np.asarray(port.Eval(context), float)

    def _goal(self, target, offset):
        goal = target + offset
        goal[2] = max(goal[2], self._params.min_hand_z)
        return goal

    # ------------------------------------------------------------------ events
    def _initialize(self, context, discrete_state):
        x = context.get_discrete_state(self._xd).get_value().copy()
        if self._arm_state.HasValue(context):
            x[_Q] = np.clip(self._arm_state.Eval(context)[:N_ARM], self._lower, self._upper)
        discrete_state.set_value(self._xd, x)

    def _update(self, context, discrete_state):
        p = self._params
        dt = p.period
        x = context.get_discrete_state(self._xd).get_value().copy()
        q_cmd = x[_Q].copy()
        if not self._arm_state.HasValue(context):
            raise BaltazarError("VisualServoController: input port 'arm.state' is not "
                                "connected")
        q_meas = self._arm_state.Eval(context)[:N_ARM]
        mode = int(round(float(self._input(self._mode, context, [HOLD])[0])))
        if mode not in MODES.values():
            raise BaltazarError(f"VisualServoController: unknown servo_mode {mode}; modes "
                                f"are {MODES}")
        posture = self._input(self._posture, context, self._home_arm)
        track = float(self._input(self._track, context, [1.0])[0]) > 0.5
        estimate = self._input(self._target, context, np.full(3, np.nan))
        if track and np.all(np.isfinite(estimate)):
            x[_TARGET] = estimate
        target = x[_TARGET]
        have_target = bool(np.all(np.isfinite(target)))

        hand_error = np.nan
        if mode == POSTURE:
            step = posture - q_cmd
            largest = np.max(np.abs(step))
            if largest > p.posture_speed * dt:
                step *= p.posture_speed * dt / largest
            q_cmd = q_cmd + step
        elif mode == SERVO and have_target:
            offset = self._input(self._offset, context, np.zeros(3))
            speed = float(self._input(self._speed, context, [p.hand_speed])[0])
            goal = self._goal(target, offset)
            q_cmd = q_cmd + dt * self._servo_velocity(context, q_cmd, goal, speed)
            measured = self.get_cache_entry(self._measured.cache_index()).Eval(context)
            hand_error = float(np.linalg.norm(goal - self._hand_position(measured)))
        q_cmd = np.clip(q_cmd, q_meas - p.leash, q_meas + p.leash)
        x[_Q] = np.clip(q_cmd, self._lower, self._upper)

        # Gaze: both optical axes on the target, rate limited.
        if have_target:
            goal = self._gaze.angles(target)
            if np.all(np.isfinite(goal)):
                x[_HEAD] += np.clip(goal - x[_HEAD], -p.head_speed * dt, p.head_speed * dt)
        x[_HAND_ERROR] = hand_error
        x[_POSTURE_ERROR] = float(np.max(np.abs(q_meas - posture)))
        discrete_state.set_value(self._xd, x)

    def _servo_velocity(self, context, q_cmd, goal, speed) -> np.ndarray:
        """Arm joint velocities moving the hand point towards `goal` (at most `speed`)
        with the hand pointing down, by differential IK at the commanded posture."""
        p = self._params
        plant = self._plant
        plant_context = self.get_cache_entry(self._commanded.cache_index()).Eval(context)
        X_WH = plant.CalcRelativeTransform(plant_context, plant.world_frame(), self._hand)
        p_WP = X_WH @ HAND_POINT
        v = p.gain * (goal - p_WP)
        norm = np.linalg.norm(v)
        if norm > speed > 0:
            v *= speed / norm
        elif not speed > 0:
            v[:] = 0.0
        # Rotate the hand's z axis towards the world's (the hand points down); the
        # rotation about the world vertical is free (not constrained).
        w = p.rotation_gain * np.cross(X_WH.rotation().col(2), [0.0, 0.0, 1.0])
        J = plant.CalcJacobianSpatialVelocity(
            plant_context, JacobianWrtVariable.kV, self._hand, HAND_POINT,
            plant.world_frame(), plant.world_frame())[:, self._v_index]
        rows = [0, 1, 3, 4, 5]    # angular x, y; translational x, y, z
        V = np.concatenate([w[:2], v])
        result = DoDifferentialInverseKinematics(q_cmd, np.zeros(N_ARM), V, J[rows],
                                                 self._ik)
        if (result.status != DifferentialInverseKinematicsStatus.kSolutionFound
                or result.joint_velocities is None):
            return np.zeros(N_ARM)
        return np.asarray(result.joint_velocities).reshape(N_ARM)
