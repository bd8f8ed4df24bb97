"""`lerobot-eval --env.type=dvrk_replay` (recorded d-lfd trials replayed open loop, every action scored)
and `--env.type=dvrk_sim` (the same trials in closed loop on the simulated dVRK).

A LeRobot environment plugin of its own distribution (`lerobot_env_dvrk`): LeRobot 0.6 and 0.7 import
every installed `lerobot_env_*` distribution at start-up, which registers the config below; LeRobot 0.4.4
imports only `lerobot_policy_*` ones, so there `--env.discover_packages_path=lerobot_env_dvrk` imports it.
The gym environment itself (env.py) loads only when gym makes it.
"""

from .configuration import DvrkReplayEnvConfig, DvrkSimEnvConfig

__all__ = ["DvrkReplayEnvConfig", "DvrkSimEnvConfig"]
