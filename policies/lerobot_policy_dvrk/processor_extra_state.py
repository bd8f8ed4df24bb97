"""More of the robot's state for a LeRobot policy that reads one state vector and one extra vector.

ACT and Diffusion Policy read `observation.state` (arm 2's pose) and, optionally, one
`observation.environment_state` vector. `ExtraStateStep` (a preprocessor step, before the normaliser)
concatenates the chosen observation vectors of the dataset (arm 2's setpoint, arm 1's pose and
setpoint...) into that vector, frame by frame, for training items, robot observations and the replay
env alike; `extra_state_stats` gives the normaliser its statistics, the concatenation of theirs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from lerobot_dvrk.core.lerobot_compat.policies import (
    OBS_ENV_STATE,
    FeatureType,
    ObservationProcessorStep,
    PipelineFeatureType,
    PolicyFeature,
    ProcessorStepRegistry,
)
from lerobot_dvrk.core.schema import ENVIRONMENT_STATE, ENVIRONMENT_STATE_WIDTH

EXTRA_STATE_STEP = "dvrk_extra_state"


@ProcessorStepRegistry.register(name=EXTRA_STATE_STEP)
@dataclass
class ExtraStateStep(ObservationProcessorStep):
    """`observation.environment_state` = the concatenation of `keys`, in that order.

    Where a key is missing but the observation carries the replay env's packed vector (LeRobot before
    0.7 forwards an env's vectors only packed into `observation.environment_state`,
    schema.ENVIRONMENT_STATE), the key is read from there.
    """

    keys: list[str] = field(default_factory=list)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        packed = observation.get(OBS_ENV_STATE)
        parts = []
        for key in self.keys:
            value = observation.get(key)
            if value is None:
                value = _unpacked(packed, key)
            parts.append(value)
        observation = dict(observation)
        observation[OBS_ENV_STATE] = torch.cat(parts, dim=-1)
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"keys": list(self.keys)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        """The observation gains `observation.environment_state`, as wide as the keys together."""
        widths = dict(ENVIRONMENT_STATE)
        observed = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        observed[OBS_ENV_STATE] = PolicyFeature(
            type=FeatureType.ENV, shape=(sum(widths[k] for k in self.keys),)
        )
        return {**features, PipelineFeatureType.OBSERVATION: observed}


def _unpacked(packed: torch.Tensor | None, key: str) -> torch.Tensor:
    start = 0
    for name, size in ENVIRONMENT_STATE:
        if name == key and packed is not None and packed.shape[-1] == ENVIRONMENT_STATE_WIDTH:
            return packed[..., start : start + size]
        start += size
    raise KeyError(f"{EXTRA_STATE_STEP}: the observation has no {key!r} (extra state keys: {key})")


def extra_state_stats(stats: dict[str, dict[str, Any]], keys: Sequence[str]) -> dict[str, np.ndarray]:
    """Per-dimension statistics of the concatenated vector, from the dataset's statistics of each key."""
    missing = [k for k in keys if k not in stats]
    if missing:
        raise KeyError(f"{EXTRA_STATE_STEP}: the dataset has no statistics of {missing}")
    names = set.intersection(*(set(stats[k]) for k in keys)) - {"count"}
    out = {
        n: np.concatenate([np.asarray(stats[k][n], dtype=np.float64).reshape(-1) for k in keys])
        for n in names
    }
    out["count"] = np.asarray(stats[keys[0]].get("count", [0])).reshape(-1)[:1]
    return out
