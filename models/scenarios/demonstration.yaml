# Demonstrations (§5.3.3, §5.5.2, Fig. 5.12): the playground with a second agent, the
# demonstrator, whose hand (models/demonstrator/hand.sdf) stands across the table facing
# Baltazar and grasps, taps and touches the objects while Baltazar watches through its own
# eyes. The hand is a free body driven by systems/demonstrator.py (through the station's
# "applied_spatial_force" input); it waits at the pose below, out of the objects' way.
# Everything else is the default playground (systems/scenario.py): the robot, the table,
# the bin, the floor, the eye cameras, and the whole object pool parked, so that a
# demonstration or a game puts any objects on the table in a fresh context.
random_seed: 0

plant_config:
  time_step: 0.002
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: lagged

directives:
- add_directives:
    file: package://baltazar/playground/playground.dmd.yaml
- add_model:
    name: demonstrator
    file: package://baltazar/demonstrator/hand.sdf
    # The hand's rest ("home") pose: above the far half of the table (table top at
    # z = 0.70, x in [0.18, 0.88]), the back of the hand up, the fingers pointing down,
    # its +x (the fingers' width) towards Baltazar (yaw 180 deg), so the closing axis is
    # the world's y. systems/demonstrator.py reads it from the plant as the home pose.
    default_free_body_pose:
      palm:
        translation: [0.80, 0.0, 0.90]
        rotation: !Rpy {deg: [0.0, 0.0, 180.0]}

objects: []

object_pool:
  shapes: [ball, box]
  colors: [yellow, green1, green2, blue]
  sizes: [tiny, small, medium, large, big]
  copies: 1

# The demonstration's settings (systems.demonstrator.DemonstrationParams: the demonstrator's
# script and gains, the effects Baltazar sees in another's action) over the dataclasses'
# defaults, Baltazar's loop over the playground's (playground.yaml's `loop:`): none differ.
demonstration: {}
