"""LeRobot's feature statistics, computed as LeRobot computes them, without importing it.

Per episode, every numeric feature gets min, max, mean, std, count and the quantiles q01..q99 (LeRobot's
`compute_episode_stats`: its quantiles interpolate within a histogram of QUANTILE_BINS bins spanning the
episode's range); camera features get the same per channel over the frames LeRobot samples
(`sample_indices`), downsampled as LeRobot downsamples them, in [0, 1]. The dataset's stats combine the
episodes' (`aggregate`: LeRobot's `aggregate_stats`). `tests/conversion/test_stats.py` checks each
against the installed LeRobot.
"""

from __future__ import annotations

import numpy as np

from lerobot_dvrk.core.lerobot_compat.formats import QUANTILE_BINS, QUANTILES, QUANTILES_AGGREGATE_BY_EXTREMES

QUANTILE_KEYS = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)

Stats = dict[str, np.ndarray]


def sample_indices(num_frames: int) -> list[int]:
    """The frames of an episode whose images LeRobot's stats sample: about num_frames ** 0.75 of them,
    at least 100 (or all, if fewer), evenly spread."""
    samples = max(min(100, num_frames), min(int(num_frames**0.75), 10_000))
    return np.round(np.linspace(0, num_frames - 1, samples)).astype(int).tolist()


def downsample(chw: np.ndarray) -> np.ndarray:
    """LeRobot's downsampling of a (C, H, W) image before stats: every k-th pixel once a side reaches
    300 pixels, k bringing the longer side to about 150."""
    _, height, width = chw.shape
    if max(height, width) < 300:
        return chw
    step = int(width / 150) if width > height else int(height / 150)
    return chw[:, ::step, ::step]


def vector_stats(values: np.ndarray) -> Stats:
    """An episode's stats of one numeric feature, (N, dim) or (N,): each of shape (dim,), count (1,)."""
    data = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    n = len(data)
    low, high, mean = data.min(axis=0), data.max(axis=0), data.mean(axis=0)
    if n < 2:  # LeRobot: no histogram, every quantile is the mean
        stats = {"min": low, "max": high, "mean": mean, "std": data.std(axis=0), "count": np.array([n])}
        return {**stats, **{key: mean.copy() for key in QUANTILE_KEYS}}
    std = np.sqrt(np.maximum(0.0, (data**2).mean(axis=0) - mean**2))
    stats = {"min": low, "max": high, "mean": mean, "std": std, "count": np.array([n])}
    columns = [_column_quantiles(data[:, i], low[i], high[i]) for i in range(data.shape[1])]
    for j, key in enumerate(QUANTILE_KEYS):
        stats[key] = np.array([column[j] for column in columns])
    return stats


def _column_quantiles(column: np.ndarray, low: float, high: float) -> list[float]:
    edges = np.linspace(low - 1e-10, high + 1e-10, QUANTILE_BINS + 1)
    cumulative = np.cumsum(np.histogram(column, bins=edges)[0])
    return [histogram_quantile(cumulative, edges, q * len(column)) for q in QUANTILES]


def histogram_quantile(cumulative: np.ndarray, edges: np.ndarray, target: float) -> float:
    """The value below which `target` of the histogrammed values lie, linear within its bin."""
    i = int(np.searchsorted(cumulative, target))
    if i == 0:
        return float(edges[0])
    if i >= len(cumulative):
        return float(edges[-1])
    below = cumulative[i - 1]
    inside = cumulative[i] - below
    if inside == 0:
        return float(edges[i])
    return float(edges[i] + (target - below) / inside * (edges[i + 1] - edges[i]))


def aggregate(episodes: list[dict[str, Stats]]) -> dict[str, Stats]:
    """The dataset's stats from its episodes' (LeRobot's `aggregate_stats`): every feature any episode
    has, mean and variance pooled by frame count, quantiles combined as the installed release does."""
    keys = list(dict.fromkeys(key for stats in episodes for key in stats))
    return {key: _aggregate_feature([stats[key] for stats in episodes if key in stats]) for key in keys}


def _aggregate_feature(parts: list[Stats]) -> Stats:
    means = np.stack([p["mean"] for p in parts])
    variances = np.stack([p["std"] ** 2 for p in parts])
    counts = np.stack([p["count"] for p in parts])
    total = counts.sum(axis=0)
    while counts.ndim < means.ndim:
        counts = np.expand_dims(counts, axis=-1)
    mean = (means * counts).sum(axis=0) / total
    variance = ((variances + (means - mean) ** 2) * counts).sum(axis=0) / total
    out = {
        "min": np.min(np.stack([p["min"] for p in parts]), axis=0),
        "max": np.max(np.stack([p["max"] for p in parts]), axis=0),
        "mean": mean,
        "std": np.sqrt(variance),
        "count": total,
    }
    for key in (k for k in parts[0] if k in QUANTILE_KEYS and all(k in p for p in parts)):
        values = np.stack([p[key] for p in parts])
        if QUANTILES_AGGREGATE_BY_EXTREMES:
            out[key] = values.min(axis=0) if int(key[1:]) <= 50 else values.max(axis=0)
        else:
            out[key] = (values * counts).sum(axis=0) / total
    return out


def to_json(stats: dict[str, Stats]) -> dict:
    """Stats as LeRobot writes them to JSON (nested lists)."""
    return {
        key: {name: np.asarray(v).tolist() for name, v in feature.items()} for key, feature in stats.items()
    }
