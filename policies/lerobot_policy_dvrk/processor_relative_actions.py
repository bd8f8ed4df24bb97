"""Relative actions for any LeRobot policy: a processor step pair around its normaliser.

The dataset's `action` is arm 2's absolute commanded pose for t+1. `RelativePoseActionsStep` (in the
preprocessor, before the normaliser) turns every action of an item, a whole chunk for ACT or Diffusion,
into the motion from arm 2's measured pose at t (`observation.state`, the newest frame of a window), so
the policy learns motions (lerobot_policy_dvrk.relative_poses, in the base or the tool frame);
`AbsolutePoseActionsStep` (in the postprocessor, after the un-normaliser) turns a predicted motion back
into a pose command from the same anchor. They are subclasses of LeRobot's own relative/absolute pair
(from LeRobot 0.6 on), so LeRobot re-pairs them when it loads a checkpoint, and LeRobot 0.7's
lerobot-eval and rollout hold the anchor while the policy serves a chunk predicted from it
(`bind_action_queue`, LeRobot's protocol; `bind_chunk_anchor` does the same for any release).

`add_relative_actions` puts the pair into a policy's pipelines and gives its (un)normaliser the
statistics of the motions (`relative_action_stats`), which are what the policy now predicts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from lerobot_dvrk.core.lerobot_compat.policies import (
    ACTION,
    OBS_STATE,
    AbsoluteActionsProcessorStep,
    NormalizerProcessorStep,
    PipelineFeatureType,
    PolicyFeature,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    RelativeActionsProcessorStep,
    TransitionKey,
    UnnormalizerProcessorStep,
    hotswap_stats,
)

from .relative_poses import FRAMES, to_absolute, to_relative

RELATIVE_STEP = "dvrk_relative_pose_actions"
ABSOLUTE_STEP = "dvrk_absolute_pose_actions"


def newest_state(state: torch.Tensor) -> torch.Tensor:
    """The anchor: arm 2's measured pose at t, the newest frame of a (B, T, 7) observation window."""
    return state[:, -1] if state.ndim == 3 else state


@ProcessorStepRegistry.register(name=RELATIVE_STEP)
@dataclass
class RelativePoseActionsStep(RelativeActionsProcessorStep):
    """Absolute pose actions -> motions from the measured pose at t (training); caches that pose as the
    anchor of the paired AbsolutePoseActionsStep (inference), held while a chunk predicted from it is
    served once `bind_action_queue` was called.

    Attributes:
        frame: `base` or `tool` (lerobot_policy_dvrk.relative_poses).
        n_action_steps: the actions a policy serves from one prediction; above 1 the anchor must be held
            (bound), else the paired step refuses to convert.
    """

    frame: str = "tool"
    n_action_steps: int = 1
    enabled: bool = True
    _last_state: torch.Tensor | None = field(default=None, init=False, repr=False)
    _count_queued_actions: Callable[[], int] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"relative actions: frame must be one of {list(FRAMES)}, got {self.frame!r}")

    def __call__(self, transition):
        observation = transition.get(TransitionKey.OBSERVATION) or {}
        state = observation.get(OBS_STATE)
        if state is None:
            return transition
        anchor = newest_state(state)
        if not self._chunk_in_flight():
            self._last_state = anchor.detach().clone()
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        new_transition = transition.copy()
        new_transition[TransitionKey.ACTION] = to_relative(action, anchor, self.frame)
        return new_transition

    def reset(self) -> None:
        self._last_state = None

    def bind_action_queue(self, count_queued_actions: Callable[[], int] | None) -> None:
        self._count_queued_actions = count_queued_actions

    def _chunk_in_flight(self) -> bool:
        return self._count_queued_actions is not None and self._count_queued_actions() > 0

    def anchor(self) -> torch.Tensor:
        """The measured pose the policy's current actions are motions from."""
        if self._last_state is None:
            raise RuntimeError(
                "relative actions: no measured pose seen yet; run the preprocessor on an observation "
                "(with observation.state) before the postprocessor"
            )
        if self.n_action_steps > 1 and self._count_queued_actions is None:
            raise RuntimeError(
                f"relative actions: the policy serves {self.n_action_steps} actions a prediction, each a "
                "motion from the pose it was predicted at, but nothing holds that pose while they are "
                "served: bind the preprocessor to the policy's action queue "
                "(lerobot_policy_dvrk.bind_chunk_anchor(policy, preprocessor); LeRobot 0.7's "
                "lerobot-eval and lerobot-rollout do it themselves)"
            )
        return self._last_state

    def get_config(self) -> dict[str, Any]:
        return {"frame": self.frame, "n_action_steps": self.n_action_steps}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register(name=ABSOLUTE_STEP)
@dataclass
class AbsolutePoseActionsStep(AbsoluteActionsProcessorStep):
    """Predicted motions -> absolute pose commands from the anchor of the paired RelativePoseActionsStep."""

    enabled: bool = True
    relative_step: RelativePoseActionsStep | None = field(default=None, repr=False)

    def __call__(self, transition):
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        if self.relative_step is None:
            raise RuntimeError(
                f"relative actions: the postprocessor's {ABSOLUTE_STEP} step is not paired with the "
                f"preprocessor's {RELATIVE_STEP} (pair_relative_steps(preprocessor, postprocessor))"
            )
        step = self.relative_step
        new_transition = transition.copy()
        new_transition[TransitionKey.ACTION] = to_absolute(action, step.anchor(), step.frame)
        return new_transition

    def get_config(self) -> dict[str, Any]:
        return {}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def pair_relative_steps(
    preprocessor: PolicyProcessorPipeline, postprocessor: PolicyProcessorPipeline
) -> bool:
    """Link the postprocessor's AbsolutePoseActionsStep to the preprocessor's RelativePoseActionsStep
    (a link no saved pipeline keeps; LeRobot >= 0.6 makes it on loading too). True if there is a pair."""
    relative = next((s for s in preprocessor.steps if isinstance(s, RelativePoseActionsStep)), None)
    absolute = [s for s in postprocessor.steps if isinstance(s, AbsolutePoseActionsStep)]
    if relative is None or not absolute:
        if relative is not None or absolute:
            raise ValueError(f"relative actions: {RELATIVE_STEP} and {ABSOLUTE_STEP} come as a pair")
        return False
    for step in absolute:
        step.relative_step = relative
    return True


def queued_actions(policy) -> int:
    """Actions the policy has computed and not served yet (LeRobot 0.7's `count_queued_actions`; before,
    read from the queues ACT and Diffusion keep: `_action_queue`, `_queues["action"]`)."""
    if hasattr(policy, "count_queued_actions"):
        return int(policy.count_queued_actions())
    total = 0
    for attr in ("_queues", "_action_queue"):
        queue = getattr(policy, attr, None)
        if isinstance(queue, dict):
            queue = queue.get(ACTION)
        total += len(queue) if queue is not None else 0
    return total


def bind_chunk_anchor(policy, preprocessor: PolicyProcessorPipeline) -> RelativePoseActionsStep | None:
    """Hold the anchor of `preprocessor`'s relative step while `policy` serves a chunk predicted from it
    (what LeRobot 0.7's `bind_relative_anchor` does, for every supported release). Returns the step."""
    step = next((s for s in preprocessor.steps if isinstance(s, RelativePoseActionsStep)), None)
    if step is not None:
        step.bind_action_queue(lambda: queued_actions(policy))
    return step


def relative_action_stats(
    states: np.ndarray,
    actions: np.ndarray,
    episodes: np.ndarray,
    offsets: Sequence[int],
    frame: str,
    quantiles: Sequence[str] = (),
) -> dict[str, np.ndarray]:
    """Statistics of the motions a relative policy learns: for every frame t and every chunk offset k,
    the action of frame t+k (clamped to t's episode, as LeRobot pads a chunk) from the state at t.

    `quantiles` are LeRobot's quantile keys to add (`q01`, `q99`, ...), the others are mean, std, min,
    max and count.
    """
    motions = []
    for episode in np.unique(episodes):
        rows = np.flatnonzero(episodes == episode)
        state = torch.from_numpy(states[rows].astype(np.float64))
        index = np.clip(np.arange(len(rows))[:, None] + np.asarray(offsets)[None, :], 0, len(rows) - 1)
        chunk = torch.from_numpy(actions[rows].astype(np.float64)[index])
        motions.append(to_relative(chunk, state, frame).reshape(-1, chunk.shape[-1]).numpy())
    values = np.concatenate(motions)
    stats = {
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "count": np.asarray([len(values)]),
    }
    for key in quantiles:
        stats[key] = np.quantile(values, int(key[1:]) / 100, axis=0)
    return stats


def add_relative_actions(
    preprocessor: PolicyProcessorPipeline,
    postprocessor: PolicyProcessorPipeline,
    action_stats: dict[str, np.ndarray],
    frame: str = "tool",
    n_action_steps: int = 1,
) -> tuple[PolicyProcessorPipeline, PolicyProcessorPipeline]:
    """A policy's pipelines with the relative pair around its (un)normaliser, whose `action` statistics
    become `action_stats` (`relative_action_stats`); the other statistics are kept."""
    normalizer = _only(preprocessor, NormalizerProcessorStep)
    unnormalizer = _only(postprocessor, UnnormalizerProcessorStep)
    stats = {**(normalizer.stats or {}), ACTION: action_stats}
    preprocessor = hotswap_stats(preprocessor, stats)
    postprocessor = hotswap_stats(postprocessor, {**(unnormalizer.stats or {}), ACTION: action_stats})
    relative = RelativePoseActionsStep(frame=frame, n_action_steps=n_action_steps)
    pre_steps = list(preprocessor.steps)
    pre_steps.insert(pre_steps.index(_only(preprocessor, NormalizerProcessorStep)), relative)
    post_steps = list(postprocessor.steps)
    post_steps.insert(
        post_steps.index(_only(postprocessor, UnnormalizerProcessorStep)) + 1, AbsolutePoseActionsStep()
    )
    preprocessor.steps = pre_steps
    postprocessor.steps = post_steps
    pair_relative_steps(preprocessor, postprocessor)
    return preprocessor, postprocessor


def _only(pipeline: PolicyProcessorPipeline, kind: type):
    found = [s for s in pipeline.steps if isinstance(s, kind)]
    if len(found) != 1:
        raise ValueError(
            f"relative actions: expected one {kind.__name__} in {pipeline.name}, found {len(found)}"
        )
    return found[0]
