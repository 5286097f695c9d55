"""One stereo frame: segment both eyes, describe, match, triangulate and track.

The left eye is the reference eye: every object is a left-eye blob (its descriptors,
centroid, velocity and track come from the left image); its right-eye match, when there is
one, gives the 3-D position. Right-eye blobs without a left match are not reported.
Given the table's height (`table_z`), a box standing on it is placed by its top face
(`stereo.resting_centre`); every other object by its two centroids.
"""

from dataclasses import dataclass, field

import numpy as np

from baltazar_drake.perception.camera import PinholeCamera
from baltazar_drake.perception.descriptors import HUE_COLUMNS, blob_descriptors
from baltazar_drake.perception.segmentation import HUE_BINS, Blob, SegmentationParams, segment
from baltazar_drake.perception.stereo import (StereoParams, match_stereo, resting_centre,
                                              triangulate_midpoint)
from baltazar_drake.perception.tracking import TrackerParams, TrackerState, update_tracks


@dataclass
class HandMarker:
    """A hand told from the objects by the colour it wears (a glove, a painted palm): a blob
    is the hand when at least `min_share` of its hue histogram lies within `tolerance_deg`
    (plus half a bin) of `hue_deg`."""

    hue_deg: float = float("nan")     # NaN (no colour given): marks nothing
    tolerance_deg: float = 25.0
    min_share: float = 0.5

    def share(self, hue_hist) -> float:
        """Share of a hue histogram (HUE_BINS bins, any scale) near the marker's hue."""
        h = np.asarray(hue_hist, float).reshape(HUE_BINS)
        total = float(h.sum())
        if not total > 0:
            return 0.0
        width = 360.0 / HUE_BINS
        centres = (np.arange(HUE_BINS) + 0.5) * width
        distance = np.abs((centres - self.hue_deg + 180.0) % 360.0 - 180.0)
        return float(h[distance <= self.tolerance_deg + width / 2].sum() / total)

    def marks(self, obj) -> bool:
        """Whether a PerceivedObject, a segmentation Blob or a descriptor mapping is the
        marked hand."""
        if isinstance(obj, Blob):
            return self.share(obj.hue_hist) >= self.min_share
        descriptors = getattr(obj, "descriptors", obj)
        return self.share([descriptors[c] for c in HUE_COLUMNS]) >= self.min_share

    def split(self, objects) -> tuple[tuple, "PerceivedObject | Blob | None"]:
        """(the objects (or blobs) that are not the hand, the largest that is, or None)."""
        marked = [self.marks(o) for o in objects]
        hands = [o for o, m in zip(objects, marked) if m]
        return (tuple(o for o, m in zip(objects, marked) if not m),
                max(hands, key=lambda o: o.area) if hands else None)


@dataclass
class PerceptionParams:
    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    stereo: StereoParams = field(default_factory=StereoParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    coarse: int = 2          # subsampling of the detection pass (see segmentation.segment)
    # The perceiving robot's own hand, by its colour: not an object, seen as the hand
    # (ObjectPerception's "hand_image_position"). None: every blob is an object.
    hand: HandMarker | None = None


@dataclass(frozen=True, eq=False)
class PerceivedObject:
    """An object seen in one stereo frame.

    descriptors: the trial-table descriptors (hue_0..hue_15, convexity, eccentricity,
    compactness, roundness, squareness, size) of the left-eye blob; p_W: the stereo estimate
    of the object's centre in world (m), NaN without a right-eye match; uv_left /
    uv_right: blob centroids (px), uv_right NaN without a match; velocity: left-eye image
    velocity of the track (px/s); stereo_gap: distance between the two viewing rays that
    gave p_W (m).
    """

    track_id: int
    descriptors: dict[str, float]
    p_W: np.ndarray
    uv_left: np.ndarray
    uv_right: np.ndarray
    velocity: np.ndarray
    area: int
    bbox: tuple[int, int, int, int]
    stereo_gap: float
    touches_border: bool

    @property
    def has_position(self) -> bool:
        return bool(np.all(np.isfinite(self.p_W)))


def perceive_stereo(left_image, right_image, cam_left: PinholeCamera,
                    cam_right: PinholeCamera, tracker: TrackerState, dt: float,
                    params: PerceptionParams = PerceptionParams(),
                    table_z: float | None = None
                    ) -> tuple[tuple[PerceivedObject, ...], TrackerState]:
    """Objects of a stereo frame and the tracker state after it (`tracker` is unchanged);
    `table_z`: the world height of the level table the objects stand on, None if unknown."""
    left = segment(left_image, params.segmentation, params.coarse)
    right = segment(right_image, params.segmentation, params.coarse)
    return objects_from_blobs(left, right, cam_left, cam_right, tracker, dt, params, table_z)


def objects_from_blobs(left: list[Blob], right: list[Blob], cam_left: PinholeCamera,
                       cam_right: PinholeCamera, tracker: TrackerState, dt: float,
                       params: PerceptionParams = PerceptionParams(),
                       table_z: float | None = None
                       ) -> tuple[tuple[PerceivedObject, ...], TrackerState]:
    uv_l = np.array([b.centroid for b in left]).reshape(-1, 2)
    uv_r = np.array([b.centroid for b in right]).reshape(-1, 2)
    h_l = np.array([b.hue_hist for b in left]).reshape(len(left), HUE_BINS)
    h_r = np.array([b.hue_hist for b in right]).reshape(len(right), HUE_BINS)
    pairs = dict(match_stereo(uv_l, h_l, uv_r, h_r, cam_left, cam_right, params.stereo))
    upd = update_tracks(tracker, uv_l, h_l, dt, params.tracker)
    objects = []
    for i, blob in enumerate(left):
        if i in pairs:
            j = pairs[i]
            resting = None if table_z is None else resting_centre(
                cam_left, blob, cam_right, right[j], table_z, params.stereo)
            p_W, gap = resting or triangulate_midpoint(cam_left, uv_l[i], cam_right, uv_r[j])
            uv_right = uv_r[j].copy()
        else:
            p_W, gap, uv_right = np.full(3, np.nan), float("nan"), np.full(2, np.nan)
        objects.append(PerceivedObject(
            track_id=int(upd.ids[i]), descriptors=blob_descriptors(blob), p_W=p_W,
            uv_left=uv_l[i].copy(), uv_right=uv_right, velocity=upd.velocities[i].copy(),
            area=blob.area, bbox=blob.bbox, stereo_gap=gap,
            touches_border=blob.touches_border))
    return tuple(objects), upd.state


def select_target(objects, previous_id: int, requested_id: int = -1,
                  alive_ids=()) -> int:
    """Track id of the target: `requested_id` when >= 0; otherwise the previous target while
    it is in view or its track is still alive (`alive_ids`: the ids of the tracker's tracks,
    which survive a few missed frames, e.g. while the hand occludes the object); otherwise
    the largest object with a 3-D position (else the largest object); -1 when nothing is in
    view. A requested id is kept even when not in view."""
    if requested_id >= 0:
        return int(requested_id)
    ids = [o.track_id for o in objects]
    if previous_id >= 0 and (previous_id in ids or previous_id in set(alive_ids)):
        return int(previous_id)
    if not objects:
        return -1
    with_pos = [o for o in objects if o.has_position]
    pool = with_pos or list(objects)
    return int(max(pool, key=lambda o: o.area).track_id)
