"""Discretization of perceptual information (§5.4.4): X-means per feature group.

The robot's raw trial table becomes a `Dataset` of named states: X-means clusters for the
object features (Color, Shape, Size) and the effects, a fixed grid for λ (Height), the
action copied. The fitted `Discretizer` is plain JSON, so that new trials and new objects
are categorised by their nearness to the clusters already learned. What the chapter
leaves open: a hue histogram is normalised per row and all its bins share one scale;
velocities are clustered by magnitude on a log scale; the BIC pools one full covariance
(`fit`); a split refused locally is still tried globally (`xmeans`); states are ordered
by `order_states` and named by magnitude, colour word or roundness.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.variables import (
    CATALOGUE, HUE_BINS, SHAPE_COLUMNS, CatalogueEntry, Dataset, Role, Variable, order_states,
    read_frame)
from baltazar_drake.affordances.network import check_integer, is_finite_number
from baltazar_drake.errors import BaltazarError, shown
from baltazar_drake.jsonfile import check_format, read_json, write_json
from baltazar_drake.trials import COLUMN_RANGES

FORMAT = "baltazar-drake/discretizer"
VERSION = 1
DEFAULT_K_MAX = 8
COVARIANCES = ("spherical", "full")
# Added to the variance (standardised units): keeps a cluster of one repeated value (contact 0
# in every tap) and the null direction of a histogram (bins sum to 1) finite.
_RIDGE = 1e-6


# --------------------------------------------------------------------------- X-means

def _covariance_dof(covariance: str, m: int) -> int:
    """Rows a model needs beyond k to estimate its variance: none for one pooled variance,
    m for a pooled m x m covariance."""
    if covariance not in COVARIANCES:
        raise BaltazarError(f"unknown covariance {covariance!r}; use one of {list(COVARIANCES)}")
    return m if covariance == "full" else 0


def pooled_covariance(points: np.ndarray, labels: np.ndarray, centres: np.ndarray,
                      covariance: str = "spherical") -> np.ndarray:
    """The (M, M) covariance a hard clustering pools over its clusters (Pelleg & Moore 2000):
    "spherical" is their sigma^2 I with sigma^2 = RSS / (M (R - K)); "full" pools the M x M
    within-cluster scatter / (R - K), which makes the model invariant to scaling and
    correlation of the features. A small ridge keeps it invertible."""
    n, m = points.shape
    residuals = points - centres[labels]
    if covariance == "full":
        scatter = residuals.T @ residuals / (n - len(centres))
    else:
        scatter = np.eye(m) * float((residuals ** 2).sum()) / (m * (n - len(centres)))
    return scatter + _RIDGE * np.eye(m)


def bic_score(points: np.ndarray, labels: np.ndarray, centres: np.ndarray,
              covariance: str = "spherical") -> float:
    """BIC of a hard clustering as a Gaussian mixture with one `pooled_covariance`. Free
    parameters: K-1 weights, K*M means and the covariance (1 value, or M (M+1) / 2)."""
    n, m = points.shape
    k = len(centres)
    dof = _covariance_dof(covariance, m)
    if n - k <= dof:
        return -np.inf
    cov = pooled_covariance(points, labels, centres, covariance)
    residuals = points - centres[labels]
    log_det = np.linalg.slogdet(cov)[1]
    quadratic = float(np.trace(np.linalg.solve(cov, residuals.T @ residuals)))
    n_cov = m * (m + 1) // 2 if covariance == "full" else 1
    counts = np.bincount(labels, minlength=k)
    used = counts[counts > 0]
    log_likelihood = (float((used * np.log(used / n)).sum())
                      - 0.5 * n * (m * np.log(2 * np.pi) + log_det) - 0.5 * quadratic)
    n_parameters = (k - 1) + k * m + n_cov
    return log_likelihood - 0.5 * n_parameters * np.log(n)


@dataclass(frozen=True, eq=False)
class XMeansResult:
    centres: np.ndarray          # (k, M)
    labels: np.ndarray           # (N,) index of each point's centre
    bic: dict[int, float]        # global BIC of every k visited
    # Global BIC of the best model with one cluster more that X-means tried and refused when
    # it stopped below k_max ({k + 1: BIC}, empty when it stopped at k_max): how decisively
    # the data turned the next category down.
    refused: dict[int, float] = field(default_factory=dict)

    @property
    def k(self) -> int:
        return len(self.centres)


def _kmeans(points, init, seed: int, n_init: int):
    """k-means++ with n_init restarts for a number of clusters, one run from given centres."""
    from sklearn.cluster import KMeans
    if isinstance(init, int):
        return KMeans(init, n_init=n_init, random_state=seed).fit(points)
    return KMeans(len(init), init=init, n_init=1, random_state=seed).fit(points)


def _split_gain(region, seed: int, n_init: int, covariance: str):
    """(local BIC gain, two child centres) of describing a region by two Gaussians (2-means)
    rather than one (Pelleg & Moore's improve-structure test), or None for a region too small
    to split: under 2 (M + 2) points, or one distinct value (BIC splits a few points in M
    dimensions by chance), or whose 2-means leaves a child of fewer than M + 2 points (one
    outlying trial, e.g. a touch whose lift was blocked for 3 s, is not a category)."""
    if len(region) < 2 * (region.shape[1] + 2) or len(np.unique(region, axis=0)) < 2:
        return None
    two = _kmeans(region, 2, seed, n_init)
    if np.bincount(two.labels_, minlength=2).min() < region.shape[1] + 2:
        return None
    whole = bic_score(region, np.zeros(len(region), dtype=np.int64), region.mean(0)[None],
                      covariance)
    return bic_score(region, two.labels_, two.cluster_centers_, covariance) - whole, \
        two.cluster_centers_


def _candidate_splits(points, labels, k: int, seed: int, n_init: int, covariance: str):
    """(local gain, cluster, two child centres) of every cluster that can be split, best first."""
    splits = []
    for j in range(k):
        tested = _split_gain(points[labels == j], seed, n_init, covariance)
        if tested is not None:
            splits.append((tested[0], j, tested[1]))
    return sorted(splits, key=lambda s: (-s[0], s[1]))


def _refined(points, centres, splits, seed: int, n_init: int):
    """k-means from the centres with the split clusters replaced by their children."""
    split = {j for _, j, _ in splits}
    init = np.vstack([centres[[j for j in range(len(centres)) if j not in split]]]
                     + [children for _, _, children in splits])
    return _kmeans(points, init, seed, n_init)


def _pairs_stay_apart(points, labels, k: int, seed: int, n_init: int, covariance: str) -> bool:
    """Whether the union of every pair of clusters passes the split test: no two of them would
    be better described as one Gaussian."""
    for i in range(k):
        for j in range(i + 1, k):
            tested = _split_gain(points[(labels == i) | (labels == j)], seed, n_init, covariance)
            if tested is None or not tested[0] > 0:
                return False
    return True


def _straddling_split(points, model, current_bic: float, splits, seed: int, n_init: int,
                      covariance: str):
    """(model, best BIC tried): a model with one cluster more when the local tests refused
    every split: each refused split in turn, refined globally, is kept if it raises the
    global BIC above the model's `current_bic` and all its pairs of clusters stay apart.
    The model is None if no split qualifies; the BIC is the best of the grown models tried
    (None when there was none to try)."""
    best_tried = None
    for split in splits:
        grown = _refined(points, model.cluster_centers_, [split], seed, n_init)
        k = len(grown.cluster_centers_)
        grown_bic = bic_score(points, grown.labels_, grown.cluster_centers_, covariance)
        best_tried = grown_bic if best_tried is None else max(best_tried, grown_bic)
        if (grown_bic > current_bic
                and _pairs_stay_apart(points, grown.labels_, k, seed, n_init, covariance)):
            return grown, best_tried
    return None, best_tried


def xmeans(points, k_min: int = 2, k_max: int = DEFAULT_K_MAX, seed: int = 0,
           n_init: int = 4, covariance: str = "spherical") -> XMeansResult:
    """k-means with k chosen by BIC in [k_min, k_max] (Pelleg & Moore 2000): split every cluster
    whose local 2-split improves its BIC, refine globally, repeat until no split helps or k_max
    is reached, and keep the k with the best global BIC among those visited. When it stops
    below k_max, the best global BIC it tried with one cluster more is kept as `refused`.

    The local test sees one region at a time, so it misses a cluster that straddles the
    boundary between two regions (a sparse group of medium values between a slow and a fast
    mode: each region's 2-split cuts it in half and loses). When it refuses every split, each
    refused split is still refined globally and kept if the global BIC rises and every pair of
    the grown model's clusters passes the split test (so that no two of them are one
    Gaussian cut in two, which the global BIC alone can prefer in many dimensions)."""
    points = np.asarray(points, dtype=float)
    points = points[:, None] if points.ndim == 1 else points
    if points.ndim != 2 or not np.isfinite(points).all():
        raise BaltazarError(f"X-means needs a finite (N, M) array; got shape {points.shape}")
    if not 1 <= k_min <= k_max:
        raise BaltazarError(f"X-means needs 1 <= k_min <= k_max; got k_min={k_min}, "
                            f"k_max={k_max}")
    n, m = points.shape
    n_distinct = len(np.unique(points, axis=0))
    if n_distinct < k_min:
        raise BaltazarError(f"only {n_distinct} distinct value(s) in {n} rows: too few for "
                            f"{k_min} clusters")
    k_max = min(k_max, n_distinct, n - 1 - _covariance_dof(covariance, m))
    if k_max < k_min:
        raise BaltazarError(f"{n} rows are too few for {k_min} clusters with a {covariance} "
                            f"covariance in {m} dimensions")
    # One thread: for hundreds of points OpenMP threads cost more than they save, several
    # times more when other processes (the parallel executor's workers) share the cores.
    from threadpoolctl import threadpool_limits
    visited, refused = {}, {}
    with threadpool_limits(1):
        model = _kmeans(points, k_min, seed, n_init)
        while True:
            centres, labels = model.cluster_centers_, model.labels_
            k = len(centres)
            visited[k] = (bic_score(points, labels, centres, covariance), centres, labels)
            if k >= k_max:
                break
            splits = _candidate_splits(points, labels, k, seed, n_init, covariance)
            improving = [s for s in splits if s[0] > 0][:k_max - k]
            if improving:
                model = _refined(points, centres, improving, seed, n_init)
                continue
            model, tried_bic = _straddling_split(points, model, visited[k][0], splits, seed,
                                                 n_init, covariance)
            if model is None:
                if tried_bic is not None:
                    refused[k + 1] = float(tried_bic)
                break
    best = max(visited, key=lambda kk: visited[kk][0])
    return XMeansResult(visited[best][1], visited[best][2],
                        {kk: float(v[0]) for kk, v in sorted(visited.items())}, refused)


# --------------------------------------------------------------------------- state names

_LADDER_PICKS = {1: (3,), 2: (1, 3), 3: (1, 2, 3), 4: (0, 1, 3, 4), 5: (0, 1, 2, 3, 4)}
_FLOOR_WORDS = ("none", "zero")
_HUE_WORDS = ((15, "red"), (45, "orange"), (75, "yellow"), (165, "green"), (195, "cyan"),
              (255, "blue"), (285, "purple"), (345, "magenta"), (360, "red"))


def _numbered(word: str, count: int) -> list[str]:
    """word1..wordN, zero-padded so that alphabetical order is numeric order."""
    width = len(str(count))
    return [f"{word}{i:0{width}d}" for i in range(1, count + 1)]


def magnitude_names(names: Sequence[str], k: int) -> tuple[str, ...]:
    """Names of k ordered 1-D clusters: the catalogue's own when k matches them, else a ladder
    built from its lowest and highest words, very_low < low < medium < high < very_high
    (2: low/high, 4: very_low/low/high/very_high); a floor word such as "none" stays for the
    lowest cluster and the ladder names the rest. Beyond the ladder: level1..levelk."""
    if k == len(names):
        return tuple(names)
    low, high = names[0], names[-1]
    floor = low in _FLOOR_WORDS
    if floor:
        low = names[1]
    words = (f"very_{low}", low, "medium", high, f"very_{high}")
    picks = _LADDER_PICKS.get(k - floor)
    if picks is None:
        return tuple(_numbered("level", k))
    return (names[0],) * floor + tuple(words[i] for i in picks)


def colour_word(hue_bin: int, n_bins: int = HUE_BINS) -> str:
    hue = (hue_bin + 0.5) * 360.0 / n_bins
    return next(word for upper, word in _HUE_WORDS if hue < upper)


def colour_names(centres: np.ndarray) -> list[str]:
    """Colour word of each centre's dominant hue bin; repeated words numbered by hue, as the
    chapter's green1 and green2."""
    dominant = centres.argmax(1)
    mean_bin = centres @ np.arange(centres.shape[1]) / centres.sum(1)
    words = [colour_word(b, centres.shape[1]) for b in dominant]
    names = list(words)
    for word in set(words):
        same = sorted((i for i, w in enumerate(words) if w == word),
                      key=lambda i: (dominant[i], mean_bin[i]))
        if len(same) > 1:
            for i, name in zip(same, _numbered(word, len(same))):
                names[i] = name
    return names


def shape_names(centres: np.ndarray) -> list[str]:
    """box (less round) and ball for two clusters, else shape1..k by roundness."""
    ladder = ["box", "ball"] if len(centres) == 2 else _numbered("shape", len(centres))
    return [ladder[r] for r in _ranks(centres[:, SHAPE_COLUMNS.index("roundness")])]


def _ranks(values: np.ndarray) -> np.ndarray:
    return np.argsort(np.argsort(values, kind="stable"), kind="stable")


def _cluster_names(centres: np.ndarray, entry: CatalogueEntry) -> list[str]:
    """State name of each cluster, from its centre in raw units."""
    if entry.name == "Color":
        return colour_names(centres)
    if entry.name == "Shape":
        return shape_names(centres)
    ladder = magnitude_names(entry.state_names, len(centres))
    return [ladder[r] for r in _ranks(centres[:, 0])]


# --------------------------------------------------------------------------- reading the table

def ok_positions(frame, source: str) -> np.ndarray:
    """Positions of the rows to learn from: status "ok" (every row if there is no status)."""
    if frame.shape[0] == 0:
        raise BaltazarError(f"{source}: the table has no rows")
    if "status" not in frame.columns:
        return np.arange(frame.shape[0])
    status = frame["status"].fillna("").astype(str).str.strip()
    ok = np.flatnonzero((status == "ok").to_numpy())
    if len(ok) == 0:
        raise BaltazarError(f"{source}: none of the {frame.shape[0]} rows has status 'ok' "
                            f"(statuses seen: {sorted(set(status))[:5]})")
    return ok


def _where(source: str, column: str, position: int) -> str:
    return f"{source}: column {column!r}, row {position + 1} (data row)"


def numeric_columns(frame, columns: Sequence[str], positions: np.ndarray,
                    source: str) -> np.ndarray:
    """The columns at `positions` as floats; the first bad cell is an error naming it."""
    import pandas as pd
    out = np.empty((len(positions), len(columns)))
    for j, column in enumerate(columns):
        raw = frame[column].iloc[positions]
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if len(bad):
            value = raw.iloc[bad[0]]
            missing = pd.isna(value) or str(value).strip().lower() in ("", "nan")
            what = ("empty or NaN value" if missing else
                    f"non-finite value {value!r}" if np.isinf(values[bad[0]]) else
                    f"non-numeric value {value!r}")
            raise BaltazarError(f"{_where(source, column, positions[bad[0]])}: {what}")
        out[:, j] = values
    return out


def check_ranges(frame, source: str) -> None:
    """Refuse a physically impossible value in an ok row of a raw trial table: every column of
    `trials.COLUMN_RANGES` in the table (sizes > 0, contact >= 0, hue entries in [0, 1], ...)
    must hold a value in its range. Failed rows (their measurements are empty) are not
    looked at; an empty or non-numeric cell is left to the group that reads it (`_numeric`)."""
    import pandas as pd
    positions = ok_positions(frame, source)
    for column, valid in COLUMN_RANGES.items():
        if column not in frame.columns:
            continue
        raw = frame[column].iloc[positions]
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isnan(values) & ~valid.contains(values))
        if len(bad):
            position = positions[bad[0]]
            trial = (f", trial {str(frame['trial'].iloc[position]).strip()}"
                     if "trial" in frame.columns and column != "trial" else "")
            raise BaltazarError(
                f"{source}: column {column!r}, row {position + 1} (data row{trial}): value "
                f"{str(raw.iloc[bad[0]]).strip()} is impossible for {valid.meaning}; the "
                f"valid values are {valid}")


def read_raw_table(path: str | Path):
    """A raw trial table (exploration's), read as strings and checked by `check_ranges`."""
    frame = read_frame(path)
    check_ranges(frame, str(path))
    return frame


def observed_positions(frame, columns: Sequence[str], positions: np.ndarray,
                       source: str) -> np.ndarray:
    """The positions (of `positions`) whose cells of `columns` are all filled: a group of
    a row is observed or not as a whole (a watched row has no action and no contact); a
    row with some of a group's cells empty and others filled is an error naming one."""
    empty = np.column_stack([frame[c].iloc[positions].fillna("").astype(str).str.strip()
                             .to_numpy() == "" for c in columns])
    partial = np.flatnonzero(empty.any(1) & ~empty.all(1))
    if len(partial):
        k = partial[0]
        column = columns[int(np.argmax(empty[k]))]
        raise BaltazarError(f"{_where(source, column, positions[k])}: empty, while the "
                            f"row's other cells of {_span(columns)} are filled")
    return positions[~empty.all(1)]


def string_column(frame, column: str, positions, source: str) -> np.ndarray:
    raw = frame[column].iloc[positions]
    values = raw.fillna("").astype(str).str.strip().to_numpy(dtype=object)
    bad = np.flatnonzero(values == "")
    if len(bad):
        raise BaltazarError(f"{_where(source, column, positions[bad[0]])}: empty or NaN value")
    return values


def _check_histograms(values: np.ndarray, column: str, positions, source: str) -> None:
    """Refuse a histogram row whose bins do not sum to a positive total."""
    sums = values.sum(1)
    bad = np.flatnonzero(sums <= 0)
    if len(bad):
        raise BaltazarError(f"{_where(source, column, positions[bad[0]])}: the histogram "
                            f"{column.rsplit('_', 1)[0]}_* sums to {sums[bad[0]]:g}; it "
                            "needs a positive total")


def normalised_rows(values: np.ndarray, column: str, positions, source: str) -> np.ndarray:
    _check_histograms(values, column, positions, source)
    return values / values.sum(1)[:, None]


# --------------------------------------------------------------------------- fitted groups

# Image velocities span three orders of magnitude (a touch ~1 px/s, a grasp tens, a tap
# hundreds): z-scored they would lump all but the tap, so they are clustered on
# log(1 + |x| / u), u = LOG_FLOOR_FRACTION x the median |x|: the floor keeps tracking
# noise near zero from spreading over many decades.
LOG_FLOOR_FRACTION = 1 / 30


@dataclass(frozen=True, eq=False)
class _Group:
    variable: Variable
    columns: tuple[str, ...]

    def _base_json(self, kind: str) -> dict:
        return {"kind": kind, "variable": self.variable.to_json(), "columns": list(self.columns)}

    def describe(self) -> dict:
        return {"role": self.variable.role.value, "columns": list(self.columns)}

    def code(self, row) -> int:
        """The state index of one row of raw numbers (one per column, all finite), as
        `encode` gives it, without a table: for coding one perceived object at a time."""
        raise BaltazarError(f"{self.variable.name} is not coded from numbers; give its state")


@dataclass(frozen=True, eq=False)
class _Categories(_Group):
    """A categorical column (the action) copied as it is."""

    @staticmethod
    def fit(entry: CatalogueEntry, frame, positions, source: str) -> "_Categories":
        column = entry.raw_columns[0]
        values = string_column(frame, column, positions, source)
        seen = set(values)
        states = entry.state_names if seen <= set(entry.state_names) else order_states(seen)
        if len(states) < 2:
            raise BaltazarError(f"{source}: column {column!r} has the single value "
                                f"{states[0]!r} in every ok row; {entry.name} needs two")
        return _Categories(Variable(entry.name, tuple(states), entry.role), (column,))

    def encode(self, frame, positions, source: str) -> np.ndarray:
        column = self.columns[0]
        values = string_column(frame, column, positions, source)
        lookup = {s: i for i, s in enumerate(self.variable.states)}
        codes = np.array([lookup.get(v, -1) for v in values], dtype=np.int64)
        bad = np.flatnonzero(codes < 0)
        if len(bad):
            raise BaltazarError(f"{_where(source, column, positions[bad[0]])}: unknown value "
                                f"{values[bad[0]]!r}; the states are "
                                f"{list(self.variable.states)}")
        return codes

    def to_json(self) -> dict:
        return self._base_json("categories")

    @staticmethod
    def from_json(d) -> "_Categories":
        return _Categories(*_group_base(d, (), n_columns=1))

    def describe(self) -> dict:
        return {**super().describe(), "method": "categorical"}


@dataclass(frozen=True, eq=False)
class _Grid(_Group):
    """A free parameter on equal-width bins over its fitted range ("a predefined resolution");
    values outside the range fall in the end bins."""

    edges: np.ndarray

    @staticmethod
    def fit(entry: CatalogueEntry, frame, positions, source: str) -> "_Grid":
        column = entry.raw_columns[0]
        values = numeric_columns(frame, (column,), positions, source)[:, 0]
        low, high = values.min(), values.max()
        if low == high:
            raise BaltazarError(f"{source}: column {column!r} has the single value {low:g} in "
                                f"every ok row; {entry.name} cannot be discretized (drop it)")
        edges = np.linspace(low, high, len(entry.state_names) + 1)
        return _Grid(Variable(entry.name, entry.state_names, entry.role), (column,), edges)

    def encode(self, frame, positions, source: str) -> np.ndarray:
        return self.codes(numeric_columns(frame, self.columns, positions, source)[:, 0])

    def codes(self, values) -> np.ndarray:
        """The bin of each value (values outside the range in the end bins)."""
        return np.searchsorted(self.edges[1:-1], np.asarray(values, float),
                               side="right").astype(np.int64)

    def code(self, row) -> int:
        return int(self.codes(row[:1])[0])

    def state(self, value: float) -> str:
        """The state (bin) of one value, e.g. the λ an action is performed with."""
        return self.variable.states[self.code([value])]

    def to_json(self) -> dict:
        return {**self._base_json("grid"), "edges": self.edges.tolist()}

    @staticmethod
    def from_json(d) -> "_Grid":
        """Edges finite, strictly increasing, one more than the states."""
        variable, columns = _group_base(d, ("edges",), n_columns=1)
        n = variable.cardinality
        edges = _float_array(d["edges"], "edges", (n + 1,),
                             f" (one more than the {n} states of {variable.name})")
        down = np.flatnonzero(np.diff(edges) <= 0)
        if len(down):
            i = int(down[0]) + 1
            raise BaltazarError(f"edges must increase strictly: edges[{i}] is "
                                f"{float(edges[i])!r}, not above edges[{i - 1}] = "
                                f"{float(edges[i - 1])!r}")
        return _Grid(variable, columns, edges)

    def describe(self) -> dict:
        return {**super().describe(), "method": "grid", "edges": self.edges.tolist()}


@dataclass(frozen=True, eq=False)
class _Clusters(_Group):
    """X-means clusters in a standardised space. A row's state is its nearest centre's in the
    metric of the pooled covariance the BIC scored the clusters with (the Mahalanobis distance,
    equal priors): with the default full covariance, a view unlike the training rows (a box
    seen face-on, its outline squarer than any explored one) is measured against how the
    descriptors vary together within a category, not in plain standardised units. For 1-D
    groups it is the plain nearest centre (cuts half-way between centres)."""

    normalize_rows: bool
    offset: np.ndarray           # (M,) subtracted, then divided by scale
    scale: np.ndarray            # (M,)
    log_unit: np.ndarray | None  # (M,) u of the log-magnitude scale, None for a linear one
    centres: np.ndarray          # (k, M) in the standardised space
    precision: np.ndarray        # (M, M) inverse of the pooled covariance, standardised space
    cluster_codes: np.ndarray    # (k,) state index of each cluster
    covariance: str              # the BIC's model, for the record
    bic: dict[int, float]
    bic_refused: dict[int, float]  # XMeansResult.refused

    @staticmethod
    def fit(entry: CatalogueEntry, frame, positions, source: str, seed: int, k_min: int,
            k_max: int, n_init: int, covariance: str) -> "_Clusters":
        columns = entry.raw_columns
        values = numeric_columns(frame, columns, positions, source)
        histogram = entry.name == "Color"
        if histogram:
            values = normalised_rows(values, columns[0], positions, source)
        log_unit = None
        if entry.log_scale:
            log_unit = np.median(np.abs(values), axis=0) * LOG_FLOOR_FRACTION
            log_unit = np.where(log_unit > 0, log_unit, 1.0)
            values = _log_magnitude(values, log_unit)
        offset = values.mean(0)
        spread = values.std(0)
        # A histogram's bins share one scale: near-empty bins' noise is not blown up.
        scale = np.full_like(spread, np.sqrt((spread ** 2).mean())) if histogram else spread
        scale = np.where(scale > 0, scale, 1.0)
        try:
            result = xmeans((values - offset) / scale, k_min, k_max, seed, n_init, covariance)
        except BaltazarError as e:
            raise BaltazarError(f"{source}: {entry.name} (columns {_span(columns)}): {e}") from None
        if result.k < 2:
            raise BaltazarError(f"{source}: {entry.name} (columns {_span(columns)}) forms a "
                                "single cluster; a variable needs at least two states (use "
                                "k_min >= 2 or drop its columns)")
        names = _cluster_names(result.centres * scale + offset, entry)
        states = order_states(names)
        precision = np.linalg.inv(pooled_covariance((values - offset) / scale, result.labels,
                                                    result.centres, covariance))
        return _Clusters(Variable(entry.name, states, entry.role), columns, histogram, offset,
                         scale, log_unit, result.centres, (precision + precision.T) / 2,
                         np.array([states.index(s) for s in names]), covariance, result.bic,
                         result.refused)

    def encode(self, frame, positions, source: str) -> np.ndarray:
        values = numeric_columns(frame, self.columns, positions, source)
        if self.normalize_rows:
            _check_histograms(values, self.columns[0], positions, source)
        return self.codes(values)

    def codes(self, values: np.ndarray) -> np.ndarray:
        """The state index of each row of raw values (n, M): finite, a histogram's rows
        summing to more than 0."""
        if self.normalize_rows:
            values = values / values.sum(1)[:, None]
        if self.log_unit is not None:
            values = _log_magnitude(values, self.log_unit)
        z = (values - self.offset) / self.scale
        weighted = self.centres @ self.precision                 # (k, M)
        distances = (weighted * self.centres).sum(1) - 2 * z @ weighted.T
        return self.cluster_codes[distances.argmin(1)]

    def code(self, row) -> int:
        return int(self.codes(np.asarray(row, float)[None, :])[0])

    def boundaries(self) -> np.ndarray:
        """Cut points between consecutive clusters of a 1-D group, in raw units."""
        centres = np.sort(self.centres[:, 0] * self.scale[0] + self.offset[0])
        cuts = (centres[1:] + centres[:-1]) / 2
        if self.log_unit is None:
            return cuts
        return self.log_unit[0] * np.expm1(cuts)      # cuts of |x|

    def to_json(self) -> dict:
        return {**self._base_json("clusters"), "normalize_rows": self.normalize_rows,
                "offset": self.offset.tolist(), "scale": self.scale.tolist(),
                "log_unit": None if self.log_unit is None else self.log_unit.tolist(),
                "centres": self.centres.tolist(), "precision": self.precision.tolist(),
                "cluster_codes": self.cluster_codes.tolist(),
                "covariance": self.covariance, "bic": [[k, v] for k, v in self.bic.items()],
                "bic_refused": [[k, v] for k, v in self.bic_refused.items()]}

    @staticmethod
    def from_json(d) -> "_Clusters":
        """Every array finite and of its group's shape (k centres, m columns), scale and
        log_unit > 0, the precision symmetric positive definite (it is the Mahalanobis metric
        of `encode`), cluster codes naming every state."""
        variable, columns = _group_base(
            d, ("normalize_rows", "offset", "scale", "centres", "cluster_codes", "covariance",
                "bic"), optional=("log_unit", "precision", "bic_refused"))
        m = len(columns)
        per_column = f" (one per column of {_span(columns)})"
        if not isinstance(d["normalize_rows"], bool):
            raise BaltazarError(f"normalize_rows must be true or false, not "
                                f"{shown(d['normalize_rows'])}")
        offset = _float_array(d["offset"], "offset", (m,), per_column)
        scale = _positive(_float_array(d["scale"], "scale", (m,), per_column), "scale")
        log_unit = (None if d.get("log_unit") is None else
                    _positive(_float_array(d["log_unit"], "log_unit", (m,), per_column),
                              "log_unit"))
        centres = _float_array(d["centres"], "centres", (None, m),
                               f" (k clusters, one value per column of {_span(columns)})")
        # A file written before the precision was stored encodes as it did then (Euclidean).
        precision = _precision(d["precision"], m) if "precision" in d else np.eye(m)
        with np.errstate(over="ignore", invalid="ignore"):
            norms = ((centres @ precision) * centres).sum(1)     # as `encode` computes them
        if not np.isfinite(norms).all():
            j = int(np.flatnonzero(~np.isfinite(norms))[0])
            raise BaltazarError(f"centres[{j}] is {shown(centres[j].tolist())}: too large for "
                                "the precision (its squared norm in that metric overflows)")
        codes = _cluster_codes(d["cluster_codes"], len(centres), variable)
        covariance = d["covariance"]
        if not isinstance(covariance, str) or covariance not in COVARIANCES:
            raise BaltazarError(f"covariance must be one of {', '.join(COVARIANCES)}, not "
                                f"{shown(covariance)}")
        return _Clusters(variable, columns, d["normalize_rows"], offset, scale, log_unit,
                         centres, precision, codes, covariance, _bic_json(d["bic"], "bic"),
                         _bic_json(d.get("bic_refused", []), "bic_refused"))

    def describe(self) -> dict:
        return {**super().describe(), "method": "xmeans", "covariance": self.covariance,
                "k": len(self.centres), "bic": dict(self.bic),
                "bic_refused": dict(self.bic_refused)}


def _log_magnitude(values: np.ndarray, unit: np.ndarray) -> np.ndarray:
    return np.log1p(np.abs(values) / unit)


def _span(columns: Sequence[str]) -> str:
    return columns[0] if len(columns) == 1 else f"{columns[0]}..{columns[-1]}"


_GROUP_KINDS = {"categories": _Categories, "grid": _Grid, "clusters": _Clusters}


# --------------------------------------------------------------------------- file checks
# A discretizer file edited by hand into nonsense is refused by `Discretizer.from_json`, the
# message naming the file, the group, the field and its value (`transform` would otherwise
# give wrong states or crash). The helpers raise without the file and group: from_json
# prefixes them.

def _fields(d, required: Sequence[str], optional: Sequence[str] = ()) -> dict:
    """`d` as an object with every `required` field, perhaps the `optional` ones, no other
    (a misspelt optional field would silently be left out)."""
    if not isinstance(d, dict):
        raise BaltazarError(f"must be an object, not {shown(d)}")
    missing = [k for k in required if k not in d]
    if missing:
        raise BaltazarError(f"missing field {missing[0]!r}")
    unknown = [k for k in d if k not in required and k not in optional]
    if unknown:
        raise BaltazarError(f"unknown field {shown(unknown[0])}")
    return d


def _group_base(d, required: Sequence[str], optional: Sequence[str] = (),
                n_columns: int | None = None) -> tuple[Variable, tuple[str, ...]]:
    """The fields every group has: its variable and its raw columns (distinct names;
    `n_columns` of them if given)."""
    _fields(d, ("kind", "variable", "columns", *required), optional)
    variable = Variable.from_json(d["variable"])
    columns = d["columns"]
    if not (isinstance(columns, list) and columns
            and all(isinstance(c, str) and c.strip() for c in columns)
            and len(set(columns)) == len(columns)
            and (n_columns is None or len(columns) == n_columns)):
        want = ("a list of one column name" if n_columns == 1 else
                "a list of distinct non-empty column names")
        raise BaltazarError(f"columns must be {want}, not {shown(columns)}")
    return variable, tuple(columns)


def _float_array(value, name: str, shape: tuple[int | None, ...], meaning: str = ""
                 ) -> np.ndarray:
    """Nested JSON lists of finite numbers (not bools) of this shape (None: any length
    >= 1); the error names the first entry that is not."""
    def walk(v, depth: int, where: str):
        if depth == len(shape):
            if is_finite_number(v):
                return float(v)
            problem = f"{where} is {shown(v)}"
        elif not isinstance(v, list):
            problem = f"{where} is {shown(v)}"
        elif (not v) if shape[depth] is None else len(v) != shape[depth]:
            problem = f"{where} has {len(v)} entries"
        else:
            return [walk(x, depth + 1, f"{where}[{i}]") for i, x in enumerate(v)]
        dims = " x ".join("k" if n is None else str(n) for n in shape)
        kind = f"a list of {dims}" if len(shape) == 1 else f"a {dims} array of"
        raise BaltazarError(f"{name} must be {kind} finite numbers{meaning}; {problem}")
    return np.array(walk(value, 0, name), dtype=float)


def _positive(values: np.ndarray, name: str) -> np.ndarray:
    bad = np.flatnonzero(values <= 0)
    if len(bad):
        raise BaltazarError(f"{name} must be > 0; {name}[{bad[0]}] is {float(values[bad[0]])!r}")
    return values


_SYMMETRY_TOLERANCE = 1e-9   # relative to the largest entry


def _precision(value, m: int) -> np.ndarray:
    """The inverse of the pooled covariance: m x m, symmetric, positive definite (`encode`'s
    nearest centre is only the Mahalanobis nearest for such a matrix)."""
    p = _float_array(value, "precision", (m, m), f" ({m} columns)")
    off = np.argwhere(np.abs(p - p.T) > _SYMMETRY_TOLERANCE * np.abs(p).max())
    if len(off):
        i, j = (int(x) for x in off[0])
        raise BaltazarError(f"precision must be symmetric; precision[{i}][{j}] is "
                            f"{float(p[i, j])!r} but precision[{j}][{i}] is {float(p[j, i])!r}")
    try:
        lowest = float(np.linalg.eigvalsh(p).min())
    except np.linalg.LinAlgError:
        lowest = float("nan")
    if not lowest > 0:
        raise BaltazarError(f"precision (the inverse of the pooled covariance) must be "
                            f"positive definite; its smallest eigenvalue is {lowest:.6g}")
    return p


def _cluster_codes(value, k: int, variable: Variable) -> np.ndarray:
    """One state index per centre; every state has a cluster."""
    n = variable.cardinality
    if not isinstance(value, list) or len(value) != k:
        raise BaltazarError(f"cluster_codes must be a list of {k} state indices (one per "
                            f"centre), not {shown(value)}")
    codes = np.array([check_integer(c, f"cluster_codes[{j}]", 0, n - 1)
                      for j, c in enumerate(value)], dtype=np.int64)
    empty = [s for i, s in enumerate(variable.states) if i not in codes]
    if empty:
        raise BaltazarError(f"cluster_codes {shown(value)} give no cluster to the state "
                            f"{empty[0]!r} (index {variable.states.index(empty[0])}) of "
                            f"{variable.name}")
    return codes


def _bic_json(value, name: str) -> dict[int, float]:
    """`[[k, BIC], ...]`: k an integer >= 1, each once; the BIC a finite number."""
    if not isinstance(value, list):
        raise BaltazarError(f"{name} must be a list of pairs [k, BIC], not {shown(value)}")
    out = {}
    for j, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise BaltazarError(f"{name} must be a list of pairs [k, BIC]; {name}[{j}] is "
                                f"{shown(pair)}")
        k = check_integer(pair[0], f"{name}[{j}]: k", 1)
        if not is_finite_number(pair[1]):
            raise BaltazarError(f"{name}[{j}]: the BIC of k={k} must be a finite number, not "
                                f"{shown(pair[1])}")
        if k in out:
            raise BaltazarError(f"{name} gives k={k} twice")
        out[k] = float(pair[1])
    return out


def _group_label(i: int, g) -> str:
    """`group 3 (Color)`: its position in the file and, if readable, its variable's name."""
    name = g.get("variable") if isinstance(g, dict) else None
    name = name.get("name") if isinstance(name, dict) else None
    return f"group {i} ({name})" if isinstance(name, str) else f"group {i}"


def _group_from_json(g) -> _Group:
    if not isinstance(g, dict) or "kind" not in g:
        _fields(g, ("kind",))
    kind = g["kind"]
    if not isinstance(kind, str) or kind not in _GROUP_KINDS:
        raise BaltazarError(f"kind must be one of {', '.join(_GROUP_KINDS)}, not {shown(kind)}")
    return _GROUP_KINDS[kind].from_json(g)


# --------------------------------------------------------------------------- the discretizer

@dataclass(frozen=True, eq=False)
class Discretizer:
    """One fitted discretization per catalogue group found in the raw table.

    Make one with `fit` (or `load` a saved one); the constructor takes fitted groups.

    Attributes:
        groups: The fitted groups, in catalogue order: the action copied, Height on a
            grid, X-means clusters for the features and effects. Empty: not fitted.
        seed: The random seed the clusters were fitted with.
    """

    groups: tuple[_Group, ...] = ()
    seed: int = 0

    @property
    def variables(self) -> tuple[Variable, ...]:
        """The discrete variables the groups make, in group order."""
        return tuple(g.variable for g in self.groups)

    def group(self, name: str) -> _Group | None:
        """The fitted group of a variable.

        Args:
            name: The variable's name (Action, Height, Color, ...).

        Returns:
            The group, or None when no group makes that variable.
        """
        return next((g for g in self.groups if g.variable.name == name), None)

    @classmethod
    def fit(cls, frame, seed: int = 0, k_min: int = 2, k_max: int | None = None,
            n_init: int = 4, covariance: str = "full", source: str = "<frame>",
            allow_missing: bool = False) -> "Discretizer":
        """Learn the discretization from the rows with status "ok" of a raw trial table.

        Groups with no columns in the table are skipped; a group with only some of its
        columns is an error.

        Args:
            frame: The raw trial table as a pandas DataFrame (as `read_raw_table` reads
                it); every row if it has no `status` column.
            seed: The random seed of the k-means runs.
            k_min: The fewest clusters of a clustered group.
            k_max: The most clusters of every clustered group. None bounds each group by
                the catalogue: the number of values Table 5.2 gives it (Size 3,
                velocities 3, Contact 3, Shape 2; at least `k_min`), DEFAULT_K_MAX where it
                names none (Color). Without the bound, X-means splits the simulation's
                crisp sizes and speeds far finer than the chapter's categories.
            n_init: The k-means++ restarts of each clustering.
            covariance: The model the BIC scores clusters with: "full" (one pooled full
                covariance, the default) or "spherical". Full, because the object
                features' noise is neither isotropic nor independent: the spherical test
                splits every cluster whose spread is not isotropic (z-scored shape
                descriptors, normalised hue histograms); for 1-D groups both are the same.
            source: The table's name in messages.
            allow_missing: A group's cells all empty in a row are unobserved (watched
                rows: no action, no contact); each group is fitted on the rows that
                observe it. Otherwise an empty cell is an error.

        Returns:
            The fitted Discretizer.

        Raises:
            BaltazarError: No row has status "ok"; the table has no catalogue columns, or
                only some of a group's; a cell is empty or not a finite number; a group
                forms a single cluster or has too few rows for `k_min` clusters; an unknown
                `covariance`.
        """
        positions = ok_positions(frame, source)
        groups = []
        for entry in CATALOGUE:
            present = [c for c in entry.raw_columns if c in frame.columns]
            if not present:
                continue
            missing = [c for c in entry.raw_columns if c not in frame.columns]
            if missing:
                raise BaltazarError(f"{source}: {entry.name} needs columns {missing} (the table "
                                    f"has {present} of {_span(entry.raw_columns)})")
            rows = positions
            if allow_missing:
                rows = observed_positions(frame, entry.raw_columns, positions, source)
                if not len(rows):
                    raise BaltazarError(f"{source}: {entry.name} (columns "
                                        f"{_span(entry.raw_columns)}) is empty in every ok "
                                        "row: nothing to learn its states from")
            if entry.role is Role.ACTION:
                groups.append(_Categories.fit(entry, frame, rows, source))
            elif entry.role is Role.PARAMETER:
                groups.append(_Grid.fit(entry, frame, rows, source))
            else:
                bound = k_max if k_max is not None else (
                    max(k_min, len(entry.state_names)) if entry.state_names else DEFAULT_K_MAX)
                groups.append(_Clusters.fit(entry, frame, rows, source, seed, k_min,
                                            bound, n_init, covariance))
        if not groups:
            raise BaltazarError(f"{source}: no columns of the variable catalogue; expected some "
                                f"of {[c for e in CATALOGUE for c in e.raw_columns][:8]}...; "
                                f"the table has {list(frame.columns)}")
        return cls(tuple(groups), seed)

    def transform(self, frame, source: str = "<frame>",
                  allow_missing: bool = False) -> Dataset:
        """The ok rows of a raw table as states, each row by its nearest fitted centre
        (in the metric of the group's pooled covariance: `_Clusters`).

        Args:
            frame: A raw trial table as a pandas DataFrame, with the columns of every
                fitted group (new trials, or the table the discretizer was fitted on).
            source: The table's name in messages and in the Dataset.
            allow_missing: A group's cells all empty in a row make that cell unobserved
                (code -1: `baltazar learn` learns by EM); otherwise an error.

        Returns:
            A Dataset of the ok rows, one variable per group.

        Raises:
            BaltazarError: The discretizer is not fitted; a group's column is missing; no
                row has status "ok"; a cell is empty, not a finite number, or an unknown
                action.
        """
        if not self.groups:
            raise BaltazarError("the discretizer is not fitted")
        for g in self.groups:
            missing = [c for c in g.columns if c not in frame.columns]
            if missing:
                raise BaltazarError(f"{source}: missing column {missing[0]!r} needed by the "
                                    f"fitted variable {g.variable.name}")
        positions = ok_positions(frame, source)
        codes = np.full((len(positions), len(self.groups)), -1, dtype=np.int64)
        for j, g in enumerate(self.groups):
            rows = (observed_positions(frame, g.columns, positions, source) if allow_missing
                    else positions)
            codes[np.isin(positions, rows), j] = g.encode(frame, rows, source)
        return Dataset(self.variables, codes, source)

    def summary(self, data: Dataset) -> dict:
        """Per variable: method, states and their counts in `data`, k and BIC per k visited.

        Args:
            data: A Dataset this discretizer made (`transform`).

        Returns:
            A dict variable name -> a dict of its description and its state counts.
        """
        out = {}
        for g in self.groups:
            column = data.codes[:, data.index(g.variable.name)]
            counts = np.bincount(column[column >= 0], minlength=g.variable.cardinality)
            out[g.variable.name] = {**g.describe(), "states": list(g.variable.states),
                                    "counts": dict(zip(g.variable.states, counts.tolist())),
                                    "unobserved": int((column < 0).sum())}
        return out

    def to_json(self) -> dict:
        """The discretizer as plain JSON (what `from_json` reads and `save` writes)."""
        return {"format": FORMAT, "version": VERSION, "seed": self.seed,
                "groups": [g.to_json() for g in self.groups]}

    @classmethod
    def from_json(cls, d, source: str = "<json>") -> "Discretizer":
        """The discretizer `to_json` wrote, every field checked (see "file checks").

        Args:
            d: The JSON object (a dict) that `to_json` made.
            source: Its name in messages (a file name).

        Returns:
            The Discretizer.

        Raises:
            BaltazarError: Another format or version, or a field edited into nonsense: one
                message naming `source`, the group, the field and its value.
        """
        check_format(d, source, FORMAT, VERSION, "discretizer")
        try:
            _fields(d, ("format", "version", "seed", "groups"))
            seed = check_integer(d["seed"], "seed", 0, 2 ** 32 - 1)
            if not isinstance(d["groups"], list) or not d["groups"]:
                raise BaltazarError(f"groups must be a non-empty list, not {shown(d['groups'])}")
        except BaltazarError as e:
            raise BaltazarError(f"{source}: {e}") from None
        groups, seen = [], {}
        for i, g in enumerate(d["groups"], 1):
            try:
                group = _group_from_json(g)
                name = group.variable.name
                if name in seen:
                    raise BaltazarError(f"the variable name {name!r} is already group "
                                        f"{seen[name]}'s")
            except BaltazarError as e:
                raise BaltazarError(f"{source}: {_group_label(i, g)}: {e}") from None
            seen[name] = i
            groups.append(group)
        return cls(tuple(groups), seed)

    def save(self, path: str | Path) -> None:
        """Writes the discretizer as JSON (`to_json`).

        Args:
            path: The JSON file to write.
        """
        write_json(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> "Discretizer":
        """The discretizer that `save` wrote.

        Args:
            path: The JSON file.

        Returns:
            The Discretizer.

        Raises:
            BaltazarError: The file is missing or not JSON, or a field is wrong
                (`from_json`).
        """
        return cls.from_json(read_json(path, "discretizer"), str(path))


def as_discretizer(discretizer) -> Discretizer | None:
    """A Discretizer from a Discretizer, its JSON dict or file, or None."""
    if discretizer is None or isinstance(discretizer, Discretizer):
        return discretizer
    if isinstance(discretizer, Mapping):
        return Discretizer.from_json(discretizer, "the model's discretizer")
    if isinstance(discretizer, (str, Path)):
        return Discretizer.load(discretizer)
    raise BaltazarError(f"a discretizer is a Discretizer, its JSON dict or its file, not "
                        f"{type(discretizer).__name__}")


def discretize_file(raw_path: str | Path, out_path: str | Path, model_path: str | Path,
                    seed: int = 0, k_min: int = 2, k_max: int | None = None,
                    covariance: str = "full", allow_missing: bool = False) -> dict:
    """The whole `baltazar discretize` job: fit on a raw trial table, write the discrete
    table and the discretizer, and return the summary the CLI prints.

    Args:
        raw_path: The raw trial table (CSV or Parquet, from `baltazar explore`), read and
            range-checked by `read_raw_table`.
        out_path: The discrete table to write (CSV; TSV for a `.tsv` or `.txt` suffix).
        model_path: The discretizer file to write (JSON).
        seed: The random seed of the k-means runs.
        k_min: The fewest clusters of a clustered group (`Discretizer.fit`).
        k_max: The most clusters of every clustered group; None bounds each group by the
            catalogue (`Discretizer.fit`).
        covariance: The BIC's model: "full" or "spherical" (`Discretizer.fit`).
        allow_missing: Empty groups of a row are unobserved (`Discretizer.fit`), e.g. the
            action and contact of `baltazar watch`'s rows.

    Returns:
        The summary, a dict: the three paths, the seed, the number of rows and of ok rows,
        and per variable its method, states and state counts (`Discretizer.summary`).

    Raises:
        BaltazarError: The table cannot be read, holds an impossible value, or cannot be
            discretized (`Discretizer.fit`).
    """
    frame = read_raw_table(raw_path)
    source = str(raw_path)
    discretizer = Discretizer.fit(frame, seed, k_min, k_max, covariance=covariance,
                                  source=source, allow_missing=allow_missing)
    data = discretizer.transform(frame, source, allow_missing)
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    data.save(out_path)
    discretizer.save(model_path)
    return {"raw": source, "out": str(out_path), "model": str(model_path), "seed": seed,
            "rows": int(frame.shape[0]), "ok_rows": data.n_rows,
            "variables": discretizer.summary(data)}
