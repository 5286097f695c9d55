"""Tracking of blobs across frames with persistent ids and image velocities.

Functional: `update_tracks(state, observations, dt)` returns a new `TrackerState` and never
mutates its argument, so the state can live in a Drake Context (abstract state).

Association of the observations (blob centroids, hue histograms) of a new frame with the
current tracks:

- each track predicts its centroid with constant velocity over the time since it was last
  seen: c + v (misses + 1) dt;
- a pair (track, observation) is admissible when the distance from the prediction to the
  observed centroid is <= `gate_px` and the Hellinger distance of the hue histograms is
  <= `max_hue_distance`;
- among admissible pairs the assignment minimising distance / gate_px +
  hue_distance / max_hue_distance is chosen (Hungarian algorithm);
- an unmatched observation starts a new track (id = next_id, then next_id + 1; ids are
  never reused); a track unmatched for more than `max_misses` consecutive frames ends.

The velocity of a matched track is the displacement of its centroid since it was last seen
divided by the elapsed time, in pixels per unit of `dt` (pixels/s when dt is in seconds,
pixels/frame with dt = 1); a new track has velocity 0.
"""

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from baltazar_drake.perception.stereo import hellinger_distance


@dataclass
class TrackerParams:
    gate_px: float = 60.0
    max_hue_distance: float = 0.5
    max_misses: int = 5


@dataclass(frozen=True, eq=False)
class Track:
    id: int
    centroid: np.ndarray          # (u, v) px, last observed
    velocity: np.ndarray          # px per unit of dt
    hue_hist: np.ndarray
    age: int = 1                  # frames in which the track was observed
    misses: int = 0               # consecutive frames without an observation


@dataclass(frozen=True, eq=False)
class TrackerState:
    tracks: tuple[Track, ...] = ()
    next_id: int = 0
    frame: int = 0

    def track(self, track_id: int) -> Track | None:
        for t in self.tracks:
            if t.id == track_id:
                return t
        return None


@dataclass(frozen=True, eq=False)
class TrackUpdate:
    """Result of one frame: the new state, and per observation its track id and velocity."""

    state: TrackerState
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def update_tracks(state: TrackerState, centroids, hue_hists, dt: float = 1.0,
                  params: TrackerParams = TrackerParams()) -> TrackUpdate:
    centroids = np.asarray(centroids, float).reshape(-1, 2)
    n_obs = len(centroids)
    hue_hists = np.asarray(hue_hists, float).reshape(n_obs, -1) if n_obs else np.zeros((0, 1))
    tracks = state.tracks
    matches: dict[int, int] = {}              # observation index -> track index
    if tracks and n_obs:
        pred = np.array([t.centroid + t.velocity * (t.misses + 1) * dt for t in tracks])
        dist = np.linalg.norm(pred[:, None, :] - centroids[None, :, :], axis=2)
        hue = hellinger_distance(np.array([t.hue_hist for t in tracks]), hue_hists)
        ok = (dist <= params.gate_px) & (hue <= params.max_hue_distance)
        if ok.any():
            cost = np.where(ok, dist / params.gate_px + hue / params.max_hue_distance, 1e6)
            rows, cols = linear_sum_assignment(cost)
            matches = {int(c): int(r) for r, c in zip(rows, cols) if ok[r, c]}
    ids = np.empty(n_obs, dtype=np.int64)
    vels = np.zeros((n_obs, 2))
    new_tracks: list[Track] = []
    matched_tracks = set(matches.values())
    next_id = state.next_id
    for j in range(n_obs):
        if j in matches:
            t = tracks[matches[j]]
            v = (centroids[j] - t.centroid) / ((t.misses + 1) * dt)
            new_tracks.append(replace(t, centroid=centroids[j].copy(), velocity=v,
                                      hue_hist=hue_hists[j].copy(), age=t.age + 1, misses=0))
            ids[j] = t.id
            vels[j] = v
        else:
            new_tracks.append(Track(next_id, centroids[j].copy(), np.zeros(2),
                                    hue_hists[j].copy()))
            ids[j] = next_id
            next_id += 1
    for k, t in enumerate(tracks):
        if k not in matched_tracks and t.misses < params.max_misses:
            new_tracks.append(replace(t, misses=t.misses + 1))
    new_tracks.sort(key=lambda t: t.id)
    return TrackUpdate(TrackerState(tuple(new_tracks), next_id, state.frame + 1), ids, vels)
