"""Perception algorithms (numpy only): segmentation, descriptors, cameras, stereo, tracking."""

import sys
import zlib

import numpy as np
import pytest

from baltazar_drake.affordances.variables import CATALOGUE
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.camera import CameraIntrinsics, PinholeCamera, look_at
from baltazar_drake.perception.descriptors import (DESCRIPTOR_NAMES, blob_descriptors,
                                                   shape_descriptors)
from baltazar_drake.perception.pipeline import HandMarker, perceive_stereo, select_target
from baltazar_drake.perception.segmentation import (SegmentationParams, chromatic_mask,
                                                    hue_degrees, segment)
from baltazar_drake.perception.stereo import (epipolar_distances, fundamental_matrix,
                                              hellinger_distance, match_stereo,
                                              triangulate_midpoint)
from baltazar_drake.perception.synthetic import (COLOURS, Scene, SceneObject, iou,
                                                 project_ball, render)
from baltazar_drake.perception.tracking import TrackerState, update_tracks

SIZES = (6, 9, 13, 18, 25)          # five object sizes, image radius / half-side in px
KINDS = ("ball", "box", "cube")


def _best_iou(blob, masks):
    full = blob.full_mask()
    return max(iou(full, m) for m in masks)


# --------------------------------------------------------------------------- segmentation

@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("colour", sorted(COLOURS))
def test_segmentation_iou_every_kind_colour_and_size(kind, colour):
    rng = np.random.default_rng(zlib.crc32(f"{kind}/{colour}".encode()))   # not hash(): salted
    for r in SIZES:
        obj = SceneObject(kind, colour, (160 + rng.uniform(-3, 3), 100 + rng.uniform(-3, 3)),
                          r, angle=rng.uniform(0, np.pi / 2),
                          aspect=1.0 if kind != "box" else rng.uniform(1.0, 1.4))
        img, masks = render(Scene(objects=[obj]), rng=int(rng.integers(1 << 30)))
        blobs = segment(img)
        assert len(blobs) == 1, (kind, colour, r, [b.area for b in blobs])
        assert iou(blobs[0].full_mask(), masks[0]) >= 0.9, (kind, colour, r)


def test_segmentation_several_objects_next_to_the_robot_and_touching():
    objs = [SceneObject("ball", "yellow", (60, 60), 12),
            SceneObject("box", "blue", (160, 70), 10, angle=0.3),
            SceneObject("cube", "green1", (250, 150), 14, angle=np.pi / 4),
            SceneObject("ball", "green2", (100, 165), 8),        # touches the robot
            SceneObject("ball", "blue", (200, 60), 9),
            SceneObject("box", "yellow", (219, 60), 9)]               # touches the blue ball
    img, masks = render(Scene(objects=objs), rng=3)
    for coarse in (1, 2):
        blobs = segment(img, coarse=coarse)
        assert len(blobs) == len(objs)
        for b in blobs:
            assert _best_iou(b, masks) >= 0.9
    # the dark robot region and the white table are background
    bare, _ = render(Scene(objects=[]), rng=4)
    assert segment(bare) == []
    assert chromatic_mask(bare).mean() < 1e-3         # a few isolated noise pixels at most


def test_blob_fields_and_contour():
    img, masks = render(Scene(objects=[SceneObject("ball", "blue", (80.3, 90.7), 10)]), rng=1)
    (b,) = segment(img)
    ys, xs = np.nonzero(b.full_mask())
    assert b.area == len(xs)
    np.testing.assert_allclose(b.centroid, [80.3, 90.7], atol=0.3)
    r0, c0, r1, c1 = b.bbox
    assert (r0, c0) == (ys.min(), xs.min()) and (r1, c1) == (ys.max() + 1, xs.max() + 1)
    assert not b.touches_border
    c = b.contour
    assert c.shape[1] == 2 and 40 < len(c) < 120
    np.testing.assert_allclose(np.linalg.norm(c - b.centroid, axis=1), 10, atol=1.5)
    assert b.hue_hist.sum() == pytest.approx(1.0)


def test_holes_are_filled_and_tiny_blobs_dropped():
    img, masks = render(Scene(objects=[SceneObject("box", "yellow", (100, 100), 15)]), rng=2)
    img[98:103, 98:103, :3] = 250            # a white highlight inside the box
    img[20:23, 20:23, :3] = (0, 0, 255)      # a 9-pixel blue speck
    (b,) = segment(img)
    assert iou(b.full_mask(), masks[0]) >= 0.97
    assert len(segment(img, SegmentationParams(min_area=5))) == 2


def test_hue_and_histogram():
    px = np.array([[255, 0, 0], [255, 255, 0], [0, 255, 0], [0, 255, 255], [0, 0, 255],
                   [255, 0, 255], [128, 128, 128]], dtype=np.uint8)
    np.testing.assert_allclose(hue_degrees(px), [0, 60, 120, 180, 240, 300, 0], atol=1e-4)
    expected_bin = {"yellow": 2, "green1": 4, "green2": 6, "blue": 9}
    for colour, k in expected_bin.items():
        img, _ = render(Scene(objects=[SceneObject("ball", colour, (160, 120), 15)]), rng=5)
        (b,) = segment(img)
        d = blob_descriptors(b)
        h = np.array([d[f"hue_{i}"] for i in range(16)])
        assert int(np.argmax(h)) == k, colour
        # one salient peak (uniform colour): the peak bin and a neighbour hold nearly all
        assert h[k] + max(h[k - 1], h[(k + 1) % 16]) > 0.97, colour


def test_bad_images_are_rejected():
    with pytest.raises(BaltazarError):
        segment(np.zeros((10, 10), dtype=np.uint8))
    with pytest.raises(BaltazarError):
        segment(np.zeros((10, 10, 3), dtype=np.float32))


# --------------------------------------------------------------------------- descriptors

def test_descriptor_names_are_the_trial_table_columns():
    cols = [c for e in CATALOGUE if e.name in ("Color", "Shape", "Size") for c in e.raw_columns]
    assert list(DESCRIPTOR_NAMES) == cols


def test_descriptors_of_ideal_shapes():
    yy, xx = np.mgrid[0:201, 0:201]
    disc = (xx - 100) ** 2 + (yy - 100) ** 2 <= 80 ** 2
    d = shape_descriptors(disc)
    assert d["roundness"] == pytest.approx(1.0, abs=0.03)
    assert d["compactness"] == pytest.approx(1.0, abs=0.03)
    assert d["squareness"] == pytest.approx(np.pi / 4, abs=0.02)
    assert d["eccentricity"] < 0.05 and d["convexity"] > 0.97
    assert d["size"] == pytest.approx(160, rel=0.01)
    square = np.zeros((120, 120), bool)
    square[10:110, 10:110] = True
    d = shape_descriptors(square)
    assert d["squareness"] == pytest.approx(1.0, abs=1e-4) and d["convexity"] == 1.0
    assert d["roundness"] == pytest.approx(2 / np.pi, abs=0.01)
    assert d["compactness"] == pytest.approx(np.pi / 4, abs=0.01)
    assert d["eccentricity"] < 1e-6
    rect = np.zeros((120, 220), bool)
    rect[10:110, 10:210] = True            # 2:1
    d = shape_descriptors(rect)
    assert d["eccentricity"] == pytest.approx(np.sqrt(1 - 0.25), abs=0.01)
    assert d["roundness"] == pytest.approx(4 * 2 / (np.pi * 5), abs=0.01)
    assert d["compactness"] == pytest.approx(4 * np.pi * 2 / 36, abs=0.01)
    hexagon = np.zeros((201, 201), bool)     # regular, circumradius 90
    ang = np.deg2rad(np.arange(6) * 60)
    normals = np.column_stack([np.cos(ang + np.pi / 6), np.sin(ang + np.pi / 6)])
    hexagon[:] = np.all(np.stack([xx - 100, yy - 100], -1) @ normals.T <= 90 * np.sqrt(3) / 2, -1)
    d = shape_descriptors(hexagon)
    assert d["compactness"] == pytest.approx(0.907, abs=0.01)
    assert d["roundness"] == pytest.approx(0.827, abs=0.01)
    assert d["squareness"] == pytest.approx(0.75, abs=0.015)
    line = np.zeros((5, 40), bool)
    line[2, 3:30] = True                     # collinear centres
    d = shape_descriptors(line)
    assert d["eccentricity"] > 0.99 and d["convexity"] == pytest.approx(1.0)
    # Its hull is the 26 px segment between the end pixels' centres, taken twice round, so
    # H1 (that segment grown by a 1 px disc) has area 26 + pi/4 and perimeter 52 + pi.
    assert d["compactness"] == pytest.approx(4 * np.pi * (26 + np.pi / 4) / (52 + np.pi) ** 2,
                                             rel=1e-3)
    yy2, xx2 = np.mgrid[:300, :300] - 150.0
    along, across = (xx2 + yy2) / np.sqrt(2), (yy2 - xx2) / np.sqrt(2)
    turned = (np.abs(along) <= 100) & (np.abs(across) <= 50)          # 2:1 turned 45 deg
    assert shape_descriptors(turned)["eccentricity"] == pytest.approx(np.sqrt(1 - 0.25),
                                                                      abs=0.01)
    ring = disc & ~((xx - 100) ** 2 + (yy - 100) ** 2 <= 40 ** 2)
    cshape = ring & (xx < 120)              # concave
    assert shape_descriptors(cshape)["convexity"] < 0.8


def _shape_samples(rng, n_per_size=4):
    rows = []
    for kind in KINDS:
        for r in SIZES:
            for _ in range(n_per_size):
                obj = SceneObject(
                    kind, str(rng.choice(sorted(COLOURS))),
                    (160 + rng.uniform(-2, 2), 110 + rng.uniform(-2, 2)), r,
                    angle=rng.uniform(0, np.pi / 2),
                    aspect=rng.uniform(0.95, 1.0) if kind == "ball" else
                    (rng.uniform(1.0, 1.4) if kind == "box" else 1.0),
                    elevation=np.deg2rad(rng.uniform(35, 65)))
                img, _ = render(Scene(objects=[obj]), rng=int(rng.integers(1 << 30)))
                (b,) = segment(img)
                rows.append((kind, r, blob_descriptors(b)))
    return rows


def test_descriptors_separate_balls_from_boxes_at_every_size():
    rows = _shape_samples(np.random.default_rng(7))

    def values(kinds, name):
        return np.array([d[name] for k, _, d in rows if k in kinds])

    balls = ("ball",)
    # roundness separates balls from boxes seen in any pose
    assert values(balls, "roundness").min() > 0.845 > values(("box", "cube"), "roundness").max()
    # squareness separates balls from box faces
    assert values(balls, "squareness").max() < 0.92 < values(("box",), "squareness").min()
    # compactness: balls are ~1, box faces far lower
    assert values(balls, "compactness").min() > 0.94 > values(("box",), "compactness").max()
    # the size grows with the object size, for each kind
    for kind in KINDS:
        sizes = [np.mean([d["size"] for k, r, d in rows if k == kind and r == s]) for s in SIZES]
        assert np.all(np.diff(sizes) > 0)
    # a linear rule on the five shape descriptors classifies all of them
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import LinearSVC
    names = ["convexity", "eccentricity", "compactness", "roundness", "squareness"]
    X = StandardScaler().fit_transform([[d[n] for n in names] for _, _, d in rows])
    y = np.array([k == "ball" for k, _, _ in rows])
    assert LinearSVC(C=10.0, max_iter=20000).fit(X, y).score(X, y) == 1.0


# --------------------------------------------------------------------------- cameras

INTR = CameraIntrinsics.from_fov_y(320, 240, np.deg2rad(45))


def _eyes(baseline=0.07, fixation=(0.45, 0.0, 0.0)):
    """Two verging eyes 0.4 m above the table looking at `fixation`."""
    left = PinholeCamera(INTR, look_at([0.0, baseline / 2, 0.4], fixation))
    right = PinholeCamera(INTR, look_at([0.0, -baseline / 2, 0.4], fixation))
    return left, right


def test_camera_projection_convention_and_rays():
    cam = PinholeCamera(INTR, look_at([0, 0, 0], [1, 0, 0]))    # looking along +x, up +z
    uv, z = cam.project([[2.0, 0, 0], [2.0, -0.5, 0], [2.0, 0, 0.5], [-1.0, 0, 0]])
    np.testing.assert_allclose(uv[0], [INTR.cx, INTR.cy])
    assert uv[1, 0] > INTR.cx            # world -y is to the right
    assert uv[2, 1] < INTR.cy            # world +z is up in the image (smaller v)
    assert np.all(np.isnan(uv[3])) and z[3] < 0
    pts = np.random.default_rng(0).uniform([1, -0.5, -0.5], [3, 0.5, 0.5], (20, 3))
    uv, z = cam.project(pts)
    o, d = cam.rays(uv)
    np.testing.assert_allclose(o + d * (np.linalg.norm(pts - o, axis=1))[:, None], pts,
                               atol=1e-9)
    with pytest.raises(BaltazarError):
        PinholeCamera(INTR, np.eye(3))


def test_triangulation_within_a_millimetre():
    left, right = _eyes()
    rng = np.random.default_rng(1)
    for p in rng.uniform([0.3, -0.15, 0.0], [0.6, 0.15, 0.1], (25, 3)):
        uv_l, _ = left.project(p)
        uv_r, _ = right.project(p)
        q, gap = triangulate_midpoint(left, uv_l[0], right, uv_r[0])
        assert np.linalg.norm(q - p) < 1e-3 and gap < 1e-6
    # noisy pixels: the midpoint lies between the rays, the gap reports the mismatch
    uv_l, _ = left.project([0.45, 0.05, 0.02])
    uv_r, _ = right.project([0.45, 0.05, 0.02])
    q, gap = triangulate_midpoint(left, uv_l[0] + [0, 2.0], right, uv_r[0])
    assert 0 < gap < 0.01 and np.linalg.norm(q - [0.45, 0.05, 0.02]) < 0.01
    # parallel rays do not meet
    q, gap = triangulate_midpoint(left, uv_l[0], left, uv_l[0])
    assert np.all(np.isnan(q))


def test_epipolar_geometry_and_matching():
    left, right = _eyes()
    pts = np.array([[0.4, 0.1, 0.02], [0.5, -0.1, 0.03], [0.45, 0.0, 0.05]])
    uv_l, _ = left.project(pts)
    uv_r, _ = right.project(pts)
    F = fundamental_matrix(left, right)
    D = epipolar_distances(F, uv_l, uv_r)
    assert np.all(np.diag(D) < 1e-6)
    hists = np.eye(16)[[2, 10, 5]]
    order = [2, 0, 1]                     # shuffled right blobs
    pairs = match_stereo(uv_l, hists, uv_r[order], hists[order], left, right)
    assert sorted(pairs) == [(0, 1), (1, 2), (2, 0)]
    # same colour everywhere: the epipolar constraint alone still pairs them
    same = np.tile(np.eye(16)[2], (3, 1))
    pairs = match_stereo(uv_l, same, uv_r[order], same, left, right)
    assert sorted(pairs) == [(0, 1), (1, 2), (2, 0)]
    # different colours do not match
    assert match_stereo(uv_l[:1], hists[:1], uv_r[1:2], hists[1:2], left, right) == []


def test_stereo_pipeline_on_rendered_balls():
    left, right = _eyes()
    balls = [("yellow", [0.42, 0.08, 0.025]), ("blue", [0.50, -0.06, 0.03]),
             ("green1", [0.46, 0.0, 0.02])]
    imgs = []
    for cam in (left, right):
        objs = [project_ball(c, p, 0.025, cam) for c, p in balls]
        img, _ = render(Scene(objects=objs, robot_region=None), rng=len(imgs))
        imgs.append(img)
    objects, tracker = perceive_stereo(imgs[0], imgs[1], left, right, TrackerState(), 1 / 30)
    assert len(objects) == 3 and len(tracker.tracks) == 3
    for colour, p in balls:
        hue_bin = {"yellow": 2, "blue": 9, "green1": 4}[colour]
        (o,) = [o for o in objects if o.descriptors[f"hue_{hue_bin}"] > 0.5]
        assert np.linalg.norm(o.p_W - p) < 0.005, (colour, o.p_W, p)
        assert o.stereo_gap < 0.002
    assert select_target(objects, -1) == max(objects, key=lambda o: o.area).track_id
    assert select_target(objects, objects[1].track_id) == objects[1].track_id
    assert select_target(objects, 99, requested_id=7) == 7
    # Track ids start at 0: a request for track 0 holds even when it is out of view.
    assert select_target([o for o in objects if o.track_id != 0], 99, requested_id=0) == 0
    assert select_target((), -1) == -1
    # an occluded target (not in view, track alive) stays the target
    assert select_target(objects[:1], objects[2].track_id,
                         alive_ids=[o.track_id for o in objects]) == objects[2].track_id
    assert select_target(objects[:1], objects[2].track_id) == objects[0].track_id


# --------------------------------------------------------------------------- tracking

def test_tracking_keeps_ids_through_motion():
    yellow, blue = np.eye(16)[2], np.eye(16)[10]
    state = TrackerState()
    a, b = np.array([50.0, 100.0]), np.array([250.0, 100.0])
    va, vb = np.array([12.0, 2.0]), np.array([-12.0, 0.0])     # px/frame: they cross
    ids0 = None
    for k in range(20):
        pa, pb = a + k * va, b + k * vb
        order = [1, 0] if k % 2 else [0, 1]                     # observation order varies
        cents = np.array([pa, pb])[order]
        hists = np.array([yellow, blue])[order]
        upd = update_tracks(state, cents, hists, dt=1.0)
        ids = dict(zip(order, upd.ids))
        if ids0 is None:
            ids0 = ids
            assert sorted(ids.values()) == [0, 1]
        assert ids == ids0, k
        if k > 0:
            vel = dict(zip(order, upd.velocities))
            np.testing.assert_allclose(vel[0], va)
            np.testing.assert_allclose(vel[1], vb)
        state = upd.state
    assert state.next_id == 2 and state.frame == 20


def test_tracking_misses_new_tracks_and_immutability():
    h = np.eye(16)[5]
    s0 = TrackerState()
    s1 = update_tracks(s0, [[100, 100]], [h], dt=0.1).state
    assert s0.tracks == () and len(s1.tracks) == 1
    s2 = update_tracks(s1, np.zeros((0, 2)), np.zeros((0, 16)), dt=0.1).state  # not seen
    assert s2.tracks[0].misses == 1
    u3 = update_tracks(s2, [[104, 100]], [h], dt=0.1)           # seen again, 2 frames later
    assert u3.ids[0] == 0
    np.testing.assert_allclose(u3.velocities[0], [20.0, 0.0])   # 4 px over 0.2 s
    far = update_tracks(u3.state, [[300, 200]], [h], dt=0.1)    # beyond the gate: new id
    assert far.ids[0] == 1
    s = far.state
    for _ in range(6):
        s = update_tracks(s, np.zeros((0, 2)), np.zeros((0, 16)), dt=0.1).state
    assert s.tracks == () and s.next_id == 2                    # ended, ids never reused


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))



def test_an_eye_that_sees_nothing_gives_no_stereo_position():
    """An object that leaves one eye's view (a tapped ball) must not stop the pipeline."""
    left, right = _eyes()
    seen, _ = render(Scene(objects=[project_ball("yellow", [0.45, 0.0, 0.025], 0.025, left)],
                           robot_region=None), rng=0)
    empty, _ = render(Scene(objects=[], robot_region=None), rng=1)
    objects, _ = perceive_stereo(seen, empty, left, right, TrackerState(), 1 / 30)
    assert len(objects) == 1 and np.isnan(objects[0].p_W).all()
    objects, _ = perceive_stereo(empty, empty, left, right, TrackerState(), 1 / 30)
    assert objects == ()


@pytest.mark.parametrize("fx, fy", [(0.0, 250.0), (250.0, 0.0), (-1.0, 250.0)])
def test_a_camera_needs_positive_focal_lengths(fx, fy):
    with pytest.raises(BaltazarError, match="focal lengths must be positive"):
        CameraIntrinsics(fx, fy, 160.0, 120.0, 320, 240)
    assert CameraIntrinsics(1e-3, 1e-3, 160.0, 120.0, 320, 240).fx == 1e-3


def test_a_hand_marker_counts_the_bins_within_its_tolerance_and_half_a_bin():
    width = 360.0 / 16
    marker = HandMarker(hue_deg=5.5 * width, tolerance_deg=25.0)    # bin 5's centre
    for k, inside in [(5, True), (6, True), (4, True), (7, False), (3, False)]:
        hist = np.zeros(16)
        hist[k] = 3.0                  # 1, 2 bins away: 22.5 and 45 degrees from the hue
        assert marker.share(hist) == (1.0 if inside else 0.0), k
    assert HandMarker().share(np.ones(16)) == 0.0                   # no hue: marks nothing


def test_epipolar_distance_is_the_mean_of_the_two_point_line_distances():
    left, right = _eyes()
    F = fundamental_matrix(left, right)
    uv_l, _ = left.project(np.array([[0.45, 0.05, 0.03]]))
    uv_r, _ = right.project(np.array([[0.45, 0.05, 0.03]]))
    line_r = F @ np.append(uv_l[0], 1.0)                 # uv_l's epipolar line in the right eye
    normal = line_r[:2] / np.hypot(*line_r[:2])
    off = uv_r[0] + 2.0 * normal                         # 2 px off that line
    line_l = F.T @ np.append(off, 1.0)                   # off's epipolar line in the left eye
    to_line_l = abs(line_l @ np.append(uv_l[0], 1.0)) / np.hypot(*line_l[:2])
    assert epipolar_distances(F, uv_l, off[None])[0, 0] == pytest.approx(
        0.5 * (2.0 + to_line_l), rel=1e-6)


def test_matching_weighs_colour_and_epipolar_distance_by_their_limits():
    """One left blob, two right candidates: the same colour 2 px off the epipolar line
    (cost 2/8) beats an exact epipolar match of a colour 0.2 away (cost 0.2/0.5)."""
    left, right = _eyes()
    p = np.array([[0.45, 0.05, 0.03]])
    uv_l, _ = left.project(p)
    uv_r, _ = right.project(p)
    line_r = fundamental_matrix(left, right) @ np.append(uv_l[0], 1.0)
    off = uv_r[0] + 2.0 * line_r[:2] / np.hypot(*line_r[:2])
    colour = np.eye(16)[2]
    for mix in np.linspace(0, 1, 2001):                  # a colour at Hellinger distance 0.2
        other = (1 - mix) * colour + mix * np.eye(16)[9]
        if hellinger_distance(colour, other)[0, 0] >= 0.2:
            break
    pairs = match_stereo(uv_l, colour[None], np.array([off, uv_r[0]]),
                         np.array([colour, other]), left, right)
    assert pairs == [(0, 0)]


@pytest.mark.parametrize("colours", [("green1", "green2"), ("yellow", "green1"),
                                     ("blue", "green2")])
def test_touching_objects_of_two_colours_are_two_blobs(colours):
    """One connected region whose hues form two modes is split at them."""
    objs = [SceneObject("ball", colours[0], (150, 100), 12),
            SceneObject("box", colours[1], (174, 100), 12)]
    img, masks = render(Scene(objects=objs), rng=5)
    blobs = segment(img)
    assert len(blobs) == 2
    assert all(_best_iou(b, masks) >= 0.85 for b in blobs)


def test_the_synthetic_table_is_nearly_uniform_and_lit_from_the_top_left():
    """The renderer's background: within 9% of the table's colour everywhere, the top left
    brightest (a gentle gradient, as the station's lights give)."""
    from baltazar_drake.perception.synthetic import TABLE_RGB
    rgba, _ = render(Scene(objects=[], robot_region=None, noise=0.0))
    table = rgba[..., :3].astype(float) / np.asarray(TABLE_RGB, float)
    assert table.min() > 0.91 and table.max() <= 1.0 + 1 / 236
    assert rgba[0, 0, 0] > rgba[-1, -1, 0]


def test_a_synthetic_cube_shows_its_top_and_two_shaded_sides():
    """Seen from above at 50 degrees and yawed, a cube's silhouette is its bright top face
    and, below it, a lit and a dark side face."""
    cube = SceneObject("cube", "blue", (160, 120), 20, angle=np.deg2rad(30))
    rgba, (mask,) = render(Scene(objects=[cube], robot_region=None, noise=0.0,
                                 supersample=1))
    rgb = rgba[..., :3].astype(float)
    shade = rgb[mask] / cube.rgb
    levels = np.round(shade.mean(axis=1), 2)
    top = (np.abs(levels - 1.0) < 0.02).sum()
    lit = (np.abs(levels - 0.55) < 0.02).sum()
    dark = (np.abs(levels - 0.15) < 0.02).sum()
    assert top > 0 and lit > 0.2 * top and dark > 0.2 * top
    assert top + lit + dark > 0.95 * mask.sum()


def _ray_cast_box(cam, lo, hi, rgb, shades=(1.0, 0.6, 0.3)):
    """An image of the table (z = lo[2], white) with an axis-aligned box [lo, hi] on it,
    by casting each pixel's ray: the top face shaded shades[0], faces along x shades[1],
    along y shades[2] (a flat face is uniformly lit, as the station renders it)."""
    k = cam.intrinsics
    v, u = np.mgrid[0:k.height, 0:k.width]
    origin, d = cam.rays(np.column_stack([u.ravel(), v.ravel()]).astype(float))
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (np.asarray(lo) - origin) / d
        t1 = (np.asarray(hi) - origin) / d
    near = np.minimum(t0, t1).max(axis=1)
    far = np.maximum(t0, t1).min(axis=1)
    hit = (near <= far) & (far > 0)
    axis = np.argmax(np.minimum(t0, t1), axis=1)          # the slab entered last: the face
    image = np.full((len(d), 3), 236.0)
    for a, shade in zip((2, 0, 1), shades):
        on = hit & (axis == a)
        image[on] = shade * np.asarray(rgb, float)
    return image.reshape(k.height, k.width, 3).clip(0, 255).astype(np.uint8)


def test_a_box_on_the_table_is_placed_by_its_lit_top_face():
    """Two eyes 6 cm apart look down at a box standing on the table: the centre found
    from the top face's two centroids is the box's within 5 mm (the faces' pixel edges:
    the station's boxes come out within 2-5 mm too); lifted off the table, the rule does
    not apply."""
    from baltazar_drake.perception.stereo import resting_centre
    k = CameraIntrinsics.from_fov_y(320, 240, np.deg2rad(45))
    target = np.array([0.0, 0.45, 0.0])
    cams = [PinholeCamera(k, look_at([x, 0.0, 0.35], target)) for x in (-0.03, 0.03)]
    lo, hi = np.array([0.02, 0.42, 0.0]), np.array([0.07, 0.48, 0.05])   # off the axis
    blobs = [max(segment(_ray_cast_box(cam, lo, hi, (40, 60, 220))), key=lambda b: b.area)
             for cam in cams]
    found = resting_centre(cams[0], blobs[0], cams[1], blobs[1], table_z=0.0)
    assert found is not None
    centre, gap = found
    np.testing.assert_allclose(centre, 0.5 * (lo + hi), atol=5e-3)
    assert gap < 5e-3
    lifted = [max(segment(_ray_cast_box(cam, lo + [0, 0, 0.03], hi + [0, 0, 0.03],
                                        (40, 60, 220))), key=lambda b: b.area)
              for cam in cams]
    assert resting_centre(cams[0], lifted[0], cams[1], lifted[1], table_z=0.0) is None
