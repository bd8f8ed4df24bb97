"""The command limits on their own (no ROS): what passes, what is shortened, what is refused."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_robot_dvrk.poses import rotation_angle
from lerobot_robot_dvrk.safety import CommandGuard, CommandRefused, DvrkSafetyConfig

MEASURED = np.array([-0.024, 0.080, -0.186, 0.0, 0.0, 0.0, 1.0])


def moved(dx_m: float = 0.0, axis: int = 0, rotation_deg: float = 0.0) -> np.ndarray:
    pose = MEASURED.copy()
    pose[axis] += dx_m
    if rotation_deg:
        pose[3:] = Rotation.from_euler("z", rotation_deg, degrees=True).as_quat()
    return pose


def test_a_command_within_the_step_limit_is_sent_unchanged():
    checked = CommandGuard(DvrkSafetyConfig()).check(moved(1.5e-4), MEASURED)
    assert not checked.shortened
    np.testing.assert_allclose(checked.pose, moved(1.5e-4))


def test_a_step_over_the_limit_is_shortened_to_it_along_its_direction():
    checked = CommandGuard(DvrkSafetyConfig()).check(moved(5e-4, axis=1), MEASURED)
    assert checked.shortened
    np.testing.assert_allclose(checked.pose[:3] - MEASURED[:3], [0.0, 2e-4, 0.0], atol=1e-12)


def test_a_jump_beyond_the_refusal_line_is_refused_not_shortened():
    with pytest.raises(CommandRefused, match=r"3\.000 mm from the measured position: refused above 1 mm"):
        CommandGuard(DvrkSafetyConfig()).check(moved(3e-3), MEASURED)


def test_a_rotation_over_the_limit_is_shortened_and_beyond_the_line_refused():
    guard = CommandGuard(DvrkSafetyConfig(max_step_deg=0.5, refuse_step_deg=5.0))
    checked = guard.check(moved(rotation_deg=2.0), MEASURED)
    assert checked.shortened
    assert np.degrees(rotation_angle(checked.pose[3:], MEASURED[3:])) == pytest.approx(0.5, abs=1e-6)
    with pytest.raises(CommandRefused, match="rotated 8.00 deg"):
        guard.check(moved(rotation_deg=8.0), MEASURED)


@pytest.mark.parametrize("axis,value", [(0, 0.0), (1, 0.2), (2, -0.5)])
def test_a_target_outside_the_workspace_box_is_refused(axis, value):
    target = MEASURED.copy()
    target[axis] = value
    with pytest.raises(CommandRefused, match=f"outside the workspace box \\({'xyz'[axis]} ="):
        CommandGuard(DvrkSafetyConfig()).check(target, MEASURED)


def test_a_measured_pose_outside_the_box_refuses_even_small_steps():
    outside = MEASURED.copy()
    outside[0] = -0.0047  # just past workspace_max x
    target = outside.copy()
    target[0] += 1e-5
    with pytest.raises(CommandRefused, match="outside the workspace box"):
        CommandGuard(DvrkSafetyConfig()).check(target, outside)


def test_quaternions_are_normalised_and_keep_the_sign_of_the_last_one_sent():
    guard = CommandGuard(DvrkSafetyConfig())
    first = guard.check(moved(1e-5), MEASURED)
    assert first.pose[6] > 0
    flipped = moved(2e-5)
    flipped[3:] = -1.02 * flipped[3:]  # the same rotation, other sign, 2 % off unit (a linear blend)
    second = guard.check(flipped, MEASURED)
    assert np.linalg.norm(second.pose[3:]) == pytest.approx(1.0, abs=1e-12)
    assert float(np.dot(second.pose[3:], first.pose[3:])) > 0


@pytest.mark.parametrize(
    "bad,match",
    [(np.r_[MEASURED[:3], 0.0, 0.0, 0.0, 0.5], "norm 0.500"), (np.r_[np.nan, MEASURED[1:]], "not finite")],
)
def test_malformed_commands_are_refused(bad, match):
    with pytest.raises(CommandRefused, match=match):
        CommandGuard(DvrkSafetyConfig()).check(bad, MEASURED)


def test_the_config_refuses_inconsistent_limits():
    with pytest.raises(ValueError, match="max_step_m <= refuse_step_m"):
        DvrkSafetyConfig(max_step_m=2e-3, refuse_step_m=1e-3)
    with pytest.raises(ValueError, match="min < max"):
        DvrkSafetyConfig(workspace_min=[0, 0, 0], workspace_max=[0.1, -0.1, 0.1])


def test_a_goal_farther_than_the_limit_from_the_newest_measured_pose_is_clamped_to_it():
    guard = CommandGuard(DvrkSafetyConfig())
    goal = guard.limit_goal(moved(6e-4, axis=2, rotation_deg=3.0), MEASURED, first=True)
    assert np.linalg.norm(goal[:3] - MEASURED[:3]) == pytest.approx(2e-4, rel=1e-6)
    assert np.linalg.norm(goal[:3] - MEASURED[:3]) < 2e-4  # inside the limit, never past it by rounding
    assert np.degrees(rotation_angle(goal[3:], MEASURED[3:])) < 0.5
    assert np.linalg.norm(goal[3:]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(guard.limit_goal(moved(1e-4), MEASURED), moved(1e-4), atol=1e-15)


def test_a_measured_pose_that_jumps_between_two_goals_stops_the_stream_naming_the_jump():
    from lerobot_robot_dvrk.safety import MeasuredJump

    guard = CommandGuard(DvrkSafetyConfig())
    guard.limit_goal(MEASURED, MEASURED, first=True)
    guard.limit_goal(moved(1e-4), moved(0.9e-3))  # 0.9 mm since the last goal: an arm moving, not a jump
    with pytest.raises(MeasuredJump, match=r"jumped 1\.300 mm .*\(refused above 1 mm"):
        guard.limit_goal(moved(1e-4), moved(2.2e-3))
    # a new stream has no previous goal: it starts wherever the arm is
    guard.limit_goal(moved(2.2e-3), moved(2.2e-3), first=True)


def test_a_goal_outside_the_box_is_refused():
    guard = CommandGuard(DvrkSafetyConfig())
    outside = MEASURED.copy()
    outside[0] = -0.0047
    with pytest.raises(CommandRefused, match="goal is outside the workspace box"):
        guard.limit_goal(outside, outside, first=True)
