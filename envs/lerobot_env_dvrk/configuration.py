"""`--env.type=dvrk_replay` and `--env.type=dvrk_sim` for `lerobot-eval`: LeRobot EnvConfigs that replay
held-out trials, open loop and in closed loop on the simulated dVRK.

Importing this module registers the config with LeRobot's EnvConfig choice registry and the gym id
with gymnasium (see the package docstring for who imports it):

    lerobot-eval --policy.path=<ckpt>/pretrained_model --env.type=dvrk_replay \
        --env.dataset_root=<dataset> --env.episodes=26-30 --eval.n_episodes=5 --eval.batch_size=1

The config is declared the way LeRobot declares its own gym environments (aloha, pusht) in every
supported release: a gym id and its keyword arguments, which LeRobot < 0.7 makes into a gym vector env
itself, and (LeRobot 0.7) the simulator settings of LeRobot's gym integration, which runs the same gym
id in its own vector env and describes it (observations, a 7-d end-effector pose action, the dvrk
robot). The environments live in `env.py` and `sim_env.py` and are imported only when gym makes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym

from lerobot_dvrk.core.lerobot_compat.envs import EnvConfig, gym_sim_settings
from lerobot_dvrk.core.lerobot_compat.policies import (
    ACTION,
    OBS_ENV_STATE,
    OBS_STATE,
    FeatureType,
    PolicyFeature,
    PolicyProcessorPipeline,
)
from lerobot_dvrk.core.schema import (
    CAMERAS,
    ENVIRONMENT_STATE_WIDTH,
    FPS,
    POSE_NAMES,
    ROBOT_TYPE,
    VIDEO_HEIGHT,
    VIDEO_WIDTH,
    image_key,
)
from lerobot_dvrk.evaluation.metrics import DEFAULT_THRESHOLD_DEG, DEFAULT_THRESHOLD_MM
from lerobot_policy_dvrk.processor_extra_state import ExtraStateStep

ENV_TYPE = "dvrk_replay"
GYM_ID = "lerobot_env_dvrk/DvrkReplay-v0"
"""Namespaced by this package: a process that has not imported it (an env worker of LeRobot 0.7) gets
the id registered by importing the namespace, as gym ids of LeRobot's own env packages are."""
CONTROL_MODE = "eef_pose"
"""What an action commands, in LeRobot 0.7's terms: arm 2's pose for t+1."""

SIM_ENV_TYPE = "dvrk_sim"
SIM_GYM_ID = "lerobot_env_dvrk/DvrkSim-v0"

for _gym_id, _entry_point in (
    (GYM_ID, "lerobot_env_dvrk.env:DvrkReplayEnv"),
    (SIM_GYM_ID, "lerobot_env_dvrk.sim_env:DvrkSimEnv"),
):
    if _gym_id not in gym.registry:
        # No gym wrappers: every trial ends (terminates) on its own last sample, so no TimeLimit is
        # needed (the env states its own `_max_episode_steps`), and lerobot-eval's
        # `hasattr(env.envs[0], "task")` checks only see attributes of an unwrapped env.
        gym.register(id=_gym_id, entry_point=_entry_point, order_enforce=False, disable_env_checker=True)


@EnvConfig.register_subclass(ENV_TYPE)
@dataclass
class DvrkReplayEnvConfig(EnvConfig):
    """Open-loop replay of recorded trials: observations from the dataset, each action scored."""

    task: str | None = "DvrkReplay-v0"
    fps: int = FPS
    dataset_root: str | None = None
    dataset_repo_id: str | None = None
    episodes: str | None = None
    """Trial numbers, e.g. '26-30' (default: the dataset's test split)."""
    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    """Cameras served as `pixels`; a policy reads the ones it was trained on (or use --rename_map)."""
    threshold_mm: float = DEFAULT_THRESHOLD_MM
    threshold_deg: float = DEFAULT_THRESHOLD_DEG
    metrics_path: str | None = None
    """If set, one JSON line of metrics per finished episode is appended here (lerobot-eval before 0.7
    keeps only rewards and success in eval_info.json; 0.7 also keeps each episode's `metrics`)."""
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    """The env's observations and action as lerobot-eval before 0.7 reads them from the config (0.7
    reads them from the env itself)."""
    features_map: dict[str, str] = field(default_factory=dict)
    extra_state: list[str] = field(default_factory=list)
    """The observation vectors a LeRobot policy trained with processor_train's `--extra-state` reads as
    `observation.environment_state`, in the same order. LeRobot 0.7's lerobot-eval checks every input
    feature of a checkpoint against the env before it runs it, and the env serves each vector under its
    own name, so the env builds that vector here (in its preprocessor, with the policy's own step);
    before 0.7 the policy's step reads it from the env's packed vector and this is not needed."""

    def __post_init__(self):
        unknown = [c for c in self.cameras if c not in CAMERAS]
        if unknown:
            raise ValueError(f"dvrk_replay: unknown camera(s) {unknown}; expected some of {list(CAMERAS)}")
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(7,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(7,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(ENVIRONMENT_STATE_WIDTH,)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE, "environment_state": OBS_ENV_STATE}
        for camera in self.cameras:
            self.features[f"pixels/{camera}"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(VIDEO_HEIGHT, VIDEO_WIDTH, 3)
            )
            self.features_map[f"pixels/{camera}"] = image_key(camera)

    @property
    def package_name(self) -> str:
        return __name__

    def get_env_processors(self):
        """(preprocessor, postprocessor) lerobot-eval runs between the env and the policy's own: the
        extra state, where the env serves its vectors by name (LeRobot 0.7)."""
        steps = [ExtraStateStep(keys=list(self.extra_state))] if self.extra_state and gym_sim_settings else []
        return PolicyProcessorPipeline(steps=steps), PolicyProcessorPipeline(steps=[])

    @property
    def gym_id(self) -> str:
        return GYM_ID

    def sim_settings(self) -> dict:
        """LeRobot 0.7's simulator settings: this gym id through LeRobot's gym integration, serving every
        observation vector under its own name (0.7 forwards them all; see env.py)."""
        if gym_sim_settings is None:
            raise NotImplementedError(f"LeRobot < 0.7 makes {self.type} from its gym_id and gym_kwargs")
        names = tuple(POSE_NAMES)
        settings = gym_sim_settings(self, CONTROL_MODE, names, names)
        settings["kwargs"]["gym_kwargs"] = {**self.gym_kwargs, "pack_environment_state": False}
        return {**settings, "robot_type": ROBOT_TYPE}

    @property
    def gym_kwargs(self) -> dict:
        if self.dataset_root is None:
            raise ValueError(f"{self.type} needs --env.dataset_root=<converted dataset>")
        return {
            "dataset_root": self.dataset_root,
            "repo_id": self.dataset_repo_id,
            "episodes": self.episodes,
            "cameras": list(self.cameras),
            "threshold_mm": self.threshold_mm,
            "threshold_deg": self.threshold_deg,
            "metrics_path": self.metrics_path,
        }


@EnvConfig.register_subclass(SIM_ENV_TYPE)
@dataclass
class DvrkSimEnvConfig(DvrkReplayEnvConfig):
    """Recorded trials in closed loop: arm 2 follows the policy on the simulated dVRK (sim_env.py), through
    the robot's guard; arm 1 and the cameras replay the trial. The observations are the replay env's."""

    task: str | None = "DvrkSim-v0"
    baselines: bool = True
    """Run the closed-loop baselines on each trial too (their figures beside the policy's in `metrics`)."""

    @property
    def gym_id(self) -> str:
        return SIM_GYM_ID

    @property
    def gym_kwargs(self) -> dict:
        return {**super().gym_kwargs, "baselines": self.baselines}
