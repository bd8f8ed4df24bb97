"""LeRobot's per-episode camera stats, computed from pixel-value counts.

LeRobot computes a camera's episode stats over its sampled frames (`stats.sample_indices`, each
`stats.downsample`d): per channel min, max, mean, std and the histogram quantiles, in [0, 1]. Frames are
uint8, so a channel is fully described by how often each of its 256 values occurs; every statistic is
derived from those counts (LeRobot's histogram over every sampled pixel gives the same numbers up to
float rounding, tests/conversion/test_stats.py).
"""

from __future__ import annotations

import numpy as np

from lerobot_dvrk.core.lerobot_compat.formats import QUANTILE_BINS, QUANTILES
from lerobot_dvrk_conversion.stats import QUANTILE_KEYS, Stats, histogram_quantile

_LEVELS = np.arange(256)


class ImageStats:
    """Accumulates sampled (3, H, W) uint8 frames of one camera's episode."""

    def __init__(self) -> None:
        self._counts = np.zeros((3, 256), dtype=np.int64)

    def add(self, chw: np.ndarray) -> None:
        if chw.dtype != np.uint8 or chw.ndim != 3 or chw.shape[0] != 3:
            raise ValueError(f"expected a (3, H, W) uint8 frame, got {chw.dtype} {chw.shape}")
        offsets = (np.arange(3) * 256)[:, None, None]
        self._counts += np.bincount((chw + offsets).ravel(), minlength=768).reshape(3, 256)

    def result(self, num_frames: int) -> Stats:
        """The episode's stats as LeRobot stores them: each (3, 1, 1) in [0, 1], count = the episode's
        `num_frames` (its frame count, not the number sampled)."""
        pixels = int(self._counts[0].sum())
        if pixels < 2:
            raise ValueError("image stats need at least two pixels")
        channels = [self._channel(counts, pixels) for counts in self._counts]
        stats = {key: np.array([c[key] for c in channels]).reshape(3, 1, 1) / 255.0 for key in channels[0]}
        order = ("min", "max", "mean", "std")
        return {
            **{k: stats[k] for k in order},
            "count": np.array([num_frames]),
            **{k: stats[k] for k in QUANTILE_KEYS},
        }

    @staticmethod
    def _channel(counts: np.ndarray, pixels: int) -> dict[str, float]:
        present = np.flatnonzero(counts)
        low, high = float(present[0]), float(present[-1])
        # Integer sums are exact: one division gives the float64 mean of every pixel.
        mean = int(counts @ _LEVELS) / pixels
        mean_of_squares = int(counts @ (_LEVELS * _LEVELS)) / pixels
        edges = np.linspace(low - 1e-10, high + 1e-10, QUANTILE_BINS + 1)
        cumulative = np.cumsum(np.histogram(_LEVELS, bins=edges, weights=counts.astype(np.float64))[0])
        channel = {
            "min": low,
            "max": high,
            "mean": mean,
            "std": float(np.sqrt(max(0.0, mean_of_squares - mean**2))),
        }
        for key, q in zip(QUANTILE_KEYS, QUANTILES, strict=True):
            channel[key] = histogram_quantile(cumulative, edges, q * pixels)
        return channel
