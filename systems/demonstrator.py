"""The demonstrator (§5.3.3, §5.5.2): a second agent who grasps, taps and touches the
objects while Baltazar watches, and the systems with which Baltazar watches it.

The demonstrator is a hand across the table (models/demonstrator/hand.sdf, with a magenta
glove band). It is "the human": it knows the objects' true poses and follows a script,
tracked with applied spatial forces, so that its hand moves the objects through contact.

Demonstrator    the scripted grasp / tap / touch and the forces that carry it out.
GloveTracker    Baltazar's vision of the demonstrator's hand (the blobs of the glove's hue).
WatchTarget     which perceived object Baltazar watches (never the glove).
MakeDemonstrationDiagram  the scene on Baltazar's loop, with the affordance block.
"""

import copy
import dataclasses
import math
import typing

import numpy as np

from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.pipeline import HandMarker
from systems.applied_forces import min_jerk, spatial_force
from systems.loop import AddBaltazarLoop, LoopDiagram
from systems.playground import PlaygroundParams, load_playground_params
from systems.primitives import (ACT, ACTIONS, APPROACH, APPROACH_PRE, APPROACH_VIA, DONE,
                                GRASP, GRASP_CLOSE, GRASP_HOLD, GRASP_LIFT, IDLE, INIT,
                                INIT_MOVE, INIT_SETTLE, OBSERVE, RETURN, RETURN_HOME,
                                RETURN_RAISE, STOP, TAP, TAP_PAUSE, TAP_SWIPE, TOUCH,
                                TOUCH_DESCEND, TOUCH_LIFT, TOUCH_REST, WINDOW_PHASES)
from systems.scenario import DEMONSTRATION_SCENARIO, EYES, load_settings

# ------------------------------------------------------------------------- the hand
DEMONSTRATOR_URL = "package://baltazar/demonstrator/hand.sdf"
DEMONSTRATOR_INSTANCE = "demonstrator"
PALM, FINGERS = "palm", ("finger_left", "finger_right")
FINGER_AXES_H = {"finger_left": np.array([0.0, 1.0, 0.0]),
                 "finger_right": np.array([0.0, -1.0, 0.0])}
# Geometry of models/demonstrator/hand.sdf (palm frame H, metres).
GRIP_POINT_H = np.array([0.0, 0.0, -0.06])   # between the fingers, 2.75 cm above the tips
TIP_BELOW_GRIP = 0.0275                      # fingertips below the grip point
FINGER_HALF_THICKNESS = 0.007
FINGER_OFFSET_RANGE = (0.008, 0.058)         # finger centre line off the mid-plane

GLOVE_HUE_DEG = 340.0
GLOVE = HandMarker(GLOVE_HUE_DEG)

# Stages ("stage" output): the robot's codes, and one of the demonstrator's own: the open
# hand going down around the object before a grasp's Act.
APPROACH_AROUND = APPROACH_PRE + 1


@dataclasses.dataclass
class DemonstratorParams:
    """The demonstrator's timing, geometry and gains (plain values: it pickles)."""

    period: float = 0.01              # s, command latch update
    # INIT
    init_move_sec: float = 0.8
    settle_sec: float = 0.4           # the record window
    # APPROACH
    via_height: float = 0.10          # m above the pre-action pose
    via_sec: float = 1.0
    pre_sec: float = 0.5
    # grasp
    grasp_clearance: float = 0.012    # m, fingertips above the top at the pre pose
    grasp_descend_sec: float = 0.6
    close_sec: float = 0.4
    lift_height: float = 0.10
    lift_sec: float = 0.5
    hold_sec: float = 0.2
    # tap
    tap_start_y: float = -0.10        # m, world y offset of the pre pose
    tap_end_y: float = 0.12           # m, at the end of the swipe
    tap_sec: float = 0.35             # the swipe (min-jerk: peak ~1.2 m/s)
    tap_pause_sec: float = 0.3
    # touch
    touch_clearance: float = 0.02     # m, least fingertip height above the top, pre pose
    touch_speed: float = 0.06         # m/s, mean descent speed
    touch_press: float = 0.003        # m, fingertips' goal below the top while resting
    rest_sec: float = 1.6
    # RETURN / OBSERVE
    raise_height: float = 0.06
    raise_sec: float = 0.4
    home_sec: float = 1.0
    observe_sec: float = 0.3
    # lowest fingertip height above the table
    tip_clearance: float = 0.006
    # finger offsets (centre line off the palm's mid-plane)
    grip_open: float = 0.052          # inner gap 9 cm: big (10 cm) objects do not fit
    grip_closed: float = 0.0          # beyond the limit: squeeze with F_grip
    grip_idle: float = 0.03
    # gains
    kp: float = 600.0                 # N/m
    kd: float = 30.0                  # N s/m
    max_force: float = 10.0           # N, PD part on the palm
    kr: float = 2.0                   # N m/rad
    kw: float = 0.04                  # N m s/rad
    max_torque: float = 0.5           # N m
    finger_kp: float = 300.0          # N/m
    finger_kd: float = 3.0            # N s/m
    grip_force: float = 6.0           # N, finger actuator limit


class Segment(typing.NamedTuple):
    """One piece of the script: a min-jerk move of the grip point (and yaw) from the end
    of the previous segment to `G`, `yaw` in `duration`, with the fingers' goal `grip`."""

    phase: int
    stage: int
    duration: float
    G: np.ndarray
    yaw: float
    grip: float


class Reference(typing.NamedTuple):
    phase: int
    stage: int
    G: np.ndarray
    G_dot: np.ndarray
    G_ddot: np.ndarray
    yaw: float
    grip: float


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def hand_yaw_for(shape: str, object_yaw: float, home_yaw: float) -> float:
    """The hand's yaw for an object: turned to a box's faces (the closest of the four to
    the home yaw), the home yaw for a ball."""
    if shape != "box":
        return home_yaw
    quarter = math.pi / 2
    delta = _wrap(object_yaw - home_yaw)
    return home_yaw + (delta - quarter * round(delta / quarter))


# State layout of the Demonstrator (one discrete vector).
_T0, _ACTION, _LAMBDA, _SEQ = 0, 1, 2, 3
_OBJ = slice(4, 7)
_OBJ_YAW, _HALF, _SHAPE = 7, 8, 9
_START = slice(10, 13)
_START_YAW = 13
_STATE_SIZE = 14


class HandModel(typing.NamedTuple):
    """What the Demonstrator needs of the plant (numbers only, read once)."""

    palm: int                       # BodyIndex (as int)
    fingers: tuple                  # BodyIndex of finger_left, finger_right
    masses: dict                    # BodyIndex -> mass
    coms: dict                      # BodyIndex -> p_BoBcm_B
    gravity: np.ndarray             # world gravity vector
    home: RigidTransform            # the palm's default (rest) pose


def hand_model(plant, instance_name: str = DEMONSTRATOR_INSTANCE) -> HandModel:
    try:
        instance = plant.GetModelInstanceByName(instance_name)
    except RuntimeError as e:
        raise BaltazarError(f"the plant has no model {instance_name!r} (add "
                            f"{DEMONSTRATOR_URL} to the scenario's directives)") from e
    context = plant.CreateDefaultContext()
    palm = plant.GetBodyByName(PALM, instance)
    fingers = [plant.GetBodyByName(n, instance) for n in FINGERS]
    masses, coms = {}, {}
    for body in [palm] + fingers:
        M = body.CalcSpatialInertiaInBodyFrame(context)
        masses[int(body.index())] = float(M.get_mass())
        coms[int(body.index())] = np.array(M.get_com())
    home = RigidTransform(plant.EvalBodyPoseInWorld(context, palm))
    return HandModel(int(palm.index()), tuple(int(f.index()) for f in fingers), masses,
                     coms, np.array(plant.gravity_field().gravity_vector()), home)


class Demonstrator(LeafSystem):
    """The demonstrator's scripted grasp / tap / touch, tracked with applied forces.

    Inputs   "command" 3       [action, λ, sequence] as ActionPrimitives' (a new
                               sequence starts a command; NaN is none)
             "object_index" 1  BodyIndex of the object to act on
             "body_poses", "body_spatial_velocities"  (abstract) the station's
    Outputs  "phase" 1, "stage" 1  the robot's codes (`systems.primitives.PHASES`)
             "window" 1        1 in ACT, as the robot's
             "record_features" 1  1 in INIT's settle stage (hand still and away)
             "done" 1          1 after OBSERVE, until the next command
             "sequence" 1      the sequence of the latched command
             "reference" 5     [grip point (3), yaw, finger offset]
             "spatial_forces"  (abstract) list of ExternallyAppliedSpatialForce
    State: the latched command, the object's pose and size and the hand's pose at its
    start; the reference is a pure function of them and of the time since.

    λ is the height of the grip point (`GRIP_POINT_H`, between the fingertips) above the
    object's centre at the pre-action pose, as the robot's λ is its hand point's. A
    grasp's descent around the object is still APPROACH, so that the window holds the
    lift; a tap swipes along +y (away from Baltazar's waiting hand) at a min-jerk speed;
    a touch rests on the top and lifts back to the pre pose, as Baltazar's own does.

    Forces: a saturated PD with feed-forward on the palm, a PD on its orientation, a
    saturated PD actuator between each finger and the palm, and gravity compensation.
    They are explicit in the plant's step, so the gains stay well inside the explicit
    stability limits at the 2 ms step.

    Args:
        hand: what it needs of the plant's demonstrator hand (`hand_model(plant)`).
        objects: BodyIndex (as int) -> (shape, extent in m) of every object it may act
            on.
        table_z: world height of the table top (m).
        params: its timing, geometry and gains (copied); None: `DemonstratorParams()`.
    """

    def __init__(self, hand: HandModel, objects: typing.Mapping[int, tuple],
                 table_z: float, params: DemonstratorParams = None):
        LeafSystem.__init__(self)
        self._p = p = copy.deepcopy(params or DemonstratorParams())
        if not p.period > 0:
            raise BaltazarError(f"DemonstratorParams.period must be > 0, got {p.period}")
        self._hand = hand
        self._objects = {int(k): (str(s), float(e)) for k, (s, e) in objects.items()}
        self._table_z = float(table_z)
        self._total_mass = float(sum(hand.masses.values()))
        self._home_G = hand.home @ GRIP_POINT_H
        R = hand.home.rotation().matrix()
        self._home_yaw = math.atan2(R[1, 0], R[0, 0])
        self._ids = {v: k for k, v in ACTIONS.items()}

        self._command = self.DeclareVectorInputPort("command", 3)
        self._object = self.DeclareVectorInputPort("object_index", 1)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))

        x0 = np.full(_STATE_SIZE, np.nan)
        x0[_ACTION] = STOP
        self._xd = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(p.period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)

        timed = {self.discrete_state_ticket(self._xd), self.time_ticket()}

        def out(name, size, fn):
            self.DeclareVectorOutputPort(
                name, size, lambda context, output: output.SetFromVector(
                    np.atleast_1d(np.asarray(fn(self.reference(context)), float))),
                prerequisites_of_calc=timed)

        out("phase", 1, lambda r: r.phase)
        out("stage", 1, lambda r: r.stage)
        out("window", 1, lambda r: float(r.phase in WINDOW_PHASES))
        out("record_features", 1, lambda r: float(r.phase == INIT and r.stage == INIT_SETTLE))
        out("done", 1, lambda r: float(r.phase == DONE))
        out("reference", 5, lambda r: np.concatenate([r.G, [r.yaw, r.grip]]))
        self.DeclareVectorOutputPort(
            "sequence", 1, lambda context, output: output.SetAtIndex(
                0, self._state(context)[_SEQ]),
            prerequisites_of_calc={self.discrete_state_ticket(self._xd)})
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_forces,
            prerequisites_of_calc=timed | {self._poses.ticket(), self._velocities.ticket()})

    @staticmethod
    def FromStation(station, params: DemonstratorParams = None) -> "Demonstrator":
        """A demonstrator for a BaltazarStation whose scenario adds its hand.

        Args:
            station: the BaltazarStation; it may act on each of its objects.
            params: as the constructor's; None: `DemonstratorParams()`.

        Returns:
            The Demonstrator.

        Raises:
            BaltazarError: the station's plant has no demonstrator hand.
        """
        from systems.objects import object_extent
        objects = {int(o.body_index): (o.shape, object_extent(o.size))
                   for o in station.objects.values()}
        return Demonstrator(hand_model(station.plant), objects,
                            float(station.X_WT().translation()[2]), params)

    # ------------------------------------------------------------------ properties
    @property
    def params(self) -> DemonstratorParams:
        return copy.deepcopy(self._p)

    @property
    def hand(self) -> HandModel:
        return self._hand

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._xd).get_value()

    def phase(self, context) -> int:
        """The script's phase at the context's time.

        Args:
            context: a context of this system.

        Returns:
            Its code (`systems.primitives.PHASES`).
        """
        return self.reference(context).phase

    # ------------------------------------------------------------------ the script
    def plan(self, x) -> list[Segment]:
        """The script of the command latched in a state.

        Args:
            x: the system's discrete state vector.

        Returns:
            Its Segments, in order; empty: idle at home.
        """
        p = self._p
        action = int(x[_ACTION])
        if action == STOP or not np.isfinite(x[_T0]):
            return []
        lam = float(x[_LAMBDA])
        c = np.array(x[_OBJ], float)
        r = float(x[_HALF])
        shape = "box" if x[_SHAPE] > 0.5 else "ball"
        top = c[2] + r
        home, home_yaw = self._home_G, self._home_yaw
        low = self._table_z + TIP_BELOW_GRIP + p.tip_clearance   # lowest grip point
        yaw = hand_yaw_for(shape, float(x[_OBJ_YAW]), home_yaw) if action == GRASP \
            else home_yaw
        idle = p.grip_idle

        def at(dx=0.0, dy=0.0, z=None):
            return np.array([c[0] + dx, c[1] + dy, c[2] if z is None else z])

        segs = [Segment(INIT, INIT_MOVE, p.init_move_sec, home, home_yaw, idle),
                Segment(INIT, INIT_SETTLE, p.settle_sec, home, home_yaw, idle)]
        if action == GRASP:
            pre = at(z=max(c[2] + lam, top + TIP_BELOW_GRIP + p.grasp_clearance))
            grasp = at(z=max(c[2], low))
            lifted = grasp + [0.0, 0.0, p.lift_height]
            grip = p.grip_open
            segs += [Segment(APPROACH, APPROACH_VIA, p.via_sec,
                             pre + [0, 0, p.via_height], yaw, grip),
                     Segment(APPROACH, APPROACH_PRE, p.pre_sec, pre, yaw, grip),
                     Segment(APPROACH, APPROACH_AROUND, p.grasp_descend_sec, grasp, yaw, grip),
                     Segment(ACT, GRASP_CLOSE, p.close_sec, grasp, yaw, p.grip_closed),
                     Segment(ACT, GRASP_LIFT, p.lift_sec, lifted, yaw, p.grip_closed),
                     Segment(ACT, GRASP_HOLD, p.hold_sec, lifted, yaw, p.grip_closed)]
        elif action == TAP:
            z = max(c[2] + lam, low)
            pre = at(dy=p.tap_start_y, z=z)
            grip = p.grip_closed
            segs += [Segment(APPROACH, APPROACH_VIA, p.via_sec,
                             pre + [0, 0, p.via_height], yaw, grip),
                     Segment(APPROACH, APPROACH_PRE, p.pre_sec, pre, yaw, grip),
                     Segment(ACT, TAP_SWIPE, p.tap_sec, at(dy=p.tap_end_y, z=z), yaw, grip),
                     Segment(ACT, TAP_PAUSE, p.tap_pause_sec, at(dy=p.tap_end_y, z=z), yaw,
                             grip)]
        elif action == TOUCH:
            pre_z = top + TIP_BELOW_GRIP + max(lam, p.touch_clearance)
            rest_z = top + TIP_BELOW_GRIP - p.touch_press
            grip = p.grip_closed
            descend = max(0.4, (pre_z - rest_z) / p.touch_speed)
            segs += [Segment(APPROACH, APPROACH_VIA, p.via_sec,
                             at(z=pre_z + p.via_height), yaw, grip),
                     Segment(APPROACH, APPROACH_PRE, p.pre_sec, at(z=pre_z), yaw, grip),
                     Segment(ACT, TOUCH_DESCEND, descend, at(z=rest_z), yaw, grip),
                     Segment(ACT, TOUCH_REST, p.rest_sec, at(z=rest_z), yaw, grip),
                     Segment(ACT, TOUCH_LIFT, descend, at(z=pre_z), yaw, grip)]
        else:
            raise BaltazarError(f"Demonstrator: unknown action {action}")
        last = segs[-1].G
        segs += [Segment(RETURN, RETURN_RAISE, p.raise_sec, last + [0, 0, p.raise_height],
                         yaw, p.grip_open),
                 Segment(RETURN, RETURN_HOME, p.home_sec, home, home_yaw, p.grip_open),
                 Segment(OBSERVE, 0, p.observe_sec, home, home_yaw, idle)]
        return segs

    def duration(self, context) -> float:
        """Length of the command being run.

        Args:
            context: a context of this system.

        Returns:
            Its whole script's duration (s); NaN when idle.
        """
        segs = self.plan(self._state(context))
        return sum(s.duration for s in segs) if segs else float("nan")

    def reference(self, context) -> Reference:
        """Where the script wants the hand at the context's time.

        Args:
            context: a context of this system.

        Returns:
            The Reference: phase, stage, the grip point's position, velocity and
            acceleration (world), the yaw and the fingers' goal.
        """
        x = self._state(context)
        segs = self.plan(x)
        zero = np.zeros(3)
        if not segs:
            return Reference(IDLE, 0, self._home_G.copy(), zero, zero, self._home_yaw,
                             self._p.grip_idle)
        tau = context.get_time() - x[_T0]
        G0, yaw0 = np.array(x[_START], float), float(x[_START_YAW])
        for seg in segs:
            if tau < seg.duration:
                s, ds, dds = min_jerk(tau / seg.duration)
                dG = seg.G - G0
                dyaw = _wrap(seg.yaw - yaw0)
                return Reference(seg.phase, seg.stage, G0 + s * dG, ds / seg.duration * dG,
                                 dds / seg.duration**2 * dG, yaw0 + s * dyaw, seg.grip)
            tau -= seg.duration
            G0, yaw0 = seg.G, seg.yaw
        last = segs[-1]
        return Reference(DONE, 0, last.G.copy(), zero, zero, last.yaw, last.grip)

    # ------------------------------------------------------------------ update
    def _update(self, context, discrete_state):
        if not self._command.HasValue(context):
            return
        action, lam, sequence = (float(v) for v in self._command.Eval(context))
        x = self._state(context)
        if not math.isfinite(sequence) or sequence == x[_SEQ]:
            return
        a = int(round(action))
        if a not in ACTIONS.values() or not math.isfinite(lam):
            raise BaltazarError(f"Demonstrator: bad command [{action}, {lam}, {sequence}]: "
                                f"the action is one of {ACTIONS}, λ a finite height (m)")
        x = np.full(_STATE_SIZE, np.nan)
        x[_T0], x[_ACTION], x[_LAMBDA], x[_SEQ] = context.get_time(), a, lam, sequence
        poses = self._poses.Eval(context)
        X_WP = poses[self._hand.palm]
        R = X_WP.rotation().matrix()
        x[_START] = X_WP @ GRIP_POINT_H
        x[_START_YAW] = math.atan2(R[1, 0], R[0, 0])
        if a != STOP:
            index = int(round(float(self._object.Eval(context)[0]))) \
                if self._object.HasValue(context) else -1
            if index not in self._objects:
                raise BaltazarError(f"Demonstrator: {self._ids[a]} needs an object: "
                                    f"\"object_index\" is {index}, not the BodyIndex of one "
                                    "of the station's objects")
            shape, extent = self._objects[index]
            X_WO = poses[index]
            R_O = X_WO.rotation().matrix()
            x[_OBJ] = X_WO.translation()
            x[_OBJ_YAW] = math.atan2(R_O[1, 0], R_O[0, 0])
            x[_HALF] = extent / 2
            x[_SHAPE] = 1.0 if shape == "box" else 0.0
        discrete_state.set_value(self._xd, x)

    # ------------------------------------------------------------------ forces
    def _calc_forces(self, context, output):
        p, hand = self._p, self._hand
        ref = self.reference(context)
        poses = self._poses.Eval(context)
        velocities = self._velocities.Eval(context)
        X_WP = poses[hand.palm]
        V_WP = velocities[hand.palm]
        R_WP = X_WP.rotation()
        R_d = RotationMatrix.MakeZRotation(ref.yaw)
        # Palm origin: desired from the grip point's reference.
        p_d = ref.G - R_d @ GRIP_POINT_H
        e = p_d - X_WP.translation()
        e_dot = ref.G_dot - V_WP.translational()
        f_pd = p.kp * e + p.kd * e_dot
        norm = float(np.linalg.norm(f_pd))
        if norm > p.max_force:
            f_pd *= p.max_force / norm
        force = f_pd + self._total_mass * ref.G_ddot
        aa = (R_d @ R_WP.inverse()).ToAngleAxis()
        tau = p.kr * aa.angle() * aa.axis() - p.kw * V_WP.rotational()
        norm = float(np.linalg.norm(tau))
        if norm > p.max_torque:
            tau *= p.max_torque / norm
        forces = [spatial_force(hand.palm, np.zeros(3), tau, force)]
        # Fingers: an actuator between each finger and the palm.
        for index, name in zip(hand.fingers, FINGERS):
            X_WF = poses[index]
            axis = R_WP @ FINGER_AXES_H[name]
            p_PF_W = X_WF.translation() - X_WP.translation()
            d = float(p_PF_W @ axis)
            v_rel = (velocities[index].translational() - V_WP.translational()
                     - np.cross(V_WP.rotational(), p_PF_W))
            f = p.finger_kp * (ref.grip - d) - p.finger_kd * float(v_rel @ axis)
            f = min(max(f, -p.grip_force), p.grip_force)
            com = hand.coms[index]
            p_WQ = X_WF @ com
            forces.append(spatial_force(index, com, np.zeros(3), f * axis))
            forces.append(spatial_force(hand.palm, X_WP.inverse() @ p_WQ, np.zeros(3),
                                        -f * axis))
        # Gravity compensation of every body of the hand.
        for index, mass in hand.masses.items():
            forces.append(spatial_force(index, hand.coms[index], np.zeros(3),
                                        -mass * hand.gravity))
        output.set_value(forces)


# ------------------------------------------------------------------------- watching
class GloveTracker(LeafSystem):
    """Baltazar's vision of the demonstrator's hand, from its own perception.

    Input  "objects" (abstract tuple of PerceivedObject, ObjectPerception's "objects")
    Outputs "hand_image_position" 2: the left-eye centroid of the largest glove blob
              (px), NaN when the glove is not in view;
            "hand_position" 3: its triangulated world position, NaN without a match;
            "scene_objects" (abstract tuple): the perceived objects that are not the glove.
    No state: a function of perception's last frame (its outputs are state-only)."""

    def __init__(self):
        LeafSystem.__init__(self)
        self._objects = self.DeclareAbstractInputPort("objects", AbstractValue.Make(()))
        ticket = {self._objects.ticket()}
        self.DeclareVectorOutputPort("hand_image_position", 2, self._calc_uv,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("hand_position", 3, self._calc_p,
                                     prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("scene_objects", lambda: Value[object](()),
                                       self._calc_scene, prerequisites_of_calc=ticket)

    def glove(self, context):
        """The glove's PerceivedObject in the last frame, or None."""
        return GLOVE.split(self._objects.Eval(context))[1]

    def _calc_uv(self, context, output):
        glove = self.glove(context)
        output.SetFromVector(glove.uv_left if glove is not None else np.full(2, np.nan))

    def _calc_p(self, context, output):
        glove = self.glove(context)
        output.SetFromVector(glove.p_W if glove is not None else np.full(3, np.nan))

    def _calc_scene(self, context, output):
        output.set_value(GLOVE.split(self._objects.Eval(context))[0])


class WatchTarget(LeafSystem):
    """Which perceived object Baltazar watches: the perception's "target_id".

    Inputs  "objects" (abstract tuple of PerceivedObject: the scene's objects, without
            the glove, e.g. GloveTracker's "scene_objects");
            "requested_id" 1 (optional): a track id to watch (negative or NaN: none).
    Output  "target_id" 1: the watched track id, -1 before any.
    State: [target id, its last image position (2), frames missed, last request]. A
    periodic update (the perception period; also a forced update): a new request (a
    value that differs from the last one seen) is taken as it is; otherwise the first
    target is the largest object with a 3-D position (else the largest); a target
    missing from `reacquire_after` frames in a row is replaced by the object nearest its
    last image position, within `reacquire_px`, or by the only object in view (its track
    was lost, e.g. while the demonstrator's hand hid it or while the head turned, and it
    came back under a new id), a requested one too."""

    def __init__(self, period_sec: float, reacquire_after: int = 3,
                 reacquire_px: float = 60.0):
        LeafSystem.__init__(self)
        if not period_sec > 0:
            raise BaltazarError(f"WatchTarget: period_sec must be > 0, got {period_sec}")
        self._reacquire_after = int(reacquire_after)
        self._reacquire_px = float(reacquire_px)
        self._objects = self.DeclareAbstractInputPort("objects", AbstractValue.Make(()))
        self._requested = self.DeclareVectorInputPort("requested_id", 1)
        self._xd = self.DeclareDiscreteState(np.array([-1.0, np.nan, np.nan, 0.0, -1.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        self.DeclareVectorOutputPort(
            "target_id", 1, lambda context, output: output.SetAtIndex(
                0, context.get_discrete_state(self._xd).get_value()[0]),
            prerequisites_of_calc={self.discrete_state_ticket(self._xd)})

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._xd).get_value().copy()
        objects = list(self._objects.Eval(context))
        if self._requested.HasValue(context):
            value = float(self._requested.Eval(context)[0])
            request = int(round(value)) if math.isfinite(value) and value >= 0 else -1
            if request >= 0 and request != int(x[4]):
                x[:4] = [request, np.nan, np.nan, 0.0]
                for o in objects:
                    if o.track_id == request:
                        x[1:3] = o.uv_left
            x[4] = request
        target = int(x[0])
        seen = next((o for o in objects if o.track_id == target), None)
        if seen is not None:
            x[1:3] = seen.uv_left
            x[3] = 0.0
        elif target < 0:
            if objects:
                with_position = [o for o in objects if o.has_position] or objects
                best = max(with_position, key=lambda o: o.area)
                x[:4] = [best.track_id, *best.uv_left, 0.0]
        else:
            x[3] += 1
            if x[3] >= self._reacquire_after and objects:
                d = [float(np.linalg.norm(o.uv_left - x[1:3])) for o in objects]
                k = int(np.nanargmin(d)) if np.any(np.isfinite(d)) else 0
                if len(objects) == 1 or d[k] <= self._reacquire_px:
                    x[:4] = [objects[k].track_id, *objects[k].uv_left, 0.0]
        discrete_state.set_value(self._xd, x)


# ------------------------------------------------------------------------- diagram
@dataclasses.dataclass
class DemonstrationParams:
    """What the demonstration diagram is tuned with (picklable); a scene's are its scenario
    file's `demonstration:` section (`load_demonstration_params`)."""

    playground: PlaygroundParams = dataclasses.field(default_factory=PlaygroundParams)
    demonstrator: DemonstratorParams = dataclasses.field(default_factory=DemonstratorParams)
    # Effect variables Baltazar can see in someone else's action: all but Contact (felt
    # only). Its eyes follow its own hand by the palm's colour as they follow the
    # demonstrator's by the glove's, so the object-hand velocity means the same for both.
    observed_effects: list[str] = dataclasses.field(
        default_factory=lambda: ["ObjVel", "HandVel", "ObjHandVel"])


def load_demonstration_params(path=DEMONSTRATION_SCENARIO) -> DemonstrationParams:
    """The demonstration's settings of a scenario file.

    Args:
        path: the scenario file (default: DEMONSTRATION_SCENARIO).

    Returns:
        Its `demonstration:` section over the playground's loop
        (`load_playground_params`), as DemonstrationParams.
    """
    return load_settings(path, "demonstration", DemonstrationParams,
                         DemonstrationParams(playground=load_playground_params()))


def MakeDemonstrationDiagram(scenario, model=None, discretizer=None, meshcat=None,
                             params: DemonstrationParams = None) -> "DemonstrationDiagram":
    """Builds the demonstration scene for `scenario` around a learned affordance model.

    Args:
        scenario: the station's scenario; its directives must add the demonstrator's
            hand (e.g. models/scenarios/demonstration.yaml).
        model: the learned affordance model (an AffordanceModel) of the affordance block;
            None: no block (Baltazar watches without recognising).
        discretizer: the model's discretizer, when the model does not carry its own.
        meshcat: a Meshcat for the station; None: none.
        params: what the scene is tuned with; None: `load_demonstration_params()`.

    Returns:
        The DemonstrationDiagram.
    """
    return DemonstrationDiagram(scenario, model, discretizer, meshcat, params)


class DemonstrationDiagram(LoopDiagram):
    """The demonstration scene: Baltazar's loop (`AddBaltazarLoop`)
    with the demonstrator acting in it, Baltazar watching it (the glove, the watched
    object, its gaze held in the demonstrator's window, the features recorded in the
    demonstrator's settle stage) and, given a model, the affordance block that
    recognises what it sees (without one, Baltazar only watches: `watch`). No trial
    state.

    Inputs   "command" 3            Baltazar's primitives [action, λ, sequence]
             "demonstrator.command" 3, "demonstrator.object" 1 (BodyIndex)
             "requested_target" 1   a track id for Baltazar to watch / act on
                                    (optional: automatic)
             "goal_effects"         abstract: the games' goal (with a model only)
    Outputs  "objects" (scene objects, without the glove), "target_id" 1,
             "target_position" 3, "hand_image_position" 2 (the glove, from vision),
             "demo_effects" 4 (contact NaN), "own_effects" 4, "features" 22,
             "feature_frames" 1, with a model "action_posterior", "recognised_action" 1
             and "best_choice" (abstract), "demonstrator.phase" / ".window" / ".done" /
             ".record_features" / ".reference", "phase", "done", "window" (Baltazar's),
             "left_eye.rgb", "right_eye.rgb".

    Args:
        scenario: the station's scenario (with the demonstrator's hand).
        model: the learned affordance model of the block (`AffordanceNetworkSystem`);
            None: no block (Baltazar watches without recognising).
        discretizer: the model's discretizer, when the model does not carry its own.
        meshcat: a Meshcat for the station; None: none.
        params: what the scene is tuned with (copied); None:
            `load_demonstration_params()`.
    """

    def __init__(self, scenario, model=None, discretizer=None, meshcat=None,
                 params: DemonstrationParams = None):
        super().__init__()
        from systems.affordance_block import AffordanceNetworkSystem
        from systems.station import MakeBaltazarStation

        self.params = params = copy.deepcopy(params or load_demonstration_params())
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", MakeBaltazarStation(scenario, meshcat))
        demonstrator = builder.AddNamedSystem(
            "demonstrator", Demonstrator.FromStation(station, params.demonstrator))
        self.demonstrator = demonstrator
        for name in ("body_poses", "body_spatial_velocities"):
            builder.Connect(station.GetOutputPort(name), demonstrator.GetInputPort(name))
        builder.Connect(demonstrator.GetOutputPort("spatial_forces"),
                        station.GetInputPort("applied_spatial_force"))
        self.loop = loop = AddBaltazarLoop(
            builder, station, params.playground,
            record_features=demonstrator.GetOutputPort("record_features"))
        builder.Connect(demonstrator.GetOutputPort("window"), loop.gaze.GetInputPort("hold"))
        perception = loop.perception

        glove = builder.AddNamedSystem("glove", GloveTracker())
        builder.Connect(perception.GetOutputPort("objects"), glove.GetInputPort("objects"))
        watch = builder.AddNamedSystem("watch", WatchTarget(loop.period))
        builder.Connect(glove.GetOutputPort("scene_objects"), watch.GetInputPort("objects"))
        builder.Connect(watch.GetOutputPort("target_id"), perception.GetInputPort("target_id"))
        self.glove, self.watch = glove, watch

        unfelt = builder.AddNamedSystem("no_contact", ConstantVectorSource([np.nan]))
        demo_effects = builder.AddNamedSystem("demo_effects",
                                              params.playground.effect_monitor())
        for port, source in (
                ("object_image_position", perception.GetOutputPort("target_image_position")),
                ("hand_image_position", glove.GetOutputPort("hand_image_position")),
                ("contact", unfelt.get_output_port()),
                ("window", demonstrator.GetOutputPort("window"))):
            builder.Connect(source, demo_effects.GetInputPort(port))
        self.demo_effects = demo_effects

        builder.ExportInput(loop.primitives.GetInputPort("command"), "command")
        builder.ExportInput(demonstrator.GetInputPort("command"), "demonstrator.command")
        builder.ExportInput(demonstrator.GetInputPort("object_index"), "demonstrator.object")
        builder.ExportInput(watch.GetInputPort("requested_id"), "requested_target")
        for name, port in (
                ("objects", glove.GetOutputPort("scene_objects")),
                ("target_id", watch.GetOutputPort("target_id")),
                ("target_position", perception.GetOutputPort("target_position")),
                ("hand_image_position", glove.GetOutputPort("hand_image_position")),
                ("demo_effects", demo_effects.GetOutputPort("effects")),
                ("own_effects", loop.effects.GetOutputPort("effects")),
                ("features", loop.features.GetOutputPort("features")),
                ("feature_frames", loop.features.GetOutputPort("feature_frames"))):
            builder.ExportOutput(port, name)

        self.affordances = None
        if model is not None:
            block = builder.AddNamedSystem("affordances", AffordanceNetworkSystem(
                model, discretizer, observed_effects=params.observed_effects))
            builder.Connect(loop.features.GetOutputPort("features"),
                            block.GetInputPort("object_descriptors"))
            builder.Connect(demo_effects.GetOutputPort("effects"),
                            block.GetInputPort("effects"))
            builder.Connect(glove.GetOutputPort("scene_objects"),
                            block.GetInputPort("candidates"))
            builder.ExportInput(block.GetInputPort("goal_effects"), "goal_effects")
            for name in ("action_posterior", "recognised_action", "best_choice"):
                builder.ExportOutput(block.GetOutputPort(name), name)
            self.affordances = block
        for name in ("phase", "window", "done", "record_features", "reference"):
            builder.ExportOutput(demonstrator.GetOutputPort(name), f"demonstrator.{name}")
        for name in ("phase", "done", "window"):
            builder.ExportOutput(loop.primitives.GetOutputPort(name), name)
        for eye in EYES:
            builder.ExportOutput(station.GetOutputPort(f"{eye}.rgb"), f"{eye}.rgb")
        builder.BuildInto(self)
        self.set_name("baltazar_demonstration")

    # ------------------------------------------------------------------ helpers
    def set_up(self, context, placements: typing.Mapping[str, tuple]) -> None:
        """Sets up a demonstration in a fresh (root) context.

        Every object is parked but those of `placements`, put at rest on the table; the
        parked ones are hidden from the eyes in this context
        (`station.hide_objects_from_eyes`).

        Args:
            context: a fresh root context of this diagram.
            placements: object name -> (where, yaw_deg); where: xy in the table-top frame
                (m), or the name of one of the scenario's slots; yaw in degrees.
        """
        station = self.station
        station.park_all_objects(context)
        for name, (where, yaw) in placements.items():
            if isinstance(where, str):
                station.place_object_in_slot(context, name, where, yaw)
            else:
                station.place_object_on_table(context, name, where, yaw)
        station.hide_objects_from_eyes(context, keep=tuple(placements))

    def hand_pose(self, context) -> RigidTransform:
        """The demonstrator's palm pose (ground truth, for tests and checks).

        Args:
            context: a root context of this diagram.

        Returns:
            The palm's pose in world.
        """
        plant = self.station.plant
        body = plant.get_body(_body_index(self.demonstrator.hand.palm))
        return RigidTransform(plant.EvalBodyPoseInWorld(
            plant.GetMyContextFromRoot(context), body))


def _body_index(i: int):
    from pydrake.multibody.tree import BodyIndex
    return BodyIndex(int(i))
