"""Perception on the station's own renders, scored against Drake's label image: every object
kind (two shapes x five sizes, colours cycling) alone on the table, seen by both eyes."""

import numpy as np
import pytest

from baltazar_drake.perception.camera import CameraIntrinsics, PinholeCamera
from baltazar_drake.perception.pipeline import perceive_stereo
from baltazar_drake.perception.segmentation import segment
from baltazar_drake.perception.tracking import TrackerState
from systems import objects as catalogue
from systems.scenario import DEFAULT_SCENARIO, EYES, load_scenario
from systems.station import MakeBaltazarStation

COLOURS = ("yellow", "green1", "green2", "blue")


@pytest.fixture(scope="module")
def station():
    return MakeBaltazarStation(load_scenario(DEFAULT_SCENARIO))


def camera(station, context, eye):
    info = station.camera_info(eye)
    intrinsics = CameraIntrinsics.from_fov_y(info.width(), info.height(), info.fov_y())
    return PinholeCamera(intrinsics, station.camera_pose(context, eye).GetAsMatrix4())


@pytest.fixture(scope="module")
def scored(station):
    """Per object kind: IoU of the largest blob with the label mask in each eye, and the
    stereo position error against the object's centre."""
    rows = []
    kinds = [(shape, size) for shape in ("ball", "box") for size in catalogue.SIZES]
    for k, (shape, size) in enumerate(kinds):
        (name,) = station.find_objects(shape=shape, color=COLOURS[k % 4], size=size)
        context = station.CreateDefaultContext()
        station.fix_commands(context)
        station.park_all_objects(context)
        station.place_object_on_table(context, name, (0.0, 0.0), yaw_deg=-15.0)
        body = int(station.object_body(name).index())
        images, ious = {}, []
        for eye in EYES:
            rgb = station.GetOutputPort(f"{eye}.rgb").Eval(context).data
            label = station.GetOutputPort(f"{eye}.label").Eval(context).data[:, :, 0]
            truth = label == body
            blob = max(segment(rgb), key=lambda b: b.area)
            mask = blob.full_mask(truth.shape)
            ious.append(np.count_nonzero(mask & truth) / np.count_nonzero(mask | truth))
            images[eye] = rgb
        cams = [camera(station, context, eye) for eye in EYES]
        objects, _ = perceive_stereo(images[EYES[0]], images[EYES[1]], *cams, TrackerState(),
                                     1 / 30)
        p_true = station.object_pose(context, name).translation()
        error = float(np.linalg.norm(objects[0].p_W - p_true))
        rows.append((shape, size, min(ious), error))
    return rows


def test_segmentation_iou_against_the_label_image(scored):
    worst = min(scored, key=lambda r: r[2])
    assert worst[2] >= 0.9, f"worst IoU {worst[2]:.3f} for {worst[0]} {worst[1]}: {scored}"


def test_triangulated_position_error(scored):
    """Within 1 cm of the object's centre for every kind (balls 2-4 mm; a box's stereo
    point lies on its visible faces, up to 1 cm off for the big one)."""
    for shape, size, _, error in scored:
        assert error <= 0.01, f"{shape} {size}: {100 * error:.2f} cm"
