"""Where Baltazar's eyes go: the one place that decides what the servo's gaze follows."""

from __future__ import annotations

import numpy as np

from pydrake.systems.framework import LeafSystem

from systems.primitives import DONE, IDLE


class Gaze(LeafSystem):
    """Perception's "target_position" and the primitives' "track_target", passed on to
    the servo but
    - while the primitives wait for a command (`waiting_phases`), the `workspace` point
      when one is given (a game's slots: between actions the policy sees the slots, not
      the object it acted on as it rolls away or is carried off);
    - while "hold" is > 0.5 (someone else's effect window), "track_target" 0: the gaze
      stays where it is, so that image velocities are the object's, not the head's.

    Inputs  "target_position" 3, "track_target" 1, "phase" 1, "hold" 1 (optional)
    Outputs "target_position" 3, "track_target" 1
    No state: a function of inputs that come from state, so no algebraic loop.

    Args:
        workspace: the world point (m) the gaze rests on while the primitives wait;
            None: the target, always.
        waiting_phases: the "phase" codes (PHASES) in which the primitives wait.
    """

    def __init__(self, workspace=None, waiting_phases=(IDLE, DONE)):
        LeafSystem.__init__(self)
        self._workspace = None if workspace is None else np.asarray(workspace, float).reshape(3)
        self._waiting = tuple(int(p) for p in waiting_phases)
        self._target = self.DeclareVectorInputPort("target_position", 3)
        self._track = self.DeclareVectorInputPort("track_target", 1)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self._hold = self.DeclareVectorInputPort("hold", 1)
        self.DeclareVectorOutputPort("target_position", 3, self._calc_target)
        self.DeclareVectorOutputPort("track_target", 1, self._calc_track)

    def _calc_target(self, context, output):
        waiting = (self._workspace is not None
                   and int(round(float(self._phase.Eval(context)[0]))) in self._waiting)
        output.SetFromVector(self._workspace if waiting else self._target.Eval(context))

    def _calc_track(self, context, output):
        hold = self._hold.HasValue(context) and float(self._hold.Eval(context)[0]) > 0.5
        output.SetAtIndex(0, 0.0 if hold else float(self._track.Eval(context)[0]))
