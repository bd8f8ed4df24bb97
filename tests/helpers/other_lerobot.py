"""The project venvs with the other supported LeRobot releases, for the tests that cross versions.

`make test` tells the suite of the default venv the interpreters of the others in $DVRK_OTHER_PYTHONS
(`os.pathsep`-separated), and the other suites an empty list: each pair of releases is then crossed
once, both ways. Without the variable the venvs that `make setup` makes are tried (KNOWN_VENVS). The
`other_lerobot` fixture runs a test once per other venv; it skips, saying why, where there is none.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION

REPO = Path(__file__).resolve().parents[2]
KNOWN_VENVS = (".venv", ".venv-lerobot-0.6", ".venv-lerobot-0.4")


@dataclass(frozen=True)
class OtherLeRobot:
    python: Path
    version: str

    def bin(self, script: str) -> Path:
        """A console script of that venv (lerobot-train, lerobot-dvrk, ...)."""
        return self.python.with_name(script)

    def start(self, program: str | Path, *args: str | Path, cwd: Path) -> subprocess.Popen:
        """Start `program` (a console script of that venv, or a script its interpreter runs) beside
        what this process does meanwhile; `finish` waits for it."""
        command = [str(self.bin(program))] if isinstance(program, str) else [str(self.python), str(program)]
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        return subprocess.Popen(
            [*command, *map(str, args)],
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )


def finish(process: subprocess.Popen, timeout: float = 600) -> str:
    """Wait for a started process; fails the test, with the end of its output, if it exits non-zero."""
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        stdout, stderr = process.communicate()
    assert process.returncode == 0, f"{process.args}:\n{stdout[-2000:]}{stderr[-4000:]}"
    return stdout + stderr


def _probe(python: Path) -> tuple[str, str] | None:
    """(sys.prefix, LeRobot version) of an interpreter, None when it does not run or lacks LeRobot."""
    code = "import importlib.metadata as m, json, sys; print(json.dumps([sys.prefix, m.version('lerobot')]))"
    try:
        done = subprocess.run([str(python), "-c", code], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if done.returncode != 0:
        return None
    prefix, version = json.loads(done.stdout.strip().splitlines()[-1])
    return prefix, version


def other_pythons() -> list[Path]:
    """The interpreters of the other venvs: as $DVRK_OTHER_PYTHONS names them, else those of
    KNOWN_VENVS that exist (this one is recognised and left out when the fixture probes them)."""
    named = os.environ.get("DVRK_OTHER_PYTHONS")
    if named is not None:
        return [Path(p) for p in named.split(os.pathsep) if p]
    return [
        REPO / venv / "bin" / "python" for venv in KNOWN_VENVS if (REPO / venv / "bin" / "python").is_file()
    ]


def _other_lerobot(python: Path) -> OtherLeRobot | None:
    """That interpreter as another LeRobot than this one, None if it does not run or is this one."""
    found = _probe(python) if python.is_file() else None
    if found is None:
        return None
    prefix, version = found
    if Path(prefix).resolve() == Path(sys.prefix).resolve() or version == str(LEROBOT_VERSION):
        return None
    return OtherLeRobot(python, version)


@pytest.fixture(
    scope="session", params=other_pythons() or [None], ids=lambda p: p.parent.parent.name if p else "none"
)
def other_lerobot(request) -> OtherLeRobot:
    other = None if request.param is None else _other_lerobot(request.param)
    if other is None:
        where = os.environ.get("DVRK_OTHER_PYTHONS")
        looked = f"DVRK_OTHER_PYTHONS={where!r}" if where is not None else ", ".join(KNOWN_VENVS)
        what = request.param or "no other venv"
        pytest.skip(
            f"{what}: no venv with another LeRobot than {LEROBOT_VERSION} ({looked}); `make test` crosses "
            "each pair of releases in the suite of the default venv"
        )
    return other
