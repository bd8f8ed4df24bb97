"""The robot and teleoperator plugins: found by LeRobot with no flags, importable without ROS 2, and
ROS 2 imported nowhere else than the robot's own ROS package."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ROS_MODULES = ("rclpy", "geometry_msgs", "sensor_msgs", "std_msgs", "builtin_interfaces", "rosidl_runtime_py")
ROS_PACKAGE = REPO / "robot" / "lerobot_robot_dvrk" / "ros"


def run_python(code: str) -> str:
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    return result.stdout


def test_lerobot_discovers_the_robot_and_the_teleoperator_at_start_up():
    """A fresh process, as LeRobot's scripts start: only its plugin discovery, no import of ours."""
    out = run_python(
        "from lerobot_dvrk.core.lerobot_compat.runtime import register_plugins\n"
        "from lerobot_dvrk.core.lerobot_compat.robots import robot_types, teleoperator_types\n"
        "register_plugins()\n"
        "print('dvrk' in robot_types(), 'dvrk_mtm' in teleoperator_types())\n"
    )
    assert out.split() == ["True", "True"]


def test_the_plugins_import_and_describe_themselves_without_ros():
    """With rclpy unimportable: both plugins import, register, list their features; connecting says
    what to install."""
    out = run_python(
        "import sys\n"
        "for name in ('rclpy', 'geometry_msgs', 'sensor_msgs', 'std_msgs'):\n"
        "    sys.modules[name] = None\n"
        "from lerobot_robot_dvrk import Dvrk, DvrkConfig\n"
        "from lerobot_teleoperator_dvrk import DvrkMtm, DvrkMtmConfig\n"
        "robot = Dvrk(DvrkConfig())\n"
        "print(len(robot.observation_features), len(robot.action_features), len(robot.cameras))\n"
        "try:\n"
        "    robot.connect()\n"
        "except ImportError as err:\n"
        "    print('refused:', err)\n"
        "print(sorted(DvrkMtm(DvrkMtmConfig()).action_features) == sorted(robot.action_features))\n"
    )
    lines = out.splitlines()
    assert lines[0] == "47 7 6"  # 41 floats (pose, setpoints, flag, arm 1, joints) + 6 cameras
    assert lines[1].startswith("refused: ROS 2 is not usable") and "pip install" in lines[1]
    assert lines[2] == "True"


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.add(node.module)
    return found


def python_files() -> list[Path]:
    """The shipped code and the benchmarks; not the tests, whose ROS clients stand in for a lab's own."""
    skip = {".venv", ".git", "build", "dist", "outputs", "tests"}
    return [
        p
        for p in REPO.rglob("*.py")
        if not any(part in skip or part.startswith(".venv") for part in p.relative_to(REPO).parts)
    ]


def ros_imports(path: Path) -> list[str]:
    return sorted(m for m in imported_modules(path) if m.split(".")[0] in ROS_MODULES)


def test_only_the_robots_ros_package_imports_ros():
    offenders = {
        str(path.relative_to(REPO)): ros_imports(path)
        for path in python_files()
        if ROS_PACKAGE not in path.parents
    }
    assert {k: v for k, v in offenders.items() if v} == {}
    assert any(m.split(".")[0] == "rclpy" for p in ROS_PACKAGE.glob("*.py") for m in imported_modules(p)), (
        "the check found no rclpy import at all: it looks in the wrong place"
    )


@pytest.mark.parametrize("module", ["lerobot_robot_dvrk", "lerobot_teleoperator_dvrk"])
def test_the_plugin_names_follow_lerobots_discovery_convention(module):
    from importlib.metadata import distribution

    assert distribution(module).metadata["Name"] == module


def test_where_the_robot_is_tested_a_missing_ros_fails_instead_of_skipping():
    """DVRK_REQUIRE_ROS=1 (scripts/test.sh sets it for the venvs set up with ROS): without rclpy the sim
    tests are not skipped (they run, and fail saying what to install); without the variable they skip."""
    code = (
        "import sys\n"
        "sys.modules['rclpy'] = None\n"
        f"sys.path.insert(0, {str(REPO / 'tests')!r})\n"
        "from helpers.ros import ROS_MISSING, requires_ros\n"
        "print(ROS_MISSING is not None, requires_ros.args[0])\n"
    )
    for required, skips in (("1", "False"), ("0", "True")):
        result = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=300,
            env={**os.environ, "DVRK_REQUIRE_ROS": required},
        )
        assert result.returncode == 0, result.stderr[-3000:]
        assert result.stdout.split() == ["True", skips], (required, result.stdout)


def test_ros_is_usable_where_the_robot_is_tested():
    from helpers.ros import ROS_MISSING, ROS_REQUIRED

    if not ROS_REQUIRED:
        pytest.skip("DVRK_REQUIRE_ROS is not 1: this venv is not one the robot is tested in")
    assert ROS_MISSING is None, ROS_MISSING
