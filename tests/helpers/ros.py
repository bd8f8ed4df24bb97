"""ROS 2 for the robot tests: a DDS domain no other run uses, the simulated dVRK in a subprocess.

Every test that crosses processes talks over loopback only (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`)
on a domain it holds a lock on for its duration (`ros_domain`), so that runs in parallel on one
machine (three LeRobot venvs, several checkouts) never hear each other. Without the ROS wheels the
tests skip, saying why, unless DVRK_REQUIRE_ROS=1 (the venvs where the robot is tested): there they
run and fail.

`goal_problems` reads the sim's log of every goal received against the limits a goal must hold.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from lerobot_robot_dvrk.ros import ros_missing

ROS_MISSING = ros_missing()
ROS_REQUIRED = os.environ.get("DVRK_REQUIRE_ROS") == "1"
"""Set where the robot is tested: a missing ROS then fails the robot tests instead of skipping them."""
requires_ros = pytest.mark.skipif(ROS_MISSING is not None and not ROS_REQUIRED, reason=str(ROS_MISSING))

MAX_STEP_M = 2e-4
MAX_STEP_DEG = 0.5
WORKSPACE = ((-0.0403, 0.0619, -0.2097), (-0.0048, 0.1051, -0.1745))
"""The robot's default limits, as a goal received must hold them (test_freshness.py pins the defaults)."""

DOMAINS = range(120, 230)
"""Domains the tests take: above those a lab uses by hand, below Fast DDS's limit (232)."""
LOCK_DIR = Path(tempfile.gettempdir()) / "lerobot_dvrk_ros_domains"


@contextlib.contextmanager
def ros_domain() -> Iterator[int]:
    """A DDS domain locked for this block (a lock file per domain: free ones are taken at random)."""
    LOCK_DIR.mkdir(exist_ok=True)
    for domain in random.sample(list(DOMAINS), len(DOMAINS)):
        handle = open(LOCK_DIR / f"{domain}.lock", "w")  # noqa: SIM115 - held for the block
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f"every ROS domain of {DOMAINS} is taken")


def ros_env(domain: int) -> dict[str, str]:
    """The environment of a process on `domain`, over loopback only, with one torch thread; Python's
    faulthandler on, so that a test can have a hung process print every thread's stack (SIGABRT)."""
    return {
        **os.environ,
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "OMP_NUM_THREADS": "1",
        "PYTHONFAULTHANDLER": "1",
    }


WAIT_S = 60.0
"""The most a test waits for what it counts to arrive (it goes on as soon as it has)."""


def until(condition, what: str):
    """`condition()`'s first true value, polled; fails after WAIT_S (a stuck test, not a slow one)."""
    deadline = time.monotonic() + WAIT_S
    while not (value := condition()):
        assert time.monotonic() < deadline, f"no {what} within {WAIT_S:g} s"
        time.sleep(0.01)
    return value


def state_of(observation: dict):
    """Arm 2's measured pose in a dvrk observation."""
    import numpy as np

    from lerobot_robot_dvrk.features import robot_keys

    return np.array([observation[k] for k in robot_keys("observation.state")])


def goal_problems(goals: list[dict]) -> list[str]:
    """What is wrong with each goal the sim received (its `servo_cp` log lines): farther than the cap
    from arm 2's pose at receipt and from the poses it left within the last few goals (which the robot
    may not have received when it sent the goal), rotated more than the rotation cap, outside the box,
    not a unit quaternion as sent. Empty when every goal holds."""
    import numpy as np

    from lerobot_robot_dvrk.poses import rotation_angle

    problems = []
    low, high = np.asarray(WORKSPACE[0]), np.asarray(WORKSPACE[1])
    for i, event in enumerate(goals):
        goal = np.asarray(event["pose"])
        arms = [np.asarray(event["arm"]), *(np.asarray(arm) for arm in event["arm_recent"])]
        step_m = min(float(np.linalg.norm(goal[:3] - arm[:3])) for arm in arms)
        norm = float(np.linalg.norm(goal[3:]))
        q = goal[3:] / norm
        step_deg = min(
            float(np.degrees(rotation_angle(q, arm[3:] / np.linalg.norm(arm[3:])))) for arm in arms
        )
        where = f"goal {i} (t {event['t']:.4f})"
        if step_m > MAX_STEP_M:
            problems.append(f"{where}: {step_m * 1e3:.4f} mm from the arm (cap {MAX_STEP_M * 1e3} mm)")
        if step_deg > MAX_STEP_DEG:
            problems.append(f"{where}: rotated {step_deg:.3f} deg from the arm (cap {MAX_STEP_DEG} deg)")
        if np.any(goal[:3] < low) or np.any(goal[:3] > high):
            problems.append(f"{where}: outside the workspace box at {goal[:3].tolist()}")
        if abs(norm - 1.0) > 1e-9:
            problems.append(f"{where}: quaternion norm {norm!r}")
    return problems


class SimProcess:
    """`lerobot-dvrk sim` on one converted trial, in a subprocess of this venv's Python."""

    READY = "waiting for the first servo_cp"

    def __init__(self, dataset: Path, episode: int, domain: int, log: Path, *args: str):
        self.domain = domain
        self.log = log
        self.killed = False
        command = [sys.executable, "-m", "lerobot_dvrk.cli", "sim", "--dataset.root", str(dataset)]
        command += ["--episode", str(episode), "--domain-id", str(domain), "--log", str(log), *args]
        self.output = log.with_suffix(".out")
        self._out = self.output.open("w")
        self.process = subprocess.Popen(
            command, stdout=self._out, stderr=subprocess.STDOUT, env=ros_env(domain), text=True
        )

    def wait_ready(self, timeout_s: float = 600.0) -> None:
        """Until the sim is serving (decoding the trial's frames first takes long on a loaded machine)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.READY in self.output.read_text():
                return
            if self.process.poll() is not None:
                output = self.output.read_text()[-2000:]
                raise RuntimeError(f"the sim exited ({self.process.returncode}): {output}")
            time.sleep(0.1)
        raise TimeoutError(f"the sim did not start in {timeout_s} s: {self.output.read_text()[-2000:]}")

    def events(self, kind: str | None = None) -> list[dict]:
        """The sim's log so far (one dict per event), of one `kind` if given."""
        if not self.log.is_file():
            return []
        # only whole lines: the sim may be writing the last one as it is read
        complete = self.log.read_text().split("\n")[:-1]
        records = [json.loads(line) for line in complete if line.strip()]
        return [r for r in records if kind is None or r["event"] == kind]

    def goals(self, since_ns: int = 0) -> list[dict]:
        """Every goal received, of commands stamped at or after `since_ns` (a robot connected then)."""
        return [e for e in self.events("servo_cp") if e["stamp_ns"] >= since_ns]

    def kill(self) -> None:
        """The sim gone at once, as a crash or a pulled cable (it prints no summary then)."""
        self.killed = True
        self.process.kill()
        self.process.wait(timeout=10)

    def stop(self) -> str:
        """Stop it as Ctrl-C does; returns its output."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)
        self._out.close()
        return self.output.read_text()


class SimOperator:
    """Faults and the operator's hand sent to a running sim (`sim_control`); each call returns once the
    sim applied it (its log's monotonic time of it)."""

    def __init__(self, sim: SimProcess):
        from lerobot_robot_dvrk.ros.sim_control import SimControl

        self.sim = sim
        self.control = SimControl(sim.domain)

    def __call__(self, command: str) -> float:
        before = len(self.sim.events("fault"))
        self.control.send(command)
        return until(lambda: self.sim.events("fault")[before:], f"the sim applying {command!r}")[0]["t"]

    def close(self) -> None:
        self("clear")
        self.control.close()


BURN = "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"


@contextlib.contextmanager
def cpu_burner(processes: int = 2, seconds: float = 600.0) -> Iterator[None]:
    """`processes` busy Python processes beside the block, as a loaded CI machine has: each stops by
    itself after `seconds`, and all are ended when the block ends."""
    command = [sys.executable, "-c", BURN.format(seconds=seconds)]
    burners = [subprocess.Popen(command) for _ in range(processes)]
    try:
        yield
    finally:
        for burner in burners:
            burner.kill()
            burner.wait(timeout=10)


@contextlib.contextmanager
def checked_sim(dataset: Path, episode: int, folder: Path, *args: str) -> Iterator[SimProcess]:
    """`running_sim` whose every goal received is held to the limits at the end (`goal_problems`), and
    whose own count of goals beyond the cap, printed when it stops, is 0."""
    with running_sim(dataset, episode, folder, *args) as sim:
        yield sim
        problems = goal_problems(sim.goals())
    assert problems == [], problems[:10]
    if sim.killed:  # its log holds every goal it received until then, checked above
        return
    summary = [line for line in sim.output.read_text().splitlines() if line.startswith("sim served")]
    assert summary and "(0 beyond the cap)" in summary[-1], summary


@contextlib.contextmanager
def running_sim(dataset: Path, episode: int, folder: Path, *args: str) -> Iterator[SimProcess]:
    """A sim on a domain of its own, ready for a robot; stopped at the end of the block."""
    with ros_domain() as domain:
        sim = SimProcess(dataset, episode, domain, folder / f"sim-{domain}.jsonl", *args)
        try:
            sim.wait_ready()
            yield sim
        finally:
            sim.stop()
