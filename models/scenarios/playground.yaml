# The default playground (§5.4.1): Baltazar at a white table with one object on it.
# The whole object set (2 shapes x 4 colours x 5 sizes) is built as a parked pool, so
# that an exploration trial puts any object on the table by setting poses in a fresh
# context, without rebuilding the station. Schema and defaults: systems/scenario.py.
random_seed: 0

# Physics: a discrete plant (4 ms: grasps, taps and touches give the same effects as at
# 2 ms, at two thirds of the cost) solved by SAP's lagged approximation, with
# hydroelastic contact where both geometries have hydroelastic properties (boxes,
# finger pads, table, floor, bin) and point contact otherwise (balls, robot links).
plant_config:
  time_step: 0.004
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: lagged

# The robot, the table, the bin and the floor.
directives:
- add_directives:
    file: package://baltazar/playground/playground.dmd.yaml

# Initial posture (and the commands that hold it): the head looks at the workspace,
# the hand is open above the table at the right of the view.
robot:
  initial_head: [-0.12, 1.02, 0.06, 0.06]   # neck pan, neck tilt, l/r eye vergence
  initial_arm: [0.38, 0.15, 0.05, 1.44, 0.0, -1.71]
  initial_hand: [-0.3, 0.0, -0.3, 0.0]

# Positions on the table-top frame (origin at the centre of the top, x away from the
# robot, y to its left): the two slots of the recycling game and the region where
# exploration places objects at random.
slots:
  left: [-0.13, -0.06]
  right: [-0.13, -0.25]
table_region:
  center: [-0.13, -0.16]
  half_extents: [0.05, 0.07]
  yaw_range_deg: 45.0

objects:
- name: ball_yellow_medium
  shape: ball
  color: yellow
  size: medium
  table_xy: [-0.13, -0.15]

object_pool:
  shapes: [ball, box]
  colors: [yellow, green1, green2, blue]
  sizes: [tiny, small, medium, large, big]
  copies: 1

# The two eye cameras: 320 x 240 colour (and label, for tests) images rendered by VTK,
# on the camera frames of the eyes, so they move with the neck and the vergence.
# `fps` is the rate perception should sample them at (images render on demand).
cameras:
  left_eye: &eye
    name: left_eye
    width: 320
    height: 240
    focal: !FovDegrees {y: 50.0}
    clipping_near: 0.01
    clipping_far: 10.0
    z_near: 0.05
    z_far: 3.0
    X_PB:
      base_frame: baltazar::left_eye_camera
    renderer_name: vtk
    renderer_class: !RenderEngineVtkParams
      default_clear_color: [0.55, 0.55, 0.55]
      lights:
      # A key light, a fill light from the other side (so that no face of a box is left
      # black, without colour to segment) and a weak light along the view.
      - {type: directional, frame: world, direction: [0.2, -0.3, -1.0], intensity: 0.5}
      - {type: directional, frame: world, direction: [0.3, 0.6, -0.6], intensity: 0.3}
      - {type: directional, frame: camera, direction: [0.0, 0.0, 1.0], intensity: 0.25}
    background: {rgba: [0.55, 0.55, 0.55, 1.0]}
    fps: 15.0
    rgb: true
    label: true
    depth: false
  right_eye:
    <<: *eye
    name: right_eye
    X_PB:
      base_frame: baltazar::right_eye_camera

# Meshcat (only when the station is given one).
visualization:
  publish_period: 0.03125
  show_proximity: false
  show_contacts: true

# Baltazar's loop (systems.playground.PlaygroundParams): what the playground sets over the
# dataclasses' defaults; every scene's loop starts from these (systems.scenario.load_settings).
loop:
  # A gain of 8/s (not 4): the hand's exponential approach of its goal ends in half the
  # time, still without overshoot beyond the tolerance on the station.
  servo:
    gain: 8.0
  primitives:
    # An unobstructed approach takes well under 2 s per stage; a stage not converged by
    # then is blocked (the hand on a big object, or a pre-action pose inside the object for
    # a low λ), and waiting longer only costs time.
    approach_timeout: 2.0
    # The hand passes over the biggest objects (10 cm) on its way to the via point
    # instead of knocking them over before the action.
    via_height: 0.12
    approach_speed: 0.3
    # Touch wide open: the palm's pad comes down on the object between the spread fingers
    # and presses it, where the default posture lands the fingertips on the big boxes'
    # tops; the smallest objects fit between the fingers.
    hand_touch: [-0.5, -0.3, -0.5, -0.3]
  # Baltazar's palm by its violet (HAND_HUE_DEG of models/baltazar/make_baltazar.py): its
  # hand is not an object, and its effects follow the hand as the eyes see it, as they
  # follow a demonstrator's glove (the same measurement of the same effects, whoever acts).
  perception:
    hand: {hue_deg: 285.0}

# What the exploration trials draw (baltazar_drake.experiments.exploration.ExplorationSettings:
# also the objects and actions to draw from, by default all of them) and how long one may run.
exploration:
  lambda_range: [0.0, 0.08]     # m, the hand's height above the object's estimated centre
  # A grasp explores the heights at which the hand can close on an object of the set (up to
  # its largest graspable half-size, 3.75 cm, and a margin): the chapter freezes λ at a
  # working value for the first learning (§5.4.1) and tunes it on its own (§5.5.1.1, the
  # controller stage, which sweeps the whole range).
  action_lambda_ranges:
    grasp: [0.0, 0.04]
  # The boxes face the eyes, within 15 degrees of face-on (the eyes look at the region
  # along ~-15 deg). Over the table region's whole +-45 deg, a cube shows one face or two
  # depending on its yaw, and the shape descriptors of boxes would form two clusters by
  # yaw, where the chapter finds one.
  yaw_range_deg: [-30.0, 0.0]
  timeout: 25.0                 # s of simulated time per trial
