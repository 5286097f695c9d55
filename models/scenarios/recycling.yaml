# The recycling game (§5.5.3, Fig. 5.13): two slots in front of the robot, Left and
# Right, each empty or holding a big ball, a small ball or a box. Boxes go into the bin,
# small balls are tapped off the table, big balls are touched (and then removed).
# Two of each kind of object are built so that any state of the game (both slots, any
# kinds) is set by placing objects in a fresh context: station.place_object_in_slot().
random_seed: 0
# Baltazar's home (the primitives' Init / Return posture, the servo's nominal posture): the
# playground's, with the hand point 4.5 cm further right and 7 cm higher ((0.387, -0.297,
# 0.847) in world instead of (0.384, -0.255, 0.777)). From the playground's home, 5.5 cm from
# the edge of a big ball in the right slot, the arm's way to the left slot and back knocks
# that ball out of its slot; this home is the nearest posture (inverse
# kinematics, hand within 0.25 rad of pointing down) clear of it.
robot:
  initial_arm: [0.447, 0.223, -0.042, 1.584, -0.027, -1.852]
slots:
  left: [-0.13, -0.06]
  right: [-0.13, -0.25]
objects:
- {name: big_ball_1, shape: ball, color: blue, size: big, slot: left}
- {name: small_ball_1, shape: ball, color: yellow, size: small, slot: right}
- {name: big_ball_2, shape: ball, color: blue, size: big}
- {name: small_ball_2, shape: ball, color: yellow, size: small}
- {name: box_1, shape: box, color: green1, size: small}
- {name: box_2, shape: box, color: green1, size: small}

# The game's settings (systems.recycling.RecyclingParams) over the dataclasses' defaults,
# Baltazar's loop over the playground's (playground.yaml's `loop:`). The grasp's carry
# posture is the game's own (RecyclingGame computes it from the bin).
recycling:
  playground:
    primitives:
      # With two slots 19 cm apart, the way from home to the far (left) slot passes over
      # the near one; 0.12 m knocks the near object out of its slot, and much higher a
      # tap's pre-action stage times out above the ball.
      via_height: 0.18
      # A grasp carries the box to the bin in joint space (open loop), whose path dips;
      # lifted 10 cm, the carried box swept the right slot's box into the bin with it.
      lift_height: 0.20
