"""A whole trial in closed loop, in process: a controller (a policy or a baseline) drives the simulated
arm 2 (lerobot_dvrk.evaluation.closed_loop_sim) from the first sample to the last.

    from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
    from lerobot_dvrk.evaluation.closed_loop_controllers import PolicyController, baseline_controller

    policy = PolicyController.from_pretrained("outputs/train/run/checkpoints/last/pretrained_model")
    result = run_closed_loop(policy, "path/to/conversion", trial=27)
    print(result.metrics["distance_mean_mm"], run_closed_loop(baseline_controller("hold"), ...).metrics)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_dvrk.evaluation.closed_loop_controllers import Controller
from lerobot_dvrk.evaluation.closed_loop_metrics import trial_metrics
from lerobot_dvrk.evaluation.closed_loop_sim import ClosedLoopTrial
from lerobot_dvrk.evaluation.replay_data import ReplayDataset, ReplayEpisode
from lerobot_robot_dvrk.safety import DvrkSafetyConfig


@dataclass
class ClosedLoopResult:
    """One trial driven in closed loop: what the arm did, what was commanded, and the figures."""

    trial: int
    recorded_states: np.ndarray
    """(T, 7) arm 2's recorded measured pose."""
    recorded_commands: np.ndarray
    """(T, 7) the recorded commands for t+1."""
    states: np.ndarray
    """(T, 7) arm 2's measured pose in the closed loop, as observed at each sample."""
    commands: np.ndarray
    """(T, 7) the controller's commands, before the guard."""
    sent: np.ndarray
    """(T, 7) what the guard let through (NaN where it refused)."""
    shortened: np.ndarray
    refused: np.ndarray
    metrics: dict = field(default_factory=dict)
    controller_s: float = 0.0
    """Seconds spent in the controller (for a policy: its processors and select_action)."""


def _episode(data: ReplayDataset | str | Path, trial: int) -> ReplayEpisode:
    return (data if isinstance(data, ReplayDataset) else ReplayDataset(data)).load(trial)


def run_closed_loop(
    controller: Controller,
    data: ReplayDataset | str | Path,
    trial: int,
    safety: DvrkSafetyConfig | None = None,
) -> ClosedLoopResult:
    """Drive trial `trial` of the converted dataset `data` (a root or an open ReplayDataset) with
    `controller`, every command through the robot's guard (`safety`, default limits), from the first
    sample to the last; returns the trajectory and its metrics (closed_loop_metrics)."""
    episode = _episode(data, trial)
    loop = ClosedLoopTrial(episode, safety)
    frames = {key: episode.iter_frames(key) for key in controller.image_keys}
    n = len(loop)
    states, commands, sent = np.empty((n, 7)), np.empty((n, 7)), np.full((n, 7), np.nan)
    shortened, refused = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    controller.reset(episode)
    spent = 0.0
    for t in range(n):
        observation: dict = loop.observation()
        observation.update({key: next(it) for key, it in frames.items()})
        states[t] = loop.measured
        started = time.perf_counter()
        commands[t] = controller.act(observation)
        spent += time.perf_counter() - started
        outcome = loop.step(commands[t])
        shortened[t] = outcome.shortened
        refused[t] = outcome.refused is not None
        if outcome.sent is not None:
            sent[t] = outcome.sent
    return scored(episode, states, commands, sent, shortened, refused, controller_s=spent)


def scored(
    episode: ReplayEpisode,
    states: np.ndarray,
    commands: np.ndarray,
    sent: np.ndarray,
    shortened: np.ndarray,
    refused: np.ndarray,
    controller_s: float = 0.0,
    **extra,
) -> ClosedLoopResult:
    """A closed loop's trajectory on `episode` with its metrics (and `extra` figures beside them)."""
    metrics = trial_metrics(states, commands, episode.states, episode.commands, shortened, refused)
    return ClosedLoopResult(
        trial=episode.trial,
        recorded_states=episode.states,
        recorded_commands=episode.commands,
        states=states,
        commands=commands,
        sent=sent,
        shortened=shortened,
        refused=refused,
        metrics={"trial": episode.trial, **metrics, **extra},
        controller_s=controller_s,
    )
