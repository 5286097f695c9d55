"""ObjectPerception: the robot's stereo object perception as a Drake LeafSystem (§5.4.2).

Each camera frame it segments both eyes' images, describes the blobs, matches them
between the eyes, triangulates and tracks them (`baltazar_drake.perception.pipeline`), and
gives the objects, the target's position for the servo and the hand's image position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.camera import CameraIntrinsics, PinholeCamera
from baltazar_drake.perception.pipeline import (PerceivedObject, PerceptionParams,
                                                perceive_stereo, select_target)
from baltazar_drake.perception.tracking import TrackerState


@dataclass(frozen=True, eq=False)
class PerceptionState:
    """Everything ObjectPerception remembers between frames."""

    tracker: TrackerState = field(default_factory=TrackerState)
    objects: tuple[PerceivedObject, ...] = ()
    target_id: int = -1
    target_p_W: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    target_uv: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    hand_uv: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    frames: int = 0
    last_time: float = float("nan")


class ObjectPerception(LeafSystem):
    """Segment, describe, match, triangulate and track the objects seen by the two eyes.

    Inputs   "<eye>.rgb"        (abstract) ImageRgba8U, e.g. an RgbdSensor's "color_image"
             "<eye>.X_WC"       (abstract) RigidTransform, the colour camera's world pose
                                (an RgbdSensor's "body_pose_in_world" is X_WB: compose
                                X_BC unless it is the identity)
             "looking" 1        (optional) <= 0.5: frames skipped, state kept
             "target_id" 1      (optional) the track to servo to; unconnected or negative:
                                automatic (`pipeline.select_target`)
    Outputs  (all from the state: the last frame, at most one camera period old)
             "objects"          (abstract) tuple of PerceivedObject, not the robot's hand
             "target_position" 3  triangulated (m); NaN before the first, then held while
                                the target is briefly out of view
             "target_image_position" 2  left-eye centroid (px), NaN when not in view
             "hand_image_position" 2  left-eye centroid of the robot's own hand (the blob
                                `PerceptionParams.hand` marks), NaN when not seen
    State: one abstract `PerceptionState`, a periodic (`period_sec`, the camera rate) and
    a forced unrestricted update (`ExecuteForcedEvents` processes one frame).

    Args:
        fx: the left eye's focal length along x (px).
        fy: the left eye's focal length along y (px).
        cx: the left eye's principal point, x (px).
        cy: the left eye's principal point, y (px).
        width: the images' width (px); the "<eye>.rgb" inputs must have this size.
        height: the images' height (px).
        period_sec: the frame period (s, > 0).
        params: the pipeline's parameters; None: `PerceptionParams()`.
        right_intrinsics: the right eye's intrinsics; None: the left eye's.
        table_z: the table top's world height (m; `AddBaltazarLoop` passes it), so that
            a box standing on it is placed by its top face (`stereo.resting_centre`);
            None: every object by its centroids.
    """

    def __init__(self, fx: float, fy: float, cx: float, cy: float, width: int, height: int,
                 period_sec: float = 1.0 / 30.0, params: PerceptionParams | None = None,
                 right_intrinsics: CameraIntrinsics | None = None,
                 table_z: float | None = None):
        LeafSystem.__init__(self)
        if not period_sec > 0:
            raise BaltazarError(f"period_sec must be positive, got {period_sec}")
        self._intrinsics_left = CameraIntrinsics(fx, fy, cx, cy, int(width), int(height))
        self._intrinsics_right = right_intrinsics or self._intrinsics_left
        self._period = float(period_sec)
        self._params = params or PerceptionParams()
        if table_z is not None and not np.isfinite(table_z):
            raise BaltazarError(f"table_z must be a finite height (m) or None, got {table_z}")
        self._table_z = None if table_z is None else float(table_z)

        self._rgb = {}
        self._pose = {}
        for eye, intr in (("left_eye", self._intrinsics_left),
                          ("right_eye", self._intrinsics_right)):
            self._rgb[eye] = self.DeclareAbstractInputPort(
                f"{eye}.rgb", AbstractValue.Make(ImageRgba8U(intr.width, intr.height)))
            self._pose[eye] = self.DeclareAbstractInputPort(
                f"{eye}.X_WC", AbstractValue.Make(RigidTransform()))
        self._target_port = self.DeclareVectorInputPort("target_id", 1)
        self._looking_port = self.DeclareVectorInputPort("looking", 1)

        self._state_index = self.DeclareAbstractState(Value[object](PerceptionState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)

        state_only = {self.abstract_state_ticket(self._state_index)}
        self.DeclareAbstractOutputPort("objects", lambda: Value[object](()),
                                       self._calc_objects, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("target_position", 3, self._calc_target_position,
                                     prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("target_image_position", 2, self._calc_target_uv,
                                     prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("hand_image_position", 2, self._calc_hand_uv,
                                     prerequisites_of_calc=state_only)

    @staticmethod
    def FromCameraInfo(info, period_sec: float = 1.0 / 30.0,
                       params: PerceptionParams | None = None,
                       table_z: float | None = None) -> "ObjectPerception":
        """Perception with a Drake `CameraInfo`'s intrinsics (both eyes share them).

        Args:
            info: the eyes' CameraInfo (e.g. `station.camera_info("left_eye")`).
            period_sec: as the constructor's (s).
            params: as the constructor's; None: `PerceptionParams()`.
            table_z: as the constructor's (m); None: every object by its centroids.

        Returns:
            The ObjectPerception.
        """
        return ObjectPerception(info.focal_x(), info.focal_y(), info.center_x(),
                                info.center_y(), info.width(), info.height(),
                                period_sec=period_sec, params=params, table_z=table_z)

    @property
    def period_sec(self) -> float:
        return self._period

    def perception_state(self, context) -> PerceptionState:
        """What the system remembers between frames.

        Args:
            context: a context of this system.

        Returns:
            Its PerceptionState.
        """
        return context.get_abstract_state(self._state_index).get_value()

    # ------------------------------------------------------------------ update
    def _image(self, eye: str, context) -> np.ndarray:
        port = self._rgb[eye]
        if not port.HasValue(context):
            raise BaltazarError(f"ObjectPerception: input port {port.get_name()!r} is not "
                                "connected (connect the eye camera's color image)")
        image = port.Eval(context)
        intr = self._intrinsics_left if eye == "left_eye" else self._intrinsics_right
        if image.width() != intr.width or image.height() != intr.height:
            raise BaltazarError(
                f"ObjectPerception: {port.get_name()!r} is {image.width()}x{image.height()}, "
                f"the intrinsics are for {intr.width}x{intr.height}")
        return image.data

    def _camera(self, eye: str, context) -> PinholeCamera:
        port = self._pose[eye]
        if not port.HasValue(context):
            raise BaltazarError(f"ObjectPerception: input port {port.get_name()!r} is not "
                                "connected (connect the eye camera's world pose)")
        intr = self._intrinsics_left if eye == "left_eye" else self._intrinsics_right
        return PinholeCamera(intr, port.Eval(context).GetAsMatrix4())

    def _update(self, context, state):
        if self._looking_port.HasValue(context) and not self._looking_port.Eval(context)[0] > 0.5:
            return
        prev: PerceptionState = context.get_abstract_state(self._state_index).get_value()
        t = context.get_time()
        dt = t - prev.last_time if prev.frames > 0 else self._period
        if not dt > 0:
            dt = self._period
        cam_l = self._camera("left_eye", context)
        cam_r = self._camera("right_eye", context)
        objects, tracker = perceive_stereo(self._image("left_eye", context),
                                           self._image("right_eye", context),
                                           cam_l, cam_r, prev.tracker, dt, self._params,
                                           self._table_z)
        hand_uv = np.full(2, np.nan)
        if self._params.hand is not None:
            objects, hand = self._params.hand.split(objects)
            if hand is not None:
                hand_uv = hand.uv_left.copy()
        requested = -1
        if self._target_port.HasValue(context):
            value = float(self._target_port.Eval(context)[0])
            requested = int(round(value)) if np.isfinite(value) else -1
        target_id = select_target(objects, prev.target_id, requested,
                                  alive_ids=[t.id for t in tracker.tracks])
        target = next((o for o in objects if o.track_id == target_id), None)
        target_p_W = prev.target_p_W
        target_uv = np.full(2, np.nan)
        if target is not None:
            target_uv = target.uv_left.copy()
            if target.has_position:
                target_p_W = target.p_W.copy()
        if target_id != prev.target_id and (target is None or not target.has_position):
            target_p_W = np.full(3, np.nan)     # never report another object's position
        new = PerceptionState(tracker=tracker, objects=objects, target_id=target_id,
                              target_p_W=target_p_W, target_uv=target_uv, hand_uv=hand_uv,
                              frames=prev.frames + 1, last_time=t)
        state.get_mutable_abstract_state(self._state_index).set_value(new)

    # ------------------------------------------------------------------ outputs
    def _calc_objects(self, context, output):
        output.set_value(self.perception_state(context).objects)

    def _calc_target_position(self, context, output):
        output.SetFromVector(self.perception_state(context).target_p_W)

    def _calc_target_uv(self, context, output):
        output.SetFromVector(self.perception_state(context).target_uv)

    def _calc_hand_uv(self, context, output):
        output.SetFromVector(self.perception_state(context).hand_uv)
