# The interaction games of §5.5.2 (Fig. 5.12 a-d, Table 5.3): one-step emulation. The robot
# sees a demonstrator act on an object, then picks the action and object (among those in front
# of it) most likely to reproduce what it saw: argmax over (a, o) of P(seen effects | A = a, o).
#
# What the robot sees of a demonstration: the visual effects, never the contact (a
# proprioceptive measurement, "not available when observing others", §5.5.2). Without a camera
# watching a demonstrator, a demonstration's effects are its most likely visual effects under
# the network, P(observe | A = action, object); an `effects:` mapping given with a
# demonstration is used as seen instead.
#
# Objects are named as the simulation's objects are (shape_colour_size) and are the ones the
# simulated games put in front of Baltazar; colour is left out of the evidence, since the
# network finds it irrelevant (§5.5.1.3) and colour names differ between data sources.
observe: [ObjVel, ObjHandVel, HandVel]
demonstrations:
  tap_small_ball: {action: tap, object: {Shape: ball, Size: small}}
  grasp_small_box: {action: grasp, object: {Shape: box, Size: small}}
objects:
  ball_green1_small: {Shape: ball, Size: small}
  ball_yellow_small: {Shape: ball, Size: small}
  ball_blue_big: {Shape: ball, Size: big}
  box_yellow_small: {Shape: box, Size: small}
  ball_yellow_big: {Shape: ball, Size: big}
  box_blue_small: {Shape: box, Size: small}
games:
  - name: Fig. 5.12a
    description: one object; the tap's effects
    demonstration: tap_small_ball
    objects: [ball_green1_small]
  - name: Fig. 5.12b (Table 5.3)
    description: two objects; the tap's effects
    demonstration: tap_small_ball
    objects: [ball_blue_big, box_yellow_small]
  - name: Fig. 5.12c
    description: three objects; the grasp's effects
    demonstration: grasp_small_box
    objects: [ball_yellow_big, ball_yellow_small, box_blue_small]
  - name: Fig. 5.12d
    description: three objects; the grasp's effects and the demonstrated object's shape
    demonstration: grasp_small_box
    objects: [ball_yellow_big, ball_yellow_small, box_blue_small]
    match: [Shape]
action_variable: Action
# baltazar-affdata.tsv (the real robot's trials) calls a ball a circle.
aliases:
  Shape: {ball: [circle]}
