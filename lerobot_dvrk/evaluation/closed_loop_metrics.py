"""How far a closed loop took arm 2 from its recorded trial, per trial and over trials (numpy only).

Per trial, from the arm's measured positions at every sample against the recorded ones and the
commands against the recorded commands:

- `AvgPE_mm`, `MaxPE_mm` (and the orientation figures): each command against the trial's recorded
  command for the same sample, as the one-step protocol scores them;
- `distance_mean_mm`, `distance_max_mm`, `distance_end_mm`: the arm's distance from the recorded path
  (|p_t - p_rec_t|) over the trial and at its last sample;
- `progress`: how much of the recorded motion the arm covered: its displacement from its first position
  along the trial's direction (first to last recorded position) at the end, as a share of the recorded
  displacement (1: all of it; 0: none; negative: the other way);
- `start_s` and `recorded_start_s`: when the arm, and the recorded arm, had first covered
  START_SHARE of the recorded displacement along that direction (None: never);
- `first_over_1mm_s`: when the distance from the recorded path first exceeded 1 mm (None: never);
- `shortened`, `refused`: commands the robot's guard shortened to its per-step limit, and refused.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lerobot_dvrk.core.geometry import MM_PER_M
from lerobot_dvrk.core.schema import FPS
from lerobot_dvrk.evaluation.metrics import step_errors, summarize

START_SHARE = 0.1
"""The share of the recorded displacement that counts as "started moving": every public trial holds
still for a quarter of it or more, then moves several millimetres (docs/evaluation.md)."""
DRIFT_LIMIT_MM = 1.0
COMMAND_METRICS = ("n_steps", "AvgPE_mm", "MaxPE_mm", "AvgOE_deg", "MaxOE_deg")


def _along(positions: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    return (positions - origin) @ direction


def _first_time(mask: np.ndarray) -> float | None:
    hits = np.flatnonzero(mask)
    return float(hits[0] / FPS) if len(hits) else None


def trial_metrics(
    states: np.ndarray,
    commands: np.ndarray,
    recorded_states: np.ndarray,
    recorded_commands: np.ndarray,
    shortened: np.ndarray,
    refused: np.ndarray,
) -> dict[str, float | int | None]:
    """The closed-loop figures of one trial (module docstring); poses (T, 7) in metres."""
    errors = summarize(step_errors(commands, recorded_commands))
    position = np.asarray(states, dtype=np.float64)[:, :3]
    recorded = np.asarray(recorded_states, dtype=np.float64)[:, :3]
    distance = np.linalg.norm(position - recorded, axis=1) * MM_PER_M
    motion = recorded[-1] - recorded[0]
    extent = float(np.linalg.norm(motion))
    if extent > 0:
        direction = motion / extent
        covered = _along(position, position[0], direction)
        covered_recorded = _along(recorded, recorded[0], direction)
        progress = float(covered[-1] / extent)
        start = _first_time(covered >= START_SHARE * extent)
        recorded_start = _first_time(covered_recorded >= START_SHARE * extent)
    else:
        progress, start, recorded_start = None, None, None
    return {
        **{k: errors[k] for k in COMMAND_METRICS},
        "distance_mean_mm": float(distance.mean()),
        "distance_max_mm": float(distance.max()),
        "distance_end_mm": float(distance[-1]),
        "recorded_motion_mm": extent * MM_PER_M,
        "progress": progress,
        "start_s": start,
        "recorded_start_s": recorded_start,
        "first_over_1mm_s": _first_time(distance > DRIFT_LIMIT_MM),
        "shortened": int(np.sum(shortened)),
        "refused": int(np.sum(refused)),
    }


def distance_mm(states: np.ndarray, recorded_states: np.ndarray) -> np.ndarray:
    """(T,) the arm's distance from the recorded path at every sample (mm)."""
    return np.linalg.norm(np.asarray(states)[:, :3] - np.asarray(recorded_states)[:, :3], axis=1) * MM_PER_M


def _mean(values: Sequence[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


def overall_metrics(per_trial: Sequence[dict]) -> dict[str, float | int | None]:
    """Over trials: command errors pooled over every step (MaxPE the worst step), the distances and the
    progress averaged over trials (the max the worst), the guard's counts summed."""
    if not per_trial:
        raise ValueError("no trials to summarise")
    steps = np.array([m["n_steps"] for m in per_trial], dtype=np.float64)

    def pooled(key: str) -> float:
        return float(np.dot([m[key] for m in per_trial], steps) / steps.sum())

    return {
        "n_trials": len(per_trial),
        "n_steps": int(steps.sum()),
        "AvgPE_mm": pooled("AvgPE_mm"),
        "MaxPE_mm": max(m["MaxPE_mm"] for m in per_trial),
        "AvgOE_deg": pooled("AvgOE_deg"),
        "MaxOE_deg": max(m["MaxOE_deg"] for m in per_trial),
        "distance_mean_mm": _mean([m["distance_mean_mm"] for m in per_trial]),
        "distance_max_mm": max(m["distance_max_mm"] for m in per_trial),
        "distance_end_mm": _mean([m["distance_end_mm"] for m in per_trial]),
        "progress": _mean([m["progress"] for m in per_trial]),
        "start_delay_s": _mean(
            [
                m["start_s"] - m["recorded_start_s"]
                if m["start_s"] is not None and m["recorded_start_s"] is not None
                else None
                for m in per_trial
            ]
        ),
        "never_started": sum(m["start_s"] is None for m in per_trial),
        "first_over_1mm_s": _mean([m["first_over_1mm_s"] for m in per_trial]),
        "shortened": sum(m["shortened"] for m in per_trial),
        "refused": sum(m["refused"] for m in per_trial),
    }
