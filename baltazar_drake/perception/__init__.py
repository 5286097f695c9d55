"""Perception of objects and effects (§5.4.2-5.4.3), numpy + scipy only (never pydrake).

- `segmentation`: colour image -> object blobs (mask, area, centroid, bbox, contour, hue).
- `descriptors`: blob -> the trial table's object descriptors (hue_0..hue_15, convexity,
  eccentricity, compactness, roundness, squareness, size).
- `camera`, `stereo`: pinhole cameras in Drake's convention, stereo matching and
  triangulation.
- `tracking`: persistent track ids and image velocities across frames.
- `pipeline`: one stereo frame end to end (used by systems/perception.py).
- `effects`: the effect regressions (obj_vel, hand_vel, obj_hand_vel, contact).
- `synthetic`: numpy-drawn playground images for tests and benchmarks.
"""
