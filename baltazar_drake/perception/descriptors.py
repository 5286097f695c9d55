"""Object descriptors of the chapter (§5.4.2): colour, shape and size of one blob.

The descriptor names are the trial table's columns (the variable catalogue's raw columns):
`hue_0` .. `hue_15`, `convexity`, `eccentricity`, `compactness`, `roundness`,
`squareness`, `size`.

Geometry of a blob. A blob is a set of pixels; pixel (row i, column j) is the unit square
centred at (u, v) = (j, i). Its *area* A is the pixel count. Three convex sets are used:

- Hc, the convex hull of the pixel centres (computed from the leftmost and rightmost pixel
  of each row, which have the same hull), with area a_c, perimeter p_c and diameter F_c
  (the largest distance between two pixel centres);
- H = Hc + unit square (Minkowski sum): the convex hull of the union of the pixel squares,
  area(H) = a_c + W + H_b - 1 (W x H_b the bounding box in pixels), so that A <= area(H);
- H1 = Hc + disc of diameter 1 px: the blob's hull with the pixel's extent counted
  isotropically (the square's extent grows by up to 41% along the diagonals, which would
  bias small blobs), area(H1) = a_c + p_c / 2 + pi / 4, perimeter p_c + pi, diameter
  F = F_c + 1, and width in any direction = width of Hc + 1.

Measuring the shape on H1 keeps it consistent under digitisation: a digital disc of radius r
gives H1 close to a disc of radius r + 1/2, a box face gives H1 close to its rectangle.

Definitions (all but `size` are dimensionless and lie in [0, 1]):

- `convexity`    = A / area(H) (solidity). 1 for an axis-aligned box face; 0.9-0.97 for the
  other convex objects (a digital boundary's staircase lies inside its hull); lower for
  concave regions.
- `eccentricity` = sqrt(1 - l2 / l1), with l1 >= l2 the eigenvalues of the covariance of
  the region (second central moments of the pixel squares: var(u) + 1/12, var(v) + 1/12,
  cov(u, v)). 0 for a disc *and* a square, sqrt(1 - q^2) for an ellipse or rectangle of
  axis ratio q, -> 1 for a line.
- `compactness`  = 4 pi area(H1) / perimeter(H1)^2, the isoperimetric quotient of the hull:
  1 for a disc, ~1 for any ellipse (0.995 at axis ratio 0.9, 0.95 at 0.7), 0.91 for a
  regular hexagon, pi/4 = 0.785 for a square, 0.70 for a 2:1 rectangle. (It is insensitive
  to elongation and sensitive to corners: the strongest ball/box cue.)
- `roundness`    = 4 area(H1) / (pi F^2): the share of the circle of diameter F (the
  maximum Feret diameter, the blob's largest extent) that the hull fills. 1 for a disc, q
  for an ellipse of axis ratio q (a ball imaged off-axis: q ~ cos of the angle off the
  optical axis), 0.83 for a regular hexagon (a cube seen on a corner), 2/pi = 0.64 for a
  square, 0.51 for a 2:1 rectangle.
- `squareness`   = area(H1) / area(R), R the smallest rectangle enclosing H1 among those
  with a side parallel to an edge of Hc or to the image axes (rotating calipers: for a
  polygon the minimum-area enclosing rectangle has a side along one of its edges). 1 for a
  box face at any rotation, pi/4 = 0.785 for a disc, 0.75 for a regular hexagon. (The
  hull's area rather than the pixel count is used so that the staircase edges of a rotated
  digital box do not lower it; the pixel-count version is about convexity x squareness.)
- `size`         = sqrt(4 A / pi), the equivalent diameter in pixels (the diameter of the
  disc with the blob's area): the object's size "in terms of the image".

Measured on the Drake station's own renders (systems/station.py, VTK, 320x240; each of
the 40 objects, 2 shapes x 4 colours x 5 sizes, alone at a random place and yaw of the
table region; `benchmarks/bench_perception.py --station`): balls have roundness
0.91-0.99, compactness 0.98-0.99, squareness 0.79-0.84; boxes roundness 0.63-0.75,
compactness 0.82-0.93, squareness 0.83-0.96 (a box's top and front faces together are
not quite a rectangle). On the
harder synthetic scenes of `perception.synthetic` (radius 6 to 25 px, balls of off-axis
axis ratio 0.95-1, boxes as rotated rectangles and as cubes seen from 35-65 degrees
elevation at any yaw, noise; see tests/test_perception.py): roundness balls >= 0.86, box
faces <= 0.75, cubes seen on a corner <= 0.86 (small ones); compactness balls >= 0.945,
box faces <= 0.89, cubes <= 0.95; squareness balls <= 0.90, box faces >= 0.92, but not
cubes seen on a corner (a hexagon). The five together separate balls from boxes linearly.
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
    (bool array, cropped or not); see the module docstring for the definitions."""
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
