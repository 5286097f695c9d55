# Demonstrations of the recycling game (§5.5.3, Table 5.4): the demonstration scene
# (models/scenarios/demonstration.yaml: the demonstrator's hand across the table, Baltazar
# watching) with the recycling game's objects (models/scenarios/recycling.yaml: two of
# each kind, so that any state of the game is set by placing objects in a fresh context
# with station.place_object_in_slot) instead of the whole object pool (40 parked free
# bodies would cost ~40% of the physics). The objects are recycling.yaml's, all parked;
# tests/test_recycling_demos.py checks that the two lists stay the same.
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
    # The hand's rest pose, as in demonstration.yaml.
    default_free_body_pose:
      palm:
        translation: [0.80, 0.0, 0.90]
        rotation: !Rpy {deg: [0.0, 0.0, 180.0]}

# Baltazar watches with its arm abducted to the right, its hand beyond the table's right
# edge and out of the eyes' view: at the playground's rest posture its hand hangs over the
# right slot's approach (at y = -0.25 m in the world, where the demonstrator's tap on the
# right slot starts) and would block the demonstrator's hand there.
robot:
  initial_arm: [0.38, 0.6, 0.05, 1.44, 0.0, -1.71]

slots:
  left: [-0.13, -0.06]
  right: [-0.13, -0.25]

objects:
- {name: big_ball_1, shape: ball, color: blue, size: big}
- {name: small_ball_1, shape: ball, color: yellow, size: small}
- {name: big_ball_2, shape: ball, color: blue, size: big}
- {name: small_ball_2, shape: ball, color: yellow, size: small}
- {name: box_1, shape: box, color: green1, size: small}
- {name: box_2, shape: box, color: green1, size: small}

# The demonstration's settings (systems.demonstrator.DemonstrationParams: the demonstrator's
# script and gains, the effects Baltazar sees in another's action) over the dataclasses'
# defaults, Baltazar's loop over the playground's (playground.yaml's `loop:`): none differ.
demonstration: {}
