"""Perception on the station's own renders, scored against Drake's label image: every object
kind (two shapes x five sizes, colours cycling) alone on the table, seen by both eyes, at
the table's centre turned by -15 degrees and at random places and yaws."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from baltazar_drake.perception.camera import CameraIntrinsics, PinholeCamera
from baltazar_drake.perception.pipeline import perceive_stereo
from baltazar_drake.perception.segmentation import segment
from baltazar_drake.perception.stereo import lit_face, resting_centre, triangulate_midpoint
from baltazar_drake.perception.tracking import TrackerState
from systems import objects as catalogue
from systems.playground import load_playground_params
from systems.scenario import DEFAULT_SCENARIO, EYES, load_scenario
from systems.station import MakeBaltazarStation

COLOURS = ("yellow", "green1", "green2", "blue")
RANDOM_POSES = 2          # per object kind, besides the fixed pose
HAND = load_playground_params().perception.hand     # Baltazar's violet palm, in view at home


def object_blobs(image):
    """The blobs of an image that are not Baltazar's hand."""
    return HAND.split(segment(image))[0]


def perceived_objects(images, cams, station):
    """The objects of a stereo frame, Baltazar's hand left out (as ObjectPerception does)."""
    objects, _ = perceive_stereo(images[EYES[0]], images[EYES[1]], *cams, TrackerState(),
                                 1 / 30, table_z=table_z(station))
    return HAND.split(objects)[0]


@pytest.fixture(scope="module")
def station():
    return MakeBaltazarStation(load_scenario(DEFAULT_SCENARIO))


def table_z(station):
    return station.X_WT().translation()[2]


def camera(station, context, eye):
    info = station.camera_info(eye)
    intrinsics = CameraIntrinsics.from_fov_y(info.width(), info.height(), info.fov_y())
    return PinholeCamera(intrinsics, station.camera_pose(context, eye).GetAsMatrix4())


def seen(station, name, place):
    """(context, {eye: rgb}, [left, right] cameras) with object `name` alone, placed by
    `place(context)`."""
    context = station.CreateDefaultContext()
    station.fix_commands(context)
    station.park_all_objects(context)
    place(context)
    images = {eye: station.GetOutputPort(f"{eye}.rgb").Eval(context).data for eye in EYES}
    return context, images, [camera(station, context, eye) for eye in EYES]


@pytest.fixture(scope="module")
def scored(station):
    """Per object kind and pose: IoU of the largest blob with the label mask in each eye, and
    the stereo position error against the object's centre."""
    rows = []
    rng = np.random.default_rng(3)
    kinds = [(shape, size) for shape in ("ball", "box") for size in catalogue.SIZES]
    for k, (shape, size) in enumerate(kinds):
        (name,) = station.find_objects(shape=shape, color=COLOURS[k % 4], size=size)
        placements = [lambda c: station.place_object_on_table(c, name, (0.0, 0.0), -15.0)]
        placements += [lambda c: station.place_object_randomly(c, name, rng)] * RANDOM_POSES
        body = int(station.object_body(name).index())
        for place in placements:
            context, images, cams = seen(station, name, place)
            ious = []
            for eye in EYES:
                label = station.GetOutputPort(f"{eye}.label").Eval(context).data[:, :, 0]
                truth = label == body
                mask = max(object_blobs(images[eye]), key=lambda b: b.area).full_mask(truth.shape)
                ious.append(np.count_nonzero(mask & truth) / np.count_nonzero(mask | truth))
            objects = perceived_objects(images, cams, station)
            p_true = station.object_pose(context, name).translation()
            error = float(np.linalg.norm(objects[0].p_W - p_true))
            rows.append((shape, size, min(ious), error))
    return rows


def test_segmentation_iou_against_the_label_image(scored):
    worst = min(scored, key=lambda r: r[2])
    assert worst[2] >= 0.9, f"worst IoU {worst[2]:.3f} for {worst[0]} {worst[1]}: {scored}"


def test_triangulated_position_error(scored):
    """Within 1 cm of the object's centre for every kind and pose (balls 2-4 mm by their
    centroids, boxes 1-5 mm by their top face; by their centroids boxes turned a little
    from facing the eyes are up to 3.5 cm off)."""
    for shape, size, _, error in scored:
        assert error <= 0.01, f"{shape} {size}: {100 * error:.2f} cm"


def blobs_of(images):
    return [max(object_blobs(images[eye]), key=lambda b: b.area) for eye in EYES]


def test_only_a_box_shows_a_lit_face(station):
    """The top face of a box is uniformly lit and over half its blob; a ball has none."""
    for shape in ("ball", "box"):
        (name,) = station.find_objects(shape=shape, color="blue", size="medium")
        _, images, _ = seen(station, name,
                            lambda c: station.place_object_on_table(c, name, (0.0, 0.0), 30.0))
        for blob in blobs_of(images):
            face = lit_face(blob)
            if shape == "ball":
                assert face is None
            else:
                assert face is not None and np.count_nonzero(face) > 0.4 * blob.area


def test_a_lifted_box_is_placed_by_its_centroids(station):
    """The top-face rule is for boxes standing on the table: a box held 4 cm above it keeps
    the centroids' point (moving its face's centre half-way down to the table would put it
    2 cm low)."""
    (name,) = station.find_objects(shape="box", color="yellow", size="small")

    def lift(context):
        station.place_object_on_table(context, name, (0.0, 0.0), 20.0)
        X = station.object_pose(context, name)
        station.set_object_pose(context, name, RigidTransform(X.rotation(),
                                                              X.translation() + [0, 0, 0.04]))

    context, images, cams = seen(station, name, lift)
    left, right = blobs_of(images)
    assert lit_face(left) is not None and lit_face(right) is not None
    assert resting_centre(cams[0], left, cams[1], right, table_z(station)) is None
    objects = perceived_objects(images, cams, station)
    centroids, _ = triangulate_midpoint(cams[0], left.centroid, cams[1], right.centroid)
    np.testing.assert_allclose(objects[0].p_W, centroids)
    assert np.linalg.norm(objects[0].p_W - station.object_pose(context, name).translation()) < 0.02
