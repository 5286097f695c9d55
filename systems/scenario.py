"""The typed scenario of the Baltazar playground, loaded from YAML with
`pydrake.common.yaml.yaml_load_typed` (as in Drake's and RussTedrake/manipulation's
hardware_station).

A scenario says what the station is made of: the static models (Drake model
directives: robot, table, bin, floor), the physics (`MultibodyPlantConfig`: time step,
contact model and approximation), the robot's initial posture and PD gains, the objects
and where they stand, the object pool kept parked off the table for later trials, the
table's slots and the region where objects are placed at random, the two eye cameras
(`CameraConfig`), and the Meshcat visualisation. Every field has a default, so a YAML
file names only what differs; `Scenario()` is the default playground.

Object placement (`ObjectSpec`): give at most one of
    slot: left                      rest on the table at that slot
    table_xy: [x, y]  (+ yaw_deg)    rest on the table at (x, y) in the table-top frame
    pose: {translation: [..], rotation: !Rpy {deg: [..]}, base_frame: ...}
                                      the object's centre anywhere (world by default)
and none of them to keep the object parked (out of sight, below the floor).

This module is the one home of the scenario schema; the catalogue of shapes, colours
and sizes is `systems.objects`, the joint names and their order `ROBOT_JOINTS` here
(read from the robot generator so there is a single source).
"""

import dataclasses
import math
import typing
from pathlib import Path

from pydrake.common.schema import Rotation, Transform
from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load, yaml_load_typed
from pydrake.geometry import RenderEngineVtkParams, LightParameter, Rgba
from pydrake.multibody.parsing import ModelDirective, AddDirectives
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.sensors import CameraConfig

import baltazar_models
from baltazar_models.baltazar import make_baltazar as ROBOT_DESCRIPTION
from baltazar_drake.errors import BaltazarError
from systems import objects as catalogue

MODELS_DIR = Path(baltazar_models.__file__).resolve().parent
PACKAGE_XML = MODELS_DIR / "package.xml"
SCENARIOS_DIR = MODELS_DIR / "scenarios"
DEFAULT_SCENARIO = SCENARIOS_DIR / "playground.yaml"
"""The exploration's playground scenario file (its `loop:` section tunes the loop)."""
RECYCLING_SCENARIO = SCENARIOS_DIR / "recycling.yaml"
DEMONSTRATION_SCENARIO = SCENARIOS_DIR / "demonstration.yaml"
# The top-level sections of a scenario file that are not the station's: the scenes'
# settings (Baltazar's loop, the exploration, the games), each read into its own dataclass
# by `load_settings`, so that the Scenario and its dump are the station's alone.
SETTINGS_SECTIONS = ("loop", "exploration", "recycling", "demonstration")

HEAD_JOINTS: tuple = ROBOT_DESCRIPTION.HEAD_JOINTS
ARM_JOINTS: tuple = ROBOT_DESCRIPTION.ARM_JOINTS
HAND_JOINTS: tuple = ROBOT_DESCRIPTION.HAND_JOINTS
ROBOT_JOINTS: tuple = HEAD_JOINTS + ARM_JOINTS + HAND_JOINTS
TACTILE_PADS: tuple = ROBOT_DESCRIPTION.TACTILE_PADS
TACTILE_SKIN: tuple = ROBOT_DESCRIPTION.TACTILE_SKIN     # what the TactileSensor reads
HAND_HUE_DEG: float = ROBOT_DESCRIPTION.HAND_HUE_DEG     # the palm's colour, how eyes tell it
JOINT_GROUPS = {"head": HEAD_JOINTS, "arm": ARM_JOINTS, "hand": HAND_JOINTS}
EYES = ("left_eye", "right_eye")


@dataclasses.dataclass
class ObjectSpec:
    """One object instance: what it is and where it stands at the start."""

    name: str = ""             # default: "<shape>_<color>_<size>"
    shape: str = "ball"        # systems.objects.SHAPES
    color: str = "yellow"      # systems.objects.COLORS
    size: str = "medium"       # systems.objects.SIZES
    slot: str = ""             # rest on the table at this slot
    table_xy: list[float] = dataclasses.field(default_factory=list)  # rest at
    #                          (x, y) of the table-top frame; empty: not given
    yaw_deg: float = 0.0       # about the vertical, with `slot` or `table_xy`
    pose: typing.Optional[Transform] = None                # free pose of the centre

    def resolved_name(self) -> str:
        return self.name or catalogue.default_object_name(self.shape, self.color,
                                                          self.size)

    @property
    def parked(self) -> bool:
        return not self.slot and not self.table_xy and self.pose is None


@dataclasses.dataclass
class ObjectPool:
    """Extra parked instances so that a trial can pick any combination without a
    rebuild: `copies` of each shape x colour x size (counting those already listed in
    `Scenario.objects`). Empty lists make no pool."""

    shapes: list[str] = dataclasses.field(default_factory=list)
    colors: list[str] = dataclasses.field(default_factory=list)
    sizes: list[str] = dataclasses.field(default_factory=list)
    copies: int = 1


@dataclasses.dataclass
class PdGains:
    kp: list[float] = dataclasses.field(default_factory=list)  # N m / rad
    kd: list[float] = dataclasses.field(default_factory=list)  # N m s / rad


@dataclasses.dataclass
class RobotConfig:
    """Initial posture (also the commands that hold it) and the actuators' PD gains,
    per group, in the order of HEAD_JOINTS / ARM_JOINTS / HAND_JOINTS (radians)."""

    model_instance: str = "baltazar"
    initial_head: list[float] = dataclasses.field(
        default_factory=lambda: [-0.12, 1.02, 0.06, 0.06])
    initial_arm: list[float] = dataclasses.field(
        default_factory=lambda: [0.38, 0.15, 0.05, 1.44, 0.0, -1.71])
    initial_hand: list[float] = dataclasses.field(
        default_factory=lambda: [-0.3, 0.0, -0.3, 0.0])
    head_gains: PdGains = dataclasses.field(default_factory=lambda: PdGains(
        kp=[30.0, 30.0, 2.0, 2.0], kd=[1.5, 1.5, 0.02, 0.02]))
    arm_gains: PdGains = dataclasses.field(default_factory=lambda: PdGains(
        kp=[400.0, 400.0, 200.0, 200.0, 30.0, 30.0], kd=[25.0, 25.0, 10.0, 10.0, 1.0, 1.0]))
    hand_gains: PdGains = dataclasses.field(default_factory=lambda: PdGains(
        kp=[2.0, 1.0, 2.0, 1.0], kd=[0.03, 0.015, 0.03, 0.015]))
    # Feed-forward gravity compensation of the robot's own weight (a copy of the robot
    # alone in a controller plant), so that PD tracks without steady-state sag.
    gravity_compensation: bool = True

    def initial(self, group: str) -> list[float]:
        return list(getattr(self, f"initial_{group}"))

    def gains(self, group: str) -> PdGains:
        return getattr(self, f"{group}_gains")


@dataclasses.dataclass
class TableRegion:
    """Where objects are placed at random (table-top frame, metres / degrees)."""

    center: list[float] = dataclasses.field(default_factory=lambda: [-0.13, -0.16])
    half_extents: list[float] = dataclasses.field(default_factory=lambda: [0.05, 0.07])
    yaw_range_deg: float = 45.0


@dataclasses.dataclass
class Visualization:
    """Meshcat visualisation, used only when the station is given a Meshcat."""

    publish_period: float = 1.0 / 32
    show_proximity: bool = False
    show_contacts: bool = True
    # Contact arrows at the hand's scale: Drake's default, 10 N per metre, draws a grasp's
    # tens of newtons metres long, across the scene.
    contact_newtons_per_meter: float = 400.0
    contact_newton_meters_per_meter: float = 10.0
    contact_force_threshold: float = 1.0      # N: smaller forces are not drawn
    delete_on_initialization_event: bool = True


def _light(frame: str, direction, intensity: float) -> LightParameter:
    light = LightParameter()
    light.type = "directional"
    light.frame = frame
    light.direction = list(direction)
    light.intensity = intensity
    return light


def _eye_renderer() -> RenderEngineVtkParams:
    """A key light, a fill light from the other side (no face of a box is left black,
    without colour to segment) and a weak light along the view."""
    params = RenderEngineVtkParams()
    params.default_clear_color = [0.55, 0.55, 0.55]
    params.lights = [_light("world", [0.2, -0.3, -1.0], 0.5),
                     _light("world", [0.3, 0.6, -0.6], 0.3),
                     _light("camera", [0.0, 0.0, 1.0], 0.25)]
    return params


def default_eye_camera(eye: str) -> CameraConfig:
    """A 320x240 colour + label camera on `baltazar::<eye>_camera` (§5.4.2)."""
    config = CameraConfig()
    config.name = eye
    config.width = 320
    config.height = 240
    config.focal = CameraConfig.FovDegrees(y=50.0)
    config.clipping_near = 0.01
    config.clipping_far = 10.0
    config.z_near = 0.05
    config.z_far = 3.0
    config.X_PB = Transform(base_frame=f"baltazar::{eye}_camera")
    config.renderer_name = "vtk"
    config.renderer_class = _eye_renderer()
    config.background = Rgba(0.55, 0.55, 0.55, 1.0)
    config.fps = 15.0
    config.rgb = True
    config.label = True
    config.depth = False
    return config


def _default_plant_config() -> MultibodyPlantConfig:
    config = MultibodyPlantConfig()
    config.time_step = 0.004
    config.discrete_contact_approximation = "lagged"
    config.contact_model = "hydroelastic_with_fallback"
    return config


def _default_directives() -> list[ModelDirective]:
    directive = ModelDirective()
    directive.add_directives = AddDirectives(
        file="package://baltazar/playground/playground.dmd.yaml")
    return [directive]


@dataclasses.dataclass
class Scenario:
    """What the station is made of (the module docstring has the whole schema).

    Every field has a default (`Scenario()`: the playground's robot, table and eyes, no
    objects), so that a YAML file names only what differs.

    Attributes:
        random_seed: a seed kept with the scenario; the station draws nothing from it.
        plant_config: the physics: time step (s, > 0: the station needs a discrete
            plant), contact model and approximation (a SAP-family one).
        directives: the static models (robot, table, bin, floor) as Drake model
            directives.
        robot: the robot's initial posture and PD gains.
        table_frame: the scoped name of the table-top frame (centre of the top, z up).
        slots: slot name -> [x, y] of its centre in the table-top frame (m).
        table_region: where objects are placed at random.
        objects: the object instances and where they stand at the start.
        object_pool: extra parked instances, for trials that pick other objects.
        cameras: camera name -> its CameraConfig; must include both EYES.
        visualization: the Meshcat visualisation, used only with a Meshcat.
    """

    random_seed: int = 0
    plant_config: MultibodyPlantConfig = dataclasses.field(
        default_factory=_default_plant_config)
    directives: list[ModelDirective] = dataclasses.field(
        default_factory=_default_directives)
    robot: RobotConfig = dataclasses.field(default_factory=RobotConfig)
    table_frame: str = "table::top"
    slots: dict[str, list[float]] = dataclasses.field(
        default_factory=lambda: {"left": [-0.13, -0.06], "right": [-0.13, -0.25]})
    table_region: TableRegion = dataclasses.field(default_factory=TableRegion)
    objects: list[ObjectSpec] = dataclasses.field(default_factory=list)
    object_pool: ObjectPool = dataclasses.field(default_factory=ObjectPool)
    cameras: dict[str, CameraConfig] = dataclasses.field(
        default_factory=lambda: {eye: default_eye_camera(eye) for eye in EYES})
    visualization: Visualization = dataclasses.field(default_factory=Visualization)


def load_scenario(path=None, *, data: str = None, child_name: str = None) -> Scenario:
    """Loads a Scenario from a YAML file (or a YAML string `data`) and checks it.

    Fields missing from the YAML keep the defaults of `Scenario()`; a mapping given in
    the YAML (cameras, slots) replaces the default mapping as a whole. The scenes'
    settings (SETTINGS_SECTIONS) are not the Scenario's: `load_settings` reads them.

    Args:
        path: the scenario YAML file (e.g. DEFAULT_SCENARIO); give exactly one of `path`
            and `data`.
        data: the YAML document as a string, instead of a file.
        child_name: the top-level key the scenario is under in the document; None: the
            document is the scenario.

    Returns:
        The checked Scenario (`check_scenario`).

    Raises:
        BaltazarError: neither or both of `path` and `data`, a missing file, a YAML or
            schema error (naming the key and the value), or a failed check.
    """
    if (path is None) == (data is None):
        raise BaltazarError("load_scenario needs exactly one of a path or data")
    where = f"scenario {str(path)!r}" if path is not None else "scenario"
    document = _document(where, path, data)
    if child_name is not None and isinstance(document, dict):
        document = document.get(child_name)
    if isinstance(document, dict):
        document = {k: v for k, v in document.items() if k not in SETTINGS_SECTIONS}
    scenario = _typed(Scenario, document, where)
    check_scenario(scenario)
    return scenario


def load_settings(path, section: str, schema, defaults=None):
    """Section `section` of the scenario file `path` as a `schema` dataclass: the file's
    values over the playground's (DEFAULT_SCENARIO's section, when it has one) over
    `defaults` (default `schema()`), so that a scene names only what it changes; then the
    `check()` of each dataclass in it. Errors name the file, the key and the value."""
    settings = defaults if defaults is not None else schema()
    for file in dict.fromkeys((DEFAULT_SCENARIO, Path(path).resolve())):
        where = f"scenario {str(file)!r}"
        document = _document(where, file)
        if isinstance(document, dict) and section in document:
            settings = _typed(schema, document[section], where, settings, f"{section}.")
            try:
                _check_settings(settings, section)
            except BaltazarError as e:
                raise BaltazarError(f"{where}: {e}") from e
    return settings


def _document(where: str, path=None, data: str = None) -> dict:
    """The YAML document of a scenario file (or string), untyped."""
    if path is not None and not Path(path).is_file():
        raise BaltazarError(f"scenario file {str(path)!r} does not exist")
    try:
        return yaml_load(filename=None if path is None else str(path), data=data)
    except Exception as e:  # yaml syntax errors from pydrake, as one message
        raise BaltazarError(f"{where}: {' '.join(str(e).split())}") from e


def _typed(schema, raw, where: str, defaults=None, prefix: str = ""):
    """YAML data `raw` read into a `schema` dataclass over `defaults`; an error names the
    key and the value that the schema rejects."""
    try:
        return yaml_load_typed(schema=schema, data=yaml_dump(raw), defaults=defaults,
                               retain_map_defaults=False)
    except Exception as e:  # yaml / schema errors from pydrake, as one message
        key, value = _rejected(schema, raw, prefix)
        raise BaltazarError(f"{where}: {key or '(root)'}: {value!r}: "
                            f"{' '.join(str(e).split())}") from e


def _rejected(schema, raw, prefix: str) -> tuple[str, typing.Any]:
    """(dotted key, value) of the first entry of `raw` that `schema` rejects, down into
    nested dataclasses (pydrake's messages name the last key at most)."""
    if not isinstance(raw, dict):
        return prefix.rstrip("."), raw
    types = {f.name: f.type for f in dataclasses.fields(schema)}
    for key, value in raw.items():
        try:
            yaml_load_typed(schema=schema, data=yaml_dump({key: value}))
        except Exception:
            sub = types.get(key)
            sub = next((t for t in typing.get_args(sub) if dataclasses.is_dataclass(t)), sub)
            if dataclasses.is_dataclass(sub):
                return _rejected(sub, value, f"{prefix}{key}.")
            return f"{prefix}{key}", value
    return prefix.rstrip("."), raw


def _check_settings(settings, key: str) -> None:
    """Runs the `check()` of `settings` and of the dataclasses in it, the message prefixed
    with the dotted key of the one that failed."""
    for field in dataclasses.fields(settings):
        value = getattr(settings, field.name)
        if dataclasses.is_dataclass(value):
            _check_settings(value, f"{key}.{field.name}")
    if hasattr(settings, "check"):
        try:
            settings.check()
        except BaltazarError as e:
            raise BaltazarError(f"{key}.{e}") from e


def save_scenario(scenario: Scenario, path) -> None:
    Path(path).write_text(scenario_to_yaml(scenario))


def scenario_to_yaml(scenario: Scenario) -> str:
    return yaml_dump_typed(scenario)


def expand_objects(scenario: Scenario) -> list[ObjectSpec]:
    """All object instances the station builds: the scenario's objects, then the pool's
    parked extras, with names resolved (pool copies beyond the first get `_2`, `_3`..).
    """
    result = [dataclasses.replace(spec, name=spec.resolved_name())
              for spec in scenario.objects]
    pool = scenario.object_pool
    names = {spec.name for spec in result}
    for shape in pool.shapes:
        for color in pool.colors:
            for size in pool.sizes:
                have = sum(1 for s in result
                           if (s.shape, s.color, s.size) == (shape, color, size))
                for k in range(have, pool.copies):
                    base = catalogue.default_object_name(shape, color, size)
                    name = base if k == 0 and base not in names else f"{base}_{k + 1}"
                    while name in names:
                        name += "_"
                    names.add(name)
                    result.append(ObjectSpec(name=name, shape=shape, color=color,
                                             size=size))
    return result


def check_scenario(scenario: Scenario) -> None:
    """Raises BaltazarError naming the first problem found."""
    def fail(message):
        raise BaltazarError(f"scenario: {message}")

    if not scenario.plant_config.time_step > 0:
        fail("plant_config.time_step must be > 0 (the station needs a discrete plant "
             "for its PD-controlled actuators)")
    if scenario.plant_config.discrete_contact_approximation not in ("sap", "lagged",
                                                                    "similar"):
        fail("plant_config.discrete_contact_approximation must be sap, lagged or "
             "similar: the station's PD position control needs a SAP-family solver, got "
             f"{scenario.plant_config.discrete_contact_approximation!r}")
    robot = scenario.robot
    for group, joints in JOINT_GROUPS.items():
        n = len(joints)
        if len(robot.initial(group)) != n:
            fail(f"robot.initial_{group} needs {n} values ({', '.join(joints)}), got "
                 f"{len(robot.initial(group))}")
        gains = robot.gains(group)
        if len(gains.kp) != n or len(gains.kd) != n:
            fail(f"robot.{group}_gains needs {n} kp and {n} kd values")
        if any(not (g >= 0 and math.isfinite(g)) for g in gains.kp + gains.kd):
            fail(f"robot.{group}_gains must be finite and >= 0")
    for name, xy in scenario.slots.items():
        if len(xy) != 2:
            fail(f"slot {name!r} needs [x, y] in the table frame, got {xy}")
    region = scenario.table_region
    if len(region.center) != 2 or len(region.half_extents) != 2:
        fail("table_region.center and half_extents need two values each")
    seen = set()
    for spec in expand_objects(scenario):
        try:
            catalogue.check_object(spec.shape, spec.color, spec.size)
        except ValueError as e:
            fail(f"object {spec.name!r}: {e}")
        if spec.name in seen:
            fail(f"two objects are named {spec.name!r}")
        seen.add(spec.name)
        given = [k for k, v in (("slot", bool(spec.slot)),
                                ("table_xy", bool(spec.table_xy)),
                                ("pose", spec.pose is not None)) if v]
        if len(given) > 1:
            fail(f"object {spec.name!r} gives {' and '.join(given)}: give at most one")
        if spec.slot and spec.slot not in scenario.slots:
            fail(f"object {spec.name!r} is in unknown slot {spec.slot!r}; slots are "
                 f"{sorted(scenario.slots)}")
        if spec.table_xy and len(spec.table_xy) != 2:
            fail(f"object {spec.name!r}: table_xy needs [x, y]")
    for name in ("contact_newtons_per_meter", "contact_newton_meters_per_meter",
                 "contact_force_threshold"):
        value = getattr(scenario.visualization, name)
        if not (value > 0 and math.isfinite(value)):
            fail(f"visualization.{name} must be finite and > 0, got {value}")
    for eye in EYES:
        if eye not in scenario.cameras:
            fail(f"cameras must include {eye!r} (have {sorted(scenario.cameras)})")
    for name, camera in scenario.cameras.items():
        for what in ("X_BC", "X_BD"):
            X = getattr(camera, what)
            if (X.base_frame or X.translation.any()
                    or not isinstance(X.rotation.value, Rotation.Identity)):
                fail(f"camera {name!r}: {what} must be the identity (give the camera's "
                     "pose in X_PB) so that the sensor's pose is the camera's pose")
