"""The arguments that keep lerobot-train off its experiment tracker are the installed release's own, and
turn every tracker its config has off (the training runs of reproduce, the tests, the benchmarks and
the quickstart pass them)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.runtime import parse_train_config
from lerobot_dvrk.core.lerobot_compat.tracking import TRACKER_OFF_ARGS, TRACKIO_SINCE, tracker_off_args

BASE = ["--dataset.repo_id=local/x", "--policy.type=dvrk_lstm"]
TRACKERS = ("wandb", "trackio")
"""The tracker sections lerobot-train's config has had."""


def trackers(config) -> dict[str, bool]:
    return {name: getattr(config, name).enable for name in TRACKERS if hasattr(config, name)}


def test_the_arguments_turn_every_tracker_of_this_lerobot_train_off():
    assert tracker_off_args(LEROBOT_VERSION) == TRACKER_OFF_ARGS
    off = trackers(parse_train_config([*BASE, *TRACKER_OFF_ARGS]))
    assert off and not any(off.values()), off
    if LEROBOT_VERSION >= TRACKIO_SINCE:  # Trackio is on unless told otherwise
        assert trackers(parse_train_config(BASE)) == {"trackio": True}


def test_the_other_trackers_arguments_are_not_this_lerobot_trains():
    other = tracker_off_args("0.6" if LEROBOT_VERSION >= TRACKIO_SINCE else "0.7")
    assert other != TRACKER_OFF_ARGS
    with pytest.raises(SystemExit):
        parse_train_config([*BASE, *other])


def test_the_module_prints_them_without_importing_lerobot_or_torch():
    code = (
        "import runpy, sys\n"
        "runpy.run_module('lerobot_dvrk.core.lerobot_compat.tracking', run_name='__main__')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('lerobot', 'torch')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    *printed, imported = done.stdout.splitlines()
    assert tuple(printed) == TRACKER_OFF_ARGS and imported == "[]"
