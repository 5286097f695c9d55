"""ObjectPerception and EffectMonitor LeafSystems, each alone (FixValue, forced and periodic
updates) and wired together."""

import colorsys

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, PortDataType
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.systems.sensors import CameraInfo, ImageRgba8U
from pydrake.trajectories import PiecewisePolynomial

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.camera import CameraIntrinsics, PinholeCamera, look_at
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.effects import EFFECT_NAMES, effect_descriptors
from baltazar_drake.perception.pipeline import HandMarker, PerceptionParams
from baltazar_drake.perception.synthetic import Scene, project_ball, render
from systems.effects import EffectMonitor
from systems.perception import ObjectPerception
from systems.scenario import HAND_HUE_DEG

W, H = 320, 240
INTR = CameraIntrinsics.from_fov_y(W, H, np.deg2rad(45))
X_WL = look_at([0.0, 0.035, 0.4], [0.45, 0.0, 0.0])
X_WR = look_at([0.0, -0.035, 0.4], [0.45, 0.0, 0.0])
BALLS = [("yellow", np.array([0.42, 0.08, 0.03]), 0.03),
         ("blue", np.array([0.50, -0.06, 0.02]), 0.02)]


def _image(balls, X_WC, seed=0):
    cam = PinholeCamera(INTR, X_WC)
    objs = [project_ball(c, p, r, cam) for c, p, r in balls]
    rgba, _ = render(Scene(objects=objs, robot_region=(200, 0, 240, 60)), rng=seed)
    img = ImageRgba8U(W, H)
    img.mutable_data[:] = rgba
    return img


# Baltazar's hand as the eyes see it: a violet blob, the colour of its palm.
VIOLET = tuple(int(255 * c) for c in colorsys.hsv_to_rgb(HAND_HUE_DEG / 360, 0.85, 0.9))
HAND = (VIOLET, np.array([0.36, 0.0, 0.10]), 0.025)
MARKER = HandMarker(HAND_HUE_DEG)


def _perception(period=0.1, hand_marker=None):
    return ObjectPerception(INTR.fx, INTR.fy, INTR.cx, INTR.cy, W, H, period_sec=period,
                            params=PerceptionParams(hand=hand_marker))


def _fix_inputs(system, context, balls=BALLS, seed=0):
    system.GetInputPort("left_eye.rgb").FixValue(context, _image(balls, X_WL, seed))
    system.GetInputPort("right_eye.rgb").FixValue(context, _image(balls, X_WR, seed + 1))
    system.GetInputPort("left_eye.X_WC").FixValue(context, RigidTransform(X_WL))
    system.GetInputPort("right_eye.X_WC").FixValue(context, RigidTransform(X_WR))


# --------------------------------------------------------------------------- ObjectPerception

def test_object_perception_ports():
    s = _perception()
    kinds = {s.get_input_port(i).get_name(): s.get_input_port(i).get_data_type()
             for i in range(s.num_input_ports())}
    assert kinds == {"left_eye.rgb": PortDataType.kAbstractValued,
                     "left_eye.X_WC": PortDataType.kAbstractValued,
                     "right_eye.rgb": PortDataType.kAbstractValued,
                     "right_eye.X_WC": PortDataType.kAbstractValued,
                     "target_id": PortDataType.kVectorValued,
                     "looking": PortDataType.kVectorValued}
    outs = {s.get_output_port(i).get_name(): s.get_output_port(i)
            for i in range(s.num_output_ports())}
    assert set(outs) == {"objects", "target_position", "target_image_position",
                         "hand_image_position"}
    assert outs["objects"].get_data_type() == PortDataType.kAbstractValued
    assert [outs[n].size() for n in ("target_position", "target_image_position",
                                     "hand_image_position")] == [3, 2, 2]
    assert not s.HasAnyDirectFeedthrough()        # outputs come from the state only


def test_object_perception_forced_update_perceives_and_triangulates():
    s = _perception()
    ctx = s.CreateDefaultContext()
    _fix_inputs(s, ctx)
    assert s.GetOutputPort("objects").Eval(ctx) == ()
    assert np.all(np.isnan(s.GetOutputPort("target_position").Eval(ctx)))
    s.ExecuteForcedEvents(ctx)
    objects = s.GetOutputPort("objects").Eval(ctx)
    assert len(objects) == 2
    for o in objects:
        assert list(o.descriptors) == list(DESCRIPTOR_NAMES)
        truth = min(BALLS, key=lambda b: np.linalg.norm(b[1] - o.p_W))
        assert np.linalg.norm(o.p_W - truth[1]) < 0.005
        assert o.descriptors["roundness"] > 0.85
        assert np.all(np.isfinite(o.uv_right))
    big = max(objects, key=lambda o: o.area)         # the default target: the largest
    np.testing.assert_allclose(s.GetOutputPort("target_position").Eval(ctx), big.p_W)
    np.testing.assert_allclose(s.GetOutputPort("target_image_position").Eval(ctx), big.uv_left)
    assert np.all(np.isnan(s.GetOutputPort("hand_image_position").Eval(ctx)))
    assert s.perception_state(ctx).frames == 1


def _forced(system, balls):
    """A context of `system` after one frame of `balls`."""
    ctx = system.CreateDefaultContext()
    _fix_inputs(system, ctx, balls)
    system.ExecuteForcedEvents(ctx)
    return ctx


def test_object_perception_sees_the_hand_by_its_colour_and_not_as_an_object():
    """A violet blob (the colour of Baltazar's palm) among two balls: with the hand's marker
    it is the hand, reported at its centroid, and not an object; without, an object."""
    marked = _perception(hand_marker=MARKER)
    ctx = _forced(marked, BALLS + [HAND])
    objects = marked.GetOutputPort("objects").Eval(ctx)
    assert len(objects) == 2 and not any(MARKER.marks(o) for o in objects)
    uv, _ = PinholeCamera(INTR, X_WL).project(HAND[1])
    np.testing.assert_allclose(marked.GetOutputPort("hand_image_position").Eval(ctx), uv[0],
                               atol=1.0)
    unmarked = _perception()
    ctx = _forced(unmarked, BALLS + [HAND])
    assert len(unmarked.GetOutputPort("objects").Eval(ctx)) == 3
    assert np.all(np.isnan(unmarked.GetOutputPort("hand_image_position").Eval(ctx)))


def test_object_perception_target_request():
    s = _perception()
    ctx = s.CreateDefaultContext()
    _fix_inputs(s, ctx)
    s.ExecuteForcedEvents(ctx)
    objects = s.GetOutputPort("objects").Eval(ctx)
    small = min(objects, key=lambda o: o.area)
    s.GetInputPort("target_id").FixValue(ctx, [small.track_id])
    ctx.SetTime(0.1)
    s.ExecuteForcedEvents(ctx)
    np.testing.assert_allclose(s.GetOutputPort("target_position").Eval(ctx), small.p_W,
                               atol=1e-3)
    assert s.perception_state(ctx).target_id == small.track_id


def test_object_perception_skips_frames_while_not_looking():
    s = _perception()
    ctx = s.CreateDefaultContext()
    _fix_inputs(s, ctx)
    s.GetInputPort("looking").FixValue(ctx, [0.0])
    s.ExecuteForcedEvents(ctx)
    assert s.perception_state(ctx).frames == 0 and s.GetOutputPort("objects").Eval(ctx) == ()
    s.GetInputPort("looking").FixValue(ctx, [1.0])
    s.ExecuteForcedEvents(ctx)
    assert s.perception_state(ctx).frames == 1 and len(s.GetOutputPort("objects").Eval(ctx)) == 2


def test_object_perception_tracks_in_the_context():
    s = _perception(period=0.1)
    ctx = s.CreateDefaultContext()
    other = s.CreateDefaultContext()
    _fix_inputs(s, ctx)
    _fix_inputs(s, other)
    s.ExecuteForcedEvents(ctx)
    first = {o.track_id: o for o in s.GetOutputPort("objects").Eval(ctx)}
    moved = [(c, p + [0.0, 0.02, 0.0], r) for c, p, r in BALLS]     # both balls move 2 cm
    _fix_inputs(s, ctx, moved, seed=5)
    ctx.SetTime(0.1)
    s.ExecuteForcedEvents(ctx)
    second = {o.track_id: o for o in s.GetOutputPort("objects").Eval(ctx)}
    assert set(second) == set(first)                 # same ids after the motion
    for k, o in second.items():
        np.testing.assert_allclose(o.velocity, (o.uv_left - first[k].uv_left) / 0.1)
        assert np.linalg.norm(o.velocity) > 10
        assert np.linalg.norm(o.p_W - first[k].p_W - [0, 0.02, 0]) < 0.006
    # the other context was never updated: the state lives in the context
    assert s.perception_state(other).frames == 0
    assert s.GetOutputPort("objects").Eval(other) == ()


def test_object_perception_holds_an_occluded_target():
    s = _perception(period=0.1)
    ctx = s.CreateDefaultContext()
    _fix_inputs(s, ctx)
    s.ExecuteForcedEvents(ctx)
    target = s.perception_state(ctx).target_id
    p_target = s.GetOutputPort("target_position").Eval(ctx).copy()
    # the big (target) ball disappears from view, e.g. behind the hand
    for k in range(1, 4):
        _fix_inputs(s, ctx, BALLS[1:], seed=k)
        ctx.SetTime(0.1 * k)
        s.ExecuteForcedEvents(ctx)
        assert s.perception_state(ctx).target_id == target
        np.testing.assert_allclose(s.GetOutputPort("target_position").Eval(ctx), p_target)
        assert np.all(np.isnan(s.GetOutputPort("target_image_position").Eval(ctx)))
    # once its track has ended, the remaining ball becomes the target
    for k in range(4, 10):
        ctx.SetTime(0.1 * k)
        s.ExecuteForcedEvents(ctx)
    assert s.perception_state(ctx).target_id != target
    assert np.linalg.norm(s.GetOutputPort("target_position").Eval(ctx) - BALLS[1][1]) < 0.005


def test_object_perception_periodic_update_in_a_simulator():
    s = _perception(period=0.1)
    sim = Simulator(s)
    ctx = sim.get_mutable_context()
    _fix_inputs(s, ctx)
    sim.AdvanceTo(0.25)                               # updates at t = 0, 0.1, 0.2
    st = s.perception_state(ctx)
    assert st.frames == 3 and st.last_time == pytest.approx(0.2)
    assert len(st.tracker.tracks) == 2 and all(t.age == 3 for t in st.tracker.tracks)


def test_object_perception_input_errors_and_camera_info():
    s = _perception()
    ctx = s.CreateDefaultContext()
    with pytest.raises(BaltazarError, match="not connected"):
        s.ExecuteForcedEvents(ctx)
    _fix_inputs(s, ctx)
    s.GetInputPort("left_eye.rgb").FixValue(ctx, ImageRgba8U(160, 120))
    with pytest.raises(BaltazarError, match="160x120"):
        s.ExecuteForcedEvents(ctx)
    info = CameraInfo(W, H, np.deg2rad(45))
    s2 = ObjectPerception.FromCameraInfo(info, period_sec=0.05)
    assert s2.period_sec == 0.05
    ctx2 = s2.CreateDefaultContext()
    _fix_inputs(s2, ctx2)
    s2.ExecuteForcedEvents(ctx2)
    assert len(s2.GetOutputPort("objects").Eval(ctx2)) == 2
    with pytest.raises(BaltazarError, match="table_z must be a finite height"):
        ObjectPerception.FromCameraInfo(info, table_z=float("nan"))


# --------------------------------------------------------------------------- EffectMonitor

def _fix_monitor(m, ctx, obj, hand, contact, window):
    m.GetInputPort("object_image_position").FixValue(ctx, np.asarray(obj, float))
    m.GetInputPort("hand_image_position").FixValue(ctx, np.asarray(hand, float))
    m.GetInputPort("contact").FixValue(ctx, [float(contact)])
    m.GetInputPort("window").FixValue(ctx, [float(window)])


def test_effect_monitor_ports():
    m = EffectMonitor(period_sec=0.1)
    names = [m.get_input_port(i).get_name() for i in range(m.num_input_ports())]
    assert names == ["object_image_position", "hand_image_position", "contact", "window"]
    assert [m.get_input_port(i).size() for i in range(4)] == [2, 2, 1, 1]
    assert m.GetOutputPort("effects").size() == 4 and m.effect_names == EFFECT_NAMES
    assert not m.HasAnyDirectFeedthrough()
    ctx = m.CreateDefaultContext()
    assert np.all(np.isnan(m.GetOutputPort("effects").Eval(ctx)))


def test_effect_monitor_forced_updates_record_the_window():
    dt = 0.1
    m = EffectMonitor(period_sec=dt)
    ctx = m.CreateDefaultContext()
    # closed window: nothing is recorded
    _fix_monitor(m, ctx, [0, 0], [0, 0], 1, 0)
    m.ExecuteForcedEvents(ctx)
    assert len(m.record(ctx)) == 0
    ts = np.arange(12) * dt
    obj = np.column_stack([100 + 40 * ts, np.full(12, 50.0)])              # 40 px/s
    hand = np.column_stack([np.full(12, 10.0), 20 + 30 * ts])               # 30 px/s
    contact = (ts >= 0.3) & (ts < 0.8)                                      # 5 samples
    for k, t in enumerate(ts):
        ctx.SetTime(1.0 + t)
        _fix_monitor(m, ctx, obj[k], hand[k], contact[k], 1)
        m.ExecuteForcedEvents(ctx)
    effects = m.GetOutputPort("effects").Eval(ctx)
    expected = effect_descriptors(ts, obj, hand, contact.astype(float), dt=dt)
    np.testing.assert_allclose(effects, [expected[n] for n in EFFECT_NAMES], atol=1e-9)
    assert effects[0] == pytest.approx(40.0) and effects[1] == pytest.approx(30.0)
    assert effects[3] == pytest.approx(0.5)
    # the window closes: the record (and the effects) are kept
    ctx.SetTime(3.0)
    _fix_monitor(m, ctx, [0, 0], [0, 0], 1, 0)
    m.ExecuteForcedEvents(ctx)
    m.ExecuteForcedEvents(ctx)
    assert len(m.record(ctx)) == 12 and not m.record(ctx).open
    np.testing.assert_allclose(m.GetOutputPort("effects").Eval(ctx), effects)
    # a new window restarts the record
    ctx.SetTime(4.0)
    _fix_monitor(m, ctx, [5, 5], [5, 5], 0, 1)
    m.ExecuteForcedEvents(ctx)
    rec = m.record(ctx)
    assert len(rec) == 1 and rec.open and rec.windows == 2
    assert m.GetOutputPort("effects").Eval(ctx)[3] == 0.0


def test_effect_monitor_periodic_update_in_a_diagram():
    builder = DiagramBuilder()
    m = builder.AddSystem(EffectMonitor(period_sec=0.05, contact_threshold=0.5))
    # the object crossing the image at 60 px/s (a first-order hold reproduces it exactly)
    t = np.linspace(0, 2, 5)
    line = PiecewisePolynomial.FirstOrderHold(t, np.vstack([50 + 60 * t, 80 + 0 * t]))
    src = builder.AddSystem(TrajectorySource(line))
    builder.Connect(src.get_output_port(), m.GetInputPort("object_image_position"))
    hand = builder.AddSystem(ConstantVectorSource([160.0, 120.0]))
    builder.Connect(hand.get_output_port(), m.GetInputPort("hand_image_position"))
    force = builder.AddSystem(ConstantVectorSource([3.0]))      # 3 N > threshold: contact
    builder.Connect(force.get_output_port(), m.GetInputPort("contact"))
    window = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(window.get_output_port(), m.GetInputPort("window"))
    builder.ExportOutput(m.GetOutputPort("effects"), "effects")
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0 - 1e-9)                                  # samples at 0, 0.05, ..., 0.95
    ctx = sim.get_context()
    rec = m.record(m.GetMyContextFromRoot(ctx))
    assert len(rec) == 20
    eff = diagram.GetOutputPort("effects").Eval(ctx)
    assert eff[0] == pytest.approx(60.0, rel=1e-6)             # the inclination of 50 + 60 t
    assert eff[1] == pytest.approx(0.0, abs=1e-9)
    assert eff[3] == pytest.approx(20 * 0.05)                  # contact throughout: 1 s


def test_effect_monitor_samples_touch_faster_than_images():
    """A 40 ms contact (a tap on a ball) is measured at the tactile rate, where the
    cameras' 10 Hz would miss it."""
    builder = DiagramBuilder()
    m = builder.AddSystem(EffectMonitor(period_sec=0.1, contact_period_sec=0.01))
    pulse = PiecewisePolynomial.ZeroOrderHold([0.0, 0.32, 0.36, 2.0], [[0.0, 1.0, 0.0, 0.0]])
    contact = builder.AddSystem(TrajectorySource(pulse))
    builder.Connect(contact.get_output_port(), m.GetInputPort("contact"))
    for name, value in (("object_image_position", [50.0, 80.0]),
                        ("hand_image_position", [160.0, 120.0]), ("window", [1.0])):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), m.GetInputPort(name))
    builder.ExportOutput(m.GetOutputPort("effects"), "effects")
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0 - 1e-9)
    rec = m.record(m.GetMyContextFromRoot(sim.get_context()))
    assert len(rec) == 10 and len(rec.contact_t) == 100
    np.testing.assert_allclose(rec.t, np.arange(10) * 0.1, atol=1e-9)   # the image frames
    assert rec.contact[::10].sum() == 0                                 # missed at 10 Hz
    assert diagram.GetOutputPort("effects").Eval(sim.get_context())[3] == pytest.approx(0.04)
    with pytest.raises(BaltazarError, match="contact_period_sec must divide"):
        EffectMonitor(period_sec=0.1, contact_period_sec=0.03)


# --------------------------------------------------------------------------- wired together

def test_perception_feeds_the_effect_monitor():
    builder = DiagramBuilder()
    p = builder.AddSystem(_perception(period=0.1, hand_marker=MARKER))
    m = builder.AddSystem(EffectMonitor(period_sec=0.1))
    builder.Connect(p.GetOutputPort("target_image_position"),
                    m.GetInputPort("object_image_position"))
    builder.Connect(p.GetOutputPort("hand_image_position"), m.GetInputPort("hand_image_position"))
    for name in ("contact", "window"):
        builder.ExportInput(m.GetInputPort(name), name)
    for name in ("left_eye.rgb", "right_eye.rgb", "left_eye.X_WC", "right_eye.X_WC"):
        builder.ExportInput(p.GetInputPort(name), name)
    builder.ExportOutput(m.GetOutputPort("effects"), "effects")
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    diagram.GetInputPort("left_eye.rgb").FixValue(ctx, _image(BALLS + [HAND], X_WL))
    diagram.GetInputPort("right_eye.rgb").FixValue(ctx, _image(BALLS + [HAND], X_WR, 1))
    diagram.GetInputPort("left_eye.X_WC").FixValue(ctx, AbstractValue.Make(RigidTransform(X_WL)))
    diagram.GetInputPort("right_eye.X_WC").FixValue(ctx, RigidTransform(X_WR))
    diagram.GetInputPort("contact").FixValue(ctx, [0.0])
    diagram.GetInputPort("window").FixValue(ctx, [1.0])
    sim.AdvanceTo(0.55)
    eff = diagram.GetOutputPort("effects").Eval(ctx)
    # a static scene and a static hand: zero velocity slopes, no contact
    np.testing.assert_allclose(eff, [0.0, 0.0, 0.0, 0.0], atol=1e-9)
    rec = m.record(m.GetMyContextFromRoot(ctx))
    assert len(rec) == 6 and np.all(np.isfinite(rec.obj_uv[1:]))
    assert np.all(np.isfinite(rec.hand_uv[1:]))   # the hand seen in every frame
    assert np.all(np.isnan(rec.obj_uv[0]))        # the first frame is not perceived yet
