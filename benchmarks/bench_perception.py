"""Per-frame perception time (segmentation + descriptors of all blobs), 320x240 frames.

Compares `baltazar_drake.perception` against a straightforward peer written the obvious
way, in the same run and on the same frames: float HSV conversion of the whole image,
full-resolution labelling, a full-size mask per object, scipy's binary_fill_holes, boundary
by erosion, the convex hull of all boundary-pixel corners, a Python loop of rotating
calipers, pdist for the Feret diameter. Both compute the same descriptor definitions, and
the benchmark checks that they agree.

    python benchmarks/bench_perception.py [--repeats 200] [--json] [--station [--poses 2]]

Prints the median (and best) ms/frame per scene and the peer / ours ratio; the design's
target is <= 2 ms per frame with 1-3 objects. Also times a whole stereo frame (both eyes,
matching, triangulation and tracking) for information. With --station, also renders each
of the station's 40 objects alone at `--poses` random places and yaws of the table region
(systems/station.py, VTK) and reports the segmentation IoU against the label image, the
ball/box descriptor ranges, the stereo position error (median, max, poses over 1 cm) of
the perception as the playground runs it (boxes standing on the table placed by their top
face) and, as the peer, of the two silhouette centroids alone, the time per real frame, and
the time of a whole stereo frame of a ball or a box with and without the top-face rule.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull
from scipy.spatial.distance import pdist

from baltazar_drake.perception.camera import CameraIntrinsics, PinholeCamera, look_at
from baltazar_drake.perception.descriptors import HUE_COLUMNS, blob_descriptors
from baltazar_drake.perception.pipeline import perceive_stereo
from baltazar_drake.perception.segmentation import segment
from baltazar_drake.perception.synthetic import Scene, SceneObject, project_ball, render
from baltazar_drake.perception.tracking import TrackerState

SCENES = {
    "1 object": [SceneObject("ball", "yellow", (150, 110), 14)],
    "2 objects": [SceneObject("ball", "yellow", (90, 100), 14),
                  SceneObject("box", "blue", (210, 120), 12, angle=0.4)],
    "3 objects": [SceneObject("ball", "yellow", (80, 90), 14),
                  SceneObject("box", "blue", (200, 80), 12, angle=0.4),
                  SceneObject("cube", "green1", (240, 170), 16, angle=0.8)],
    "6 objects": [SceneObject("ball", "yellow", (60, 60), 12),
                  SceneObject("box", "blue", (160, 70), 10, angle=0.3),
                  SceneObject("cube", "green1", (250, 150), 14, angle=np.pi / 4),
                  SceneObject("ball", "green2", (150, 180), 8),
                  SceneObject("ball", "blue", (200, 60), 9),
                  SceneObject("box", "yellow", (219, 60), 9)],
}


# --------------------------------------------------------------------------- the peer

def peer_perceive(rgba, min_chroma=12, min_saturation=0.30, min_area=20):
    """Segmentation + descriptors, the straightforward way (same definitions)."""
    rgb = rgba[..., :3].astype(np.float64) / 255.0
    mx = rgb.max(axis=2)
    mn = rgb.min(axis=2)
    c = mx - mn
    sat = np.where(mx > 0, c / np.where(mx > 0, mx, 1), 0)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    cs = np.where(c > 0, c, 1)
    hue = np.where(mx == r, ((g - b) / cs) % 6, np.where(mx == g, (b - r) / cs + 2,
                                                          (r - g) / cs + 4)) * 60.0
    mask = (c * 255 >= min_chroma - 1e-9) & (sat >= min_saturation - 1e-12)
    labels, n = ndimage.label(mask)
    out = []
    for k in range(1, n + 1):
        region = labels == k
        if region.sum() < min_area:
            continue
        chromatic = region.copy()
        region = ndimage.binary_fill_holes(region)
        ys, xs = np.nonzero(region)
        A = len(xs)
        hist, _ = np.histogram(hue[chromatic], bins=16, range=(0, 360))
        hist = hist / hist.sum()
        d = {name: float(h) for name, h in zip(HUE_COLUMNS, hist)}
        cov = np.cov(np.vstack([xs, ys]), bias=True) + np.eye(2) / 12.0
        l2, l1 = np.linalg.eigvalsh(cov)
        d["eccentricity"] = math.sqrt(max(0.0, 1 - l2 / l1))
        boundary = region & ~ndimage.binary_erosion(region)
        by, bx = np.nonzero(boundary)
        centres = np.column_stack([bx, by]).astype(float)
        hull = ConvexHull(centres)
        v = centres[hull.vertices]
        a_c, p_c = hull.volume, hull.area
        area_H = a_c + (xs.max() - xs.min() + 1) + (ys.max() - ys.min() + 1) - 1
        area_H1 = a_c + p_c / 2 + math.pi / 4
        F = pdist(v).max() + 1
        best = math.inf
        dirs = [v[(i + 1) % len(v)] - v[i] for i in range(len(v))] + [np.array([1.0, 0.0])]
        for e in dirs:
            u = e / np.linalg.norm(e)
            nrm = np.array([-u[1], u[0]])
            pu, pn = v @ u, v @ nrm
            best = min(best, (pu.max() - pu.min() + 1) * (pn.max() - pn.min() + 1))
        d["convexity"] = min(1.0, A / area_H)
        d["compactness"] = min(1.0, 4 * math.pi * area_H1 / (p_c + math.pi) ** 2)
        d["roundness"] = min(1.0, 4 * area_H1 / (math.pi * F * F))
        d["squareness"] = min(1.0, area_H1 / best)
        d["size"] = math.sqrt(4 * A / math.pi)
        out.append((A, d))
    out.sort(key=lambda x: -x[0])
    return [d for _, d in out]


# --------------------------------------------------------------------------- ours

def ours_perceive(rgba):
    return [blob_descriptors(b) for b in segment(rgba)]


def _time(fn, arg, repeats):
    fn(arg)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(arg)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3, min(times) * 1e3


def _agree(a, b):
    if len(a) != len(b):
        return False
    names = ("convexity", "eccentricity", "compactness", "roundness", "squareness", "size")
    return all(abs(x[n] - y[n]) <= 0.02 * max(1.0, abs(y[n])) for x, y in zip(a, b)
               for n in names)


def station_check(repeats: int, poses: int) -> dict:
    """Segmentation, descriptors and stereo positions on the Drake station's own renders
    (one object each, `poses` random placements of each)."""
    from systems.playground import load_playground_params
    from systems.scenario import DEFAULT_SCENARIO, load_scenario
    from systems.station import MakeBaltazarStation
    from baltazar_drake.perception.synthetic import iou

    station = MakeBaltazarStation(load_scenario(DEFAULT_SCENARIO))
    table_z = station.X_WT().translation()[2]
    hand = load_playground_params().perception.hand
    rng = np.random.default_rng(1)
    rows, frames, stereo = [], [], {"ball": [], "box": []}
    for name in [n for _ in range(poses) for n in station.object_names()]:
        obj = station.objects[name]
        ctx = station.CreateDefaultContext()
        station.fix_commands(ctx)
        station.park_all_objects(ctx)
        station.place_object_randomly(ctx, name, rng)
        cams, imgs = [], []
        for eye in ("left_eye", "right_eye"):
            info = station.camera_info(eye)
            intr = CameraIntrinsics(info.focal_x(), info.focal_y(), info.center_x(),
                                    info.center_y(), info.width(), info.height())
            cams.append(PinholeCamera(intr, station.camera_pose(ctx, eye).GetAsMatrix4()))
            imgs.append(station.GetOutputPort(f"{eye}.rgb").Eval(ctx).data.copy())
        label = station.GetOutputPort("left_eye.label").Eval(ctx).data[..., 0]
        # Baltazar's palm is in view at home: its blob is the hand, not an object.
        blobs = hand.split(segment(imgs[0]))[0]
        objs = hand.split(perceive_stereo(imgs[0], imgs[1], cams[0], cams[1], TrackerState(),
                                          1 / 15, table_z=table_z)[0])[0]
        centroids = hand.split(perceive_stereo(imgs[0], imgs[1], cams[0], cams[1],
                                               TrackerState(), 1 / 15)[0])[0]
        if len(blobs) != 1 or len(objs) != 1:
            rows.append({"name": name, "shape": obj.shape, "found": len(blobs)})
            continue
        mask = blobs[0].full_mask()
        body = np.bincount(label[mask].astype(np.int64).ravel()).argmax()
        p_true = station.object_pose(ctx, name).translation()
        rows.append({"name": name, "shape": obj.shape, "found": 1,
                     "iou": iou(mask, label == body),
                     "pos_err_m": float(np.linalg.norm(objs[0].p_W - p_true)),
                     "centroids_pos_err_m": float(np.linalg.norm(centroids[0].p_W - p_true)),
                     **{k: objs[0].descriptors[k] for k in
                        ("convexity", "eccentricity", "compactness", "roundness",
                         "squareness", "size")}})
        frames.append(imgs[0])
        stereo[obj.shape].append((imgs, cams))
    out = {"objects": len(rows), "all_found": all(r["found"] == 1 for r in rows)}
    for shape in ("ball", "box"):
        sel = [r for r in rows if r["shape"] == shape and r["found"] == 1]
        out[shape] = {"poses": len(sel), "min_iou": min(r["iou"] for r in sel)}
        for rule, key in (("", "pos_err_m"), ("centroids_", "centroids_pos_err_m")):
            err = [r[key] for r in sel]
            out[shape][f"{rule}pos_err_mm"] = {"median": round(1e3 * statistics.median(err), 1),
                                               "max": round(1e3 * max(err), 1),
                                               "over_1cm": sum(e > 0.01 for e in err)}
        for k in ("compactness", "roundness", "squareness", "eccentricity", "size"):
            out[shape][k] = [round(min(r[k] for r in sel), 3), round(max(r[k] for r in sel), 3)]
    ours = [_time(ours_perceive, f, max(10, repeats // 10))[0] for f in frames]
    peer = [_time(peer_perceive, f, 5)[0] for f in frames[:8]]
    out["real_frame_ours_ms"] = statistics.median(ours)
    out["real_frame_peer_ms"] = statistics.median(peer)
    # What placing boxes by their top face costs: a whole stereo frame with the rule and,
    # its peer, by centroids only, on the same frames.
    for shape, pairs in stereo.items():
        for rule, z in (("resting_rule", table_z), ("centroids", None)):
            out[f"stereo_frame_{shape}_{rule}_ms"] = statistics.median(
                _time(lambda f: perceive_stereo(*f[0], *f[1], TrackerState(), 1 / 15,
                                                table_z=z), f, max(10, repeats // 10))[0]
                for f in pairs[:8])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--station", action="store_true",
                    help="also check on the Drake station's renders (needs systems.station)")
    ap.add_argument("--poses", type=int, default=2,
                    help="random placements of each station object (with --station)")
    args = ap.parse_args(argv)
    if args.poses < 1:
        ap.error(f"--poses must be at least 1, got {args.poses}")
    results = {}
    for name, objs in SCENES.items():
        rgba, _ = render(Scene(objects=objs), rng=0)
        ours_med, ours_best = _time(ours_perceive, rgba, args.repeats)
        peer_med, peer_best = _time(peer_perceive, rgba, max(20, args.repeats // 5))
        results[name] = {"ours_ms": ours_med, "ours_best_ms": ours_best, "peer_ms": peer_med,
                         "peer_best_ms": peer_best, "ratio": peer_med / ours_med,
                         "agree": _agree(ours_perceive(rgba), peer_perceive(rgba))}
    # a whole stereo frame, 3 balls
    intr = CameraIntrinsics.from_fov_y(320, 240, np.deg2rad(45))
    cams = [PinholeCamera(intr, look_at([0, y, 0.4], [0.45, 0, 0])) for y in (0.035, -0.035)]
    balls = [("yellow", [0.42, 0.08, 0.025]), ("blue", [0.50, -0.06, 0.03]),
             ("green1", [0.46, 0.0, 0.02])]
    imgs = [render(Scene(objects=[project_ball(c, p, 0.025, cam) for c, p in balls]),
                   rng=0)[0] for cam in cams]
    stereo_med, stereo_best = _time(
        lambda _: perceive_stereo(imgs[0], imgs[1], cams[0], cams[1], TrackerState(), 1 / 30,
                                  table_z=0.0),
        None, args.repeats)
    results["stereo frame, 3 objects (both eyes + match + track)"] = {
        "ours_ms": stereo_med, "ours_best_ms": stereo_best}
    station = station_check(args.repeats, args.poses) if args.station else None
    if args.json:
        print(json.dumps({"synthetic": results, "station": station}, indent=2))
        return
    print("per-frame perception, 320x240 (segmentation + descriptors of all blobs)")
    print(f"{'scene':<52} {'ours ms':>8} {'(best)':>7} {'peer ms':>8} {'ratio':>6}  agree")
    for name, r in results.items():
        if "peer_ms" in r:
            print(f"{name:<52} {r['ours_ms']:8.3f} {r['ours_best_ms']:7.3f} "
                  f"{r['peer_ms']:8.3f} {r['ratio']:6.1f}  {r['agree']}")
        else:
            print(f"{name:<52} {r['ours_ms']:8.3f} {r['ours_best_ms']:7.3f}")
    print("target: <= 2 ms per frame with 1-3 objects (median)")
    if station is not None:
        print("\nDrake station renders, one object each:")
        print(json.dumps(station, indent=1))


if __name__ == "__main__":
    main()
