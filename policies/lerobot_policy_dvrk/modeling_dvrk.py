"""The policies: DvrkCnnPolicy (one frame) and DvrkRnnPolicy / DvrkGruPolicy / DvrkLstmPolicy (a window).

Both families share the per-frame latent of the paper's CNN path (image features + state -> 80-d).
The CNN puts a dense head on it; the recurrent policies run two recurrent layers over the latents of
the last n_obs_steps frames. With `use_setpoint` (the default) a second head reads the setpoint and
motion features of the same frames (kinematics.py) and both heads correct the last commanded step
(zero-initialised: an untrained policy repeats that step). `forward` is the training loss;
`select_action` is one control step with the processors' normalised inputs and output, keeping the
recurrent window itself.
"""

from __future__ import annotations

import contextvars
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import Tensor, nn

from lerobot_dvrk.core.lerobot_compat.policies import ACTION, OBS_STATE, PreTrainedPolicy
from lerobot_dvrk.core.schema import ARM1_POSE, ARM1_SETPOINT, SETPOINT, SETPOINT_VALID

from .camera_views import Views, blind_views, gather_views
from .configuration_dvrk import (
    DvrkCnnConfig,
    DvrkConfig,
    DvrkGruConfig,
    DvrkLstmConfig,
    DvrkRecurrentConfig,
    DvrkRnnConfig,
)
from .drift_training import drift_training_batch
from .kinematics import KinematicWindow, feature_width, last_commanded_step, window_features
from .networks import KinematicHead, LatentEncoder, PoseHead, RecurrentCore
from .pose_codec import POSE_DIM, PoseCodec
from .stage_one import load_cnn_latent_encoder

MOTION_FEATURES = 6
"""Per window step: its state relative to the newest state, in step units (position, rotation vector)."""

_RESTORING = contextvars.ContextVar("dvrk_restoring_weights", default=False)


@contextmanager
def _restoring_weights() -> Iterator[None]:
    token = _RESTORING.set(True)
    try:
        yield
    finally:
        _RESTORING.reset(token)


class DvrkPolicy(PreTrainedPolicy):
    """What the dVRK policies share: construction from LeRobot's kwargs, cameras, latent, decoding."""

    config_class = DvrkConfig
    name = "dvrk"

    def __init__(self, config: DvrkConfig, dataset_stats: dict | None = None, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.config: DvrkConfig = config
        self.pose = PoseCodec(
            config.output_mode,
            config.step_scale_m,
            config.step_scale_rad,
            config.loss,
            config.rotation_loss_weight,
            dataset_stats,
            config.max_step_m,
        )
        self.latent_encoder = LatentEncoder(config)
        self.kinematic_head = None
        if config.use_setpoint:
            width = feature_width(config.use_arm1, config.n_obs_steps)
            self.kinematic_head = KinematicHead(
                width, config.kinematic_dims, self.pose.output_dim, config.kinematic_dropout
            )

    @property
    def calibration_dim(self) -> int:
        return POSE_DIM * self.config.n_fused_cameras if self.config.use_calibration else 0

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, dataset_stats: dict | None = None, **kwargs):
        """LeRobot's loader; the saved weights make a stage-one `encoder_checkpoint` unnecessary.

        When `dataset_stats` is given (lerobot-train fine-tuning on a dataset), the pose statistics
        follow it, as LeRobot's processors then normalise with that dataset's statistics too.
        """
        with _restoring_weights():
            policy = super().from_pretrained(pretrained_name_or_path, **kwargs)
        if dataset_stats is not None:
            policy.pose.set_stats(dataset_stats)
        return policy

    def get_optim_params(self) -> list[nn.Parameter]:
        return [p for p in self.parameters() if p.requires_grad]

    def training_views(self, batch: dict[str, Tensor]) -> Views:
        cfg = self.config
        if not cfg.use_images:
            return blind_views(batch)
        return gather_views(batch, cfg.training_cameras, cfg.camera_mode, cfg.use_calibration)

    def inference_views(self, batch: dict[str, Tensor]) -> Views:
        cfg = self.config
        if not cfg.use_images:
            return blind_views(batch)
        mode = "fused" if cfg.camera_mode == "fused" else "all"
        return gather_views(batch, cfg.inference_cameras, mode, cfg.use_calibration)

    def frame_features(self, views: Views, state: Tensor) -> Tensor:
        """Latent of each sample (S, *lead, latent_dim [+ calibration])."""
        latent = self.latent_encoder(views.images, state[views.source])
        if views.calibration is None:
            return latent
        return torch.cat([latent, views.calibration], dim=-1)

    def kinematic_window(self, batch: dict[str, Tensor], source: Tensor) -> KinematicWindow:
        """The raw setpoint/motion vectors of each sample's item, (S, T, d), T = 1 without a window."""
        state = batch[OBS_STATE]
        items, steps = state.shape[0], state.shape[1] if state.dim() == 3 else 1

        def vectors(key: str) -> Tensor:
            return batch[key].reshape(items, steps, -1)[source]

        arm1 = self.config.use_arm1
        return KinematicWindow(
            state=self.pose.state_to_raw(state.reshape(items, steps, -1))[source],
            setpoint=vectors(SETPOINT),
            valid=vectors(SETPOINT_VALID).to(state.dtype),
            arm1=vectors(ARM1_POSE) if arm1 else None,
            arm1_setpoint=vectors(ARM1_SETPOINT) if arm1 else None,
        )

    def correct(self, output: Tensor, window: KinematicWindow | None, newest_raw: Tensor) -> Tensor:
        """Next pose (S, 7) in metres: the heads' output added to the kinematic head's correction of
        the last commanded step (with the setpoint), decoded from the newest pose."""
        if window is None:
            return self.pose.decode(output, newest_raw)
        output = output + self.kinematic_head(window_features(window, self.config.step_scale_m))
        return self.pose.decode(output, newest_raw, base_step=last_commanded_step(window))

    def _predict_pose(self, batch: dict[str, Tensor], views: Views) -> Tensor:
        """Next pose (S, 7) in metres of each sample of `views`."""
        raise NotImplementedError

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """Training loss over the training cameras' samples, and its parts for logging. While training,
        the batch first gets the config's training against drift (drift_training: off-path windows,
        setpoint dropout, change weighting; all off by default at 0)."""
        target = self.pose.action_to_raw(batch[ACTION])
        weights = None
        if self.training:
            batch, target, weights = drift_training_batch(batch, target, self.config, self.pose)
        views = self.training_views(batch)
        sample_weights = None if weights is None else weights[views.source]
        return self.pose.pose_loss(self._predict_pose(batch, views), target[views.source], sample_weights)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """(B, 1, 7) normalised next pose from the inference camera(s), for a batch shaped as in
        training (for the recurrent policies: a batch of windows)."""
        self._ensure_eval()
        pose = self._predict_pose(batch, self.inference_views(batch))
        return self.pose.action_to_normalized(pose).unsqueeze(1)

    def _ensure_eval(self) -> None:
        """Inference runs in eval mode (like LeRobot's policies); switching only when needed saves a
        walk over every sub-module on every control step."""
        if self.training:
            self.eval()


class DvrkCnnPolicy(DvrkPolicy):
    """The paper's CNN: latent (image + state) [+ camera pose] -> dense 20 -> next pose; with the
    setpoint, plus the kinematic head on the setpoint (and arm 1's lag) at t."""

    config_class = DvrkCnnConfig
    name = "dvrk_cnn"

    def __init__(self, config: DvrkCnnConfig, dataset_stats: dict | None = None, **kwargs):
        super().__init__(config, dataset_stats, **kwargs)
        in_dim = config.latent_dim + self.calibration_dim
        self.head = PoseHead(in_dim, config.head_dims, self.pose.output_dim)

    def reset(self) -> None:
        """Nothing to clear: each step reads one frame."""

    def _predict_pose(self, batch: dict[str, Tensor], views: Views) -> Tensor:
        state = batch[OBS_STATE]
        output = self.head(self.frame_features(views, state))
        window = self.kinematic_window(batch, views.source) if self.config.use_setpoint else None
        return self.correct(output, window, self.pose.state_to_raw(state)[views.source])

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        return self.predict_action_chunk(batch)[:, 0]


class DvrkRecurrentPolicy(DvrkPolicy):
    """The paper's recurrent models over a window of per-frame latents.

    Per window step the input is the frame's latent [+ camera pose] [+ its state relative to the newest
    one]; two recurrent layers, then dense 50 -> 40 -> the output, plus a linear path from the window's
    motion features and, with the setpoint, the kinematic head over the window. `select_action`
    encodes only the newest frame and keeps the window's latents and raw vectors.
    """

    config_class = DvrkRecurrentConfig
    name = "dvrk_recurrent"

    def __init__(self, config: DvrkRecurrentConfig, dataset_stats: dict | None = None, **kwargs):
        super().__init__(config, dataset_stats, **kwargs)
        self.config: DvrkRecurrentConfig = config
        motion_dim = MOTION_FEATURES if config.use_motion_features else 0
        in_dim = config.latent_dim + self.calibration_dim + motion_dim
        self.recurrent = RecurrentCore(config.cell, in_dim, config.recurrent_dims)
        self.head = PoseHead(config.recurrent_dims[-1], config.head_dims, self.pose.output_dim)
        # A linear path from the window's motion to the output: extrapolating the recent motion is
        # linear in it, and this makes it reachable from the first steps on.
        self.kinematic_skip = None
        if motion_dim:
            self.kinematic_skip = nn.Linear(config.n_obs_steps * motion_dim, self.pose.output_dim)
            nn.init.zeros_(self.kinematic_skip.weight)
            nn.init.zeros_(self.kinematic_skip.bias)
        if config.encoder_checkpoint and not _RESTORING.get():
            load_cnn_latent_encoder(self.latent_encoder, config.encoder_checkpoint, config)
        if config.freeze_encoder:
            self.latent_encoder.requires_grad_(False)
        self.reset()

    def reset(self) -> None:
        """Forget the window: call at the start of every episode."""
        self._window: deque[tuple[Tensor, dict[str, Tensor]]] = deque(maxlen=self.config.n_obs_steps)

    def train(self, mode: bool = True) -> DvrkRecurrentPolicy:
        super().train(mode)
        if self.config.freeze_encoder:
            self.latent_encoder.eval()  # a frozen encoder keeps its inference behaviour (e.g. BatchNorm)
        return self

    def _window_features(self, views: Views, state: Tensor) -> Tensor:
        if self.config.freeze_encoder:
            with torch.no_grad():
                return self.frame_features(views, state)
        return self.frame_features(views, state)

    def _decode_window(self, features: Tensor, states: Tensor, window: KinematicWindow | None) -> Tensor:
        """Window (S, T, ...) of frame features and states (metres) -> next pose (S, 7)."""
        newest = states[:, -1]
        inputs = [features]
        motion = None
        if self.config.use_motion_features:
            motion = self.pose.steps_from(states, newest)
            inputs.append(motion)
        output = self.head(self.recurrent(torch.cat(inputs, dim=-1)))
        if self.kinematic_skip is not None:
            output = output + self.kinematic_skip(motion.flatten(1))
        return self.correct(output, window, newest)

    def _predict_pose(self, batch: dict[str, Tensor], views: Views) -> Tensor:
        state = batch[OBS_STATE]
        if state.dim() != 3:
            raise ValueError(
                f"{self.name} needs a window: {OBS_STATE} of shape (B, T, 7), got {tuple(state.shape)}"
            )
        features = self._window_features(views, state)
        states = self.pose.state_to_raw(state)[views.source]
        window = self.kinematic_window(batch, views.source) if self.config.use_setpoint else None
        return self._decode_window(features, states, window)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """One control step: encode the newest frame, slide the window, return the normalised command.

        The first call of an episode fills the window with copies of its frame, as LeRobot pads a
        training window at an episode's start.
        """
        self._ensure_eval()
        state = batch[OBS_STATE]
        frame = self.frame_features(self.inference_views(batch), state)
        vectors = {OBS_STATE: state, **{key: batch[key] for key in self.config.kinematic_keys}}
        if not self._window:
            self._window.extend([(frame, vectors)] * self.config.n_obs_steps)
        else:
            self._window.append((frame, vectors))
        features = torch.stack([f for f, _ in self._window], dim=1)
        stacked = {
            key: torch.stack([v[key].reshape(state.shape[0], -1) for _, v in self._window], dim=1)
            for key in vectors
        }
        items = torch.arange(state.shape[0], device=state.device)
        window = self.kinematic_window(stacked, items) if self.config.use_setpoint else None
        pose = self._decode_window(features, self.pose.state_to_raw(stacked[OBS_STATE]), window)
        return self.pose.action_to_normalized(pose)


class DvrkRnnPolicy(DvrkRecurrentPolicy):
    config_class = DvrkRnnConfig
    name = "dvrk_rnn"


class DvrkGruPolicy(DvrkRecurrentPolicy):
    config_class = DvrkGruConfig
    name = "dvrk_gru"


class DvrkLstmPolicy(DvrkRecurrentPolicy):
    config_class = DvrkLstmConfig
    name = "dvrk_lstm"
