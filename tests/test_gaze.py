"""The Gaze alone (systems/gaze.py), inputs fixed with FixValue: it passes perception's
target and the primitives' tracking on, rests on the workspace between actions, and
holds still in someone else's effect window."""

import numpy as np
import pytest

from systems.gaze import Gaze
from systems.primitives import ACT, APPROACH, DONE, IDLE

TARGET = [0.4, -0.1, 0.8]
WORKSPACE = [0.5, 0.05, 0.78]


def fixed(gaze, phase, track=1.0, hold=None):
    context = gaze.CreateDefaultContext()
    gaze.GetInputPort("target_position").FixValue(context, TARGET)
    gaze.GetInputPort("track_target").FixValue(context, [track])
    gaze.GetInputPort("phase").FixValue(context, [phase])
    if hold is not None:
        gaze.GetInputPort("hold").FixValue(context, [hold])
    return context


def outputs(gaze, context):
    return (gaze.GetOutputPort("target_position").Eval(context).tolist(),
            float(gaze.GetOutputPort("track_target").Eval(context)[0]))


@pytest.mark.parametrize("phase", [IDLE, APPROACH, ACT, DONE])
def test_without_a_workspace_or_a_hold_it_passes_both_on(phase):
    gaze = Gaze()
    for track in (0.0, 1.0):
        assert outputs(gaze, fixed(gaze, phase, track)) == (TARGET, track)


def test_with_a_workspace_it_rests_there_only_between_actions():
    gaze = Gaze(WORKSPACE)
    for phase in (IDLE, DONE):
        assert np.allclose(outputs(gaze, fixed(gaze, phase))[0], WORKSPACE)
    for phase in (APPROACH, ACT):
        assert outputs(gaze, fixed(gaze, phase))[0] == TARGET
    custom = Gaze(WORKSPACE, waiting_phases=(ACT,))
    assert np.allclose(outputs(custom, fixed(custom, ACT))[0], WORKSPACE)
    assert outputs(custom, fixed(custom, IDLE))[0] == TARGET


def test_a_hold_stops_tracking_and_leaves_the_target():
    gaze = Gaze(WORKSPACE)
    assert outputs(gaze, fixed(gaze, ACT, track=1.0, hold=1.0)) == (TARGET, 0.0)
    assert outputs(gaze, fixed(gaze, ACT, track=1.0, hold=0.0)) == (TARGET, 1.0)
    assert outputs(gaze, fixed(gaze, ACT, track=0.0, hold=0.0)) == (TARGET, 0.0)
