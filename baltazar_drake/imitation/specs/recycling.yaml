# The recycling game of §5.5.3 (Fig. 5.13, Fig. 5.14): two slots, Left and Right, each empty or
# holding a big ball, a small ball or a box. Boxes go into the bin, small balls are tapped off
# the table, big balls are touched and then removed by an external agent.
# 4 x 4 slot states + invalid = 17 states; touch / tap / grasp on either slot = 6 actions.
#
# The outcome model (Fig. 5.14) reads each action's effects the same way for every object, then
# applies the task's sorting rule:
# - grasp: a long contact means the hand held the object (a long contact indicates "a
#   successful grasp", Fig. 5.8b) and carried it to the bin. A short contact is a failed grasp;
#   an object that moved with the hand (a grasp moves objects at medium velocity, §5.4.4) was
#   lifted and dropped: a dropped ball rolls away, a dropped box stays; an object that did not
#   move (ObjVel = slow) was never lifted and stays;
# - tap: the object leaves the table when it moves fast (only a tap produces high velocity,
#   §5.5.2); slower, it stays in its slot;
# - touch: moves nothing (a touch induces small velocities, §5.4.4); the external agent takes a
#   big ball away once the touch registers as a long contact;
# - an empty slot: nothing to act on, nothing changes.
# The sorting rule: an object that leaves its slot the way its type should (box into the bin,
# small ball off the table, big ball taken away) empties the slot; any other way out of the slot
# (a ball in the bin or rolling away, a box or a big ball knocked off the table) is an action
# that did not succeed: the invalid state (§5.5.3). The effect states used (Contact = long,
# ObjVel = slow / medium / fast) exist in both data sources.
name: recycling
description: >
  Separate objects by shape: boxes into the bin, small balls off the table, big balls touched
  (then removed by an external agent).
slots: [left, right]
objects:
  big_ball: {Shape: ball, Size: big}
  small_ball: {Shape: ball, Size: small}
  box: {Shape: box, Size: small}
actions:
  TcL: {action: touch, slot: left}
  TcR: {action: touch, slot: right}
  TpL: {action: tap, slot: left}
  TpR: {action: tap, slot: right}
  GrL: {action: grasp, slot: left}
  GrR: {action: grasp, slot: right}
outcomes:
  empty:
    touch: stay
    tap: stay
    grasp: stay
  big_ball:
    touch: [{when: {Contact: long}, to: empty}]
    tap: [{when: {ObjVel: fast}, to: invalid}]
    grasp: [{when: {Contact: long}, to: invalid}, {when: {ObjVel: [medium, fast]}, to: invalid}]
  small_ball:
    touch: stay
    tap: [{when: {ObjVel: fast}, to: empty}]
    grasp: [{when: {Contact: long}, to: invalid}, {when: {ObjVel: [medium, fast]}, to: invalid}]
  box:
    touch: stay
    tap: [{when: {ObjVel: fast}, to: invalid}]
    grasp: [{when: {Contact: long}, to: empty}]
gamma: 0.9
action_variable: Action
# baltazar-affdata.tsv (the real robot's trials) calls a ball a circle.
aliases:
  Shape: {ball: [circle]}
not_captured: >
  The affordances describe one action on one object, so each slot changes on its own. What
  depends on both slots is not in this model: a small ball tapped on the right stays where it
  is when an object lies on the left (§5.5.3), and a ball knocked off one slot may hit the
  other. The transition model is therefore inaccurate in those states, as the chapter says.
