"""Colour segmentation of the playground image into object blobs (§5.4.2), numpy + scipy only.

The scene is a white table with saturated, uniformly coloured objects, seen next to a
grey/black robot. So no background model is needed: a pixel belongs to an object when it is
*chromatic*, i.e. its chroma C = max(R,G,B) - min(R,G,B) is at least `min_chroma` (rejects
the dark robot and noise in dark regions) and its HSV saturation C / max(R,G,B) is at least
`min_saturation` (rejects the white/grey table, its shadows and highlights). Both tests are
done in integer arithmetic on the uint8 image.

Object pixels are grouped by connected components (4-connectivity, `scipy.ndimage.label`),
coarse to fine for speed: components are detected on the image subsampled by 2 and each is
then segmented at full resolution inside its enlarged bounding box, so masks are
full-resolution masks (`segment(..., coarse=1)` labels the full image directly).
A component whose hue distribution has two or more well separated modes (two objects of
different colour touching in the image) is split by hue: its pixels are assigned to the
nearest mode and each part is labelled again. Components smaller than `min_area` pixels
are dropped; holes inside a blob (e.g. a specular highlight) are filled.

Hue is HSV hue in degrees, [0, 360): red 0, yellow 60, green 120, cyan 180, blue 240.
The colour descriptor is its 16-bin histogram, bin i = [22.5 i, 22.5 (i + 1)) degrees,
normalised to sum to one, over the chromatic pixels of the blob (filled holes excluded).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from baltazar_drake.errors import BaltazarError

HUE_BINS = 16
_FINE_BIN_DEG = 5.0                     # resolution of the hue modes used for splitting
_FINE_BINS = int(round(360.0 / _FINE_BIN_DEG))
_CROSS = ndimage.generate_binary_structure(2, 1)


@dataclass
class SegmentationParams:
    """Thresholds of the colour segmentation (defaults suit Drake's VTK renderings and the
    synthetic scenes of `perception.synthetic`)."""

    min_chroma: int = 12            # max - min over RGB, 0..255
    min_saturation: float = 0.30    # chroma / max, 0..1
    min_area: int = 20              # pixels; smaller blobs are dropped
    fill_holes: bool = True
    split_by_hue: bool = True
    split_min_fraction: float = 0.10     # each hue mode holds at least this share of the blob
    split_min_separation_deg: float = 20.0   # and mode centres are at least this far apart

    def __post_init__(self):
        if not 0 <= self.min_chroma <= 255:
            raise BaltazarError(f"min_chroma must be in [0, 255], got {self.min_chroma}")
        if not 0.0 <= self.min_saturation <= 1.0:
            raise BaltazarError(f"min_saturation must be in [0, 1], got {self.min_saturation}")
        if self.min_area < 1:
            raise BaltazarError(f"min_area must be >= 1, got {self.min_area}")


@dataclass(frozen=True, eq=False)
class Blob:
    """One segmented object region of an image.

    `mask` is the region cropped to its bounding box `bbox = (row0, col0, row1, col1)`
    (end-exclusive), so `full_mask(shape)[row0:row1, col0:col1] == mask`. `area` is its pixel
    count (after hole filling), `centroid` = (u, v) = (column, row) mean of its pixel centres,
    `hue_hist` the normalised 16-bin hue histogram and `mean_hue` the circular mean hue in
    degrees. `value` is the image's brightness max(R, G, B) over the bounding box (uint8,
    the shape of `mask`): the shading that tells a box's faces apart.
    """

    mask: np.ndarray
    bbox: tuple[int, int, int, int]
    area: int
    centroid: np.ndarray
    hue_hist: np.ndarray
    mean_hue: float
    image_shape: tuple[int, int]
    value: np.ndarray

    def full_mask(self, shape: tuple[int, int] | None = None) -> np.ndarray:
        shape = tuple(shape or self.image_shape)
        out = np.zeros(shape, dtype=bool)
        r0, c0, r1, c1 = self.bbox
        out[r0:r1, c0:c1] = self.mask
        return out

    @property
    def touches_border(self) -> bool:
        """True when the blob reaches the image border (its shape may be cut off)."""
        r0, c0, r1, c1 = self.bbox
        return r0 == 0 or c0 == 0 or r1 == self.image_shape[0] or c1 == self.image_shape[1]

    @cached_property
    def contour(self) -> np.ndarray:
        """Boundary pixels (N, 2) as image (u, v), ordered by angle around the centroid.

        A boundary pixel is a region pixel with at least one 4-neighbour outside the region;
        for the convex objects of the playground the angular order traces the outline.
        """
        padded = np.pad(self.mask, 1)
        inner = ndimage.binary_erosion(padded, _CROSS)
        rows, cols = np.nonzero(padded & ~inner)
        r0, c0 = self.bbox[0], self.bbox[1]
        uv = np.column_stack([cols - 1 + c0, rows - 1 + r0]).astype(float)
        ang = np.arctan2(uv[:, 1] - self.centroid[1], uv[:, 0] - self.centroid[0])
        return uv[np.argsort(ang, kind="stable")]


def as_rgb_array(image) -> np.ndarray:
    """The (H, W, >=3) uint8 array of an image (numpy array or Drake ImageRgba8U)."""
    data = getattr(image, "data", image)
    arr = np.asarray(data)
    if arr.ndim != 3 or arr.shape[2] < 3:
        raise BaltazarError(f"expected an (H, W, 3 or 4) colour image, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise BaltazarError(f"expected a uint8 colour image, got dtype {arr.dtype}")
    return arr


def chromatic_mask(rgb: np.ndarray, params: SegmentationParams = SegmentationParams()
                   ) -> np.ndarray:
    """Boolean (H, W) mask of object (chromatic) pixels, in integer arithmetic."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx = np.maximum(np.maximum(r, g), b)
    chroma = mx - np.minimum(np.minimum(r, g), b)           # uint8, no overflow
    # saturation test chroma / mx >= s  <=>  1000 chroma >= round(1000 s) mx  (int32)
    s_num = int(round(1000 * params.min_saturation))
    mask = chroma >= params.min_chroma
    mask &= chroma.astype(np.int32) * 1000 >= mx.astype(np.int32) * s_num
    return mask


def hue_degrees(rgb_pixels: np.ndarray) -> np.ndarray:
    """HSV hue in degrees [0, 360) of (N, >=3) uint8 pixels (0 where chroma is 0)."""
    p = np.asarray(rgb_pixels)
    r = p[:, 0].astype(np.float32)
    g = p[:, 1].astype(np.float32)
    b = p[:, 2].astype(np.float32)
    mx = np.maximum(np.maximum(r, g), b)
    c = mx - np.minimum(np.minimum(r, g), b)
    inv = np.divide(np.float32(60.0), c, out=np.zeros_like(c), where=c > 0)
    h = (r - g) * inv + 240.0                       # blue is the maximum
    h = np.where(mx == g, (b - r) * inv + 120.0, h)
    h = np.where(mx == r, (g - b) * inv, h)
    h[h < 0] += 360.0
    h[h >= 360.0] -= 360.0
    return h


def hue_histogram(hue_deg: np.ndarray, bins: int = HUE_BINS) -> np.ndarray:
    """Normalised histogram of hues (degrees) over `bins` equal bins starting at 0 degrees."""
    idx = np.minimum((np.asarray(hue_deg) * (bins / 360.0)).astype(np.int64), bins - 1)
    counts = np.bincount(idx, minlength=bins).astype(float)
    total = counts.sum()
    return counts / total if total > 0 else counts


def _circular_mean_deg(hist: np.ndarray, centres_deg: np.ndarray) -> float:
    ang = np.deg2rad(centres_deg)
    return float(np.rad2deg(np.arctan2(hist @ np.sin(ang), hist @ np.cos(ang))) % 360.0)


_FINE_CENTRES = (np.arange(_FINE_BINS) + 0.5) * _FINE_BIN_DEG


def _hue_modes(fine_counts: np.ndarray, area: int, params: SegmentationParams) -> list[float]:
    """Centres (degrees) of the separated hue modes of one component's fine histogram.

    A mode is a circular run of bins each holding >= 2% of the pixels (and >= 2 pixels);
    modes below `split_min_fraction` of the pixels are ignored, and modes whose centres are
    closer than `split_min_separation_deg` are merged. Returns one or more centres.
    """
    thr = max(2.0, 0.02 * area)
    sig = fine_counts >= thr
    n_runs = int(np.count_nonzero(sig & ~np.roll(sig, 1)))
    if n_runs <= 1:          # one contiguous run (or none): a single mode
        return [_circular_mean_deg(fine_counts, _FINE_CENTRES)]
    start = int(np.argmin(sig))                   # rotate so that bin 0 is insignificant
    order = (np.arange(_FINE_BINS) + start) % _FINE_BINS
    s = sig[order].astype(np.int8)
    edges = np.diff(np.concatenate([[0], s, [0]]))
    run_starts, run_ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    modes = []
    for a, e in zip(run_starts, run_ends):
        bins = order[a:e]
        mass = fine_counts[bins].sum()
        if mass >= params.split_min_fraction * area and mass >= params.min_area:
            modes.append((mass, _circular_mean_deg(fine_counts[bins], _FINE_CENTRES[bins])))
    if len(modes) < 2:
        return [_circular_mean_deg(fine_counts, _FINE_CENTRES)]
    modes.sort(reverse=True)
    kept: list[float] = []
    for _, centre in modes:
        if all(_angular_distance(centre, k) >= params.split_min_separation_deg for k in kept):
            kept.append(centre)
    return kept


def _angular_distance(a, b):
    d = np.abs(np.asarray(a) - np.asarray(b)) % 360.0
    return np.minimum(d, 360.0 - d)


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """Fill the holes of a small mask: background components not connected to the border.

    Fast path: a mask equal to the union of its row spans (left to right extreme pixel of
    each row, the usual case for the convex playground objects) has no holes.
    """
    h, w = mask.shape
    has = mask.any(axis=1)
    left = np.argmax(mask, axis=1)
    right = w - 1 - np.argmax(mask[:, ::-1], axis=1)
    cols = np.arange(w)
    span = (cols >= left[:, None]) & (cols <= right[:, None]) & has[:, None]
    if np.array_equal(span, mask):
        return mask
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = mask
    bg_labels, n_bg = ndimage.label(~padded, _CROSS)
    if n_bg <= 1:
        return mask
    return (bg_labels != bg_labels[0, 0])[1:-1, 1:-1]


def _make_blob(region: np.ndarray, hues: np.ndarray, value: np.ndarray, r0: int, c0: int,
               image_shape, params: SegmentationParams) -> Blob | None:
    """A Blob from a crop `region` (bool) at offset (r0, c0), the hues (degrees) of its
    chromatic pixels (before hole filling) and the brightness crop `value` (region's shape)."""
    rows = np.flatnonzero(region.any(axis=1))
    cols = np.flatnonzero(region.any(axis=0))
    ra, rb, ca, cb = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    region = region[ra:rb, ca:cb]
    value = value[ra:rb, ca:cb]
    if params.fill_holes:
        region = _fill_holes(region)
    ys, xs = np.nonzero(region)
    area = len(xs)
    if area < params.min_area:
        return None
    counts = np.bincount(np.minimum((hues * (HUE_BINS / 360.0)).astype(np.int64), HUE_BINS - 1),
                         minlength=HUE_BINS).astype(float)
    total = counts.sum()
    hist = counts / total if total > 0 else counts
    r0 += int(ra)
    c0 += int(ca)
    fine = np.bincount(np.minimum((hues * (1.0 / _FINE_BIN_DEG)).astype(np.int64),
                                  _FINE_BINS - 1), minlength=_FINE_BINS)
    mean_hue = _circular_mean_deg(fine, _FINE_CENTRES)
    return Blob(mask=region, bbox=(r0, c0, r0 + region.shape[0], c0 + region.shape[1]),
                area=int(area), centroid=np.array([xs.mean() + c0, ys.mean() + r0]),
                hue_hist=hist, mean_hue=mean_hue, image_shape=image_shape, value=value)


def _blobs_of_region(region: np.ndarray, crop: np.ndarray, r0: int, c0: int, image_shape,
                     params: SegmentationParams) -> list[Blob]:
    """Blobs of one connected chromatic region of a crop, split by hue when it holds
    several well separated hue modes."""
    rr, cc = np.nonzero(region)
    hues = hue_degrees(crop[rr, cc])
    value = crop[:, :, :3].max(axis=2)
    modes = [0.0]
    if params.split_by_hue:
        fine = np.bincount(np.minimum((hues * (1.0 / _FINE_BIN_DEG)).astype(np.int64),
                                      _FINE_BINS - 1), minlength=_FINE_BINS)
        modes = _hue_modes(fine, len(hues), params)
    if len(modes) == 1:
        blob = _make_blob(region, hues, value, r0, c0, image_shape, params)
        return [] if blob is None else [blob]
    nearest = np.argmin(_angular_distance(hues[:, None], np.asarray(modes)[None, :]), axis=1)
    assign = np.full(region.shape, -1, dtype=np.int64)
    assign[rr, cc] = nearest
    hue_img = np.zeros(region.shape, dtype=np.float32)
    hue_img[rr, cc] = hues
    blobs = []
    for m in range(len(modes)):
        part_labels, n_part = ndimage.label(assign == m, _CROSS)
        for j, psl in enumerate(ndimage.find_objects(part_labels), start=1):
            sub = part_labels[psl] == j
            if np.count_nonzero(sub) < params.min_area:
                continue
            blob = _make_blob(sub, hue_img[psl][sub], value[psl], r0 + psl[0].start,
                              c0 + psl[1].start, image_shape, params)
            if blob is not None:
                blobs.append(blob)
    return blobs


def segment(image, params: SegmentationParams = SegmentationParams(), coarse: int = 2
            ) -> list[Blob]:
    """Object blobs of a colour image (H x W x 3/4 uint8 array or Drake ImageRgba8U),
    sorted by decreasing area.

    Detection runs on the image subsampled by `coarse` (every coarse-th pixel of every
    coarse-th row) to find the objects cheaply; each object is then segmented at full
    resolution inside its (slightly enlarged) bounding box, so the masks are full-resolution
    masks. `coarse=1` labels the full-resolution image directly. Objects thinner than
    `coarse` pixels everywhere may be missed by the coarse detection.
    """
    rgb = as_rgb_array(image)
    H, W = rgb.shape[:2]
    if coarse < 1:
        raise BaltazarError(f"coarse must be >= 1, got {coarse}")
    small = rgb[::coarse, ::coarse] if coarse > 1 else rgb
    labels, n = ndimage.label(chromatic_mask(small, params), _CROSS)
    if n == 0:
        return []
    areas = np.bincount(labels.ravel(), minlength=n + 1)
    min_coarse = max(1, params.min_area // (2 * coarse * coarse))
    margin = coarse + 1
    seen: set[tuple] = set()
    blobs: list[Blob] = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None or areas[k] < min_coarse:
            continue
        r0 = max(0, sl[0].start * coarse - margin)
        r1 = min(H, (sl[0].stop - 1) * coarse + 1 + margin)
        c0 = max(0, sl[1].start * coarse - margin)
        c1 = min(W, (sl[1].stop - 1) * coarse + 1 + margin)
        crop = rgb[r0:r1, c0:c1]
        fine_mask = chromatic_mask(crop, params)
        fine_labels, n_fine = ndimage.label(fine_mask, _CROSS)
        if n_fine == 0:
            continue
        if n_fine == 1:
            parts = [fine_mask]
        else:
            # full-resolution components that contain a pixel of coarse component k
            ci, cj = np.nonzero(labels[sl] == k)
            fi = (ci + sl[0].start) * coarse - r0
            fj = (cj + sl[1].start) * coarse - c0
            ids = np.unique(fine_labels[fi, fj])
            parts = [fine_labels == i for i in ids if i > 0]
        for part in parts:
            for blob in _blobs_of_region(part, crop, r0, c0, (H, W), params):
                key = (blob.bbox, blob.area)
                if key not in seen:
                    seen.add(key)
                    blobs.append(blob)
    blobs.sort(key=lambda b: -b.area)
    return blobs
