"""Stereo: blob correspondence between the two eyes and triangulation of 3-D positions.

Triangulation is the midpoint method: halfway between the closest points of the two
viewing rays through the blob centroids; their distance (the *gap*, m) says how well the
rays meet. A box standing on the table is placed by its lit top face instead
(`resting_centre`): its two silhouette centroids are not images of one point, while the
centres of the top face seen by both eyes are.
"""

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from baltazar_drake.perception.camera import PinholeCamera
from baltazar_drake.perception.segmentation import Blob


@dataclass
class StereoParams:
    max_hue_distance: float = 0.5
    max_epipolar_px: float = 8.0
    face_tolerance: int = 8         # brightness levels (of 255) across a lit face
    min_face_share: float = 0.25    # least share of a blob's interior a lit face covers
    max_rest_px: float = 2.0        # how far above the table's line a resting blob may end


def triangulate_midpoint(cam_a: PinholeCamera, uv_a, cam_b: PinholeCamera, uv_b
                         ) -> tuple[np.ndarray, float]:
    """World point (3,) halfway between the closest points of the two rays, and the gap
    between the rays (m). NaNs for (near-)parallel rays or points behind a camera."""
    o1, d1 = cam_a.rays(uv_a)
    o2, d2 = cam_b.rays(uv_b)
    d1, d2 = d1[0], d2[0]
    w0 = o1 - o2
    b = float(d1 @ d2)
    d = float(d1 @ w0)
    e = float(d2 @ w0)
    denom = 1.0 - b * b                    # unit directions: a = c = 1
    if denom < 1e-12:
        return np.full(3, np.nan), float("nan")
    s = (b * e - d) / denom
    t = (e - b * d) / denom
    if s <= 0 or t <= 0:
        return np.full(3, np.nan), float("nan")
    p1 = o1 + s * d1
    p2 = o2 + t * d2
    return 0.5 * (p1 + p2), float(np.linalg.norm(p1 - p2))


def lit_face(blob: Blob, params: StereoParams = StereoParams()) -> np.ndarray | None:
    """Mask (the blob's crop) of its uniformly lit face, or None when it has none.

    The face is the blob's interior (eroded by one pixel: the border mixes with the table)
    within `face_tolerance` of its brightest pixel. A flat face under the scene's lights is
    uniformly bright and a curved surface is not: a box's top face is much of the
    interior, a ball's brightest pixels a small cap (`min_face_share` lies between)."""
    interior = ndimage.binary_erosion(blob.mask)
    if not interior.any():
        return None
    brightest = int(blob.value[interior].max())
    face = interior & (blob.value >= brightest - params.face_tolerance)
    if np.count_nonzero(face) < params.min_face_share * np.count_nonzero(interior):
        return None
    return face


def _centroid(mask: np.ndarray, bbox) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean() + bbox[1], rows.mean() + bbox[0]])


def _lowest_point(mask: np.ndarray, bbox) -> np.ndarray:
    """(u, v) of the middle of the mask's lowest row."""
    row = np.flatnonzero(mask.any(axis=1))[-1]
    cols = np.flatnonzero(mask[row])
    return np.array([cols.mean() + bbox[1], row + bbox[0]])


def _on_level_plane(cam: PinholeCamera, uv, z: float) -> np.ndarray | None:
    """Where the ray through pixel uv meets the plane at height z, None if it does not."""
    o, d = cam.rays(uv)
    d = d[0]
    if abs(d[2]) < 1e-9 or (z - o[2]) / d[2] <= 0:
        return None
    return o + (z - o[2]) / d[2] * d


def resting_centre(cam_a: PinholeCamera, blob_a: Blob, cam_b: PinholeCamera, blob_b: Blob,
                   table_z: float, params: StereoParams = StereoParams()
                   ) -> tuple[np.ndarray, float] | None:
    """Centre (3,) of a box standing on the table from its lit top face seen by both eyes,
    and the gap between the faces' rays (m); None when the rule does not apply.

    The centroids of the two lit faces are images of the face's centre, and the box's
    centre is half-way from it down to the table (`table_z`, world z up). The rule
    applies when both eyes see such a face and the object stands on the table: the
    face's nearest point, moved down to the table, falls on the blob's lowest pixel
    (within `max_rest_px`), so that a lifted box or the demonstrator's glove keeps the
    centroids' point. Silhouette centroids are off by 1-2 px of disparity when the box
    is turned a little from the eyes (perspective, and a different sliver of side face
    in each eye), which is centimetres of depth at the table's distance."""
    faces = (lit_face(blob_a, params), lit_face(blob_b, params))
    if faces[0] is None or faces[1] is None:
        return None
    top, gap = triangulate_midpoint(cam_a, _centroid(faces[0], blob_a.bbox),
                                    cam_b, _centroid(faces[1], blob_b.bbox))
    height = top[2] - table_z
    if not height > 0:
        return None
    lift_px = []
    for cam, face, blob in ((cam_a, faces[0], blob_a), (cam_b, faces[1], blob_b)):
        nearest = _on_level_plane(cam, _lowest_point(face, blob.bbox), top[2])
        if nearest is None:
            return None
        foot_uv, _ = cam.project(nearest - [0.0, 0.0, height])
        lift_px.append(foot_uv[0, 1] - _lowest_point(blob.mask, blob.bbox)[1])
    if not np.mean(lift_px) <= params.max_rest_px:
        return None
    return np.array([top[0], top[1], table_z + 0.5 * height]), gap


def fundamental_matrix(cam_a: PinholeCamera, cam_b: PinholeCamera) -> np.ndarray:
    """F with x_b^T F x_a = 0 for homogeneous pixels x_a, x_b of the same world point."""
    X_BA = np.linalg.inv(cam_b.X_WC) @ cam_a.X_WC
    R, t = X_BA[:3, :3], X_BA[:3, 3]
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    E = tx @ R
    Ka_inv = np.linalg.inv(cam_a.intrinsics.K)
    Kb_inv = np.linalg.inv(cam_b.intrinsics.K)
    return Kb_inv.T @ E @ Ka_inv


def epipolar_distances(F: np.ndarray, uv_a, uv_b) -> np.ndarray:
    """(Na, Nb) symmetric epipolar distances in pixels between all pairs of points."""
    xa = np.column_stack([np.atleast_2d(uv_a), np.ones(len(np.atleast_2d(uv_a)))])
    xb = np.column_stack([np.atleast_2d(uv_b), np.ones(len(np.atleast_2d(uv_b)))])
    la = xa @ F.T            # epipolar lines in image b of the points of a, (Na, 3)
    lb = xb @ F              # epipolar lines in image a of the points of b, (Nb, 3)
    num = np.abs(la @ xb.T)  # |x_b^T F x_a|, (Na, Nb)
    na = np.hypot(la[:, 0], la[:, 1])[:, None]
    nb = np.hypot(lb[:, 0], lb[:, 1])[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return 0.5 * (num / na + num / nb)


def hellinger_distance(hists_a, hists_b) -> np.ndarray:
    """(Na, Nb) Hellinger distances between normalised histograms (rows)."""
    ha = np.sqrt(np.clip(np.atleast_2d(hists_a), 0.0, None))
    hb = np.sqrt(np.clip(np.atleast_2d(hists_b), 0.0, None))
    return np.sqrt(np.clip(1.0 - ha @ hb.T, 0.0, 1.0))


def match_stereo(uv_left, hists_left, uv_right, hists_right, cam_left: PinholeCamera,
                 cam_right: PinholeCamera, params: StereoParams = StereoParams()
                 ) -> list[tuple[int, int]]:
    """Pairs (i_left, j_right) of corresponding blobs, each matched at most once. A pair
    is admissible when the hue histograms' Hellinger distance is <= `max_hue_distance`,
    the centroids' symmetric epipolar distance (px) <= `max_epipolar_px`, and the
    triangulated point lies in front of both cameras; among them the assignment
    minimising hue / max_hue_distance + epipolar / max_epipolar_px is chosen (Hungarian)."""
    uv_left = np.asarray(uv_left, float).reshape(-1, 2)
    uv_right = np.asarray(uv_right, float).reshape(-1, 2)
    if len(uv_left) == 0 or len(uv_right) == 0:
        return []
    hue = hellinger_distance(hists_left, hists_right)
    epi = epipolar_distances(fundamental_matrix(cam_left, cam_right), uv_left, uv_right)
    ok = (hue <= params.max_hue_distance) & (epi <= params.max_epipolar_px)
    for i, j in zip(*np.nonzero(ok)):
        p, _ = triangulate_midpoint(cam_left, uv_left[i], cam_right, uv_right[j])
        if not np.all(np.isfinite(p)):
            ok[i, j] = False
    if not ok.any():
        return []
    cost = np.where(ok, hue / params.max_hue_distance + epi / params.max_epipolar_px, 1e6)
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if ok[i, j]]
