"""A dvrk_lstm checkpoint saved under one supported LeRobot, loaded under another.

One tiny `lerobot-train` run in this venv (the lstm_checkpoint fixture) and one in each other venv
(helpers.other_lerobot: the tests run once per other venv); each checkpoint is loaded as lerobot-eval
loads it and stepped on the same frames under both releases (helpers/cross_version.py). The older
release's checkpoint acts the same under the newer; the newer's is refused by the older, with a
CheckpointVersionError that names each field its config.json has that the older lacks
(CONFIG_FIELDS_ADDED: `pretrained_revision` from 0.6 on, `dtype` from 0.7 on) and the releases.
The same holds for LeRobot's ACT and Diffusion Policy trained with this package's steps (relative
actions, extra state, resize) where both releases have the relative-action pair (0.6 on).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import cross_version
from helpers.lerobot_cli import LSTM, REPO_ID, dataset_args, pretrained, tiny_args
from helpers.lerobot_policies import relative_act, relative_diffusion
from helpers.other_lerobot import finish, other_lerobot  # noqa: F401 (fixture)
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.runtime import CONFIG_FIELDS_ADDED

pytestmark = pytest.mark.slow

STEPS = 2
"""As the lstm_checkpoint fixture's run."""


@pytest.fixture(scope="module")
def actions(other_lerobot, synthetic_dataset, tmp_path_factory, request):  # noqa: F811 (fixture)
    """{(training release, loading release): the actions, or the refusal's message}."""
    work = tmp_path_factory.mktemp("cross_version_checkpoint")
    this, other = str(LEROBOT_VERSION), other_lerobot.version
    run = work / f"trained_by_{other}"
    training = other_lerobot.start(
        "lerobot-train",
        "--policy.device=cpu",
        *LSTM,
        *dataset_args(synthetic_dataset),
        *tiny_args(other),
        f"--steps={STEPS}",
        f"--output_dir={run}",
        cwd=work,
    )
    # This venv's run (the lstm_checkpoint fixture), trained meanwhile unless a test already did.
    checkpoints = {this: request.getfixturevalue("lstm_checkpoint")}
    finish(training)
    checkpoints[other] = pretrained(run, STEPS)
    return _stepped_under_both(other_lerobot, checkpoints, synthetic_dataset, work)


def _stepped_under_both(other, checkpoints: dict[str, Path], root: Path, work: Path) -> dict:
    """{(training release, loading release): actions or refusal} of each release's checkpoint, stepped
    in this venv and in the `other` one (side by side)."""
    this = str(LEROBOT_VERSION)
    jobs = [
        {"what": "actions", "checkpoint": str(path), "root": str(root), "repo_id": REPO_ID, "out": str(out)}
        for out, path in ((work / f"{trainer}.npz", path) for trainer, path in checkpoints.items())
    ]
    (work / "jobs.json").write_text(json.dumps(jobs))
    loading = other.start(Path(cross_version.__file__), work / "jobs.json", cwd=work)
    found = {}
    for job, trainer in zip(jobs, checkpoints, strict=True):
        cross_version.run_job({**job, "out": str(work / f"{trainer}_here.npz")})
        found[trainer, this] = _load(work / f"{trainer}_here.npz", this)
    finish(loading)
    for trainer in checkpoints:
        found[trainer, other.version] = _load(work / f"{trainer}.npz", other.version)
    return found


def _load(path: Path, reader: str) -> np.ndarray | str:
    with np.load(path) as saved:
        assert str(saved["lerobot_version"]) == reader
        return str(saved["error"]) if "error" in saved else saved["actions"]


def _older_newer(actions) -> tuple[str, str]:
    older, newer = sorted({trainer for trainer, _ in actions}, key=Version)
    return older, newer


def test_each_release_steps_its_own_checkpoint(actions):
    for version in _older_newer(actions):
        own = actions[version, version]
        assert isinstance(own, np.ndarray) and own.shape == (cross_version.STEPS, 7)
        assert np.isfinite(own).all()


def test_the_older_releases_checkpoint_acts_the_same_under_the_newer(actions):
    older, newer = _older_newer(actions)
    assert isinstance(actions[older, newer], np.ndarray), actions[older, newer]
    np.testing.assert_allclose(actions[older, newer], actions[older, older], rtol=0, atol=1e-6)
    moved = np.abs(np.diff(actions[older, older], axis=0)).max()
    assert moved > 1e-6  # the actions follow the frames: the comparison is not of constants


def test_the_newer_releases_checkpoint_is_refused_by_the_older_naming_each_new_field(actions):
    older, newer = _older_newer(actions)
    message = actions[newer, older]
    assert isinstance(message, str), f"a checkpoint of LeRobot {newer} loaded in {older}: update the docs"
    added = {f: r for f, r in CONFIG_FIELDS_ADDED.items() if Version(older) < Version(r) <= Version(newer)}
    assert added, f"no config field added between {older} and {newer}: why was it refused? {message}"
    for field, release in added.items():
        assert f"{field} (added in LeRobot {release})" in message
    latest = max(added.values(), key=Version)
    assert f"saved with LeRobot >= {latest}" in message and f"installed LeRobot {older}" in message


EXTRA_STATE = "--extra-state=observation.arm2.setpoint"
LEROBOT_POLICIES = {
    "act": (*relative_act(EXTRA_STATE, chunk_size=6), "--policy.n_action_steps=3"),
    "diffusion": relative_diffusion(EXTRA_STATE, horizon=8, n_action_steps=4),
}
"""LeRobot's ACT and Diffusion with this package's steps (extra state, resize, relative actions): their
processors' saved steps cross releases too. Chunks of 3 (ACT) or 4 (Diffusion, sampled from the same
seed under both releases) served from one anchor over the 12 control steps."""
RELATIVE_SINCE = Version("0.6")
"""The first LeRobot with a relative/absolute action pair to build on (docs/policies.md)."""


def _start_training(
    python: Path, policy: str, release: str, root: Path, run: Path, cwd: Path
) -> subprocess.Popen:
    """lerobot-train of `policy` with this package's steps, in the venv of `python` (LeRobot `release`)."""
    args = [*LEROBOT_POLICIES[policy], "--policy.device=cpu", *dataset_args(root), f"--steps={STEPS}"]
    args += [
        f"--output_dir={run}",
        *(a for a in tiny_args(release) if not a.startswith("--policy.image_size")),
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [str(python), *args], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


@pytest.fixture(scope="module", params=list(LEROBOT_POLICIES))
def relative_actions(request, other_lerobot, synthetic_dataset, tmp_path_factory):  # noqa: F811 (fixture)
    """{(training release, loading release): the actions of a relative ACT or Diffusion Policy, or the
    refusal's message}."""
    this, other = str(LEROBOT_VERSION), other_lerobot.version
    if min(Version(this), Version(other)) < RELATIVE_SINCE:
        pytest.skip(f"relative actions need LeRobot >= {RELATIVE_SINCE} on both sides ({this}, {other})")
    work = tmp_path_factory.mktemp(f"cross_version_{request.param}")
    runs = {release: work / f"{request.param}_{release}" for release in (this, other)}
    pythons = {this: Path(sys.executable), other: other_lerobot.python}
    for release in (other, this):  # one after the other: two trainings would share two cores
        training = _start_training(
            pythons[release], request.param, release, synthetic_dataset, runs[release], work
        )
        finish(training)
    checkpoints = {release: pretrained(run, STEPS) for release, run in runs.items()}
    return _stepped_under_both(other_lerobot, checkpoints, synthetic_dataset, work)


def test_a_relative_lerobot_policy_of_the_older_release_acts_the_same_under_the_newer(relative_actions):
    older, newer = _older_newer(relative_actions)
    for version in (older, newer):
        own = relative_actions[version, version]
        assert isinstance(own, np.ndarray) and own.shape == (cross_version.STEPS, 7), own
    assert isinstance(relative_actions[older, newer], np.ndarray), relative_actions[older, newer]
    np.testing.assert_allclose(
        relative_actions[older, newer], relative_actions[older, older], rtol=0, atol=1e-6
    )
    moved = np.abs(np.diff(relative_actions[older, older][:, :3], axis=0)).max()
    assert moved > 1e-7  # new chunks start from new measured poses: the comparison is not of constants


def test_a_relative_lerobot_policy_of_the_newer_release_is_refused_by_the_older_naming_each_new_field(
    relative_actions,
):
    older, newer = _older_newer(relative_actions)
    message = relative_actions[newer, older]
    assert isinstance(message, str), f"a checkpoint of LeRobot {newer} loaded in {older}: update the docs"
    for field, release in CONFIG_FIELDS_ADDED.items():
        if Version(older) < Version(release) <= Version(newer):
            assert f"{field} (added in LeRobot {release})" in message
