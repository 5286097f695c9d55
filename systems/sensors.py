"""The robot's own senses as Drake LeafSystems: touch (TactileSensor) and where its hand
is (HandTracker), each one concern, testable alone; and `make_robot_plant`, the one
builder of the robot-only MultibodyPlant (the HandTracker, the VisualServoController and
the station's gravity compensation use it).
"""

from __future__ import annotations

import typing

import numpy as np

from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable
from pydrake.systems.framework import LeafSystem, ValueProducer

from baltazar_drake.errors import BaltazarError
from systems.scenario import ARM_JOINTS, EYES, PACKAGE_XML

HAND_FRAME = "hand"
# The hand point, in the hand link's frame: on the palm's axis, 3.5 cm beyond the
# palm's distal face (where the thumb and finger pads meet when the hand closes).
HAND_POINT = np.array([0.0, 0.0, -0.115])
ROBOT_URL = "package://baltazar/baltazar/baltazar.urdf"
ROBOT_BASE = "torso"


def make_robot_plant(X_WB: RigidTransform = None, time_step: float = 0.0
                     ) -> MultibodyPlant:
    """The robot alone (no table, no objects), its base `torso` welded at X_WB (default:
    the world origin, as the playground's directives do), finalized; continuous unless
    a `time_step` is given. The one builder of the robot-only plant: the station's
    gravity compensation, the HandTracker and the VisualServoController all use it."""
    plant = MultibodyPlant(time_step=time_step)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(PACKAGE_XML))
    parser.AddModels(url=ROBOT_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(ROBOT_BASE),
                     RigidTransform() if X_WB is None else X_WB)
    plant.Finalize()
    return plant


def robot_base_pose(station) -> RigidTransform:
    """World pose of the robot's base in a station (from its default context)."""
    plant = station.plant
    context = plant.CreateDefaultContext()
    return RigidTransform(plant.EvalBodyPoseInWorld(
        context, plant.GetBodyByName(ROBOT_BASE, station.robot)))


def arm_indices(plant: MultibodyPlant) -> typing.Tuple[np.ndarray, np.ndarray]:
    """Position and velocity indices of ARM_JOINTS in a robot plant."""
    joints = [plant.GetJointByName(name) for name in ARM_JOINTS]
    return (np.array([j.position_start() for j in joints]),
            np.array([j.velocity_start() for j in joints]))


def project_point(X_WC: RigidTransform, K: np.ndarray, p_W) -> np.ndarray:
    """Pixel (u, v) of world point p_W in a camera at X_WC (Drake camera frame, +z
    forward) with intrinsic matrix K; NaN when the point is not in front of it."""
    p_C = X_WC.inverse() @ np.asarray(p_W, float)
    if not p_C[2] > 1e-6:
        return np.full(2, np.nan)
    uvw = K @ p_C
    return uvw[:2] / uvw[2]


# ------------------------------------------------------------------------- touch
class TactileSensor(LeafSystem):
    """Contact results -> the hand's tactile signal (§5.4.3, the contact effect).

    Input    "contact_results"  (abstract) the station's ContactResults
    Outputs  "tactile" 1        1.0 while the hand touches something not ignored with a
                                total force above `threshold` (N), else 0.0
             "contact_force" 1  the summed magnitude (N) of those contact forces
             "skin_forces" 12   the same per tactile geometry (TACTILE_SKIN order)
    No state. The whole hand is tactile, not only the pads: a tap strikes with the
    fingers' outer edge and is felt too. `FromStation` ignores the bodies welded to the
    world (table, floor, bin), which a low tap may graze: the effect is the contact with
    the object. A hydroelastic contact counts its resultant force (normal and friction).

    Args:
        tactile_geometry_ids: name -> GeometryId of each tactile geometry (e.g. the
            station's `tactile_geometry_ids()`); its order is the order of "skin_forces".
        ignored_geometry_ids: geometries whose contacts with the hand do not count (the
            robot's own, the fixed scene's).
        threshold: total force (N, >= 0) above which "tactile" is 1.
    """

    def __init__(self, tactile_geometry_ids: typing.Mapping[str, object],
                 ignored_geometry_ids: typing.Iterable[object] = (),
                 threshold: float = 0.05):
        LeafSystem.__init__(self)
        if not threshold >= 0:
            raise BaltazarError(f"TactileSensor: threshold must be >= 0, got {threshold}")
        self._names = tuple(tactile_geometry_ids)
        if not self._names:
            raise BaltazarError("TactileSensor needs at least one tactile geometry")
        self._index = {gid: k for k, gid in enumerate(tactile_geometry_ids.values())}
        self._ignored = frozenset(ignored_geometry_ids)
        self._threshold = float(threshold)
        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        n = len(self._names)
        forces = self.DeclareCacheEntry(
            "skin forces", ValueProducer(allocate=lambda: Value[object](np.zeros(n)),
                                         calc=self._calc_skin_forces),
            prerequisites_of_calc={self._contact_port.ticket()})
        self._forces = forces
        ticket = {forces.ticket()}
        self.DeclareVectorOutputPort("tactile", 1, self._calc_tactile,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("contact_force", 1, self._calc_total,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("skin_forces", n, self._calc_skin,
                                     prerequisites_of_calc=ticket)

    @staticmethod
    def FromStation(station, threshold: float = 0.05) -> "TactileSensor":
        """A sensor on the hand of a BaltazarStation.

        Contacts with its robot's geometries and with the bodies welded to the world
        (table, floor, bin) are ignored.

        Args:
            station: the BaltazarStation whose "contact_results" the sensor reads.
            threshold: as the constructor's (N).

        Returns:
            The TactileSensor.
        """
        plant = station.plant
        ignored = []
        for k in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(k))
            if body.model_instance() == station.robot or plant.IsAnchored(body):
                ignored += plant.GetCollisionGeometriesForBody(body)
        return TactileSensor(station.tactile_geometry_ids(), ignored, threshold)

    @property
    def geometry_names(self) -> typing.Tuple[str, ...]:
        return self._names

    @property
    def ignored_geometry_ids(self) -> frozenset:
        return self._ignored

    @property
    def threshold(self) -> float:
        return self._threshold

    def _tactile_of(self, id_a, id_b):
        """Index of the tactile geometry in the pair (a, b) when the other one counts,
        else None."""
        for skin, other in ((id_a, id_b), (id_b, id_a)):
            k = self._index.get(skin)
            if k is not None and other not in self._ignored and other not in self._index:
                return k
        return None

    def _calc_skin_forces(self, context, value):
        results = self._contact_port.Eval(context)
        forces = np.zeros(len(self._names))
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = info.point_pair()
            k = self._tactile_of(pair.id_A, pair.id_B)
            if k is not None:
                forces[k] += np.linalg.norm(info.contact_force())
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            k = self._tactile_of(surface.id_M(), surface.id_N())
            if k is not None:
                forces[k] += np.linalg.norm(info.F_Ac_W().translational())
        value.set_value(forces)

    def _skin_forces(self, context) -> np.ndarray:
        return self.get_cache_entry(self._forces.cache_index()).Eval(context)

    def _calc_tactile(self, context, output):
        total = float(np.sum(self._skin_forces(context)))
        output.SetAtIndex(0, 1.0 if total > self._threshold else 0.0)

    def _calc_total(self, context, output):
        output.SetAtIndex(0, float(np.sum(self._skin_forces(context))))

    def _calc_skin(self, context, output):
        output.SetFromVector(self._skin_forces(context))


# ------------------------------------------------------------------------- hand
class HandTracker(LeafSystem):
    """Arm state -> the hand point's world position, velocity and image positions, by
    forward kinematics (proprioception). The hand point (HAND_POINT) is the one the
    VisualServoController brings to the object.

    Inputs   "arm.state" 12      [q; v] over ARM_JOINTS (the station's)
             "<eye>.X_WC"        (abstract, optional) each eye camera's world pose
    Outputs  "hand_position" 3, "hand_velocity" 3  world (m, m/s)
             "<eye>.hand_image_position" 2  pixel (u, v) in that eye; NaN when its X_WC
                                 is not connected or the point is behind it
    No state: the kinematics are a cache entry (a robot-only plant context).

    Args:
        camera_infos: eye name ("left_eye", "right_eye") -> CameraInfo, the intrinsics
            used to project into that eye; eyes left out output NaN (None: every eye).
        X_WB: world pose of the robot's base; None: the world origin.
        hand_point: the tracked point in the hand link's frame (m); default HAND_POINT.
    """

    def __init__(self, camera_infos: typing.Mapping[str, object] = None,
                 X_WB: RigidTransform = None, hand_point=HAND_POINT):
        LeafSystem.__init__(self)
        camera_infos = dict(camera_infos or {})
        unknown = set(camera_infos) - set(EYES)
        if unknown:
            raise BaltazarError(f"HandTracker: unknown eyes {sorted(unknown)}; the eyes are "
                                f"{list(EYES)}")
        self._K = {eye: np.asarray(info.intrinsic_matrix(), float)
                   for eye, info in camera_infos.items()}
        self._plant = make_robot_plant(X_WB)
        self._hand = self._plant.GetFrameByName(HAND_FRAME)
        self._q_index, self._v_index = arm_indices(self._plant)
        self._p_HP = np.asarray(hand_point, float).reshape(3)

        n = len(ARM_JOINTS)
        self._state_port = self.DeclareVectorInputPort("arm.state", 2 * n)
        self._pose_ports = {eye: self.DeclareAbstractInputPort(
            f"{eye}.X_WC", AbstractValue.Make(RigidTransform())) for eye in EYES}
        plant_context = self._plant.CreateDefaultContext()
        self._kinematics = self.DeclareCacheEntry(
            "robot kinematics", ValueProducer(
                allocate=lambda: Value[object](plant_context.Clone()),
                calc=self._calc_kinematics),
            prerequisites_of_calc={self._state_port.ticket()})
        kin = {self._kinematics.ticket()}
        self.DeclareVectorOutputPort("hand_position", 3, self._calc_position,
                                     prerequisites_of_calc=kin)
        self.DeclareVectorOutputPort("hand_velocity", 3, self._calc_velocity,
                                     prerequisites_of_calc=kin)
        for eye in EYES:
            self.DeclareVectorOutputPort(
                f"{eye}.hand_image_position", 2,
                lambda context, output, eye=eye: self._calc_image(context, output, eye),
                prerequisites_of_calc=kin | {self._pose_ports[eye].ticket()})

    @staticmethod
    def FromStation(station) -> "HandTracker":
        """A tracker with both eyes of a BaltazarStation and its robot's base pose.

        Args:
            station: the BaltazarStation whose arm and eyes are tracked.

        Returns:
            The HandTracker.
        """
        return HandTracker({eye: station.camera_info(eye) for eye in EYES},
                           robot_base_pose(station))

    @property
    def hand_point(self) -> np.ndarray:
        return self._p_HP.copy()

    def _calc_kinematics(self, context, value):
        x = self._state_port.Eval(context)
        n = len(ARM_JOINTS)
        plant_context = value.get_mutable_value()
        q = self._plant.GetPositions(plant_context)
        v = np.zeros(self._plant.num_velocities())
        q[self._q_index] = x[:n]
        v[self._v_index] = x[n:]
        self._plant.SetPositions(plant_context, q)
        self._plant.SetVelocities(plant_context, v)

    def _plant_context(self, context):
        return self.get_cache_entry(self._kinematics.cache_index()).Eval(context)

    def hand_position(self, context) -> np.ndarray:
        """The hand point's world position at the "arm.state" input.

        Args:
            context: a context of this system.

        Returns:
            The point (3,) in world (m).
        """
        plant_context = self._plant_context(context)
        return self._plant.CalcPointsPositions(plant_context, self._hand, self._p_HP,
                                               self._plant.world_frame()).reshape(3)

    def _calc_position(self, context, output):
        output.SetFromVector(self.hand_position(context))

    def _calc_velocity(self, context, output):
        plant_context = self._plant_context(context)
        J = self._plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, self._hand, self._p_HP,
            self._plant.world_frame(), self._plant.world_frame())
        output.SetFromVector(J @ self._plant.GetVelocities(plant_context))

    def _calc_image(self, context, output, eye):
        port = self._pose_ports[eye]
        if eye not in self._K or not port.HasValue(context):
            output.SetFromVector(np.full(2, np.nan))
            return
        output.SetFromVector(project_point(port.Eval(context), self._K[eye],
                                           self.hand_position(context)))
