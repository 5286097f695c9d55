"""The Baltazar station: MultibodyPlant + SceneGraph with the robot, the playground,
the objects and two eye cameras, as one Diagram with named ports (the box at the top
of design.md's closed loop).

    station = MakeBaltazarStation(load_scenario(DEFAULT_SCENARIO), meshcat=None)

The joints are position controlled by the plant's own implicit PD (stable at a 2 ms
step), with gravity compensation from `systems.sensors.make_robot_plant`. Every object
of the scenario's pool is built once, as a free body parked out of sight below the
floor; a trial takes a fresh context and sets what is on the table in it, so that one
station, built once per worker, serves every trial.
"""

import copy
import dataclasses
import typing

import numpy as np

from pydrake.geometry import (MakeRenderEngineVtk, Meshcat, MeshcatParams, MeshcatVisualizer,
                              MeshcatVisualizerParams, RenderEngineVtkParams, Role)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import PdControllerGains, ScopedName
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer
from pydrake.systems.sensors import CameraInfo, RgbdSensor
from pydrake.multibody.math import SpatialVelocity

from baltazar_drake.errors import BaltazarError
from systems import objects as catalogue
from systems.scenario import (JOINT_GROUPS, PACKAGE_XML, ROBOT_JOINTS,
                              TACTILE_SKIN, ObjectSpec, Scenario, Visualization,
                              expand_objects, check_scenario)
from systems.sensors import ROBOT_BASE, make_robot_plant

PARK_X = -2.5         # m: behind the robot, outside the eyes' view frustums
PARK_DEPTH = 1.0      # m below the floor's surface
PARK_SPACING = 0.25   # m between parked objects
PARK_COLUMNS = 16
CAMERA_FROM_TABLE = np.array([0.75, -0.95, 0.60])          # m, Meshcat's camera
CAMERA_TARGET_FROM_TABLE = np.array([-0.15, -0.12, 0.05])  # m, the point it looks at


@dataclasses.dataclass(frozen=True)
class StationObject:
    """One object instance of the station."""

    spec: ObjectSpec
    body_index: object       # BodyIndex
    model_instance: object   # ModelInstanceIndex
    X_W_park: RigidTransform

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def shape(self) -> str:
        return self.spec.shape

    @property
    def color(self) -> str:
        return self.spec.color

    @property
    def size(self) -> str:
        return self.spec.size


def StartMeshcat(host: str = "localhost") -> Meshcat:
    """Starts Drake's Meshcat server, listening on `host` only.

    The loopback interface unless asked otherwise (Drake's own default, "*", is every
    interface), so that a viewer is not open to the network by accident.

    Args:
        host: the interface the server listens on ("*": every interface).

    Returns:
        The running Meshcat, to pass to `MakeBaltazarStation` or a scene's diagram.
    """
    params = MeshcatParams()
    params.host = host
    return Meshcat(params)


def SetMeshcatCamera(meshcat: Meshcat, X_WT: RigidTransform) -> None:
    """Meshcat's camera for the live view and the recordings alike: from in front of the
    table on the arm's side, looking back at the robot and the region where objects are
    placed (offsets in world axes from the table top's centre, X_WT)."""
    p_T = X_WT.translation()
    meshcat.SetCameraPose(p_T + CAMERA_FROM_TABLE, p_T + CAMERA_TARGET_FROM_TABLE)


def contact_visualizer_params(vis: Visualization) -> ContactVisualizerParams:
    """The contact arrows of the scenario's `visualization`."""
    return ContactVisualizerParams(
        publish_period=vis.publish_period, newtons_per_meter=vis.contact_newtons_per_meter,
        newton_meters_per_meter=vis.contact_newton_meters_per_meter,
        force_threshold=vis.contact_force_threshold)


def MakeBaltazarStation(scenario: Scenario, meshcat=None) -> "BaltazarStation":
    """Builds the station Diagram for `scenario`.

    Adds a MeshcatVisualizer (and contact visualisation) and sets Meshcat's camera
    (`SetMeshcatCamera`) when `meshcat` is given.

    Args:
        scenario: what the station is made of (checked, and copied).
        meshcat: a Meshcat to draw the scene in (e.g. `StartMeshcat()`); None: no
            visualisation.

    Returns:
        The BaltazarStation (a Diagram, to simulate alone or to add to a builder).
    """
    return BaltazarStation(scenario, meshcat)


def _frame(plant, scoped_name: str):
    if not scoped_name or scoped_name == "world":
        return plant.world_frame()
    name = ScopedName.Parse(scoped_name)
    if not name.get_namespace():
        return plant.GetFrameByName(name.get_element())
    instance = plant.GetModelInstanceByName(name.get_namespace())
    return plant.GetFrameByName(name.get_element(), instance)


class BaltazarStation(Diagram):
    """The station Diagram; also holds the plant, the object table and the cameras'
    intrinsics, and helpers that act on a context.

    Inputs   "head.position" 4, "arm.position" 6, "hand.position" 4  desired joint
             positions (must be connected or fixed: `fix_commands`)
             "applied_spatial_force"  the plant's (optional; e.g. the Demonstrator's)
    Outputs  "head.state" 8, "arm.state" 12, "hand.state" 8, "robot.state" 28  [q; v]
             "<eye>.rgb" ImageRgba8U 240 x 320, "<eye>.label" (the BodyIndex shown),
             "<eye>.depth" (if the camera config has depth), "<eye>.X_WC" (Drake's
             camera frame: +z forward, +x right, +y down); eye: left_eye, right_eye
             "contact_results", "body_poses", "body_spatial_velocities" (by
             BodyIndex), "query_object", "plant.state"
    Joint orders: HEAD_JOINTS, ARM_JOINTS, HAND_JOINTS, ROBOT_JOINTS (systems.scenario).
    Images are rendered when a port is evaluated, so a consumer's rate is the camera's.

    Every helper that takes a `context` takes the ROOT context (of the outermost diagram
    being simulated) and finds its own subcontext in it, so the same call works on a
    bare station and inside a closed loop; helpers return copies, never views.

    Args:
        scenario: what the station is made of (checked, and copied: later edits of it do
            not change the station).
        meshcat: a Meshcat for the visualisation (see `MakeBaltazarStation`); None: none.
    """

    def __init__(self, scenario: Scenario, meshcat=None):
        super().__init__()
        check_scenario(scenario)
        self.scenario = copy.deepcopy(scenario)  # later edits of `scenario` don't leak in
        scenario = self.scenario
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
        self.plant = plant
        self.scene_graph = scene_graph

        parser = Parser(plant)
        parser.package_map().AddPackageXml(str(PACKAGE_XML))
        ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant,
                               parser)
        try:
            robot = plant.GetModelInstanceByName(scenario.robot.model_instance)
        except RuntimeError as e:
            raise BaltazarError(
                f"scenario: the directives add no model named "
                f"{scenario.robot.model_instance!r} (robot.model_instance)") from e
        self.robot = robot

        specs = expand_objects(scenario)
        object_instances = []
        for spec in specs:
            sdf = catalogue.object_sdf(spec.name, spec.shape, spec.color, spec.size)
            (instance,) = parser.AddModelsFromString(sdf, "sdf")
            object_instances.append(instance)

        # Position-controlled actuators: the plant's own PD controllers.
        actuators = {}
        for group, joints in JOINT_GROUPS.items():
            gains = scenario.robot.gains(group)
            for name, kp, kd in zip(joints, gains.kp, gains.kd):
                actuator = plant.GetJointActuatorByName(name, robot)
                actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
                actuators[name] = actuator
        plant.Finalize()

        # Default robot posture and object poses.
        joints = [plant.GetJointByName(name, robot) for name in ROBOT_JOINTS]
        q0 = np.concatenate([scenario.robot.initial(g) for g in JOINT_GROUPS])
        for joint, q in zip(joints, q0):
            joint.set_default_positions([q])
        context = plant.CreateDefaultContext()
        self._X_WT = plant.CalcRelativeTransform(
            context, plant.world_frame(), _frame(plant, scenario.table_frame))
        self._objects = {}
        for k, (spec, instance) in enumerate(zip(specs, object_instances)):
            body = plant.GetBodyByName("body", instance)
            X_park = RigidTransform([
                PARK_X - PARK_SPACING * (k // PARK_COLUMNS),
                PARK_SPACING * (k % PARK_COLUMNS - PARK_COLUMNS / 2), -PARK_DEPTH])
            obj = StationObject(spec, body.index(), instance, X_park)
            self._objects[spec.name] = obj
            plant.SetDefaultFloatingBaseBodyPose(body, self._initial_pose(obj, context))

        # Commands -> desired state of the PD controllers (actuator order, v_d = 0).
        nu = plant.num_actuators(robot)
        robot_actuators = [plant.get_joint_actuator(i)
                           for i in plant.GetJointActuatorIndices(robot)]
        order = {a.joint().name(): i for i, a in enumerate(robot_actuators)}
        D = np.zeros((2 * nu, len(ROBOT_JOINTS)))
        for k, name in enumerate(ROBOT_JOINTS):
            D[order[name], k] = 1.0
        mux = builder.AddNamedSystem(
            "commands", Multiplexer([len(j) for j in JOINT_GROUPS.values()]))
        to_desired = builder.AddNamedSystem("desired_state", MatrixGain(D))
        builder.Connect(mux.get_output_port(), to_desired.get_input_port())
        builder.Connect(to_desired.get_output_port(),
                        plant.get_desired_state_input_port(robot))
        for k, group in enumerate(JOINT_GROUPS):
            builder.ExportInput(mux.get_input_port(k), f"{group}.position")

        # Joint-state outputs.
        state = plant.get_state_output_port()
        for group, names in list(JOINT_GROUPS.items()) + [("robot", ROBOT_JOINTS)]:
            indices = [plant.GetJointByName(n, robot).index() for n in names]
            S = plant.MakeStateSelectorMatrix(indices)
            selector = builder.AddNamedSystem(f"{group}_state", MatrixGain(S))
            builder.Connect(state, selector.get_input_port())
            builder.ExportOutput(selector.get_output_port(), f"{group}.state")
            if group == "robot":
                robot_state = selector.get_output_port()

        # Gravity compensation of the robot's own weight.
        if scenario.robot.gravity_compensation:
            X_WB = plant.EvalBodyPoseInWorld(
                context, plant.GetBodyByName(ROBOT_BASE, robot))
            robot_plant = make_robot_plant(RigidTransform(X_WB),
                                           time_step=scenario.plant_config.time_step)
            self._robot_plant = robot_plant  # keep alive: InverseDynamics refers to it
            ctrl_joints = [robot_plant.GetJointByName(n).index() for n in ROBOT_JOINTS]
            S_ctrl = robot_plant.MakeStateSelectorMatrix(ctrl_joints)  # x_sel = S x_ctrl
            to_ctrl = builder.AddNamedSystem("to_controller_state", MatrixGain(S_ctrl.T))
            gravity = builder.AddNamedSystem(
                "gravity_compensation",
                InverseDynamics(robot_plant, InverseDynamics.InverseDynamicsMode
                                .kGravityCompensation))
            G = np.zeros((nu, robot_plant.num_velocities()))
            for i, actuator in enumerate(robot_actuators):
                G[i, robot_plant.GetJointByName(actuator.joint().name())
                  .velocity_start()] = 1.0
            to_u = builder.AddNamedSystem("gravity_torques", MatrixGain(G))
            builder.Connect(robot_state, to_ctrl.get_input_port())
            builder.Connect(to_ctrl.get_output_port(),
                            gravity.get_input_port_estimated_state())
            builder.Connect(gravity.get_output_port_generalized_force(),
                            to_u.get_input_port())
            builder.Connect(to_u.get_output_port(), plant.get_actuation_input_port(robot))

        # Eye cameras.
        self._camera_info = {}
        for name, config in scenario.cameras.items():
            if not scene_graph.HasRenderer(config.renderer_name):
                params = config.renderer_class
                if not isinstance(params, RenderEngineVtkParams):
                    params = RenderEngineVtkParams()
                    params.default_clear_color = [config.background.r(), config.background.g(),
                                                  config.background.b()]
                scene_graph.AddRenderer(config.renderer_name, MakeRenderEngineVtk(params))
            color_camera, depth_camera = config.MakeCameras()
            parent = _frame(plant, config.X_PB.base_frame)
            X_PB = parent.GetFixedPoseInBodyFrame() @ config.X_PB.GetDeterministicValue()
            sensor = builder.AddNamedSystem(name, RgbdSensor(
                parent_id=plant.GetBodyFrameIdOrThrow(parent.body().index()),
                X_PB=X_PB, color_camera=color_camera, depth_camera=depth_camera))
            builder.Connect(scene_graph.get_query_output_port(),
                            sensor.query_object_input_port())
            if config.rgb:
                builder.ExportOutput(sensor.color_image_output_port(), f"{name}.rgb")
            if config.label:
                builder.ExportOutput(sensor.label_image_output_port(), f"{name}.label")
            if config.depth:
                builder.ExportOutput(sensor.depth_image_32F_output_port(),
                                     f"{name}.depth")
            builder.ExportOutput(sensor.body_pose_in_world_output_port(), f"{name}.X_WC")
            self._camera_info[name] = color_camera.core().intrinsics()

        builder.ExportInput(plant.get_applied_spatial_force_input_port(),
                            "applied_spatial_force")
        builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
        builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
        builder.ExportOutput(plant.get_body_spatial_velocities_output_port(),
                             "body_spatial_velocities")
        builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
        builder.ExportOutput(state, "plant.state")

        if meshcat is not None:
            vis = scenario.visualization
            MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                           MeshcatVisualizerParams(
                                               publish_period=vis.publish_period,
                                               delete_on_initialization_event=vis
                                               .delete_on_initialization_event))
            if vis.show_proximity:
                MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                               MeshcatVisualizerParams(
                                                   publish_period=vis.publish_period,
                                                   role=Role.kProximity,
                                                   prefix="proximity",
                                                   visible_by_default=False))
            if vis.show_contacts:
                ContactVisualizer.AddToBuilder(builder, plant, meshcat,
                                               contact_visualizer_params(vis))
            SetMeshcatCamera(meshcat, self._X_WT)
        builder.BuildInto(self)
        self.set_name("baltazar_station")

    # ------------------------------------------------------------------ objects
    def _initial_pose(self, obj: StationObject, plant_context) -> RigidTransform:
        spec = obj.spec
        if spec.slot:
            return self._resting_pose(obj, self.scenario.slots[spec.slot], spec.yaw_deg)
        if spec.table_xy:
            return self._resting_pose(obj, spec.table_xy, spec.yaw_deg)
        if spec.pose is not None:
            X_BO = spec.pose.GetDeterministicValue()
            X_WB = self.plant.CalcRelativeTransform(
                plant_context, self.plant.world_frame(),
                _frame(self.plant, spec.pose.base_frame))
            return X_WB @ X_BO
        return obj.X_W_park

    def _resting_pose(self, obj, xy, yaw_deg) -> RigidTransform:
        z = catalogue.object_half_height(obj.shape, obj.size) + 0.0005
        X_TO = RigidTransform(RollPitchYaw(0, 0, np.radians(yaw_deg)),
                              [xy[0], xy[1], z])
        return self._X_WT @ X_TO

    @property
    def objects(self) -> typing.Dict[str, StationObject]:
        """Every object instance, by name (scenario objects first, then the pool)."""
        return dict(self._objects)

    def object_names(self) -> typing.List[str]:
        """The names of every object instance.

        Returns:
            The names, scenario objects first, then the pool's.
        """
        return list(self._objects)

    def find_objects(self, shape=None, color=None, size=None) -> typing.List[str]:
        """The objects with these properties.

        Args:
            shape: one of `systems.objects.SHAPES`; None matches any.
            color: one of `systems.objects.COLORS`; None matches any.
            size: one of `systems.objects.SIZES`; None matches any.

        Returns:
            The names of the matching objects, in `object_names()` order.
        """
        return [o.name for o in self._objects.values()
                if (shape is None or o.shape == shape) and (color is None or o.color == color)
                and (size is None or o.size == size)]

    def _object(self, name) -> StationObject:
        try:
            return self._objects[name]
        except KeyError:
            raise BaltazarError(f"the station has no object {name!r}; it has "
                                f"{sorted(self._objects)}") from None

    def object_body(self, name):
        """The plant's body of an object.

        Args:
            name: the object (one of `object_names()`).

        Returns:
            Its RigidBody in `self.plant`.
        """
        return self.plant.get_body(self._object(name).body_index)

    def X_WT(self) -> RigidTransform:
        """Pose of the table-top frame (centre of the top surface, z up) in world.

        Returns:
            X_WT, computed once from the station's default context.
        """
        return self._X_WT

    def slot_position(self, slot: str) -> np.ndarray:
        """World position of a slot's centre on the table surface.

        Args:
            slot: one of the scenario's slots.

        Returns:
            The point (3,) in world (m).
        """
        if slot not in self.scenario.slots:
            raise BaltazarError(f"no slot {slot!r}; slots are {sorted(self.scenario.slots)}")
        xy = self.scenario.slots[slot]
        return self._X_WT @ np.array([xy[0], xy[1], 0.0])

    def set_object_pose(self, context, name, X_WO: RigidTransform) -> None:
        """Puts object `name` at pose X_WO, at rest, in the (root) `context`.

        Args:
            context: a root context of the diagram that holds this station.
            name: the object (one of `object_names()`).
            X_WO: its pose (of its centre) in world.
        """
        body = self.object_body(name)
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetFreeBodyPose(plant_context, body, X_WO)
        self.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())

    def object_pose(self, context, name) -> RigidTransform:
        """Where an object is in the (root) `context`.

        Args:
            context: a root context of the diagram that holds this station.
            name: the object (one of `object_names()`).

        Returns:
            Its pose X_WO in world (a copy).
        """
        plant_context = self.plant.GetMyContextFromRoot(context)
        return RigidTransform(  # a copy, not a view of the context's cache
            self.plant.EvalBodyPoseInWorld(plant_context, self.object_body(name)))

    def place_object_on_table(self, context, name, xy, yaw_deg: float = 0.0) -> None:
        """Object `name` at rest on the table at (x, y) of the table-top frame.

        Args:
            context: a root context of the diagram that holds this station.
            name: the object (one of `object_names()`).
            xy: its centre in the table-top frame (m).
            yaw_deg: its yaw about the table's normal (degrees).
        """
        self.set_object_pose(context, name,
                             self._resting_pose(self._object(name), xy, yaw_deg))

    def place_object_in_slot(self, context, name, slot: str, yaw_deg: float = 0.0):
        """Object `name` at rest on the table, centred on a slot.

        Args:
            context: a root context of the diagram that holds this station.
            name: the object (one of `object_names()`).
            slot: one of the scenario's slots.
            yaw_deg: its yaw about the table's normal (degrees).
        """
        if slot not in self.scenario.slots:
            raise BaltazarError(f"no slot {slot!r}; slots are {sorted(self.scenario.slots)}")
        self.place_object_on_table(context, name, self.scenario.slots[slot], yaw_deg)

    def random_table_placement(self, rng: np.random.Generator):
        """A place drawn uniformly in the scenario's table_region.

        Args:
            rng: the random generator to draw with.

        Returns:
            (xy, yaw_deg): the centre in the table-top frame (m) and the yaw (degrees).
        """
        region = self.scenario.table_region
        xy = np.asarray(region.center) + rng.uniform(-1, 1, 2) * np.asarray(
            region.half_extents)
        yaw = rng.uniform(-1, 1) * region.yaw_range_deg
        return xy, float(yaw)

    def place_object_randomly(self, context, name, rng: np.random.Generator):
        """Object `name` at rest at a random place of the table_region.

        Args:
            context: a root context of the diagram that holds this station.
            name: the object (one of `object_names()`).
            rng: the random generator to draw the place with (`random_table_placement`).

        Returns:
            (xy, yaw_deg): where it was put, in the table-top frame (m, degrees).
        """
        xy, yaw = self.random_table_placement(rng)
        self.place_object_on_table(context, name, xy, yaw)
        return xy, yaw

    def park_object(self, context, name) -> None:
        """Object `name` back to its parking place below the floor, at rest.

        Args:
            context: a root context of the diagram that holds this station.
            name: the object (one of `object_names()`).
        """
        self.set_object_pose(context, name, self._object(name).X_W_park)

    def park_all_objects(self, context) -> None:
        """Every object back to its parking place below the floor, at rest.

        Args:
            context: a root context of the diagram that holds this station.
        """
        for name in self._objects:
            self.park_object(context, name)

    def hide_objects_from_eyes(self, context, keep=()) -> None:
        """Removes the perception role of every object but `keep` in this (root)
        context's SceneGraph: parked objects are out of the eyes' view anyway, but each
        perception geometry costs a render-engine pose update at every physics step.
        The model keeps the roles: a new context has them all again.

        Args:
            context: a root context of the diagram that holds this station.
            keep: the names of the objects the eyes still see.
        """
        plant, scene_graph = self.plant, self.scene_graph
        sg_context = scene_graph.GetMyMutableContextFromRoot(context)
        inspector = scene_graph.model_inspector()
        for name in self._objects:
            if name in keep:
                continue
            frame = plant.GetBodyFrameIdOrThrow(self.object_body(name).index())
            for gid in inspector.GetGeometries(frame, Role.kPerception):
                scene_graph.RemoveRole(sg_context, plant.get_source_id(), gid,
                                       Role.kPerception)

    def place_alone_on_table(self, context, name: str, xy, yaw_deg: float = 0.0) -> None:
        """One object on the table, as an exploration trial has it.

        Every object but `name` is parked and hidden from the eyes in this context
        (`hide_objects_from_eyes`); `name` is put at rest on the table.

        Args:
            context: a fresh root context of the diagram that holds this station.
            name: the object (one of `object_names()`).
            xy: its centre in the table-top frame (m).
            yaw_deg: its yaw about the table's normal (degrees).
        """
        self.park_all_objects(context)
        self.place_object_on_table(context, name, xy, yaw_deg)
        self.hide_objects_from_eyes(context, keep=(name,))

    def objects_above_floor(self, context) -> typing.List[str]:
        """Objects not parked (above the floor's surface), e.g. to check a trial.

        Args:
            context: a root context of the diagram that holds this station.

        Returns:
            Their names, in `object_names()` order.
        """
        return [n for n in self._objects if self.object_pose(context, n).translation()[2]
                > -0.05]

    # ------------------------------------------------------------------ robot
    def initial_positions(self, group: str = "robot") -> np.ndarray:
        """The scenario's initial posture (also the commands that hold it).

        Args:
            group: "head", "arm", "hand", or "robot" for all of them.

        Returns:
            The joint positions (rad) of the group, in its joint order (ROBOT_JOINTS for
            "robot").
        """
        if group == "robot":
            return np.concatenate([self.scenario.robot.initial(g) for g in JOINT_GROUPS])
        return np.array(self.scenario.robot.initial(group))

    def fix_commands(self, context, head=None, arm=None, hand=None) -> None:
        """Fixes the three position inputs.

        Args:
            context: the station's own context (of a bare station being simulated).
            head: HEAD_JOINTS positions (rad); None: the scenario's initial posture.
            arm: ARM_JOINTS positions (rad); None: the scenario's initial posture.
            hand: HAND_JOINTS positions (rad); None: the scenario's initial posture.
        """
        for group, value in (("head", head), ("arm", arm), ("hand", hand)):
            value = self.initial_positions(group) if value is None else value
            self.GetInputPort(f"{group}.position").FixValue(context,
                                                            np.asarray(value, float))

    def robot_positions(self, context) -> np.ndarray:
        """The robot's joint positions in the (root) `context`.

        Args:
            context: a root context of the diagram that holds this station.

        Returns:
            The positions (rad) over ROBOT_JOINTS (a copy).
        """
        return self._eval(context, "robot.state")[:len(ROBOT_JOINTS)].copy()

    def set_robot_positions(self, context, q) -> None:
        """Sets the robot's joint positions, at rest.

        Args:
            context: a root context of the diagram that holds this station.
            q: joint positions (rad) in ROBOT_JOINTS order.
        """
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        for name, value in zip(ROBOT_JOINTS, q):
            joint = self.plant.GetJointByName(name, self.robot)
            joint.set_angle(plant_context, float(value))
            joint.set_angular_rate(plant_context, 0.0)

    def tactile_geometry_ids(self) -> typing.Dict[str, object]:
        """The hand's tactile geometries, to read contact_results.

        Returns:
            Name -> GeometryId of each tactile geometry, in TACTILE_SKIN order.
        """
        inspector = self.scene_graph.model_inspector()
        result = {}
        for index in self.plant.GetBodyIndices(self.robot):
            for gid in self.plant.GetCollisionGeometriesForBody(self.plant.get_body(index)):
                name = inspector.GetName(gid).split("::")[-1]
                if name in TACTILE_SKIN:
                    result[name] = gid
        return {name: result[name] for name in TACTILE_SKIN}

    # ------------------------------------------------------------------ cameras
    def camera_info(self, eye: str) -> CameraInfo:
        """Intrinsics of a camera.

        Args:
            eye: the camera's name in the scenario (e.g. "left_eye").

        Returns:
            Its CameraInfo (its colour camera's).
        """
        return self._camera_info[eye]

    def camera_pose(self, context, eye: str) -> RigidTransform:
        """Where a camera is in the (root) `context`.

        Args:
            context: a root context of the diagram that holds this station.
            eye: the camera's name in the scenario (e.g. "left_eye").

        Returns:
            Its world pose X_WC (Drake's camera frame; a copy).
        """
        return RigidTransform(self._eval(context, f"{eye}.X_WC"))  # a copy

    # ------------------------------------------------------------------ contexts
    def _eval(self, context, port: str):
        """Evaluates one of the station's output ports in the ROOT `context` (the
        station's own context when it is the root, else the context of the diagram
        that contains it)."""
        return self.GetOutputPort(port).Eval(self.GetMyContextFromRoot(context))
