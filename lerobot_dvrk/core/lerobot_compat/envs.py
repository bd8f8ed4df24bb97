"""LeRobot's environment config and factory, for the replay env and the checks that run it.

LeRobot 0.7 rewrote its env layer: an EnvConfig describes a simulator (`sim_settings()`, run by
`lerobot.sim`'s own vector env, which hands observations over under LeRobot's keys already) and
`make_env` builds every env from it; before 0.7, `make_env` made a gym vector env from the config's
gym id, whose raw observations lerobot-eval converts with `preprocess_observation`. Both return
`{suite: {task_id: vector env}}`, with other suite names.
"""

from __future__ import annotations

from typing import Any

from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env
from lerobot.envs.utils import preprocess_observation

try:  # LeRobot >= 0.7
    # `gym_sim_settings(config, control_mode, state_names, action_names)`: the settings of a gym env
    # (`gym.make(config.gym_id, **config.gym_kwargs)`) that `EnvConfig.sim_settings` returns, built as
    # LeRobot's own gym envs (aloha, pusht) build theirs.
    from lerobot.envs.configs import _gym_settings as gym_sim_settings
    from lerobot.envs.utils import prepare_canonical_observation
except ImportError:  # before 0.7 there are no simulator settings, and every observation is raw
    gym_sim_settings = None
    prepare_canonical_observation = None

__all__ = [
    "EnvConfig",
    "gym_sim_settings",
    "make_env",
    "make_vector_env",
    "policy_observation",
    "preprocess_observation",
]


def make_vector_env(cfg: EnvConfig, n_envs: int = 1, use_async_envs: bool = False) -> Any:
    """The one vector env of a single-task env config, as lerobot-eval makes it."""
    envs = make_env(cfg, n_envs=n_envs, use_async_envs=use_async_envs)
    found = [env for tasks in envs.values() for env in tasks.values()]
    if len(found) != 1:
        for env in found:
            env.close()
        raise ValueError(f"{type(cfg).__name__}: expected one env, make_env made {len(found)}")
    return found[0]


def policy_observation(vector_env: Any, observation: dict) -> dict:
    """A vector env's observation as lerobot-eval hands it to a policy's preprocessor: tensors under
    LeRobot's keys, images (B, C, H, W) float in [0, 1]."""
    if prepare_canonical_observation is not None and vector_env.metadata.get("canonical_observations"):
        return prepare_canonical_observation(observation)
    return preprocess_observation(observation)
