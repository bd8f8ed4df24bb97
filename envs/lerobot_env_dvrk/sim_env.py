"""The gym environment behind `--env.type=dvrk_sim`: recorded trials in closed loop on the simulated dVRK.

`reset` starts a trial (the one `seed` picks, as in the replay env). Each `step` passes the action (arm
2's pose for t+1) through the `dvrk` robot's guard to the simulated arm 2, which answers it with the
trial's follow model and recorded disturbance (lerobot_dvrk.evaluation.closed_loop_sim: the code of
`lerobot-dvrk sim` and of the robot, imported), then serves the observation of t+1: arm 2's pose and
setpoint from the sim, arm 1, the joints and the cameras as recorded. The observations have the names
and forms of the replay env (env.py), so a checkpoint that runs there runs here.

The info of every step: `distance_mm` (arm 2 from its recorded position at t+1), `shortened`,
`refused` (the guard's answer), `trial`, `step`. On the last step of a trial: `metrics`, the trial
number and the closed-loop figures (closed_loop_metrics) of the policy and of every closed-loop baseline
on the same trial as flat `<predictor>/<metric>` numbers, and `is_success` = the arm stayed closer to
the recorded path on average than under `hold`. Reward: minus `distance_mm`.
"""

from __future__ import annotations

import json

import numpy as np

from lerobot_dvrk.core.geometry import MM_PER_M
from lerobot_dvrk.evaluation.closed_loop_controllers import CLOSED_LOOP_BASELINES, baseline_controller
from lerobot_dvrk.evaluation.closed_loop_metrics import trial_metrics
from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
from lerobot_dvrk.evaluation.closed_loop_sim import ClosedLoopTrial
from lerobot_dvrk.evaluation.predictions import POLICY
from lerobot_env_dvrk.env import DvrkReplayEnv

HOLD = "hold"


class DvrkSimEnv(DvrkReplayEnv):
    def __init__(self, *args, baselines: bool = True, **kwargs):
        super().__init__(*args, **kwargs)
        self.baselines = baselines
        self._baseline_metrics: dict[int, dict[str, dict]] = {}

    def _begin_episode(self) -> None:
        self._loop = ClosedLoopTrial(self._episode)
        n = len(self._episode)
        self._states = np.empty((n, 7))
        self._shortened = np.zeros(n, dtype=bool)
        self._refused = np.zeros(n, dtype=bool)

    def _vectors(self) -> dict[str, np.ndarray]:
        return self._loop.observation()

    def _observation(self) -> dict:
        self._states[self._t] = self._loop.measured
        return super()._observation()

    def _apply(self, t: int) -> dict:
        """The action of step t goes through the guard to the simulated arm, which answers it."""
        outcome = self._loop.step(self._actions[t])
        self._shortened[t] = outcome.shortened
        self._refused[t] = outcome.refused is not None
        recorded = self._episode.states[min(t + 1, len(self._episode) - 1)]
        return {
            "distance_mm": float(np.linalg.norm(self._loop.measured[:3] - recorded[:3]) * MM_PER_M),
            "shortened": bool(self._shortened[t]),
            "refused": bool(self._refused[t]),
        }

    @staticmethod
    def _reward(info: dict) -> float:
        return -info["distance_mm"]

    def _trial_baselines(self) -> dict[str, dict]:
        """The closed-loop baselines of the current trial (deterministic: computed once per trial)."""
        trial = self._episode.trial
        if trial not in self._baseline_metrics:
            self._baseline_metrics[trial] = {
                name: run_closed_loop(baseline_controller(name), self.data, trial).metrics
                for name in CLOSED_LOOP_BASELINES
            }
        return self._baseline_metrics[trial]

    def _episode_info(self) -> dict:
        ep = self._episode
        policy = trial_metrics(
            self._states, self._actions, ep.states, ep.commands, self._shortened, self._refused
        )
        metrics = {POLICY: policy, **(self._trial_baselines() if self.baselines else {})}
        metrics = {name: {k: v for k, v in m.items() if v is not None} for name, m in metrics.items()}
        success = HOLD in metrics and policy["distance_mean_mm"] < metrics[HOLD]["distance_mean_mm"]
        if self.metrics_path is not None:
            self.metrics_path.parent.mkdir(parents=True, exist_ok=True)
            with self.metrics_path.open("a") as f:
                f.write(json.dumps({"trial": ep.trial, "metrics": metrics, "beats_hold": success}) + "\n")
        flat = {
            f"{name}/{key}": float(value)
            for name, m in metrics.items()
            for key, value in m.items()
            if key != "trial"
        }
        return {"metrics": {"trial": float(ep.trial), **flat}, "is_success": bool(success)}
