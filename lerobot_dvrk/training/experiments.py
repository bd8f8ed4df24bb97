"""The paper's four experiments as training runs, and the presets that size them.

1. feed-forward CNN with each backbone (custom, AlexNet, VGG19, MobileNet, ResNet), six views pooled;
2. train on five cameras, test on the sixth, for each camera;
3. feed-forward vs RNN vs GRU vs LSTM (six views pooled; the recurrent models start from the
   feed-forward model's trained latent encoder and keep it frozen: the paper's two-stage recipe);
4. the calibration-augmented feed-forward model on held-out cameras 1, 3 and 5 (each held out in
   turn, as in 2, with the held-out camera's pose in arm 2's frame added to the latent).
Experiment 3 also carries this package's recipe (dvrk_lstm as configured by default) with its images
and with constant images, over several seeds; experiment 5 (not one of the paper's) takes the recipe
apart, one change a run, with constant images; experiment 6 drives the simulated dVRK with the recipe,
the recipe trained against drift and the paper's best row, over whole test trials in closed loop;
experiment 7 trains LeRobot's own ACT and Diffusion Policy, absolute and relative actions, with and
without a camera, and scores them one step and in closed loop beside the recipe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from lerobot_dvrk.core.schema import ARM1_POSE, CAMERAS, SETPOINT

EXPERIMENTS = {
    1: "Feed-forward CNN per backbone, six views pooled",
    2: "Train on five cameras, test on the sixth",
    3: "Feed-forward vs recurrent (RNN, GRU, LSTM), six views pooled",
    4: "Calibration-augmented feed-forward CNN on held-out cameras 1, 3 and 5",
    5: "The recipe taken apart: one change a run (constant images)",
    6: "Closed loop: the policies driving the simulated dVRK over whole test trials",
    7: "LeRobot's ACT and Diffusion Policy: absolute and relative actions, with and without a camera",
}
CLOSED_LOOP = 6
LEROBOT_POLICIES = 7
IN_CLOSED_LOOP = (CLOSED_LOOP, LEROBOT_POLICIES)
"""The experiments whose rows also drive the simulated dVRK over the test trials."""
LEROBOT_EXTRA_STATE = (SETPOINT, ARM1_POSE)
"""What ACT and Diffusion read besides arm 2's pose (their `observation.environment_state`): what the
recipe reads, the setpoint and arm 1."""
RELATIVE_FRAME = "tool"
"""The frame of experiment 7's relative actions (docs/policies.md: the motion as the instrument sees it)."""
CALIBRATION_HOLDOUTS = ("p1_left", "p2_left", "p3_left")
"""Cameras 1, 3 and 5 in the paper's numbering."""

PAPER_INPUTS = (
    ("use_setpoint", "false"),
    ("use_arm1", "false"),
    ("use_lr_schedule", "false"),
    ("optimizer_lr", "0.001"),
)
"""The paper's experiments read the image and the current state only and train with a constant Adam
rate of 1e-3: they stay a reproduction, whatever the policies' defaults are."""

RECIPE_ABLATIONS: dict[str, tuple[tuple[str, str], ...]] = {
    "without arm 1": (("use_arm1", "false"),),
    "without the setpoint (state history only)": (("use_setpoint", "false"), ("use_arm1", "false")),
    "no hidden layer in the kinematic head": (("kinematic_dims", "[]"),),
    "MAE (l1) loss": (("loss", "l1"),),
    "MSE loss": (("loss", "mse"),),
    "constant learning rate": (("use_lr_schedule", "false"),),
    "window of 2 frames": (("n_obs_steps", "2"),),
    "window of 8 frames": (("n_obs_steps", "8"),),
}
"""Experiment 5: label -> the one change from the recipe (with constant images, first recipe seed)."""

ONE_STEP_TRAINING: tuple[tuple[str, str], ...] = (
    ("drift_prob", "0"),
    ("setpoint_dropout", "0"),
    ("change_weight", "0"),
)
"""The recipe trained one step at a time only: every part of the training against drift switched off."""
DRIFT_TRAINING: tuple[tuple[str, str], ...] = (
    ("drift_offset_m", "0.0001"),
    ("drift_command_noise_m", "0.00005"),
    ("drift_prob", "0.5"),
)
"""The recipe trained against drift (docs/policies.md: off-path windows along the follow model)."""

RECIPE_GROUPS = {"with images": (), "images constant": (("use_images", "false"),)}
"""The recipe (dvrk_lstm as configured by default: setpoint, arm 1, kinematic head) with its images,
and the same with every image replaced by a constant grey: what vision adds, measured."""


@dataclass(frozen=True)
class Budget:
    """Training length: a fixed number of steps, or epochs over the training frames."""

    batch_size: int
    steps: int | None = None
    epochs: float | None = None

    def steps_for(self, train_frames: int) -> int:
        if self.steps is not None:
            return self.steps
        return max(1, math.ceil(self.epochs * train_frames / self.batch_size))

    def describe(self) -> str:
        length = f"{self.steps} steps" if self.steps is not None else f"{self.epochs:g} epochs"
        return f"{length}, batch {self.batch_size}"


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    device: str
    image_size: int
    camera_mode: str
    main_encoder: str
    """Encoder of experiments 2-4."""
    backbones: tuple[tuple[str, str], ...]
    """Experiment 1: (the paper's name, this package's encoder)."""
    cnn: Budget
    recurrent: Budget
    n_obs_steps: int
    num_workers: int
    vcodec: str
    """Codec of the conversion `reproduce --raw-dir` runs (decoding speed matters on a CPU)."""
    encoder_budgets: tuple[tuple[str, Budget], ...] = ()
    """Feed-forward budgets of the encoders that cannot afford `cnn`'s (the big backbones on a CPU)."""
    pooled_eval_cameras: tuple[str, ...] = CAMERAS
    extra_policy_args: tuple[tuple[str, str], ...] = ()
    """Settings of every paper run (not of the recipe's)."""
    recipe: Budget = Budget(batch_size=256, steps=1000)
    """Training of each recipe run (experiment 3's extra rows)."""
    recipe_image_size: int | None = None
    """Input size of the recipe runs (None: `image_size`); they read `pooled_eval_cameras` only."""
    recipe_seeds: tuple[int, ...] = (1000, 1001, 1002)
    """lerobot-train `--seed`s of the recipe runs: each group is trained once per seed."""
    train_threads: int | None = None
    """torch threads of each training process (OMP_NUM_THREADS; None: torch's default)."""
    lerobot_policies: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()
    """Experiment 7: LeRobot policy type -> its `--policy.<key>=<value>` settings (model size, chunk)."""
    lerobot_budget: Budget = Budget(batch_size=8, steps=100_000)
    """Training of each ACT and Diffusion run."""
    lerobot_frame: tuple[int, int] | None = None
    """(height, width) the camera frames are resized to for ACT and Diffusion (None: as recorded)."""

    def budget(self, run: Run) -> Budget:
        if run.group == LEROBOT_GROUP:
            return self.lerobot_budget
        if run.group in (*RECIPE_GROUPS, "ablation", "closed loop"):
            return self.recipe
        if run.policy_type != "dvrk_cnn":
            return self.recurrent
        return dict(self.encoder_budgets).get(run.encoder, self.cnn)


PAPER_BACKBONES = (
    ("custom CNN", "paper_cnn"),
    ("AlexNet", "alexnet"),
    ("VGG19", "vgg19"),
    ("MobileNet", "mobilenet_v2"),
)

LEROBOT_GROUP = "lerobot"
"""The group of experiment 7's ACT and Diffusion rows."""
CPU_ACT = (
    ("dim_model", "128"),
    ("n_heads", "4"),
    ("dim_feedforward", "512"),
    ("n_encoder_layers", "2"),
    ("n_decoder_layers", "1"),
    ("chunk_size", "10"),
    ("n_action_steps", "2"),
    ("optimizer_lr", "0.0001"),
)
"""ACT a CPU trains in minutes (docs/policies.md); 1e-4 instead of LeRobot's 1e-5 for a run of
hundreds of steps rather than LeRobot's hundred thousand."""
CPU_DIFFUSION = (
    ("horizon", "8"),
    ("n_action_steps", "4"),
    ("drop_n_last_frames", "3"),
    ("down_dims", "[64,128]"),
    ("num_inference_steps", "10"),
    ("scheduler_warmup_steps", "50"),
)
"""Diffusion Policy a CPU trains in minutes; a warm-up of 50 steps instead of LeRobot's 500, which
would be most of the run."""
TINY_ACT = (
    ("dim_model", "16"),
    ("n_heads", "2"),
    ("dim_feedforward", "32"),
    ("n_encoder_layers", "1"),
    ("n_decoder_layers", "1"),
    ("chunk_size", "4"),
    ("n_action_steps", "2"),
)
TINY_DIFFUSION = (
    ("down_dims", "[16,32]"),
    ("horizon", "8"),
    ("n_action_steps", "4"),
    ("drop_n_last_frames", "3"),
    ("spatial_softmax_num_keypoints", "8"),
    ("diffusion_step_embed_dim", "16"),
    ("num_inference_steps", "2"),
)

PRESETS: dict[str, Preset] = {
    "paper": Preset(
        name="paper",
        description=(
            "The paper's settings, for a GPU: 224x224 inputs, every view of an item its own sample "
            "(the pooled data set), Adam 1e-3; CNNs 7 epochs (the authors' script), recurrent models "
            "40 epochs (the authors' maximum; they stopped early with patience 5, LeRobot has no early "
            "stopping), window of 4 frames. Batch 6 items = 36 samples (the authors: 32). The recipe rows "
            "of experiment 3: dvrk_lstm as configured by default, 1000 steps of batch 256, three seeds, "
            "with its images and with constant images. Experiment 7: ACT (chunks of 20, 4 served) and "
            "Diffusion Policy (horizon 16, 8 served) at LeRobot's other defaults, 100000 steps of batch 8, "
            "frames at 120x152."
        ),
        device="cuda",
        image_size=224,
        camera_mode="all",
        main_encoder="paper_cnn",
        backbones=(*PAPER_BACKBONES, ("ResNet", "resnet50")),
        cnn=Budget(batch_size=6, epochs=7),
        recurrent=Budget(batch_size=6, epochs=40),
        n_obs_steps=4,
        num_workers=8,
        vcodec="libsvtav1",
        pooled_eval_cameras=CAMERAS,
        lerobot_policies=(
            ("act", (("chunk_size", "20"), ("n_action_steps", "4"))),
            ("diffusion", (("horizon", "16"), ("n_action_steps", "8"), ("drop_n_last_frames", "7"))),
        ),
        lerobot_budget=Budget(batch_size=8, steps=100_000),
        lerobot_frame=(120, 152),
    ),
    "cpu": Preset(
        name="cpu",
        description=(
            "Sized for about an hour on 2 CPU cores over trials 1-30 (experiments 1-4), every run training "
            "from a frame cache with one torch thread (and two data-loading workers): 64x64 inputs; one "
            "random view per item (the views are still pooled over the data set); the CPU encoder "
            "`small_cnn` for experiments 2-4; ResNet18 for the paper's ResNet; feed-forward `small_cnn` "
            "1000 steps of batch 32 (about 7 epochs of the 25 training trials; the paper: 7), AlexNet 1000,"
            " MobileNetV2 500 and ResNet18 300 steps of batch 32, the VGG-sized custom CNN and VGG19 200 "
            "steps of batch 8; recurrent models 1500 steps of batch 32 over a 4-frame window, trained with "
            "MSE instead of the paper's MAE; pooled models evaluated on the three left cameras (one per "
            "stereo pair) instead of all six. The recipe rows of experiment 3: dvrk_lstm as configured by "
            "default on the three left cameras at 32x32, 1000 steps of batch 256, three seeds, with its "
            "images and with constant images. Experiment 7: ACT (dim 128, 2 encoder layers and 1 decoder "
            "layer, chunks of 10, 2 served, learning rate 1e-4) and Diffusion Policy (U-Net 64-128, "
            "horizon 8, 4 served, 10 denoising steps, warm-up 50), ResNet18 from random weights, one "
            "camera (p1_left) at 48x60 or none, 400 steps of batch 32, torch's default threads, frames "
            "decoded by LeRobot. h264 videos when reproduce converts (--raw-dir)."
        ),
        device="cpu",
        image_size=64,
        camera_mode="random",
        main_encoder="small_cnn",
        backbones=(*PAPER_BACKBONES, ("ResNet", "resnet18")),
        cnn=Budget(batch_size=32, steps=1000),
        recurrent=Budget(batch_size=32, steps=1500),
        n_obs_steps=4,
        num_workers=2,
        vcodec="h264",
        encoder_budgets=(
            ("paper_cnn", Budget(batch_size=8, steps=200)),
            ("vgg19", Budget(batch_size=8, steps=200)),
            ("mobilenet_v2", Budget(batch_size=32, steps=500)),
            ("resnet18", Budget(batch_size=32, steps=300)),
        ),
        pooled_eval_cameras=("p1_left", "p2_left", "p3_left"),
        extra_policy_args=(("loss", "mse"),),
        recipe_image_size=32,
        train_threads=1,
        lerobot_policies=(
            ("act", CPU_ACT),
            ("diffusion", CPU_DIFFUSION),
        ),
        lerobot_budget=Budget(batch_size=32, steps=400),
        lerobot_frame=(48, 60),
    ),
    "tiny": Preset(
        name="tiny",
        description=(
            "A smoke test on synthetic data: 64x64 inputs (the recipe's 32x32), 2 steps of batch 2, one "
            "recipe seed, one camera evaluated."
        ),
        device="cpu",
        image_size=64,
        camera_mode="random",
        main_encoder="small_cnn",
        backbones=(*PAPER_BACKBONES, ("ResNet", "resnet18")),
        cnn=Budget(batch_size=2, steps=2),
        recurrent=Budget(batch_size=2, steps=2),
        n_obs_steps=2,
        num_workers=0,
        vcodec="h264",
        pooled_eval_cameras=("p2_left",),
        recipe=Budget(batch_size=2, steps=2),
        recipe_image_size=32,
        recipe_seeds=(1000,),
        lerobot_policies=(
            ("act", TINY_ACT),
            ("diffusion", TINY_DIFFUSION),
        ),
        lerobot_budget=Budget(batch_size=2, steps=2),
        lerobot_frame=(32, 40),
    ),
}


@dataclass(frozen=True)
class Run:
    """One trained policy (or one reused) and the cameras it is evaluated on."""

    name: str
    experiment: int
    label: str
    policy_type: str
    encoder: str
    policy_args: tuple[tuple[str, str], ...] = ()
    eval_cameras: tuple[str, ...] = ()
    encoder_from: str | None = None
    """A run whose trained dvrk_cnn initialises (and freezes) this run's latent encoder."""
    reuse: str | None = None
    """A run of another experiment whose policy is exactly this row's: evaluated, not retrained."""
    group: str | None = None
    """None for the paper's rows (trained with PAPER_INPUTS); a RECIPE_GROUPS key for the recipe's,
    "ablation" for experiment 5's, "defaults" for a type trained as configured by default."""
    seed: int | None = None
    """lerobot-train `--seed` (None: its default)."""
    image_size: int | None = None
    """Input size, where the run's differs from the preset's."""
    processor_options: tuple[str, ...] | None = None
    """For a LeRobot policy (ACT, Diffusion): the options of lerobot_dvrk.training.processor_train it
    trains with (cameras, resize, extra state, relative actions); None for the dvrk policies."""


def plan_runs(preset: Preset, experiments: list[int]) -> list[Run]:
    """Every run of the chosen experiments, in an order where a run's dependencies come first."""
    unknown = sorted(set(experiments) - set(EXPERIMENTS))
    if unknown:
        raise ValueError(f"unknown experiment(s) {unknown}; choose from {sorted(EXPERIMENTS)}")
    pooled = preset.pooled_eval_cameras
    runs: list[Run] = []
    if 1 in experiments:
        for label, encoder in preset.backbones:
            runs.append(Run(f"exp1_{encoder}", 1, label, "dvrk_cnn", encoder, eval_cameras=pooled))
    if 2 in experiments:
        for camera in CAMERAS:
            runs.append(
                Run(
                    f"exp2_holdout_{camera}",
                    2,
                    f"held-out {camera}",
                    "dvrk_cnn",
                    preset.main_encoder,
                    (("holdout_camera", camera),),
                    (camera,),
                )
            )
    if 3 in experiments:
        cnn_name = f"exp1_{preset.main_encoder}"
        reuse = cnn_name if 1 in experiments and any(r.name == cnn_name for r in runs) else None
        feed_forward = "exp3_dvrk_cnn"
        runs.append(
            Run(feed_forward, 3, "feed-forward CNN", "dvrk_cnn", preset.main_encoder, (), pooled, reuse=reuse)
        )
        for policy_type, label in (("dvrk_rnn", "RNN"), ("dvrk_gru", "GRU"), ("dvrk_lstm", "LSTM")):
            runs.append(
                Run(
                    f"exp3_{policy_type}",
                    3,
                    label,
                    policy_type,
                    preset.main_encoder,
                    (("n_obs_steps", str(preset.n_obs_steps)), ("freeze_encoder", "true")),
                    pooled,
                    encoder_from=feed_forward,
                )
            )
    if 3 in experiments:
        runs += recipe_runs(preset)
    if 4 in experiments:
        for camera in CALIBRATION_HOLDOUTS:
            runs.append(
                Run(
                    f"exp4_calibrated_holdout_{camera}",
                    4,
                    f"held-out {camera}, with calibration",
                    "dvrk_cnn",
                    preset.main_encoder,
                    (("holdout_camera", camera), ("use_calibration", "true")),
                    (camera,),
                )
            )
    if 5 in experiments:
        runs += ablation_runs(preset, reuse_recipe=3 in experiments)
    if CLOSED_LOOP in experiments:
        runs += closed_loop_runs(preset, reuse=3 in experiments)
    if LEROBOT_POLICIES in experiments:
        runs += lerobot_policy_runs(preset, with_closed_loop=CLOSED_LOOP in experiments)
    return [r if r.group else replace(r, policy_args=(*PAPER_INPUTS, *r.policy_args)) for r in runs]


def recipe_runs(preset: Preset) -> list[Run]:
    """Experiment 3's extra rows: the feed-forward CNN as configured by default (it reads the setpoint
    at t), then each recipe group once per seed, on the pooled cameras (one, when the images are
    constant: the camera then changes nothing)."""
    cameras = preset.pooled_eval_cameras
    runs = [
        Run(
            "exp3_cnn_defaults",
            3,
            "feed-forward CNN as configured by default (+ setpoint at t)",
            "dvrk_cnn",
            preset.main_encoder,
            (),
            cameras,
            group="defaults",
            seed=preset.recipe_seeds[0],
        )
    ]
    for group, args in RECIPE_GROUPS.items():
        blind = bool(args)
        for seed in preset.recipe_seeds:
            runs.append(
                Run(
                    f"exp3_recipe_{'blind' if blind else 'images'}_seed{seed}",
                    3,
                    f"recipe: LSTM + setpoint, {group} (seed {seed})",
                    "dvrk_lstm",
                    preset.main_encoder,
                    (_cameras_setting(cameras), *args),
                    cameras[:1] if blind else cameras,
                    group=group,
                    seed=seed,
                    image_size=preset.recipe_image_size,
                )
            )
    return runs


def ablation_runs(preset: Preset, reuse_recipe: bool) -> list[Run]:
    """Experiment 5: the recipe with constant images (the first seed's; reused from experiment 3 when
    it runs too), then each change of RECIPE_ABLATIONS on its own."""
    seed, camera = preset.recipe_seeds[0], preset.pooled_eval_cameras[:1]
    base = (_cameras_setting(preset.pooled_eval_cameras), ("use_images", "false"))
    reference = f"exp3_recipe_blind_seed{seed}" if reuse_recipe else None
    runs = [
        Run(
            "exp5_recipe",
            5,
            "the recipe, images constant",
            "dvrk_lstm",
            preset.main_encoder,
            base,
            camera,
            reuse=reference,
            group="ablation",
            seed=seed,
            image_size=preset.recipe_image_size,
        )
    ]
    for index, (label, change) in enumerate(RECIPE_ABLATIONS.items(), start=1):
        runs.append(
            Run(
                f"exp5_change{index}",
                5,
                label,
                "dvrk_lstm",
                preset.main_encoder,
                (*base, *change),
                camera,
                group="ablation",
                seed=seed,
                image_size=preset.recipe_image_size,
            )
        )
    return runs


def closed_loop_runs(preset: Preset, reuse: bool) -> list[Run]:
    """Experiment 6: the recipe trained one step at a time and trained against drift, each with its
    images and with constant images (first recipe seed), and the paper's LSTM (its best row on the
    one-step figures, two-stage on the feed-forward CNN), each driving the sim over the test trials.

    With experiment 3 in the plan its checkpoints are reused: the recipe rows as configured by default,
    the paper's CNN and LSTM."""
    seed, cameras = preset.recipe_seeds[0], preset.pooled_eval_cameras
    runs = []
    for name, label, training in (
        ("recipe", "the recipe, trained one step at a time", ONE_STEP_TRAINING),
        ("drift", "the recipe trained against drift", DRIFT_TRAINING),
    ):
        for group, images in RECIPE_GROUPS.items():
            blind = bool(images)
            reference = f"exp3_recipe_{'blind' if blind else 'images'}_seed{seed}"
            runs.append(
                Run(
                    f"exp6_{name}_{'blind' if blind else 'images'}",
                    CLOSED_LOOP,
                    f"{label}, {group}",
                    "dvrk_lstm",
                    preset.main_encoder,
                    (_cameras_setting(cameras), *images, *training),
                    cameras[:1],
                    reuse=reference if reuse and training == recipe_training() else None,
                    group="closed loop",
                    seed=seed,
                    image_size=preset.recipe_image_size,
                )
            )
    feed_forward = "exp3_dvrk_cnn" if reuse else "exp6_paper_cnn"
    if not reuse:
        runs.append(
            Run(
                feed_forward,
                CLOSED_LOOP,
                "the paper's feed-forward CNN",
                "dvrk_cnn",
                preset.main_encoder,
                (),
                cameras[:1],
            )
        )
    runs.append(
        Run(
            "exp6_paper_lstm",
            CLOSED_LOOP,
            "the paper's LSTM (two-stage)",
            "dvrk_lstm",
            preset.main_encoder,
            (("n_obs_steps", str(preset.n_obs_steps)), ("freeze_encoder", "true")),
            cameras[:1],
            encoder_from=None if reuse else feed_forward,
            reuse="exp3_dvrk_lstm" if reuse else None,
        )
    )
    return runs


def lerobot_policy_runs(preset: Preset, with_closed_loop: bool) -> list[Run]:
    """Experiment 7: each of the preset's LeRobot policies with absolute and relative actions, each
    reading arm 2's pose and LEROBOT_EXTRA_STATE with one camera (the first pooled one) and with none,
    first recipe seed; beside them the recipe trained one step at a time, with its images and with
    constant images (experiment 6's rows when it runs too)."""
    seed, camera = preset.recipe_seeds[0], preset.pooled_eval_cameras[0]
    runs = []
    for policy_type, settings in preset.lerobot_policies:
        for relative in (False, True):
            for images in (True, False):
                options = ["--cameras", camera] if images else []
                args = [("pretrained_backbone_weights", "null"), *settings]
                if images and preset.lerobot_frame is not None:
                    frame = ",".join(map(str, preset.lerobot_frame))
                    if policy_type == "diffusion":  # a window of frames: its own resize option
                        args.append(("resize_shape", f"[{frame}]"))
                    else:
                        options += ["--resize", frame]
                options += ["--extra-state", ",".join(LEROBOT_EXTRA_STATE)]
                options += ["--relative-actions", RELATIVE_FRAME] if relative else []
                actions = "relative" if relative else "absolute"
                sees = f"camera {camera}" if images else "no camera"
                runs.append(
                    Run(
                        f"exp7_{policy_type}_{actions}_{'images' if images else 'blind'}",
                        LEROBOT_POLICIES,
                        f"{_LEROBOT_NAMES.get(policy_type, policy_type)}, {actions} actions, {sees}",
                        policy_type,
                        "resnet18" if images else "-",
                        tuple(args),
                        group=LEROBOT_GROUP,
                        seed=seed,
                        processor_options=tuple(options),
                    )
                )
    cameras = preset.pooled_eval_cameras
    for group, images in RECIPE_GROUPS.items():
        blind = bool(images)
        name = "blind" if blind else "images"
        runs.append(
            Run(
                f"exp7_recipe_{name}",
                LEROBOT_POLICIES,
                f"the recipe (dvrk_lstm), {group}",
                "dvrk_lstm",
                preset.main_encoder,
                (_cameras_setting(cameras), *images, *ONE_STEP_TRAINING),
                cameras[:1],
                reuse=f"exp6_recipe_{name}" if with_closed_loop else None,
                group="closed loop",
                seed=seed,
                image_size=preset.recipe_image_size,
            )
        )
    return runs


_LEROBOT_NAMES = {"act": "ACT", "diffusion": "Diffusion Policy"}


def recipe_training() -> tuple[tuple[str, str], ...]:
    """The training settings `dvrk_lstm` has by default, as one of ONE_STEP_TRAINING or
    DRIFT_TRAINING: which closed-loop row experiment 3's recipe rows are."""
    from lerobot_policy_dvrk.configuration_dvrk import DvrkLstmConfig

    defaults = DvrkLstmConfig()
    drift = all(float(getattr(defaults, key)) == float(value) for key, value in DRIFT_TRAINING)
    return DRIFT_TRAINING if drift else ONE_STEP_TRAINING


def _cameras_setting(cameras: tuple[str, ...]) -> tuple[str, str]:
    """The `--policy.cameras` setting that trains on `cameras` (lerobot-train's list syntax)."""
    return ("cameras", f"[{','.join(cameras)}]")
