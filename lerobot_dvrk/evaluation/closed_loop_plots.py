"""Closed-loop plots read at a glance: per trial, arm 2's x / y / z over time (recorded, each policy,
hold) and its distance from the recorded path over time; one overview of the distance on every trial."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerobot_dvrk.core.geometry import MM_PER_M  # noqa: E402
from lerobot_dvrk.core.schema import FPS  # noqa: E402
from lerobot_dvrk.evaluation.closed_loop_controllers import RECORDED  # noqa: E402
from lerobot_dvrk.evaluation.closed_loop_metrics import DRIFT_LIMIT_MM, distance_mm  # noqa: E402
from lerobot_dvrk.evaluation.closed_loop_runner import ClosedLoopResult  # noqa: E402

HOLD = "hold"
BASELINE_STYLE = {
    HOLD: {"color": "tab:gray", "lw": 1.0, "ls": "--"},
    "constant_velocity": {"color": "tab:orange", "lw": 1.0, "ls": ":"},
    "repeat_last_step": {"color": "tab:green", "lw": 1.0, "ls": "-."},
}
POLICY_COLORS = ("tab:blue", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


def _style(name: str, policies: Sequence[str]) -> dict:
    if name in policies:
        return {"color": POLICY_COLORS[policies.index(name) % len(POLICY_COLORS)], "lw": 1.4}
    return BASELINE_STYLE.get(name, {"lw": 1.0})


def _drawn(results: Mapping[str, Sequence[ClosedLoopResult]]) -> list[str]:
    """Every predictor but the recorded commands, whose path is the recorded one."""
    return [name for name in results if name != RECORDED]


def plot_trial(
    index: int, results: Mapping[str, Sequence[ClosedLoopResult]], policies: Sequence[str], path: Path
) -> Path:
    """x, y, z (mm) over time for the recording, each policy and hold; then every predictor's distance."""
    first = next(iter(results.values()))[index]
    t = np.arange(len(first.recorded_states)) / FPS
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for axis, ax in enumerate(axes[:3]):
        ax.plot(t, first.recorded_states[:, axis] * MM_PER_M, color="black", lw=1.8, label="recorded")
        for name in [*policies, HOLD]:
            if name in results:
                run = results[name][index]
                ax.plot(t, run.states[:, axis] * MM_PER_M, label=name, **_style(name, policies))
        ax.set_ylabel(f"{'xyz'[axis]} (mm)")
    axes[0].legend(loc="best", fontsize=8)
    ax = axes[3]
    for name in _drawn(results):
        run = results[name][index]
        ax.plot(t, distance_mm(run.states, run.recorded_states), label=name, **_style(name, policies))
    ax.axhline(DRIFT_LIMIT_MM, color="black", lw=0.6, ls=":")
    ax.set_ylabel("distance from the\nrecorded path (mm)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(f"Trial {first.trial}: arm 2 in closed loop")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_overview(
    results: Mapping[str, Sequence[ClosedLoopResult]], policies: Sequence[str], path: Path
) -> Path:
    """The distance from the recorded path over time, one panel per trial, every predictor."""
    runs = next(iter(results.values()))
    columns = min(3, len(runs))
    rows = int(np.ceil(len(runs) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(4.5 * columns, 3.2 * rows), squeeze=False)
    for index, ax in enumerate(axes.flat):
        if index >= len(runs):
            ax.axis("off")
            continue
        for name in _drawn(results):
            run = results[name][index]
            t = np.arange(len(run.states)) / FPS
            ax.plot(t, distance_mm(run.states, run.recorded_states), label=name, **_style(name, policies))
        ax.set_title(f"trial {runs[index].trial}", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("distance (mm)")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Distance from the recorded path in closed loop")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_plots(
    results: Mapping[str, Sequence[ClosedLoopResult]], policies: Sequence[str], out: Path
) -> list[Path]:
    folder = out / "plots"
    folder.mkdir(parents=True, exist_ok=True)
    runs = next(iter(results.values()))
    paths = [
        plot_trial(i, results, policies, folder / f"trial_{run.trial:02d}_closed_loop.png")
        for i, run in enumerate(runs)
    ]
    return [*paths, plot_overview(results, policies, folder / "closed_loop_overview.png")]
