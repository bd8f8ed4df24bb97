"""`lerobot-dvrk push`: publish a converted dataset so that `LeRobotDataset(repo_id)` loads it.

LeRobot 0.4.4 downloads the revision tagged with its codebase version (`v3.0`), so a push is:
create the dataset repo, commit the dataset folder and its card in one commit (deleting files a
previous push left that the local dataset no longer has), then point the `v3.0` tag at that commit.

This follows LeRobotDataset.push_to_hub's steps but not its code, for two reasons: it overwrites the
dataset's README.md with LeRobot's generic card, and it pushes that card with DatasetCard.push_to_hub,
whose YAML check posts to https://huggingface.co whatever HF_ENDPOINT says. Here the converter's
README.md is the card (LeRobot's generic card when there is none), sent in the same commit, so the
Hub validates it through the endpoint in use. Nothing under the dataset root is ever written.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from huggingface_hub import CommitOperationAdd, CommitOperationDelete, HfApi
from huggingface_hub.errors import HfHubHTTPError, RevisionNotFoundError
from huggingface_hub.utils import DEFAULT_IGNORE_PATTERNS, filter_repo_objects

from lerobot_dvrk.core.lerobot_compat.datasets import (
    CODEBASE_VERSION,
    INFO_PATH,
    create_lerobot_dataset_card,
    load_info,
)
from lerobot_dvrk_conversion.errors import HubPushError

CARD = "README.md"
LICENSE = "apache-2.0"
"""The d-lfd release's licence (Apache-2.0), as a Hub licence identifier."""

IGNORED = ["images/", *DEFAULT_IGNORE_PATTERNS]
"""As LeRobot's own push: never the temporary PNG frames LeRobot encodes videos from."""

try:  # huggingface_hub >= 1.0 talks HTTP through the client it exports: httpx (1.x), httpx2 (2.x)
    from huggingface_hub.utils import httpx as _http

    NETWORK_ERRORS: tuple[type[Exception], ...] = (_http.HTTPError,)
except ImportError:  # 0.x, through requests
    import requests

    NETWORK_ERRORS = (requests.RequestException,)
"""What a request that got no answer raises (connection refused or reset, timed out)."""

KEPT_ON_HUB = {".gitattributes"}
"""Remote files a push never deletes (the Hub refuses to)."""


@dataclass(frozen=True)
class PushResult:
    repo_id: str
    endpoint: str
    commit: str
    commit_url: str
    tag: str


def dataset_files(root: Path) -> dict[str, Path]:
    """path in repo -> local file, for every file of the dataset that is published."""
    local = {path.relative_to(root).as_posix(): path for path in sorted(root.rglob("*")) if path.is_file()}
    return {rel: local[rel] for rel in filter_repo_objects(local, ignore_patterns=IGNORED)}


def default_card(repo_id: str, root: Path) -> bytes:
    """LeRobot's generic dataset card, for a dataset without the converter's README.md."""
    info = load_info(root)  # a dict under LeRobot 0.4, a DatasetInfo under 0.6: as the card wants it
    return str(create_lerobot_dataset_card(dataset_info=info, license=LICENSE, repo_id=repo_id)).encode()


def _local_info(root: Path) -> dict:
    """meta/info.json as a plain dict, checked to be of the format LeRobot loads."""
    if not (root / INFO_PATH).is_file():
        raise HubPushError(f"{root} is not a LeRobot dataset: {root / INFO_PATH} is missing")
    try:
        info = json.loads((root / INFO_PATH).read_text())
    except json.JSONDecodeError as e:
        raise HubPushError(f"{root / INFO_PATH} is not valid JSON ({e}): convert the dataset again") from e
    if info.get("codebase_version") != CODEBASE_VERSION:
        raise HubPushError(
            f"{root / INFO_PATH} says codebase_version {info.get('codebase_version')!r}, but LeRobot loads"
            f" {CODEBASE_VERSION} datasets: convert it again before pushing"
        )
    return info


@contextlib.contextmanager
def _step(action: str, consequence: str) -> Iterator[None]:
    """Turn a Hub or network failure into one HubPushError saying what failed and what it left."""
    try:
        yield
    except (HfHubHTTPError, *NETWORK_ERRORS, OSError, ValueError) as e:
        cause = " ".join(str(e).split()) or type(e).__name__
        raise HubPushError(f"{action} failed: {cause}. {consequence}") from e


def push_dataset(
    root: str | Path,
    repo_id: str,
    *,
    private: bool = False,
    commit_message: str | None = None,
) -> PushResult:
    """Push the dataset at `root` to dataset repo `repo_id` and tag the commit `v3.0`.

    The Hub is huggingface_hub's endpoint, $HF_ENDPOINT else https://huggingface.co: the same setting
    `LeRobotDataset(repo_id)` downloads from. (huggingface_hub 0.35 parses the commit URL the Hub
    answers against that setting, so an endpoint passed to HfApi alone breaks create_commit.) The
    token is huggingface_hub's usual one ($HF_TOKEN or `hf auth login`). Raises HubPushError.
    """
    root = Path(root)
    info = _local_info(root)
    api = HfApi()
    where = f"dataset repo {repo_id!r} at {api.endpoint}"
    untouched = f"Nothing was committed; the local dataset at {root} is unchanged."

    with _step(f"creating {where}", untouched):
        api.create_repo(repo_id, repo_type="dataset", private=private, exist_ok=True)
        remote = set(api.list_repo_files(repo_id, repo_type="dataset"))

    files = dataset_files(root)
    operations: list = [CommitOperationAdd(path_in_repo=rel, path_or_fileobj=p) for rel, p in files.items()]
    if CARD not in files:
        operations.append(CommitOperationAdd(path_in_repo=CARD, path_or_fileobj=default_card(repo_id, root)))
    stale = sorted(remote - set(files) - {CARD} - KEPT_ON_HUB)
    operations += [CommitOperationDelete(path_in_repo=rel) for rel in stale]
    message = commit_message or f"Upload {info['total_episodes']} episodes ({info['total_frames']} frames)"
    with _step(f"committing {len(files)} files of {root} to {where}", untouched):
        commit = api.create_commit(repo_id, operations, commit_message=message, repo_type="dataset")

    retag = (
        f"The files are committed ({commit.oid}) but LeRobotDataset({repo_id!r}) loads the {CODEBASE_VERSION}"
        f" tag, so run the push again; the local dataset at {root} is unchanged."
    )
    with _step(f"tagging commit {commit.oid} of {where} as {CODEBASE_VERSION}", retag):
        with contextlib.suppress(RevisionNotFoundError):
            api.delete_tag(repo_id, tag=CODEBASE_VERSION, repo_type="dataset")
        api.create_tag(repo_id, tag=CODEBASE_VERSION, revision=commit.oid, repo_type="dataset")
    return PushResult(repo_id, api.endpoint, commit.oid, commit.commit_url, CODEBASE_VERSION)
