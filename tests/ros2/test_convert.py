"""sevnav's message fields into rclpy messages (needs the ros2 extra)."""

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy absent: the ros2 extra is not installed")

from sevnav.costmap import Costmap  # noqa: E402
from sevnav.ros2.convert import grid_qos, message_class, sensor_qos, to_message  # noqa: E402
from sevnav.rosbag.messages import image_message, occupancy_grid_message, path_message  # noqa: E402


def _costmap():
    cost = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)
    cost[0, 1] = np.nan
    lethal = np.zeros((3, 4), bool)
    lethal[2, 3] = True
    return Costmap(cost, lethal, 0.25, (1.5, -0.75), "base_link")


def test_occupancy_grid_fields_cell_for_cell():
    fields = occupancy_grid_message(_costmap(), (17, 123_456_789))
    msg = to_message(message_class("nav_msgs/msg/OccupancyGrid"), fields)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (17, 123_456_789)
    assert msg.header.frame_id == "base_link"
    assert (msg.info.width, msg.info.height) == (4, 3)
    assert msg.info.resolution == pytest.approx(0.25)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (1.5, -0.75)
    assert msg.info.origin.orientation.w == 1.0
    np.testing.assert_array_equal(np.asarray(msg.data, dtype=np.int8), fields["data"])
    assert msg.data[1] == -1 and msg.data[11] == 100


def test_image_and_path():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = to_message(message_class("sensor_msgs/msg/Image"), image_message(rgb, (1, 2), "cam"))
    assert (msg.height, msg.width, msg.encoding, msg.step) == (2, 3, "rgb8", 9)
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), np.uint8), rgb.ravel())
    path = path_message([[0.0, 0.0], [1.0, 1.0]], (3, 4), "base_link")
    msg = to_message(message_class("nav_msgs/msg/Path"), path)
    assert len(msg.poses) == 2 and msg.poses[1].pose.position.y == 1.0
    assert msg.poses[0].pose.orientation.z == pytest.approx(np.sin(np.pi / 8))


def test_ros1_style_objects_are_copied_by_name():
    info = SimpleNamespace(
        header=SimpleNamespace(seq=4, stamp=SimpleNamespace(sec=5, nanosec=6), frame_id="cam"),
        height=48,
        width=80,
        distortion_model="plumb_bob",
        D=np.zeros(5),
        K=np.arange(9.0),
        R=np.eye(3).ravel(),
        P=np.arange(12.0),
    )
    msg = to_message(message_class("sensor_msgs/msg/CameraInfo"), info)
    assert msg.header.frame_id == "cam" and msg.height == 48
    np.testing.assert_array_equal(msg.k, np.arange(9.0))
    assert list(msg.d) == [0.0] * 5


def test_qos_profiles():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    g, s = grid_qos(), sensor_qos()
    assert (g.reliability, g.durability, g.depth) == (
        ReliabilityPolicy.RELIABLE,
        DurabilityPolicy.TRANSIENT_LOCAL,
        1,
    )
    assert (s.reliability, s.depth) == (ReliabilityPolicy.BEST_EFFORT, 1)
