"""The time rules of a bag episode: a fixed-rate grid of frame times, and which sample each stream holds.

- The grid: frame k is at `t_k = phase + floor(k * 1e9 / fps)` ns. Its phase is anchored on the
  reference camera: the offset after the camera's first frame at which the most of its frames are each
  on screen for exactly one grid frame (smallest such offset: the least delay), so that a camera
  running at the grid's rate has every frame used once whatever the jitter of its stamps (below one
  frame period). Without cameras the grid starts when every stream has its first sample.
- Every stream holds, at a time t, its last sample stamped at or before t: never a later one. An
  observation is read at its frame's time t_k; a command for t+1 (`action`, `command.*`) at t_{k+1}.
- The episode holds the frames at which every stream it reads is being recorded: from the stream's
  first sample on, and up to its last (after it, a later sample might have been missed: the recording
  had stopped). Frames outside are left out.
- A held sample older than `max_age` is stale: inside the episode that is a gap in the recording, an
  error, not a dropped frame, because dropping it would break the fixed rate that the dataset's
  timestamps (k / fps) promise, and holding it would show old data as current.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_dvrk_conversion.bags.errors import BagError

NS = 1_000_000_000
MAX_ANCHOR_CANDIDATES = 512
"""Grid phases tried when anchoring (every distinct one for shorter recordings)."""


@dataclass(frozen=True)
class Read:
    """One stream read at each frame: at its time (ahead 0) or at the next frame's (ahead 1)."""

    stream: str
    ahead: int = 0


@dataclass(frozen=True)
class Timeline:
    """The frames of one episode and, per read, the index of the sample it holds at each frame."""

    times_ns: np.ndarray
    """(N,) int64 frame times, on the bag's clock."""
    held: dict[Read, np.ndarray]
    """Read -> (N,) int64 index into its stream's samples."""
    phase_offset_ns: int
    """The grid's phase after the reference camera's first frame (0 without a reference camera)."""
    reference: str | None
    reference_counts: dict[str, int]
    """Reference frames within the episode used once, held for several frames, or never shown."""
    frames_before: int
    """Grid frames left out at the start (a stream had not started yet)."""

    @property
    def num_frames(self) -> int:
        return len(self.times_ns)


def grid_times(phase_ns: int, first: int, count: int, fps: int) -> np.ndarray:
    k = np.arange(first, first + count, dtype=np.int64)
    return phase_ns + (k * NS) // fps


def anchor_offset(stamps_ns: np.ndarray, fps: int) -> int:
    """The grid phase after the first stamp (ns, in [0, one period]) that shows the most frames of a
    camera exactly once each; the smallest such phase."""
    rel = stamps_ns.astype(np.int64) - int(stamps_ns[0])
    if len(rel) < 2:
        return 0
    whole = (rel * fps) // NS
    candidates = np.unique(rel - (whole * NS) // fps)
    if len(candidates) > MAX_ANCHOR_CANDIDATES:
        candidates = candidates[np.linspace(0, len(candidates) - 1, MAX_ANCHOR_CANDIDATES).astype(int)]
    best, best_once = 0, -1
    for offset in candidates:
        slots = -((-(rel - int(offset)) * fps) // NS)  # first grid frame at or after each stamp
        once = int((np.diff(slots) == 1).sum())
        if once > best_once:
            best, best_once = int(offset), once
    return best


def build_timeline(
    bag: Path,
    stamps: dict[str, np.ndarray],
    topics: dict[str, str],
    reads: list[Read],
    reference: str | None,
    fps: int,
    max_age_ns: int,
) -> Timeline:
    """The episode's frames and held samples. `stamps`: stream -> its sample stamps (sorted);
    `topics`: stream -> topic (for errors); `reference`: the stream of the reference camera."""
    origin = min(int(s[0]) for s in stamps.values())
    if reference is not None:
        offset = anchor_offset(stamps[reference], fps)
        phase = int(stamps[reference][0]) + offset
    else:
        offset = 0
        phase = max(int(stamps[r.stream][0]) for r in reads if r.ahead == 0)
    # The frames at which every read falls within its stream's recording.
    first = max(0, max(_first_at_or_after(phase, int(stamps[r.stream][0]), fps) - r.ahead for r in reads))
    last = min(_last_at_or_before(phase, int(stamps[r.stream][-1]), fps) - r.ahead for r in reads)
    if last < first:
        raise BagError(bag, None, _no_overlap(stamps, topics, origin))
    count = last - first + 1
    fresh = np.ones(count, dtype=bool)
    held: dict[Read, np.ndarray] = {}
    ages: dict[Read, np.ndarray] = {}
    for read in reads:
        times = grid_times(phase, first + read.ahead, count, fps)
        series = stamps[read.stream]
        index = np.searchsorted(series, times, side="right") - 1
        held[read] = index
        ages[read] = times - series[index]  # every index >= 0 from `first` on
        fresh &= ages[read] <= max_age_ns
    if not fresh.all():
        k = int(np.argmin(fresh))
        _raise_gap(bag, first + k, phase, fps, origin, {r: a[k] for r, a in ages.items()}, topics, max_age_ns)
    return Timeline(
        times_ns=grid_times(phase, first, count, fps),
        held=held,
        phase_offset_ns=offset,
        reference=reference,
        reference_counts=_usage(held[Read(reference)]) if reference else {},
        frames_before=first,
    )


def _usage(index: np.ndarray) -> dict[str, int]:
    counts = np.bincount(index - index[0])
    return {
        "used_once": int((counts == 1).sum()),
        "held_for_several_frames": int((counts > 1).sum()),
        "never_shown": int((counts == 0).sum()),
    }


def _first_at_or_after(phase: int, t: int, fps: int) -> int:
    """The first grid frame k with t_k >= t."""
    return -((-(t - phase) * fps) // NS)


def _last_at_or_before(phase: int, t: int, fps: int) -> int:
    """The last grid frame k with t_k <= t (t_k = phase + floor(k * NS / fps))."""
    return ((t - phase + 1) * fps - 1) // NS


def _raise_gap(bag, k, phase, fps, origin, ages, topics, max_age_ns) -> None:
    for read, age in ages.items():
        if age > max_age_ns:
            at = (int(grid_times(phase, k + read.ahead, 1, fps)[0]) - origin) / NS
            raise BagError(
                bag,
                topics[read.stream],
                f"gap in the recording: at {at:.3f} s into the bag its last sample is {age / NS:.3f} s old "
                f"(more than --max-age {max_age_ns / NS:g} s)",
            )


def _no_overlap(stamps: dict[str, np.ndarray], topics: dict[str, str], origin: int) -> str:
    starts = {s: (int(v[0]) - origin) / NS for s, v in stamps.items()}
    ends = {s: (int(v[-1]) - origin) / NS for s, v in stamps.items()}
    late = max(starts, key=starts.get)
    early = min(ends, key=ends.get)
    return (
        f"the mapped topics are never all recorded at once: {topics[late]} starts at {starts[late]:.3f} s, "
        f"{topics[early]} ends at {ends[early]:.3f} s"
    )
