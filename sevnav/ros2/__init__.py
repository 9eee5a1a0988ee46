"""sevnav in a live ROS 2 graph: the node of ``sevnav ros2 run``, the player of ``ros2 play``.

rclpy (the optional extra ``ros2``: ``pip install -e ".[ros2]"``, the ROS 2 Kilted wheels from
the package registry, no ROS installation) is imported by the modules that need it, never by
this package: :func:`require_rclpy` says, as an input error, how to install it.

Modules: :mod:`~sevnav.ros2.convert` (message fields -> rclpy messages, QoS profiles),
:mod:`~sevnav.ros2.frames` (the latest-frame slot, odometry, counters),
:mod:`~sevnav.ros2.context` (start-up, parameters, shutdown), :mod:`~sevnav.ros2.outputs`
(publishers), :mod:`~sevnav.ros2.camera` (calibration, mounting, projectors),
:mod:`~sevnav.ros2.node` (:class:`~sevnav.ros2.node.LiveNode`), :mod:`~sevnav.ros2.player`
(the player).
"""

from __future__ import annotations

import importlib.util

from sevnav.errors import InputError

__all__ = ["INSTALL_HINT", "require_rclpy"]

INSTALL_HINT = 'pip install -e ".[ros2]"'
"""How to install the extra (from a checkout of the repository)."""


def require_rclpy() -> None:
    """Check that rclpy and the message packages can be imported.

    Raises:
        InputError: rclpy or a message package is missing (the message names the pip command).
    """
    for name in ("rclpy", "sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs"):
        if importlib.util.find_spec(name) is None:
            raise InputError(f"sevnav ros2 needs {name} (the ros2 extra): {INSTALL_HINT}")
