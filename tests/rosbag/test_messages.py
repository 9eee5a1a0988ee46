import math

import numpy as np
import pytest

from sevnav.costmap import Costmap, to_nav2_costmap, to_occupancy_grid
from sevnav.rosbag.messages import (
    image_message,
    nav2_costmap_message,
    occupancy_grid_message,
    path_message,
    tf_message,
    transform_stamped,
)


@pytest.fixture
def costmap():
    cost = np.linspace(0.0, 1.0, 15, dtype=np.float32).reshape(3, 5)  # ny=3, nx=5
    cost[0, 4] = np.nan
    lethal = np.zeros((3, 5), bool)
    lethal[2, 0] = True
    return Costmap(cost, lethal, 0.25, origin=(1.0, -0.5), frame_id="base_footprint")


def test_occupancy_grid_is_to_occupancy_grid_with_the_exact_stamp(costmap):
    msg = occupancy_grid_message(costmap, (1_700_000_123, 999_999_999))
    ref = to_occupancy_grid(costmap)
    assert msg["header"] == {
        "stamp": {"sec": 1_700_000_123, "nanosec": 999_999_999},
        "frame_id": "base_footprint",
    }
    assert msg["info"] == ref["info"]
    assert msg["data"].dtype == np.int8 and msg["data"].tolist() == ref["data"]


def test_nav2_costmap_holds_the_nav2_costs(costmap):
    msg = nav2_costmap_message(costmap, (5, 6))
    meta = msg["metadata"]
    assert (meta["size_x"], meta["size_y"], meta["resolution"]) == (5, 3, 0.25)
    assert meta["origin"]["position"] == {"x": 1.0, "y": -0.5, "z": 0.0}
    assert meta["update_time"] == {"sec": 5, "nanosec": 6}
    assert msg["data"].tolist() == to_nav2_costmap(costmap).ravel().tolist()
    assert msg["data"][4] == 255 and msg["data"][10] == 254  # unknown (0, 4), lethal (2, 0)


def test_path_headings_follow_the_path():
    msg = path_message([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]], (1, 2), "base_link")
    assert msg["header"]["frame_id"] == "base_link"
    yaws = [
        2 * math.atan2(p["pose"]["orientation"]["z"], p["pose"]["orientation"]["w"])
        for p in msg["poses"]
    ]
    assert yaws == pytest.approx([0.0, math.pi / 2, math.pi / 2])
    assert [p["pose"]["position"]["y"] for p in msg["poses"]] == [0.0, 0.0, 2.0]
    assert all(p["header"]["stamp"] == {"sec": 1, "nanosec": 2} for p in msg["poses"])


def test_path_with_planner_headings_and_no_path():
    msg = path_message([[0.0, 0.0], [1.0, 1.0]], (0, 0), "b", headings=[0.5, -0.25])
    z = [p["pose"]["orientation"]["z"] for p in msg["poses"]]
    assert z == pytest.approx([math.sin(0.25), math.sin(-0.125)])
    assert path_message(None, (0, 0), "b")["poses"] == []


def test_image_message():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = image_message(rgb, (7, 8), "cam")
    assert (msg["encoding"], msg["step"], msg["header"]["frame_id"]) == ("rgb8", 9, "cam")
    assert msg["data"].tolist() == list(range(18))


def test_transform_stamped_is_the_parent_from_child_matrix():
    m = np.eye(4)
    m[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # 90° about z
    m[:3, 3] = (0.5, -0.25, 1.5)
    msg = transform_stamped(m, (3, 4), "base_link", "cam")
    assert msg["header"] == {"stamp": {"sec": 3, "nanosec": 4}, "frame_id": "base_link"}
    assert msg["child_frame_id"] == "cam"
    assert msg["transform"]["translation"] == {"x": 0.5, "y": -0.25, "z": 1.5}
    q = msg["transform"]["rotation"]
    assert (q["x"], q["y"]) == (0.0, 0.0)
    assert (q["z"], q["w"]) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    assert tf_message([msg]) == {"transforms": [msg]}


def _record(costmap, *, fused=None, pose=None, planned=False, waypoints=None):
    from types import SimpleNamespace

    return SimpleNamespace(
        costmap=costmap, fused=fused, pose=pose, planned=planned, waypoints=waypoints, headings=None
    )


def test_frame_messages_in_order_with_motion_and_a_plan(costmap):
    from sevnav.rosbag.messages import IMAGE, OCCUPANCY_GRID, TOPICS, frame_messages

    fused = Costmap(costmap.cost, costmap.lethal, 0.25, origin=(-3.0, 2.0), frame_id="odom")
    record = _record(
        costmap,
        fused=fused,
        pose=(1.0, -2.0, 0.5),
        planned=True,
        waypoints=np.array([[0.0, 0.0], [2.0, 1.0]]),
    )
    overlay = np.zeros((4, 6, 3), np.uint8)
    stamp = (7, 8)
    out = frame_messages(record, stamp, odom_frame="odom", overlay=overlay, camera_frame="cam")
    assert [m.topic for m in out] == [
        TOPICS[k] for k in ("tf", "costmap", "costmap_raw", "fused", "plan", "overlay")
    ]
    # everything but /tf latched: reliable, transient_local, depth 1, as Nav2's costmaps
    assert [m.latched for m in out] == [False, True, True, True, True, True]
    tf, grid, _, window, path, image = (m.data for m in out)
    ((edge,),) = [tf["transforms"]]
    assert (edge["header"]["frame_id"], edge["child_frame_id"]) == ("odom", "base_footprint")
    assert edge["transform"]["translation"] == {"x": 1.0, "y": -2.0, "z": 0.0}
    assert grid == {**occupancy_grid_message(costmap, stamp), "data": grid["data"]}
    assert out[3].msgtype == OCCUPANCY_GRID and window["header"]["frame_id"] == "odom"
    assert path["header"]["frame_id"] == "base_footprint" and len(path["poses"]) == 2
    assert out[5].msgtype == IMAGE and image["header"]["frame_id"] == "cam"


def test_frame_messages_without_motion_raw_costmap_or_plan(costmap):
    from sevnav.rosbag.messages import TOPICS, frame_messages

    out = frame_messages(
        _record(costmap), (1, 2), odom_frame=None, overlay=None, camera_frame="", raw_costmap=False
    )
    assert [m.topic for m in out] == [TOPICS["costmap"]]
    unsolved = _record(costmap, planned=True)
    out = frame_messages(unsolved, (1, 2), odom_frame=None, overlay=None, camera_frame="")
    assert out[-1].topic == TOPICS["plan"] and out[-1].data["poses"] == []


def test_start_messages_latch_the_mounting_and_carry_the_settings():
    from sevnav.rosbag.messages import STRING, TF_MESSAGE, TOPICS, start_messages

    matrix = np.eye(4)
    matrix[:3, 3] = (0.2, 0.0, 1.0)
    tf, info = start_messages([("base", "cam", matrix)], (3, 4), '{"a": 1}')
    assert (tf.topic, tf.msgtype, tf.latched) == (TOPICS["tf_static"], TF_MESSAGE, True)
    assert tf.data["transforms"][0]["transform"]["translation"] == {"x": 0.2, "y": 0.0, "z": 1.0}
    assert (info.topic, info.msgtype, info.data, info.latched) == (
        TOPICS["info"],
        STRING,
        {"data": '{"a": 1}'},
        True,
    )
    assert [m.topic for m in start_messages([], (3, 4), "{}")] == [TOPICS["info"]]
