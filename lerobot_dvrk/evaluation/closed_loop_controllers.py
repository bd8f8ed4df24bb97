"""What drives arm 2 in closed loop: a LeRobot policy, or a predictor that needs no learning.

A controller is reset at the start of a trial and then asked, at every sample t, for arm 2's command for
t+1 from the observation of t (the dataset's `observation.*` vectors, as the `dvrk` robot hands them
over, and the camera frames of `image_keys`, uint8 HWC). The baselines are the one-step ones
(lerobot_dvrk.evaluation.baselines), applied to the closed loop's own observations so far:

- `hold`: command the measured pose (the arm then moves only by the trial's recorded disturbance);
- `constant_velocity`, `repeat_last_step`: as offline, from the states and setpoints the loop produced;
- `recorded`: the trial's own recorded commands, whatever the arm does (open loop): the floor, which
  gives the recorded path back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from lerobot_dvrk.core.lerobot_compat.runtime import load_pretrained_policy, predict_action
from lerobot_dvrk.core.schema import ROBOT_TYPE, SETPOINT, STATE, TASK
from lerobot_dvrk.evaluation.baselines import BASELINES, Baseline
from lerobot_dvrk.evaluation.replay_data import ReplayEpisode
from lerobot_dvrk.evaluation.rollout import inference_image_keys
from lerobot_policy_dvrk.processor_relative_actions import bind_chunk_anchor

RECORDED = "recorded"
CLOSED_LOOP_BASELINES = ("hold", "constant_velocity", "repeat_last_step", RECORDED)


class Controller(Protocol):
    image_keys: tuple[str, ...]
    """The camera features (`observation.images.<camera>`) it reads; only these are decoded."""

    def reset(self, episode: ReplayEpisode) -> None: ...

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Arm 2's command for t+1 (7,) from the observation of t."""
        ...


class PolicyController:
    """A LeRobot policy with its processors, stepped as `lerobot-record` steps it (`predict_action`);
    `reset()` once at the start of every trial and nowhere else. A relative-action chunking policy
    (ACT, Diffusion) serves each chunk from the pose it was predicted at, as LeRobot 0.7's rollout
    serves it."""

    def __init__(self, policy, preprocessor, postprocessor, robot_type: str = ROBOT_TYPE):
        bind_chunk_anchor(policy, preprocessor)
        self.policy = policy
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        self.robot_type = robot_type
        self.image_keys = tuple(inference_image_keys(policy.config))

    @classmethod
    def from_pretrained(cls, path: str | Path, overrides: list[str] | None = None) -> PolicyController:
        """Load a saved policy; `overrides` are `--<field>=<value>`, as lerobot-eval's `--policy.<field>=`."""
        return cls(*load_pretrained_policy(Path(path), overrides))

    def reset(self, episode: ReplayEpisode) -> None:
        self.policy.reset()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        action = predict_action(
            observation, self.policy, self.preprocessor, self.postprocessor, TASK, self.robot_type
        )
        return action.squeeze(0).to("cpu", torch.float64).numpy()


class BaselineController:
    """A one-step baseline applied to the states and setpoints observed so far in this trial."""

    image_keys: tuple[str, ...] = ()

    def __init__(self, baseline: Baseline):
        self.baseline = baseline
        self.states: list[np.ndarray] = []
        self.setpoints: list[np.ndarray] = []

    def reset(self, episode: ReplayEpisode) -> None:
        self.states, self.setpoints = [], []

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        state = np.asarray(observation[STATE], dtype=np.float64)
        self.states.append(state)
        self.setpoints.append(np.asarray(observation.get(SETPOINT, state), dtype=np.float64))
        window = slice(-3, None)  # the baselines read at most the last two samples
        return self.baseline(np.array(self.states[window]), np.array(self.setpoints[window]))[-1]


class RecordedCommands:
    """The trial's recorded commands in order, whatever the observation (open loop)."""

    image_keys: tuple[str, ...] = ()

    def __init__(self) -> None:
        self.commands = np.zeros((0, 7))
        self.t = 0

    def reset(self, episode: ReplayEpisode) -> None:
        self.commands, self.t = episode.commands, 0

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        command = self.commands[self.t]
        self.t += 1
        return command


def baseline_controller(name: str) -> Controller:
    """The closed-loop baseline `name` (one of CLOSED_LOOP_BASELINES)."""
    if name == RECORDED:
        return RecordedCommands()
    if name not in BASELINES:
        raise ValueError(f"unknown closed-loop baseline {name!r}; expected one of {CLOSED_LOOP_BASELINES}")
    return BaselineController(BASELINES[name])
