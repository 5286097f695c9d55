# The recycling game (§5.5.3, Fig. 5.13): two slots in front of the robot, Left and
# Right, each empty or holding a big ball, a small ball or a box. Boxes go into the bin,
# small balls are tapped off the table, big balls are touched (and then removed).
# Two of each kind of object are built so that any state of the game (both slots, any
# kinds) is set by placing objects in a fresh context: station.place_object_in_slot().
random_seed: 0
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
