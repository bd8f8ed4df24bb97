"""The gym environment behind `--env.type=dvrk_replay`: recorded trials replayed open-loop.

Each `reset` starts a held-out trial (the one `seed` picks, so lerobot-eval's consecutive seeds
visit every trial once; without a seed, the next one). Each `step` scores the policy's action
against the recorded command for t+1 and then serves the recorded observation of t+1, whatever
the action was: the recorded robot, not the policy, moves the arm. The info of every step holds
that step's errors; the info of an episode's last step holds the episode's metrics for the policy
and for the baselines on the same steps, and `is_success` = the policy beat every baseline (hold,
constant velocity, repeat last step: the env serves the setpoint they read to every policy) in both
AvgPE and MaxPE on that trial. Reward is minus the position error in mm.

Observations: `pixels` (the chosen cameras), `agent_pos` (arm 2's pose) and the other recorded
observation vectors. With `pack_environment_state` (what the config asks for under LeRobot < 0.7, whose
lerobot-eval forwards no other vector) the setpoints and arm 1's pose come packed in one
`environment_state` as schema.ENVIRONMENT_STATE says (the dvrk policies' preprocessor unpacks it);
without it (LeRobot 0.7, which forwards every observation of an env) every `observation.<name>` vector of
the dataset comes under its `<name>` (`arm2.setpoint`, `calibration.pose_arm2`, ...), which reaches the
policy as `observation.<name>`: the features a policy trained on the dataset reads.

The info of a trial's last step also holds `metrics`: the trial number and, per predictor, the
episode's metrics as flat `<predictor>/<metric>` numbers (LeRobot 0.7's lerobot-eval records them per
episode in its eval_info.json).
"""

from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from lerobot_dvrk.core.schema import (
    ENVIRONMENT_STATE,
    FPS,
    STATE,
    TASK,
    VIDEO_HEIGHT,
    VIDEO_WIDTH,
    image_key,
)
from lerobot_dvrk.core.trials import parse_trials
from lerobot_dvrk.evaluation.baselines import BASELINES
from lerobot_dvrk.evaluation.metrics import step_errors, summarize
from lerobot_dvrk.evaluation.predictions import POLICY
from lerobot_dvrk.evaluation.replay_data import ReplayDataset, ReplayEpisode
from lerobot_dvrk.evaluation.report import verdict

OBSERVATION_PREFIX = "observation."


class DvrkReplayEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        dataset_root: str,
        cameras: list[str],
        repo_id: str | None = None,
        episodes: str | None = None,
        threshold_mm: float = 0.1,
        threshold_deg: float = 0.1,
        metrics_path: str | None = None,
        render_mode: str | None = "rgb_array",
        pack_environment_state: bool = True,
    ):
        if multiprocessing.parent_process() is not None:
            # A worker of lerobot-eval's asynchronous envs, forked where the release forks: torch's
            # thread pool, copied from a parent that used it, hangs on its first parallel op. One thread
            # runs torch's ops inline (the env's tensors are small).
            torch.set_num_threads(1)
        self.data = ReplayDataset(dataset_root, repo_id=repo_id)
        self.trials = parse_trials(episodes) if episodes else self.data.test_trials()
        if not self.trials:
            raise ValueError(f"{dataset_root}: no test-split trials; choose them with --env.episodes")
        # lerobot-eval's rollout reads this as its step limit: the longest listed trial.
        self._max_episode_steps = max(self.data.length(t) for t in self.trials)
        self.cameras = list(cameras)
        self.threshold_mm = threshold_mm
        self.threshold_deg = threshold_deg
        self.metrics_path = Path(metrics_path) if metrics_path else None
        self.render_mode = render_mode
        self.task = self.task_description = TASK  # the dataset's task; lerobot-eval passes it to the policy
        self.vectors = self._served_vectors(pack_environment_state)
        frame = gym.spaces.Box(0, 255, (VIDEO_HEIGHT, VIDEO_WIDTH, 3), dtype=np.uint8)
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": gym.spaces.Dict({c: frame for c in self.cameras}),
                "agent_pos": gym.spaces.Box(-np.inf, np.inf, (7,), dtype=np.float32),
                **{
                    name: gym.spaces.Box(-np.inf, np.inf, (sum(s for _, s in parts),), np.float32)
                    for name, parts in self.vectors.items()
                },
            }
        )
        self.action_space = gym.spaces.Box(-np.inf, np.inf, (7,), dtype=np.float32)
        self._next = 0
        self._episode: ReplayEpisode | None = None

    def _served_vectors(self, packed: bool) -> dict[str, tuple[tuple[str, int], ...]]:
        """Observation name -> the dataset features it is made of, in order, and their widths."""
        if packed:
            return {"environment_state": ENVIRONMENT_STATE}
        return {
            key.removeprefix(OBSERVATION_PREFIX): ((key, int(np.prod(ft["shape"]))),)
            for key, ft in self.data.meta.features.items()
            if key.startswith(OBSERVATION_PREFIX) and key != STATE and ft["dtype"] == "float32"
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        position = seed % len(self.trials) if seed is not None else self._next
        self._next = (position + 1) % len(self.trials)
        self._episode = self.data.load(self.trials[position])
        self._frames = {c: self._episode.iter_frames(image_key(c)) for c in self.cameras}
        self._actions = np.zeros((len(self._episode), 7))
        self._t = 0
        self._begin_episode()
        return self._observation(), {"trial": self._episode.trial}

    def _begin_episode(self) -> None:
        """Called once the episode is loaded, before its first observation."""

    def step(self, action: np.ndarray):
        ep = self._episode
        if ep is None:
            raise RuntimeError("call reset() before step()")
        t = self._t
        self._actions[t] = np.asarray(action, dtype=np.float64).reshape(7)
        info = {"trial": ep.trial, "step": t, **self._apply(t)}
        self._t += 1
        terminated = self._t == len(ep)
        if terminated:
            info.update(self._episode_info())
            observation = self._last_observation
        else:
            observation = self._observation()
        return observation, self._reward(info), terminated, False, info

    def _apply(self, t: int) -> dict:
        """What the action of step t does: here it is scored against the recorded command for t+1."""
        errs = step_errors(self._actions[t : t + 1], self._episode.commands[t : t + 1])
        return {
            "position_error_mm": float(errs.position_mm[0]),
            "quaternion_distance": float(errs.quaternion_distance[0]),
            "angle_error_deg": float(errs.angle_deg[0]),
        }

    @staticmethod
    def _reward(info: dict) -> float:
        return -info["position_error_mm"]

    def render(self) -> np.ndarray:
        return self._last_observation["pixels"][self.cameras[0]]

    def _vectors(self) -> dict[str, np.ndarray]:
        """The dataset's observation vectors of the current step, by feature name."""
        return {key: values[self._t] for key, values in self._episode.vectors.items()}

    def _observation(self) -> dict:
        vectors = self._vectors()
        self._last_observation = {
            "pixels": {c: next(it) for c, it in self._frames.items()},
            "agent_pos": vectors[STATE].astype(np.float32),
            **{
                name: np.concatenate([vectors[key].reshape(-1) for key, _ in parts]).astype(np.float32)
                for name, parts in self.vectors.items()
            },
        }
        return self._last_observation

    def _episode_info(self) -> dict:
        """The finished episode's metrics for the policy and every baseline, on the same steps."""
        ep = self._episode
        predictions = {POLICY: self._actions, **{n: b(ep.states, ep.setpoints) for n, b in BASELINES.items()}}
        metrics = {
            name: {
                k: v
                for k, v in summarize(
                    step_errors(p, ep.commands), self.threshold_mm, self.threshold_deg
                ).items()
                if v is not None
            }
            for name, p in predictions.items()
        }
        judged = verdict(metrics, list(BASELINES))
        if self.metrics_path is not None:
            self.metrics_path.parent.mkdir(parents=True, exist_ok=True)
            with self.metrics_path.open("a") as f:
                f.write(json.dumps({"trial": ep.trial, "metrics": metrics, "verdict": judged["text"]}) + "\n")
        flat = {f"{name}/{key}": float(value) for name, m in metrics.items() for key, value in m.items()}
        return {
            "metrics": {"trial": float(ep.trial), **flat},
            "is_success": bool(judged["beats_all_baselines"]),
        }
