"""Configurations of the paper's baselines: dvrk_cnn, dvrk_rnn, dvrk_gru and dvrk_lstm.

LeRobot 0.4.4 finds a third-party policy from its config class: `DvrkLstmConfig` in this module
(`configuration_dvrk`) -> `DvrkLstmPolicy` in `modeling_dvrk` and `make_dvrk_lstm_pre_post_processors`
in `processor_dvrk`. Registering the four types happens when this module is imported, which the
package `__init__` does, which LeRobot's `register_third_party_plugins` does at start-up.

Every hyper-parameter below carries the paper's value (Hashempour et al., the d-lfd data-set paper)
as its reference; where the default differs it is because the paper's value needs a GPU, and the
paper's setting is one flag away (see docs/policies.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from lerobot_dvrk.core.lerobot_compat.policies import (
    ACTION,
    OBS_STATE,
    AdamConfig,
    CosineDecayWithWarmupSchedulerConfig,
    NormalizationMode,
    PreTrainedConfig,
)
from lerobot_dvrk.core.schema import (
    ARM1_POSE,
    ARM1_SETPOINT,
    CAMERAS,
    SETPOINT,
    SETPOINT_VALID,
    calibration_pose_key,
    image_key,
)

CAMERA_MODES = ("all", "random", "fused")
OUTPUT_MODES = ("delta", "absolute")
LOSSES = ("mse", "l1", "l2")
ENCODER_REFERENCE_SIZES: dict[str, int] = {
    "small_cnn": 96,
    "paper_cnn": 224,
    "alexnet": 224,
    "vgg19": 224,
    "mobilenet_v2": 224,
    "resnet18": 224,
    "resnet34": 224,
    "resnet50": 224,
}
"""Encoder name -> the square input side used when `image_size` is None. The paper fed 224x224 to all
of its encoders; `small_cnn` is this package's CPU encoder, sized for 96x96."""


@dataclass
class DvrkConfig(PreTrainedConfig):
    """What the four policies share: the per-frame latent (image + state), cameras, pose output, loss.

    Inputs: the camera images `observation.images.<cam>` (float in [0, 1]), `observation.state` (arm 2
    pose, 7-d), by default the setpoints in force at t (`observation.arm2.setpoint`,
    `observation.setpoint_valid`, and arm 1's `observation.arm1.pose` / `observation.arm1.setpoint`),
    optionally `observation.calibration.pose_arm2` (every camera's pose). Output: `action`, the arm 2
    commanded pose for t+1 [x, y, z (m), qx, qy, qz, qw].

    Args:
        cameras: the cameras a training sample may show (paper: all six, pooled).
        camera_mode: how the training cameras make samples. "all": every camera of an item is its own
            sample (the paper's pooling; the item's six decoded views are all used, so a batch of B items
            trains on B x len(cameras) samples); "random": one random training camera per item; "fused":
            the features of all training cameras are concatenated into one latent (then inference needs
            all of them too).
        holdout_camera: a camera left out of training and used at inference ("train on five, test on the
            sixth" is `--policy.holdout_camera=p3_right`). Paper: none.
        inference_camera: the camera `select_action` reads in the "all"/"random" modes; None means the
            holdout camera if one is set, else the first training camera.
        use_calibration: concatenate the pose of the camera in use in arm 2's base frame (its 7 numbers
            of the dataset's `observation.calibration.pose_arm2`) to the latent: the paper's Table 4
            augmentation.
        use_setpoint: read arm 2's setpoint in force at t (the command issued at t-1, what the dVRK
            reports as `setpoint_cp`) and predict the next command as a correction of the last
            commanded step (docs/policies.md). False: the paper's inputs, image and current state only.
            Not in the paper.
        use_arm1: with the setpoint, also read arm 1's pose and setpoint (its motion along its predefined
            trajectory and how far it lags its own command).
        use_images: False shows every camera as a constant grey frame instead of its image (the same
            network, the same steps; the policy then reads no image feature at all): the ablation
            that measures what vision adds.
        kinematic_dims: hidden layers of the network on the setpoint and motion features, whose output
            corrects the last commanded step.
        kinematic_dropout: dropout after each of those layers while training.
        encoder: image encoder. "paper_cnn": the paper's customised 13-layer VGG-style CNN (64,64 |
            128,128 | 256x3 | 512x3 | 512x3 3x3 ReLU convs, 2x2 max-pool after the first four blocks,
            flattened); "small_cnn": a 4-layer strided CNN for CPUs (16, 32, 64, 64 channels, flattened);
            "alexnet", "vgg19", "mobilenet_v2", "resnet18/34/50": torchvision's, random init.
        pretrained_weights_path: local file with a torchvision state dict for the torchvision encoders
            (no download ever happens). Paper: ImageNet weights for its transfer-learning encoders.
        image_size: side of the square the (optionally cropped) frame is resized to; None = the
            encoder's reference size (224 for the paper's encoders, as in the paper; 96 for small_cnn).
        crop_shape: (height, width) crop of the 244x310 frame before resizing; None = whole frame (paper).
        crop_is_random: random crop position while training (centre crop at inference).
        state_hidden_dims: dense layers the state goes through before the concatenation (paper: 15, 25).
        latent_dim: the dense layer after concatenating image features and state (paper: 80); this is
            the per-step latent the recurrent policies consume.
        output_mode: "delta": predict the step from the current state (position in units of
            `step_scale_m`, rotation as a rotation vector in units of `step_scale_rad`), composed with
            the state into the absolute next pose; "absolute": predict the (normalised) pose itself, as the
            paper did. Either way the quaternion is normalised and its loss is sign-invariant.
        step_scale_m: a typical per-step motion of arm 2 (it moves <= 0.2 mm a step, 0.12 mm on average):
            the unit of the delta output, of the previous-command inputs and of the position loss.
        step_scale_rad: the rotation counterpart of `step_scale_m`.
        max_step_m: the largest position step arm 2 is ever commanded: the teleoperation caps the
            command at 0.2 mm from the current position (a quarter of the recorded steps sit at
            that cap). In delta mode the predicted step is projected onto that ball, which can
            only bring a prediction nearer the command. None = no limit. Not in the paper.
        loss: "mse" (paper's CNN), "l1" (the paper's MAE, for its recurrent models) or "l2" (the mean
            Euclidean error, i.e. AvgPE itself) on the position error in step units and the rotation
            angle in step units.
        rotation_loss_weight: weight of the rotation term relative to the position term.
        optimizer_lr: Adam learning rate (paper: 1e-3).
        optimizer_weight_decay: Adam weight decay (paper: none).
        optimizer_grad_clip_norm: gradient clipping of LeRobot's Adam preset (the paper: none stated).
        use_lr_schedule: warm the learning rate up linearly over `scheduler_warmup_steps`, then let it
            follow a cosine down to `scheduler_decay_lr` at `scheduler_decay_steps` (LeRobot's cosine
            decay with warm-up; a shorter run is scaled to fit). False: a constant rate, as the paper.
        scheduler_warmup_steps, scheduler_decay_steps, scheduler_decay_lr: that schedule.
        drift_offset_m: training against drift in closed loop (drift_training.py): the standard
            deviation, per axis (metres), of how far arm 2's observed position is moved off the
            recorded path at the first frame of a training window; the label becomes the recorded
            command seen from there, projected onto the cap (the capped step back toward the path).
            0 = no offset. Not in the paper.
        drift_command_noise_m: the standard deviation, per axis (metres), of an error on each setpoint
            of such a window, which the observed arm then follows by `follow_gain` (as a closed loop
            whose commands were off would show). 0 = none.
        drift_prob: the share of training items moved off the path that way.
        follow_gain: the part of the way to its command arm 2 covers in one period, used to make those
            windows: the simulated dVRK's follow model fits it per trial (docs/robot.md gives the range
            over the public trials).
        setpoint_dropout: the share of training items shown without a setpoint (the measured pose and
            the flag 0, as at a trial's first frame), so that the next command must come from more than
            the policy's own last one. Needs `use_setpoint`. Not in the paper.
        change_weight: weight each training item's loss by 1 + change_weight x how far (step units) its
            label is from repeating the last commanded step, scaled to a mean of 1 over the batch: the
            steps where the motion starts or changes, which copying the last step gets wrong, count
            more. 0 = every item alike. Not in the paper.
    """

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # paper: images scaled to [0, 1], nothing else
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    camera_mode: str = "all"
    holdout_camera: str | None = None
    inference_camera: str | None = None
    use_calibration: bool = False
    use_setpoint: bool = True
    use_arm1: bool = True
    use_images: bool = True
    kinematic_dims: tuple[int, ...] = (128, 128)
    kinematic_dropout: float = 0.1

    encoder: str = "small_cnn"
    pretrained_weights_path: str | None = None
    image_size: int | None = None
    crop_shape: tuple[int, int] | None = None
    crop_is_random: bool = True

    state_hidden_dims: tuple[int, ...] = (15, 25)
    latent_dim: int = 80

    output_mode: str = "delta"
    step_scale_m: float = 1e-4
    step_scale_rad: float = 1e-3
    max_step_m: float | None = 2e-4
    loss: str = "mse"
    rotation_loss_weight: float = 1.0

    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 0.0
    optimizer_grad_clip_norm: float = 10.0
    use_lr_schedule: bool = True
    scheduler_warmup_steps: int = 100
    scheduler_decay_steps: int = 1000
    scheduler_decay_lr: float = 1e-5

    drift_offset_m: float = 0.0
    drift_command_noise_m: float = 0.0
    drift_prob: float = 0.0
    follow_gain: float = 0.6
    setpoint_dropout: float = 0.0
    change_weight: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("drift_prob", "setpoint_dropout"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(
                    f"{name} is a share of the training items, in [0, 1]; got {getattr(self, name)}"
                )
        if not 0.0 < self.follow_gain <= 1.0:
            raise ValueError(
                f"follow_gain is a part of the way to the command, in (0, 1]; got {self.follow_gain}"
            )
        for name in ("drift_offset_m", "drift_command_noise_m", "change_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.setpoint_dropout > 0 and not self.use_setpoint:
            raise ValueError(
                "setpoint_dropout hides the setpoint from some items: it needs use_setpoint=true"
            )
        _check_choice("camera_mode", self.camera_mode, CAMERA_MODES)
        _check_choice("output_mode", self.output_mode, OUTPUT_MODES)
        _check_choice("loss", self.loss, LOSSES)
        _check_choice("encoder", self.encoder, tuple(ENCODER_REFERENCE_SIZES))
        for camera in [*self.cameras, self.holdout_camera, self.inference_camera]:
            if camera is not None:
                _check_choice("camera", camera, CAMERAS)
        if not self.training_cameras:
            raise ValueError(
                f"no training camera left: cameras={self.cameras}, holdout={self.holdout_camera}"
            )
        if self.camera_mode == "fused" and (self.holdout_camera or self.inference_camera):
            raise ValueError(
                "camera_mode='fused' reads every training camera at inference: no holdout/inference camera"
            )
        if self.crop_shape is not None and (len(self.crop_shape) != 2 or min(self.crop_shape) <= 0):
            raise ValueError(f"crop_shape must be (height, width) with positive sides, got {self.crop_shape}")
        if self.max_step_m is not None and self.max_step_m <= 0:
            raise ValueError(f"max_step_m must be positive (or None), got {self.max_step_m}")
        if self.image_size is not None and self.image_size < 16:
            raise ValueError(f"image_size must be at least 16 pixels, got {self.image_size}")
        if self.use_calibration and not self.use_images:
            raise ValueError("use_calibration adds the pose of the camera in use: it needs use_images=true")
        if self.use_arm1 and not self.use_setpoint:
            raise ValueError("use_arm1 reads arm 1 beside the setpoint: it needs use_setpoint=true")
        if not 0.0 <= self.kinematic_dropout < 1.0:
            raise ValueError(f"kinematic_dropout must be in [0, 1), got {self.kinematic_dropout}")

    @property
    def training_cameras(self) -> list[str]:
        return [c for c in self.cameras if c != self.holdout_camera]

    @property
    def inference_cameras(self) -> list[str]:
        """The cameras `select_action` encodes: one for "all"/"random", every training camera for "fused"."""
        if self.camera_mode == "fused":
            return self.training_cameras
        return [self.inference_camera or self.holdout_camera or self.training_cameras[0]]

    @property
    def resolved_image_size(self) -> int:
        return self.image_size or ENCODER_REFERENCE_SIZES[self.encoder]

    @property
    def n_fused_cameras(self) -> int:
        return len(self.training_cameras) if self.camera_mode == "fused" else 1

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig | None:
        if not self.use_lr_schedule:
            return None
        return CosineDecayWithWarmupSchedulerConfig(
            num_warmup_steps=self.scheduler_warmup_steps,
            num_decay_steps=self.scheduler_decay_steps,
            peak_lr=self.optimizer_lr,
            decay_lr=self.scheduler_decay_lr,
        )

    @property
    def image_keys(self) -> list[str]:
        """The camera features the policy reads, in training or at inference (none without images)."""
        if not self.use_images:
            return []
        return [image_key(c) for c in sorted({*self.training_cameras, *self.inference_cameras})]

    @property
    def kinematic_keys(self) -> list[str]:
        """The vector observations besides the state that the policy reads (raw, not normalised)."""
        if not self.use_setpoint:
            return []
        return [SETPOINT, SETPOINT_VALID, *([ARM1_POSE, ARM1_SETPOINT] if self.use_arm1 else [])]

    def validate_features(self) -> None:
        """Check the dataset has what the policy reads, then keep only those inputs.

        LeRobot hands every `observation.*` feature of the dataset to the policy; keeping the ones used
        makes the saved config say what the policy consumes and keeps the normaliser to those keys.
        """
        needed = [OBS_STATE, *self.image_keys, *self.kinematic_keys]
        if self.use_calibration:
            needed.append(calibration_pose_key("arm2"))
        available = self.input_features or {}
        missing = [key for key in needed if key not in available]
        if missing:
            hint = ""
            if set(missing) & set(self.kinematic_keys):
                hint = (
                    f": {', '.join(k for k in missing if k in self.kinematic_keys)} came with lerobot-dvrk's "
                    "dataset schema 2 (setpoints in force at t); a dataset converted before "
                    "lacks them. Convert it again with `lerobot-dvrk convert`, or train on the paper's "
                    "inputs with --policy.use_setpoint=false"
                )
            raise ValueError(f"{self.type}: the dataset lacks the input features {missing}{hint}")
        if ACTION not in (self.output_features or {}):
            raise ValueError(f"{self.type}: the dataset has no '{ACTION}' feature to learn")
        self.input_features = {key: ft for key, ft in available.items() if key in needed}

    @property
    def reward_delta_indices(self) -> None:
        return None


@PreTrainedConfig.register_subclass("dvrk_cnn")
@dataclass
class DvrkCnnConfig(DvrkConfig):
    """The paper's CNN: image features + state -> dense 80 -> 20 -> next pose, one frame at a time.

    Args:
        head_dims: dense layers between the 80-d latent and the pose output (paper: 20, then 7 outputs).
    The authors trained it with Adam 1e-3, batch 32, MSE, 7 epochs, 224x224 inputs in [0, 1].
    """

    head_dims: tuple[int, ...] = (20,)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError(f"dvrk_cnn reads one frame (n_obs_steps=1), got n_obs_steps={self.n_obs_steps}")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None


@dataclass
class DvrkRecurrentConfig(DvrkConfig):
    """The paper's recurrent models: the per-step latent over a window -> two recurrent layers -> dense.

    Args:
        n_obs_steps: window length (paper: 4 steps). LeRobot then decodes n_obs_steps frames of every
            camera per item (6 x 4 = 24 frames), which is what a recurrent training step costs.
        recurrent_dims: units of the two stacked recurrent layers (paper: 150, 100).
        head_dims: dense layers after the last recurrent state (paper: 50, 40, then 7 outputs).
        use_motion_features: also feed, at each window step, its state relative to the newest state in
            step units: the arm's recent motion, which the normalised state resolves poorly (a step is
            a small fraction of the state's spread). These also reach the output through a
            zero-initialised linear layer. Not in the paper.
        encoder_checkpoint: a trained dvrk_cnn `pretrained_model` folder whose latent encoder (image
            encoder, state layers, 80-d layer) initialises this one: the paper's two-stage recipe.
        freeze_encoder: keep that loaded encoder fixed (the paper's second stage trains only the
            recurrent part); needs `encoder_checkpoint`.
    The authors trained these with MAE, Adam 1e-3, early stopping (patience 5) and at most 40 epochs;
    the defaults here are the recipe that beats every simple baseline on held-out trials (the
    setpoint's kinematic head, the mean Euclidean error as the loss, Adam 2e-3 with warm-up and cosine
    decay; docs/policies.md), and `lerobot-dvrk reproduce` sets the paper's for its experiments.
    """

    n_obs_steps: int = 4
    recurrent_dims: tuple[int, ...] = (150, 100)
    head_dims: tuple[int, ...] = (50, 40)
    use_motion_features: bool = True
    encoder_checkpoint: str | None = None
    freeze_encoder: bool = False
    loss: str = "l2"
    optimizer_lr: float = 2e-3
    cell: ClassVar[str]  # "rnn", "gru" or "lstm", fixed by the registered subclass

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps < 1:
            raise ValueError(f"{self.type}: n_obs_steps must be >= 1, got {self.n_obs_steps}")
        if not self.recurrent_dims:
            raise ValueError(f"{self.type}: recurrent_dims needs at least one layer")
        if self.freeze_encoder and not self.encoder_checkpoint:
            raise ValueError(f"{self.type}: freeze_encoder needs encoder_checkpoint (a trained dvrk_cnn)")

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> None:
        return None


@PreTrainedConfig.register_subclass("dvrk_rnn")
@dataclass
class DvrkRnnConfig(DvrkRecurrentConfig):
    """Two Elman (tanh) recurrent layers; see DvrkRecurrentConfig."""

    cell: ClassVar[str] = "rnn"


@PreTrainedConfig.register_subclass("dvrk_gru")
@dataclass
class DvrkGruConfig(DvrkRecurrentConfig):
    """Two GRU layers; see DvrkRecurrentConfig."""

    cell: ClassVar[str] = "gru"


@PreTrainedConfig.register_subclass("dvrk_lstm")
@dataclass
class DvrkLstmConfig(DvrkRecurrentConfig):
    """Two LSTM layers; see DvrkRecurrentConfig."""

    cell: ClassVar[str] = "lstm"


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
