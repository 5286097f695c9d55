"""Synthetic playground images drawn with numpy, for tests and benchmarks.

A white table (with a gentle illumination gradient), an optional dark region standing for
the grey/black robot, and coloured objects: balls (shaded discs or ellipses) and boxes (a
rotated rectangle, or the silhouette of a cube seen from above at an angle: a top face and
one or two darker side faces). Edges are anti-aliased by supersampling; the ground-truth
mask of an object is the set of pixels it covers by at least half. Gaussian noise is added.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass, field

import numpy as np

# Colours of the playground objects, RGB 0..255: the station's catalogue
# (systems/objects.py: HSV hue 55, 100, 150, 220 degrees, saturation 0.85, value 0.9).
COLOURS: dict[str, tuple[int, int, int]] = {
    name: tuple(int(round(255 * c)) for c in colorsys.hsv_to_rgb(h / 360.0, 0.85, 0.9))
    for name, h in (("yellow", 55.0), ("green1", 100.0), ("green2", 150.0), ("blue", 220.0))
}
TABLE_RGB = (236, 236, 232)
ROBOT_RGB = (48, 48, 52)


@dataclass(frozen=True)
class SceneObject:
    """An object in the image.

    kind: "ball" (disc, or an ellipse when `aspect` != 1), "box" (rotated rectangle of
    half-sides `radius` x `radius * aspect`), or "cube" (top face + side faces of a cube of
    image half-width `radius`, yawed by `angle`, seen from an elevation `elevation`).
    `center` = (u, v) in pixels, `angle` in radians.
    """

    kind: str
    colour: str | tuple[int, int, int]
    center: tuple[float, float]
    radius: float
    angle: float = 0.0
    aspect: float = 1.0
    elevation: float = np.deg2rad(50.0)

    @property
    def rgb(self) -> np.ndarray:
        c = COLOURS[self.colour] if isinstance(self.colour, str) else self.colour
        return np.asarray(c, dtype=float)


def _rot(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _in_convex_polygon(px, py, poly):
    """Points inside a convex polygon (counter- or clockwise vertices)."""
    inside_pos = np.ones(px.shape, dtype=bool)
    inside_neg = np.ones(px.shape, dtype=bool)
    n = len(poly)
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        cross = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)
        inside_pos &= cross >= 0
        inside_neg &= cross <= 0
    return inside_pos | inside_neg


def _faces(obj: SceneObject):
    """List of (inside(px, py) -> bool array, shade(px, py) -> array) for an object."""
    cx, cy = obj.center
    r = obj.radius
    if obj.kind == "ball":
        a, b = r, r * obj.aspect
        R = _rot(obj.angle)

        def inside(px, py):
            q = np.stack([px - cx, py - cy], axis=-1) @ R
            return (q[..., 0] / a) ** 2 + (q[..., 1] / b) ** 2 <= 1.0

        def shade(px, py):
            # Lambertian sphere lit from the upper left
            q = np.stack([px - cx, py - cy], axis=-1) @ R
            nx, ny = q[..., 0] / a, q[..., 1] / b
            nz = np.sqrt(np.clip(1.0 - nx * nx - ny * ny, 0.0, 1.0))
            light = np.array([-0.4, -0.5, 0.77])
            light /= np.linalg.norm(light)
            return 0.45 + 0.55 * np.clip(nx * light[0] + ny * light[1] + nz * light[2], 0, 1)

        return [(inside, shade)]
    if obj.kind == "box":
        R = _rot(obj.angle)
        hw, hh = r, r * obj.aspect
        poly = (np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]]) @ R.T) + [cx, cy]
        return [(lambda px, py, p=poly: _in_convex_polygon(px, py, p),
                 lambda px, py: np.full(px.shape, 0.9))]
    if obj.kind == "cube":
        # top face: square of half-side r yawed by angle, foreshortened by sin(elevation);
        # visible side faces hang below the two lower edges by 2r cos(elevation).
        s, c = np.sin(obj.elevation), np.cos(obj.elevation)
        sq = np.array([[-r, -r], [r, -r], [r, r], [-r, r]]) @ _rot(obj.angle).T
        top = sq * [1.0, s]
        drop = np.array([0.0, 2 * r * c])
        top = top - [0.0, r * c] + [cx, cy]          # centre the silhouette vertically
        faces = [(lambda px, py, p=top: _in_convex_polygon(px, py, p),
                  lambda px, py: np.full(px.shape, 1.0))]
        # the lower edges (those whose outward normal points down in the image)
        centre = top.mean(axis=0)
        shades = [0.55, 0.15]          # lit side, and a side in the dark (as VTK renders it)
        k = 0
        for i in range(4):
            p0, p1 = top[i], top[(i + 1) % 4]
            mid = 0.5 * (p0 + p1)
            if mid[1] > centre[1] + 1e-9:
                face = np.array([p0, p1, p1 + drop, p0 + drop])
                faces.append((lambda px, py, p=face: _in_convex_polygon(px, py, p),
                              lambda px, py, v=shades[k % 2]: np.full(px.shape, v)))
                k += 1
        return faces
    raise ValueError(f"unknown object kind {obj.kind!r}")


@dataclass
class Scene:
    width: int = 320
    height: int = 240
    objects: list[SceneObject] = field(default_factory=list)
    robot_region: tuple[int, int, int, int] | None = (170, 0, 240, 90)  # rows r0:r1, cols c0:c1
    noise: float = 3.0
    supersample: int = 3


def render(scene: Scene, rng: np.random.Generator | int | None = 0):
    """(rgba uint8 (H, W, 4), [ground-truth bool mask per object]) of a scene.

    Objects are painted in order (later ones occlude earlier ones); each mask is the set of
    pixels where that object covers at least half of the pixel's samples *after* occlusion.
    """
    rng = np.random.default_rng(rng)
    H, W, S = scene.height, scene.width, scene.supersample
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    base = np.empty((H, W, 3))
    grad = 1.0 - 0.05 * (yy / H) - 0.03 * (xx / W)
    base[:] = np.asarray(TABLE_RGB, float) * grad[..., None]
    if scene.robot_region is not None:
        r0, c0, r1, c1 = scene.robot_region
        base[r0:r1, c0:c1] = ROBOT_RGB
    img = base.copy()
    offs = (np.arange(S) + 0.5) / S - 0.5
    coverages = np.zeros((len(scene.objects), H, W))
    for k, obj in enumerate(scene.objects):
        ext = obj.radius * max(1.0, obj.aspect) * 2.5 + 2
        u0, u1 = int(max(0, obj.center[0] - ext)), int(min(W, obj.center[0] + ext + 1))
        v0, v1 = int(max(0, obj.center[1] - ext)), int(min(H, obj.center[1] + ext + 1))
        if u0 >= u1 or v0 >= v1:
            continue
        rows = np.arange(v0, v1)[:, None] + offs[None, :]          # (h, S)
        cols = np.arange(u0, u1)[:, None] + offs[None, :]          # (w, S)
        shape4 = (v1 - v0, S, u1 - u0, S)
        py = np.broadcast_to(rows[:, :, None, None], shape4)
        px = np.broadcast_to(cols[None, None, :, :], shape4)
        colour_sum = np.zeros((v1 - v0, u1 - u0, 3))
        covered = np.zeros((v1 - v0, S, u1 - u0, S), dtype=bool)
        for inside, shade in _faces(obj):
            ins = inside(px, py) & ~covered
            sh = np.where(ins, shade(px, py), 0.0)
            colour_sum += (sh.sum(axis=(1, 3)))[..., None] * obj.rgb
            covered |= ins
        cov = covered.mean(axis=(1, 3))
        region = img[v0:v1, u0:u1]
        img[v0:v1, u0:u1] = region * (1.0 - cov[..., None]) + colour_sum / (S * S)
        coverages[:, v0:v1, u0:u1] *= (1.0 - cov)[None]
        coverages[k, v0:v1, u0:u1] += cov
    img += rng.normal(0.0, scene.noise, img.shape)
    rgba = np.empty((H, W, 4), dtype=np.uint8)
    rgba[..., :3] = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    rgba[..., 3] = 255
    masks = [coverages[k] >= 0.5 for k in range(len(scene.objects))]
    return rgba, masks


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks."""
    union = np.count_nonzero(a | b)
    return np.count_nonzero(a & b) / union if union else 1.0


def project_ball(colour, p_W, radius_m: float, camera) -> SceneObject | None:
    """The image of a ball of radius `radius_m` centred at world point p_W in a
    `camera.PinholeCamera`, as a disc SceneObject centred on the projection of p_W with
    radius f r / z (None when it is behind the camera). Its blob centroid is the projection
    of p_W up to digitisation, so triangulating the two eyes' centroids recovers p_W."""
    uv, z = camera.project(p_W)
    if not z[0] > 0:
        return None
    k = camera.intrinsics
    return SceneObject("ball", colour, (float(uv[0, 0]), float(uv[0, 1])),
                       0.5 * (k.fx + k.fy) * radius_m / float(z[0]))
