"""Object descriptors of the chapter (§5.4.2): colour, shape and size of one blob.

The descriptor names are the trial table's columns (DESCRIPTOR_NAMES): `hue_0` ..
`hue_15`, `convexity`, `eccentricity`, `compactness`, `roundness`, `squareness`, `size`.
The shape descriptors are measured on the blob's hull dilated by a disc of one pixel
(H1 = Hc + disc, Hc the hull of the pixel centres) rather than on the pixel squares'
hull, so that they stay consistent under digitisation at any rotation: a digital disc
gives H1 close to a disc, a box face H1 close to its rectangle.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial import QhullError

from baltazar_drake.affordances.variables import HUE_BINS as _CATALOGUE_HUE_BINS
from baltazar_drake.affordances.variables import SHAPE_COLUMNS
from baltazar_drake.perception.segmentation import HUE_BINS, Blob

assert HUE_BINS == _CATALOGUE_HUE_BINS, "segmentation's hue bins differ from the catalogue's"

HUE_COLUMNS = tuple(f"hue_{i}" for i in range(HUE_BINS))
SIZE_COLUMN = "size"
DESCRIPTOR_NAMES: tuple[str, ...] = HUE_COLUMNS + tuple(SHAPE_COLUMNS) + (SIZE_COLUMN,)



def centre_hull(mask: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Vertices (k, 2), counter-clockwise in mask (u, v) coordinates, area and perimeter of
    the convex hull Hc of the pixel centres of a non-empty mask (a segment or a point when
    the centres are collinear: then the vertices are its two ends and the area is 0)."""
    rows = np.flatnonzero(mask.any(axis=1))
    sub = mask[rows]
    n = len(rows)
    pts = np.empty((2 * n, 2))
    pts[:n, 0] = np.argmax(sub, axis=1)
    pts[n:, 0] = sub.shape[1] - 1 - np.argmax(sub[:, ::-1], axis=1)
    pts[:n, 1] = pts[n:, 1] = rows
    try:
        hull = ConvexHull(pts)
        v = pts[hull.vertices]
        return v, float(hull.volume), float(hull.area)   # 2-D: volume = area, area = perimeter
    except QhullError:                                    # collinear centres
        d = pts - pts[0]
        i = int(np.argmax((d * d).sum(axis=1)))
        j = int(np.argmax(((pts - pts[i]) ** 2).sum(axis=1)))
        v = pts[[i, j]]
        return v, 0.0, 2.0 * float(np.linalg.norm(v[1] - v[0]))


def max_feret(points: np.ndarray) -> float:
    """Largest distance between two of the points (N, 2)."""
    d = points[:, None, :] - points[None, :, :]
    return float(np.sqrt((d * d).sum(axis=2).max()))


def min_rectangle_of_dilated(vertices: np.ndarray, dilation: float = 1.0) -> float:
    """Area of the smallest rectangle enclosing Hc + disc(diameter `dilation`) among those
    with a side parallel to an edge of the convex polygon Hc (ordered `vertices`) or to the
    image axes: in direction u the enclosing width is the polygon's width + dilation."""
    e = np.empty((len(vertices) + 1, 2))
    e[:-2] = vertices[1:] - vertices[:-1]
    e[-2] = vertices[0] - vertices[-1]
    e[-1] = (1.0, 0.0)
    norms = np.hypot(e[:, 0], e[:, 1])
    e = e[norms > 1e-12]
    u = e / np.hypot(e[:, 0], e[:, 1])[:, None]
    pu = vertices @ u.T                                   # projections on the directions
    pn = vertices[:, 1:2] * u[:, 0] - vertices[:, 0:1] * u[:, 1]   # ... and on the normals
    areas = ((pu.max(axis=0) - pu.min(axis=0) + dilation)
             * (pn.max(axis=0) - pn.min(axis=0) + dilation))
    return float(areas.min())


def shape_descriptors(mask: np.ndarray) -> dict[str, float]:
    """convexity, eccentricity, compactness, roundness, squareness, size of a region mask
    (bool array, cropped or not). A is the pixel count, H the hull of the pixel squares,
    H1 = Hc + disc of diameter 1 px (module docstring), F its largest extent (Feret):

    convexity     A / area(H): 1 for an axis-aligned box face, lower for concave regions
    eccentricity  sqrt(1 - l2 / l1) of the pixel squares' covariance: 0 for a disc and a
                  square, sqrt(1 - q^2) at axis ratio q
    compactness   4 pi area(H1) / perimeter(H1)^2: 1 for a disc or any ellipse, pi/4 for a
                  square (insensitive to elongation, sensitive to corners)
    roundness     4 area(H1) / (pi F^2): 1 for a disc, q for an ellipse, 2/pi for a square
    squareness    area(H1) / its smallest enclosing rectangle: 1 for a box face at any
                  rotation, pi/4 for a disc
    size          sqrt(4 A / pi), the equivalent diameter in pixels
    All but `size` lie in [0, 1]."""
    mask = np.asarray(mask, dtype=bool)
    ys, xs = np.nonzero(mask)
    A = len(xs)
    if A == 0:
        return {name: 0.0 for name in tuple(SHAPE_COLUMNS) + (SIZE_COLUMN,)}
    # second moments of the pixel squares
    dx = xs - xs.mean()
    dy = ys - ys.mean()
    mu20 = float(dx @ dx) / A + 1.0 / 12.0
    mu02 = float(dy @ dy) / A + 1.0 / 12.0
    mu11 = float(dx @ dy) / A
    half_tr = 0.5 * (mu20 + mu02)
    root = math.sqrt(max(0.0, 0.25 * (mu20 - mu02) ** 2 + mu11 * mu11))
    eccentricity = math.sqrt(max(0.0, 1.0 - (half_tr - root) / (half_tr + root)))
    # hulls
    verts, a_c, p_c = centre_hull(mask)
    bw = float(xs.max() - xs.min() + 1)
    bh = float(ys.max() - ys.min() + 1)
    area_H = a_c + bw + bh - 1.0                          # Hc + unit square
    area_H1 = a_c + 0.5 * p_c + 0.25 * math.pi            # Hc + disc of diameter 1
    perim_H1 = p_c + math.pi
    F = max_feret(verts) + 1.0
    return {
        "convexity": float(min(1.0, A / area_H)),
        "eccentricity": float(eccentricity),
        "compactness": float(min(1.0, 4.0 * math.pi * area_H1 / (perim_H1 * perim_H1))),
        "roundness": float(min(1.0, 4.0 * area_H1 / (math.pi * F * F))),
        "squareness": float(min(1.0, area_H1 / min_rectangle_of_dilated(verts))),
        SIZE_COLUMN: float(math.sqrt(4.0 * A / math.pi)),
    }


def blob_descriptors(blob: Blob) -> dict[str, float]:
    """All descriptors of a blob, keyed by the trial-table column names (DESCRIPTOR_NAMES)."""
    out = {name: float(h) for name, h in zip(HUE_COLUMNS, blob.hue_hist)}
    out.update(shape_descriptors(blob.mask))
    return out


def descriptor_vector(descriptors: dict[str, float]) -> np.ndarray:
    """The descriptors as a vector in DESCRIPTOR_NAMES order."""
    return np.array([descriptors[name] for name in DESCRIPTOR_NAMES], dtype=float)
