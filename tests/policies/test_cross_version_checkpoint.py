"""A dvrk_lstm checkpoint saved under one supported LeRobot, loaded under another.

One tiny `lerobot-train` run in this venv (the lstm_checkpoint fixture) and one in each other venv
(helpers.other_lerobot: the tests run once per other venv); each checkpoint is loaded as lerobot-eval
loads it and stepped on the same frames under both releases (helpers/cross_version.py). The older
release's checkpoint acts the same under the newer; the newer's is refused by the older, with a
CheckpointVersionError that names each field its config.json has that the older lacks
(CONFIG_FIELDS_ADDED: `pretrained_revision` from 0.6 on, `dtype` from 0.7 on) and the releases.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import cross_version
from helpers.lerobot_cli import LSTM, REPO_ID, dataset_args, pretrained, tiny_args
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

    root = str(synthetic_dataset)
    jobs = [
        {"what": "actions", "checkpoint": str(path), "root": root, "repo_id": REPO_ID, "out": str(out)}
        for out, path in ((work / f"{trainer}.npz", path) for trainer, path in checkpoints.items())
    ]
    (work / "jobs.json").write_text(json.dumps(jobs))
    loading = other_lerobot.start(Path(cross_version.__file__), work / "jobs.json", cwd=work)
    found = {}
    for job, trainer in zip(jobs, checkpoints, strict=True):
        cross_version.run_job({**job, "out": str(work / f"{trainer}_here.npz")})
        found[trainer, this] = _load(work / f"{trainer}_here.npz", this)
    finish(loading)
    for trainer in checkpoints:
        found[trainer, other] = _load(work / f"{trainer}.npz", other)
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
