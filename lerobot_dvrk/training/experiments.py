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
the recipe trained against drift and the paper's best row, over whole test trials in closed loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from lerobot_dvrk.core.schema import CAMERAS

EXPERIMENTS = {
    1: "Feed-forward CNN per backbone, six views pooled",
    2: "Train on five cameras, test on the sixth",
    3: "Feed-forward vs recurrent (RNN, GRU, LSTM), six views pooled",
    4: "Calibration-augmented feed-forward CNN on held-out cameras 1, 3 and 5",
    5: "The recipe taken apart: one change a run (constant images)",
    6: "Closed loop: the policies driving the simulated dVRK over whole test trials",
}
CLOSED_LOOP = 6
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

    def budget(self, run: Run) -> Budget:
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

PRESETS: dict[str, Preset] = {
    "paper": Preset(
        name="paper",
        description=(
            "The paper's settings, for a GPU: 224x224 inputs, every view of an item its own sample "
            "(the pooled data set), Adam 1e-3; CNNs 7 epochs (the authors' script), recurrent models "
            "40 epochs (the authors' maximum; they stopped early with patience 5, LeRobot has no early "
            "stopping), window of 4 frames. Batch 6 items = 36 samples (the authors: 32). The recipe rows "
            "of experiment 3: dvrk_lstm as configured by default, 1000 steps of batch 256, three seeds, "
            "with its images and with constant images."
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
            "images and with constant images. h264 videos when reproduce converts (--raw-dir)."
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
