"""End to end on 127.0.0.1: convert -> `lerobot-dvrk push` -> `LeRobotDataset(repo_id)` in a fresh process.

The push goes to the write-API stand-in (tests/helpers/hub/write_api.py), which stores it in the git layout
olah serves; olah (its own venv, offline) then serves it read-only to a fresh process whose HF_HOME
and HF_LEROBOT_HOME are empty, so everything it loads came through the mirror. Both the pushing and
the loading process refuse any connection off 127.0.0.1 and hold no token.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers.hub import loopback_only
from helpers.hub.files import file_hashes
from helpers.hub.load_in_fresh_process import dataset_arrays
from helpers.hub.olah_mirror import OlahMirror, free_port, olah_cli_or_skip
from helpers.hub.write_api import GITATTRIBUTES, HubWriteStandIn
from huggingface_hub import HfApi
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.datasets import CODEBASE_VERSION, LeRobotDataset
from lerobot_dvrk_conversion.hub import HubPushError, push_dataset

pytestmark = [pytest.mark.slow, pytest.mark.every_release]  # each release's huggingface_hub and loader

HUB_PACKAGE_PARENT = Path(loopback_only.__file__).resolve().parents[2]
"""On the fresh processes' PYTHONPATH, so they import the same `helpers.hub` modules."""
REPO_ID = "dvrk-tests/needle_insertion"
UNTAGGED = "dvrk-tests/untagged"
NEVER_PUSHED = "dvrk-tests/never_pushed"
UNTAGGED_LOADS_SINCE = Version("0.7")
"""LeRobot 0.7 loads a repo without any version tag from its main branch (with a warning); earlier
releases refuse it."""


def fresh_env(endpoint: str, home: Path) -> dict[str, str]:
    """A process environment with no Hugging Face state: empty caches, no token, `endpoint` as the Hub."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("HF_") and k != "HUGGING_FACE_HUB_TOKEN"}
    return env | {
        "HF_ENDPOINT": endpoint,
        "HF_HOME": str(home),
        "HF_LEROBOT_HOME": str(home / "lerobot"),
        "HF_HUB_DISABLE_TELEMETRY": "1",
        "HF_HUB_DISABLE_IMPLICIT_TOKEN": "1",
        "NO_PROXY": "127.0.0.1,localhost",
        "PYTHONPATH": os.pathsep.join([str(HUB_PACKAGE_PARENT), env.get("PYTHONPATH", "")]),
    }


def run_checked(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    result = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"{args} failed:\n{result.stdout}\n{result.stderr[-4000:]}"
    return result


def load_in_fresh_process(endpoint: str, workdir: Path, repo_ids: list[str]) -> dict[str, Path]:
    """repo_id -> its .npz (loaded) or .error (failed), from one fresh process loading them in turn."""
    out = workdir / "out"
    out.mkdir(parents=True)
    command = [sys.executable, "-m", "helpers.hub.load_in_fresh_process", str(out), *repo_ids]
    run_checked(command, fresh_env(endpoint, workdir / "hf_home"))
    return {repo_id: next(out.glob(f"{n}.*")) for n, repo_id in enumerate(repo_ids)}


def arrays(result: Path) -> dict[str, np.ndarray]:
    assert result.suffix == ".npz", (
        f"LeRobotDataset(repo_id) failed in the fresh process: {result.read_text()}"
    )
    return dict(np.load(result))


@dataclass
class RoundTrip:
    local: Path
    local_hashes_before: dict[str, str]
    push_output: str
    untagged_push_error: str
    olah_url: str
    loaded: dict[str, Path]


@pytest.fixture(scope="module")
def olah_cli() -> Path:
    return olah_cli_or_skip()


@pytest.fixture(scope="module")
def round_trip(olah_cli, synthetic_dataset, tmp_path_factory) -> Iterator[RoundTrip]:
    """olah first: without it the module skips (or fails under CI) before paying for the conversion."""
    base = tmp_path_factory.mktemp("hub_round_trip")
    hashes = file_hashes(synthetic_dataset)
    with (
        HubWriteStandIn(base / "mirrors") as hub,
        OlahMirror(olah_cli, base / "mirrors", base / "olah") as olah,
    ):
        push_code = (
            "import sys; from helpers.hub import loopback_only; loopback_only.install();"
            " from lerobot_dvrk.cli import main; sys.exit(main(sys.argv[1:]))"
        )
        pushed = run_checked(
            [sys.executable, "-c", push_code, "push", str(synthetic_dataset), "--repo-id", REPO_ID],
            fresh_env(hub.url, base / "push_home"),
        )
        with pytest.MonkeyPatch.context() as patch:
            loopback_only.use_hub(patch, hub.url)
            hub.fail["create_tag"] = 500
            with pytest.raises(HubPushError) as untagged:
                push_dataset(synthetic_dataset, UNTAGGED)
            hub.fail.clear()
        loaded = load_in_fresh_process(olah.url, base / "load", [REPO_ID, NEVER_PUSHED, UNTAGGED])
        yield RoundTrip(
            synthetic_dataset,
            hashes,
            pushed.stdout,
            str(untagged.value),
            olah.url,
            loaded,
        )


def test_the_push_command_pushes_and_tags_through_hf_endpoint(round_trip):
    assert f"pushed to {REPO_ID} at http://127.0.0.1:" in round_trip.push_output
    assert f": {round_trip.local} (" in round_trip.push_output
    assert f"tagged {CODEBASE_VERSION}" in round_trip.push_output


def test_a_fresh_process_downloads_exactly_the_pushed_files_card_included(round_trip):
    root = Path(str(arrays(round_trip.loaded[REPO_ID])["root"]))
    assert root.is_relative_to(round_trip.loaded[REPO_ID].parents[1] / "hf_home"), (
        "loaded from the empty cache"
    )
    expected = round_trip.local_hashes_before | {".gitattributes": hashlib.sha256(GITATTRIBUTES).hexdigest()}
    assert "README.md" in expected
    assert file_hashes(root) == expected


def test_frames_and_vectors_loaded_by_repo_id_equal_the_local_dataset(round_trip):
    loaded = arrays(round_trip.loaded[REPO_ID])
    loaded.pop("root")
    local = dataset_arrays(LeRobotDataset(REPO_ID, root=round_trip.local))

    assert sorted(loaded) == sorted(local)
    assert any(key.startswith("frames/") for key in local) and "column/observation.state" in local
    for key, value in local.items():
        np.testing.assert_array_equal(loaded[key], value, err_msg=key)


def test_the_mirror_serves_the_v3_0_tag_lerobot_resolves(round_trip, monkeypatch):
    loopback_only.guard(monkeypatch)
    refs = HfApi(endpoint=round_trip.olah_url).list_repo_refs(REPO_ID, repo_type="dataset", token=False)
    assert [tag.name for tag in refs.tags] == [CODEBASE_VERSION]
    assert refs.tags[0].target_commit == refs.branches[0].target_commit


def test_the_push_left_the_local_dataset_unchanged(round_trip):
    assert file_hashes(round_trip.local) == round_trip.local_hashes_before


def test_loading_a_repo_that_was_never_pushed_names_the_repo_and_the_endpoint(round_trip):
    error = round_trip.loaded[NEVER_PUSHED].read_text()
    assert f"{round_trip.olah_url}/api/datasets/{NEVER_PUSHED}" in error, error


def test_a_push_whose_tag_failed_says_so_and_what_lerobot_makes_of_the_untagged_repo(round_trip):
    assert round_trip.untagged_push_error.startswith("tagging commit ")
    assert (
        f"'{UNTAGGED}'" in round_trip.untagged_push_error
        and "run the push again" in round_trip.untagged_push_error
    )
    loaded = round_trip.loaded[UNTAGGED]
    if LEROBOT_VERSION < UNTAGGED_LOADS_SINCE:  # LeRobot 0.4.4: RevisionNotFoundError; 0.6: RuntimeError
        error = loaded.read_text() if loaded.suffix == ".error" else f"loaded: {loaded}"
        assert "must be tagged with a codebase version" in error, error
    else:  # the main branch, where the failed push's commit is
        untagged = arrays(loaded)
        pushed = arrays(round_trip.loaded[REPO_ID])
        assert sorted(untagged) == sorted(pushed)
        for key in untagged.keys() - {"root"}:
            np.testing.assert_array_equal(untagged[key], pushed[key], err_msg=key)


def test_loading_from_a_hub_that_is_down_names_the_endpoint_and_the_repo(tmp_path, monkeypatch):
    """In-process (HF_ENDPOINT's effect set directly): no server needed, and no fresh process to pay for."""
    port = free_port()
    loopback_only.use_hub(monkeypatch, f"http://127.0.0.1:{port}")

    with pytest.raises(loopback_only.CONNECTION_ERRORS) as failure:
        LeRobotDataset(REPO_ID, root=tmp_path / "not_downloaded")

    url = str(failure.value.request.url)  # requests and httpx both keep the failed request
    assert url.startswith(f"http://127.0.0.1:{port}/api/datasets/{REPO_ID}/refs"), url
    assert "Connection refused" in str(failure.value), failure.value
