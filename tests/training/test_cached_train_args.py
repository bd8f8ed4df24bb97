"""The arguments `lerobot-dvrk train` hands lerobot-train: DataLoader workers sized to the machine."""

from __future__ import annotations

import pytest

from lerobot_dvrk.training import cached_train
from lerobot_dvrk.training.cached_train import with_default_workers


@pytest.mark.parametrize(("cores", "expected"), [(1, 1), (2, 2), (16, 4)])
def test_workers_default_to_lerobots_capped_at_the_usable_cores(monkeypatch, cores, expected):
    monkeypatch.setattr(cached_train, "usable_cores", lambda: cores)
    assert with_default_workers(["--steps=2"]) == ["--steps=2", f"--num_workers={expected}"]


@pytest.mark.parametrize("given", [["--num_workers=7"], ["--num_workers", "7"]])
def test_workers_given_on_the_command_line_are_kept(monkeypatch, given):
    monkeypatch.setattr(cached_train, "usable_cores", lambda: 2)
    assert with_default_workers(["--steps=2", *given]) == ["--steps=2", *given]
