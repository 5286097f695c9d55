"""ActionPrimitives: Baltazar's three parameterised actions grasp(λ), tap(λ) and touch(λ)
as the protocol of Fig. 5.6 (Init -> Approach -> Act -> Return -> Observe), a state
machine in a Drake LeafSystem that drives the VisualServoController and the hand.

The action, phase and stage codes (ACTIONS, PHASES, the stages) are the ones every other
system reads (the demonstrator, the gaze, the policy block, the experiments).
"""

import copy
import dataclasses
import math
import typing

import numpy as np

from pydrake.systems.framework import LeafSystem

from baltazar_drake.affordances.variables import ACTION_NAMES
from baltazar_drake.errors import BaltazarError
from systems.scenario import ARM_JOINTS, EYES, HAND_JOINTS, RobotConfig
from systems.sensors import HandTracker, TactileSensor
from systems.servo import HOLD, POSTURE, SERVO, VisualServoController

STOP, GRASP, TAP, TOUCH = 0, 1, 2, 3
ACTIONS = {"stop": STOP, **dict(zip(ACTION_NAMES, (GRASP, TAP, TOUCH)))}
"""Action name -> the action id of a "command" (stop 0, grasp 1, tap 2, touch 3)."""
IDLE, INIT, APPROACH, ACT, RETURN, OBSERVE, DONE = range(7)
PHASES = {"idle": IDLE, "init": INIT, "approach": APPROACH, "act": ACT,
          "return": RETURN, "observe": OBSERVE, "done": DONE}
"""Phase name -> the code of the "phase" output (idle 0 ... done 6, in protocol order)."""
PHASE_NAMES = {v: k for k, v in PHASES.items()}
WINDOW_PHASES = (ACT,)
# The eyes rest while the arm swings home: nothing then is an effect of the action, and a
# frame costs two renders.
RESTING_PHASES = (RETURN,)
TRACKING_PHASES = (IDLE, INIT, APPROACH, DONE)

# Stages inside a phase.
INIT_MOVE, INIT_SETTLE = 0, 1
APPROACH_VIA, APPROACH_PRE = 0, 1
GRASP_DESCEND, GRASP_CLOSE, GRASP_LIFT, GRASP_HOLD, GRASP_CARRY, GRASP_RELEASE = range(6)
TAP_SWIPE, TAP_PAUSE = 0, 1
TOUCH_DESCEND, TOUCH_REST, TOUCH_LIFT = 0, 1, 2
RETURN_RAISE, RETURN_HOME = 0, 1

# Layout of the discrete state.
_PHASE, _STAGE, _PHASE_START, _STAGE_START, _ACTION, _HEIGHT, _SEQUENCE = range(7)


@dataclasses.dataclass
class PrimitiveParams:
    period: float = 0.01
    min_stage_sec: float = 0.1        # no stage ends on convergence before this
    posture_tolerance: float = 0.03   # rad, POSTURE converged
    hand_tolerance: float = 0.01      # m, SERVO converged
    # Hand postures (HAND_JOINTS order; positive closes).
    hand_grasp_open: list[float] = dataclasses.field(
        default_factory=lambda: [-0.5, -0.3, -0.5, -0.3])
    hand_closed: list[float] = dataclasses.field(
        default_factory=lambda: [0.9, 0.5, 0.9, 0.5])
    hand_tap: list[float] = dataclasses.field(
        default_factory=lambda: [0.3, 0.3, 0.3, 0.3])
    hand_touch: list[float] = dataclasses.field(
        default_factory=lambda: [-0.3, 0.0, -0.3, 0.0])
    hand_release: list[float] = dataclasses.field(
        default_factory=lambda: [-0.5, -0.3, -0.5, -0.3])
    # Init.
    init_timeout: float = 3.0
    record_sec: float = 0.3
    # Approach.
    approach_speed: float = 0.2       # m/s
    via_height: float = 0.08          # m above the pre-action pose
    via_tolerance: float = 0.03       # m
    approach_timeout: float = 4.0     # s, per stage
    # Grasp.
    grasp_dz: float = -0.01           # m, where the hand closes relative to the pre pose
    grasp_speed: float = 0.12
    grasp_timeout: float = 1.5
    close_sec: float = 0.6
    lift_height: float = 0.10
    lift_speed: float = 0.2
    # Held up long enough that the contact of a grasp that holds (~1.7 s) stands clear
    # of a failed grasp's (~1 s: descent, closing, the start of the lift).
    hold_sec: float = 0.6
    # Carry (the recycling game, §5.5.3: a grasped box goes into the bin): the arm posture
    # (ARM_JOINTS) a grasp carries the object to before the hand opens. Empty (the
    # default, exploration): no carry, the hand opens where it lifted the object.
    carry_posture: list[float] = dataclasses.field(default_factory=list)
    carry_timeout: float = 3.0
    release_sec: float = 0.6
    # Tap.
    tap_start_y: float = -0.10        # m, world y offset of the pre pose (-y: in reach
                                      # of the right arm all over the table)
    tap_end_y: float = 0.12           # m, world y offset at the end of the swipe
    tap_speed: float = 0.8            # m/s
    tap_timeout: float = 1.0
    tap_pause_sec: float = 0.3
    # Touch.
    touch_bottom: float = -0.05       # m, lowest hand point relative to the centre
    touch_speed: float = 0.06
    touch_timeout: float = 3.0
    rest_sec: float = 1.6             # s: contact about as long as a held grasp's
    touch_lift: float = 0.06          # m above the pre-action height
    # Return / Observe.
    raise_height: float = 0.06
    raise_speed: float = 0.2
    raise_timeout: float = 1.0
    return_timeout: float = 3.0
    observe_sec: float = 0.3


class Reference(typing.NamedTuple):
    """What a stage asks of the servo and the hand."""
    mode: int
    offset: np.ndarray
    speed: float
    hand: np.ndarray


class ActionPrimitives(LeafSystem):
    """The Fig. 5.6 protocol for grasp / tap / touch.

    Inputs   "command" 3      [action (ACTIONS: 0 stop, 1 grasp, 2 tap, 3 touch), λ (m:
                              the hand point above the object's estimated centre at the
                              pre-action pose), sequence (a new value starts a command,
                              aborting the running one; NaN or unconnected: none)]
             "hand_error" 1, "posture_error" 1  the servo's outputs of the same names
             "tactile" 1      TactileSensor's (optional: 0)
    Outputs  (all from the state)
             "servo_mode" 1, "hand_target_offset" 3, "hand_speed" 1, "arm_posture" 6,
             "track_target" 1  to the VisualServoController's ports of the same names
             "hand.position" 4 to the station
             "phase" 1 (PHASES), "stage" 1 (the sub-step, for logs and tests)
             "window" 1       1 in ACT: the EffectMonitor's effect window
             "looking" 1      0 in RETURN: ObjectPerception skips those frames
             "record_features" 1  1 in Init's settle stage (hand still and away)
             "done" 1         1 in DONE, until the next command
             "sequence" 1     of the command being run or done, NaN before any
    State: [phase, stage, phase start, stage start, action, λ, sequence], a periodic
    (`period`) and a forced discrete update.

    Phases: INIT the home posture, open loop; APPROACH servoing to a via point above the
    pre-action pose, then to it with the target latched; ACT grasp (descend, close at λ +
    `grasp_dz`, so that λ decides whether the fingers close around the object or above
    it; lift, hold; with a `carry_posture`, carry and release), tap (a fast
    lateral swipe through the object) or touch (descend until felt, rest, lift off);
    RETURN open the hand, raise, home; OBSERVE wait; DONE hold. Each servo stage ends on
    convergence or on its timeout: the robot gets no feedback on success. The servo keeps
    the hand point above `ServoParams.min_hand_z`.

    Args:
        params: the protocol's timing, geometry and hand postures (copied); None:
            `PrimitiveParams()`.
        home_arm: the Init / Return arm posture (rad, ARM_JOINTS order); None:
            RobotConfig's initial posture, the posture the station starts in.
        home_hand: the hand posture while idle, stopped or done (rad, HAND_JOINTS order);
            None: RobotConfig's initial posture.
    """

    def __init__(self, params: PrimitiveParams = None, home_arm=None, home_hand=None):
        LeafSystem.__init__(self)
        self._p = p = copy.deepcopy(params or PrimitiveParams())
        if not p.period > 0:
            raise BaltazarError(f"PrimitiveParams.period must be > 0, got {p.period}")
        robot = RobotConfig()
        self._home_arm = np.asarray(robot.initial_arm if home_arm is None else home_arm,
                                    float).reshape(len(ARM_JOINTS))
        self._home_hand = np.asarray(robot.initial_hand if home_hand is None else
                                     home_hand, float).reshape(len(HAND_JOINTS))
        self._shapes = {GRASP: np.asarray(p.hand_grasp_open, float),
                        TAP: np.asarray(p.hand_tap, float),
                        TOUCH: np.asarray(p.hand_touch, float)}
        self._release = np.asarray(p.hand_release, float)
        self._carry = None
        if len(p.carry_posture):
            self._carry = np.asarray(p.carry_posture, float).reshape(len(ARM_JOINTS))

        self._command = self.DeclareVectorInputPort("command", 3)
        self._hand_error = self.DeclareVectorInputPort("hand_error", 1)
        self._posture_error = self.DeclareVectorInputPort("posture_error", 1)
        self._tactile = self.DeclareVectorInputPort("tactile", 1)

        self._xd = self.DeclareDiscreteState(np.array([IDLE, 0, 0, 0, STOP, 0, np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(p.period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)

        state = {self.discrete_state_ticket(self._xd)}

        def out(name, size, fn):
            self.DeclareVectorOutputPort(
                name, size, lambda context, output: output.SetFromVector(
                    np.atleast_1d(fn(self._state(context)))),
                prerequisites_of_calc=state)

        out("servo_mode", 1, lambda x: float(self._reference(x).mode))
        out("hand_target_offset", 3, lambda x: self._reference(x).offset)
        out("hand_speed", 1, lambda x: self._reference(x).speed)
        out("arm_posture", len(ARM_JOINTS), self._arm_posture)
        out("track_target", 1, lambda x: float(
            int(x[_PHASE]) in TRACKING_PHASES
            and not (int(x[_PHASE]) == APPROACH and int(x[_STAGE]) == APPROACH_PRE)))
        out("hand.position", len(HAND_JOINTS), lambda x: self._reference(x).hand)
        out("phase", 1, lambda x: x[_PHASE])
        out("stage", 1, lambda x: x[_STAGE])
        out("window", 1, lambda x: float(int(x[_PHASE]) in WINDOW_PHASES))
        out("record_features", 1,
            lambda x: float(int(x[_PHASE]) == INIT and int(x[_STAGE]) == INIT_SETTLE))
        out("looking", 1, lambda x: float(int(x[_PHASE]) not in RESTING_PHASES))
        out("done", 1, lambda x: float(int(x[_PHASE]) == DONE))
        out("sequence", 1, lambda x: x[_SEQUENCE])

    @staticmethod
    def FromStation(station, params: PrimitiveParams = None) -> "ActionPrimitives":
        """Primitives whose home is a BaltazarStation's initial arm and hand posture.

        Args:
            station: the BaltazarStation the primitives command.
            params: as the constructor's; None: `PrimitiveParams()`.

        Returns:
            The ActionPrimitives.
        """
        return ActionPrimitives(params, station.initial_positions("arm"),
                                station.initial_positions("hand"))

    @property
    def params(self) -> PrimitiveParams:
        return copy.deepcopy(self._p)

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._xd).get_value()

    def phase(self, context) -> int:
        """The current phase.

        Args:
            context: a context of this system.

        Returns:
            Its code (PHASES).
        """
        return int(self._state(context)[_PHASE])

    def stage(self, context) -> int:
        """The current stage inside the phase.

        Args:
            context: a context of this system.

        Returns:
            Its code (the module's stage constants, e.g. GRASP_LIFT).
        """
        return int(self._state(context)[_STAGE])

    # ------------------------------------------------------------------ references
    def _pre_offset(self, action, lam) -> np.ndarray:
        y = self._p.tap_start_y if action == TAP else 0.0
        return np.array([0.0, y, lam])

    def _act_offset(self, action, stage, lam) -> np.ndarray:
        p = self._p
        if action == GRASP:
            return np.array([0.0, 0.0, lam + p.grasp_dz if stage <= GRASP_CLOSE
                             else lam + p.grasp_dz + p.lift_height])
        if action == TAP:
            return np.array([0.0, p.tap_end_y, lam])
        if stage == TOUCH_LIFT:
            return np.array([0.0, 0.0, lam + p.touch_lift])
        return np.array([0.0, 0.0, p.touch_bottom])

    def _last_act_offset(self, action, lam) -> np.ndarray:
        last = {GRASP: GRASP_HOLD, TAP: TAP_PAUSE, TOUCH: TOUCH_LIFT}[action]
        return self._act_offset(action, last, lam)

    def _reference(self, x) -> Reference:
        p = self._p
        phase, stage, action, lam = int(x[_PHASE]), int(x[_STAGE]), int(x[_ACTION]), x[_HEIGHT]
        zero = np.zeros(3)
        if phase in (IDLE, DONE) or action == STOP:
            return Reference(HOLD, zero, 0.0, self._home_hand)
        shape = self._shapes[action]
        if phase == INIT:
            return Reference(POSTURE, zero, 0.0, shape)
        if phase == APPROACH:
            offset = self._pre_offset(action, lam)
            if stage == APPROACH_VIA:
                offset = offset + [0.0, 0.0, p.via_height]
            return Reference(SERVO, offset, p.approach_speed, shape)
        if phase == ACT:
            offset = self._act_offset(action, stage, lam)
            if action == GRASP:
                if stage == GRASP_RELEASE:
                    return Reference(HOLD, zero, 0.0, self._release)
                hand = shape if stage == GRASP_DESCEND else np.asarray(p.hand_closed, float)
                if stage == GRASP_CARRY:
                    return Reference(POSTURE, zero, 0.0, hand)
                if stage == GRASP_CLOSE:
                    return Reference(HOLD, offset, 0.0, hand)
                speed = p.grasp_speed if stage == GRASP_DESCEND else p.lift_speed
                if stage == GRASP_HOLD:
                    return Reference(HOLD, offset, 0.0, hand)
                return Reference(SERVO, offset, speed, hand)
            if action == TAP:
                if stage == TAP_PAUSE:
                    return Reference(HOLD, offset, 0.0, shape)
                return Reference(SERVO, offset, p.tap_speed, shape)
            if stage == TOUCH_REST:
                return Reference(HOLD, offset, 0.0, shape)
            speed = p.touch_speed if stage == TOUCH_DESCEND else p.raise_speed
            return Reference(SERVO, offset, speed, shape)
        if phase == RETURN and stage == RETURN_RAISE:
            offset = self._last_act_offset(action, lam) + [0.0, 0.0, p.raise_height]
            return Reference(SERVO, offset, p.raise_speed, self._release)
        # RETURN home, OBSERVE: the hand stays wide open (it lets go of what it holds).
        return Reference(POSTURE, zero, 0.0, self._release)

    def _arm_posture(self, x) -> np.ndarray:
        """The POSTURE goal: the carry posture while a grasp carries, else home."""
        if (int(x[_PHASE]) == ACT and int(x[_ACTION]) == GRASP
                and int(x[_STAGE]) in (GRASP_CARRY, GRASP_RELEASE)):
            return self._carry
        return self._home_arm

    # ------------------------------------------------------------------ updates
    def _scalar(self, port, context, default) -> float:
        if not port.HasValue(context):
            return default
        return float(port.Eval(context)[0])

    def _update(self, context, discrete_state):
        p = self._p
        t = context.get_time()
        x = self._state(context).copy()

        if self._command.HasValue(context):
            action, lam, sequence = (float(v) for v in self._command.Eval(context))
            if math.isfinite(sequence) and not sequence == x[_SEQUENCE]:
                a = int(round(action))
                if a not in ACTIONS.values() or not math.isfinite(lam):
                    raise BaltazarError(
                        f"ActionPrimitives: bad command [{action}, {lam}, {sequence}]: "
                        f"the action is one of {ACTIONS}, λ a finite height (m)")
                x[:] = [INIT if a != STOP else IDLE, 0, t, t, a, lam, sequence]
                discrete_state.set_value(self._xd, x)
                return

        phase, stage, action = int(x[_PHASE]), int(x[_STAGE]), int(x[_ACTION])
        if phase in (IDLE, DONE):
            return
        tau = t - x[_STAGE_START]
        settled = tau >= p.min_stage_sec - 1e-9
        hand_error = self._scalar(self._hand_error, context, math.nan)
        posture_error = self._scalar(self._posture_error, context, math.nan)
        at_posture = settled and posture_error < p.posture_tolerance
        at_hand = settled and hand_error < p.hand_tolerance

        def goto(new_phase, new_stage=0):
            if new_phase != phase:
                x[_PHASE_START] = t
            x[_PHASE], x[_STAGE], x[_STAGE_START] = new_phase, new_stage, t

        if phase == INIT:
            if stage == INIT_MOVE and (at_posture or tau >= p.init_timeout):
                goto(INIT, INIT_SETTLE)
            elif stage == INIT_SETTLE and tau >= p.record_sec - 1e-9:
                goto(APPROACH, APPROACH_VIA)
        elif phase == APPROACH:
            timeout = tau >= p.approach_timeout
            if stage == APPROACH_VIA and (
                    (settled and hand_error < p.via_tolerance) or timeout):
                goto(APPROACH, APPROACH_PRE)
            elif stage == APPROACH_PRE and (at_hand or timeout):
                goto(ACT, 0)
        elif phase == ACT:
            self._act_transition(x, action, stage, tau, at_hand, settled, context, goto)
        elif phase == RETURN:
            if stage == RETURN_RAISE and (at_hand or tau >= p.raise_timeout):
                goto(RETURN, RETURN_HOME)
            elif stage == RETURN_HOME and (at_posture or tau >= p.return_timeout):
                goto(OBSERVE, 0)
        elif phase == OBSERVE and tau >= p.observe_sec - 1e-9:
            goto(DONE, 0)
        discrete_state.set_value(self._xd, x)

    def _act_transition(self, x, action, stage, tau, at_hand, settled, context, goto):
        p = self._p
        touched = settled and self._scalar(self._tactile, context, 0.0) > 0.5
        if action == GRASP:
            if stage == GRASP_DESCEND and (at_hand or touched or tau >= p.grasp_timeout):
                goto(ACT, GRASP_CLOSE)
            elif stage == GRASP_CLOSE and tau >= p.close_sec - 1e-9:
                goto(ACT, GRASP_LIFT)
            elif stage == GRASP_LIFT and (at_hand or tau >= p.grasp_timeout):
                goto(ACT, GRASP_HOLD)
            elif stage == GRASP_HOLD and tau >= p.hold_sec - 1e-9:
                if self._carry is None:
                    goto(RETURN, RETURN_RAISE)
                else:
                    goto(ACT, GRASP_CARRY)
            elif stage == GRASP_CARRY and (
                    (settled and self._scalar(self._posture_error, context, math.nan)
                     < p.posture_tolerance) or tau >= p.carry_timeout):
                goto(ACT, GRASP_RELEASE)
            elif stage == GRASP_RELEASE and tau >= p.release_sec - 1e-9:
                goto(RETURN, RETURN_HOME)
        elif action == TAP:
            hand_error = self._scalar(self._hand_error, context, math.nan)
            if stage == TAP_SWIPE and ((settled and hand_error < 2 * p.hand_tolerance)
                                       or tau >= p.tap_timeout):
                goto(ACT, TAP_PAUSE)
            elif stage == TAP_PAUSE and tau >= p.tap_pause_sec - 1e-9:
                goto(RETURN, RETURN_RAISE)
        else:
            if stage == TOUCH_DESCEND and (touched or at_hand or tau >= p.touch_timeout):
                goto(ACT, TOUCH_REST)
            elif stage == TOUCH_REST and tau >= p.rest_sec - 1e-9:
                goto(ACT, TOUCH_LIFT)
            elif stage == TOUCH_LIFT and (at_hand or tau >= p.touch_timeout):
                goto(RETURN, RETURN_RAISE)


# ------------------------------------------------------------------------- wiring
class ActionSystems(typing.NamedTuple):
    primitives: "ActionPrimitives"
    servo: VisualServoController
    tactile: TactileSensor
    hand: HandTracker


def AddActionSystems(builder, station, servo_params=None, primitive_params=None,
                     tactile_threshold: float = 0.05) -> ActionSystems:
    """Adds the action loop around a BaltazarStation already in `builder`: the
    ActionPrimitives, the VisualServoController, a TactileSensor and a HandTracker,
    connected to each other and to the station's "arm.position", "head.position",
    "hand.position", "arm.state", "contact_results" and "<eye>.X_WC" ports.

    Left for the caller: the primitives' "command" input and the servo's
    "target_position" and "track_target" inputs (systems.loop wires them through the
    gaze: perception's target and the primitives' "track_target"; a test may give a
    ground-truth target); EffectMonitor / ObjectPerception take "window",
    "record_features", "tactile" and the HandTracker's outputs from the returned systems.
    """
    primitives = builder.AddNamedSystem(
        "primitives", ActionPrimitives.FromStation(station, primitive_params))
    servo = builder.AddNamedSystem("servo", VisualServoController.FromStation(
        station, servo_params))
    tactile = builder.AddNamedSystem("tactile", TactileSensor.FromStation(
        station, tactile_threshold))
    hand = builder.AddNamedSystem("hand_tracker", HandTracker.FromStation(station))
    for name in ("servo_mode", "hand_target_offset", "hand_speed", "arm_posture"):
        builder.Connect(primitives.GetOutputPort(name), servo.GetInputPort(name))
    for name in ("hand_error", "posture_error"):
        builder.Connect(servo.GetOutputPort(name), primitives.GetInputPort(name))
    builder.Connect(station.GetOutputPort("arm.state"), servo.GetInputPort("arm.state"))
    builder.Connect(servo.GetOutputPort("arm.position"),
                    station.GetInputPort("arm.position"))
    builder.Connect(servo.GetOutputPort("head.position"),
                    station.GetInputPort("head.position"))
    builder.Connect(primitives.GetOutputPort("hand.position"),
                    station.GetInputPort("hand.position"))
    builder.Connect(station.GetOutputPort("contact_results"),
                    tactile.GetInputPort("contact_results"))
    builder.Connect(tactile.GetOutputPort("tactile"), primitives.GetInputPort("tactile"))
    builder.Connect(station.GetOutputPort("arm.state"), hand.GetInputPort("arm.state"))
    for eye in EYES:
        builder.Connect(station.GetOutputPort(f"{eye}.X_WC"),
                        hand.GetInputPort(f"{eye}.X_WC"))
    return ActionSystems(primitives, servo, tactile, hand)
