"""ROS 2 for the robot, the teleoperator and the simulated dVRK: the only package that imports rclpy.

Nothing imports this package's modules until a robot connects or the sim starts, so the rest of the
plugin imports, registers and is tested without the ROS wheels (`pip install lerobot_robot_dvrk[ros]`).
"""

from __future__ import annotations

INSTALL_HINT = (
    "install the ROS 2 wheels: pip install 'lerobot_robot_dvrk[ros]' (ros-rclpy ros-geometry-msgs "
    "ros-sensor-msgs ros-std-msgs ros-rmw-fastrtps-cpp), matching the lab's ROS 2 distro"
)


def ros_missing() -> str | None:
    """Why ROS 2 cannot be used here (rclpy or a message package missing), None when it can."""
    try:
        import geometry_msgs.msg  # noqa: F401
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
    except Exception as err:  # a missing wheel, or a wheel whose shared libraries do not load
        return f"ROS 2 is not usable ({type(err).__name__}: {err}): {INSTALL_HINT}"
    return None


def require_ros() -> None:
    """Raise ImportError with the install hint when ROS 2 is not usable."""
    missing = ros_missing()
    if missing is not None:
        raise ImportError(missing)
