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
