"""The live node's state: the latest-frame slot, the odometry buffer, the counters, spans."""

import threading

import numpy as np
import pytest

from sevnav.ros2.frames import Counters, LatestSlot, OdometryBuffer, Spans, goal_in_base


def test_a_new_item_replaces_the_waiting_one():
    slot = LatestSlot()
    assert slot.put("a") is False
    assert slot.put("b") is True  # "a" dropped, never handed out
    assert slot.put("c") is True
    assert slot.take(0.01) == "c"
    assert slot.take(0.01) is None  # taken: empty


def test_take_wakes_up_when_an_item_arrives():
    slot = LatestSlot()
    timer = threading.Timer(0.05, slot.put, args=("late",))
    timer.start()
    assert slot.take(2.0) == "late"
    timer.join()


def test_odometry_interpolates_and_forgets():
    buf = OdometryBuffer(keep_ns=1000, tolerance_ns=100)
    assert buf.at(0) is None
    buf.add(0, (0.0, 0.0, 0.0), ("odom", "base_link"))
    buf.add(500, (1.0, -2.0, 0.4), ("odom", "base_link"))
    assert buf.at(250) == pytest.approx((0.5, -1.0, 0.2))
    assert buf.at(550) == pytest.approx((1.0, -2.0, 0.4))  # held within the tolerance
    assert buf.at(700) is None  # beyond it: no pose
    buf.add(2000, (3.0, 0.0, 0.0), ("odom", "base_link"))
    assert buf.at(0) is None  # older than keep_ns before the newest: forgotten
    buf.add(100, (9.0, 9.0, 0.0), ("odom2", "base"))  # time went back (a loop): start over
    assert buf.at(100) == pytest.approx((9.0, 9.0, 0.0))
    assert buf.frames == ("odom2", "base")


def test_odometry_keeps_one_pose_a_stamp_a_bounded_number_and_no_nan():
    buf = OdometryBuffer(keep_ns=10**12, tolerance_ns=0, max_samples=3)
    buf.add(0, (0.0, 0.0, 0.0), ("odom", "base_link"))
    buf.add(0, (2.0, 0.0, 0.0), ("odom", "base_link"))  # the same stamp: replaces
    assert buf.at(0) == pytest.approx((2.0, 0.0, 0.0))
    for t in range(1, 10):  # an unfilled header would stamp them all alike; here: bounded
        buf.add(t, (float(t), 0.0, 0.0), ("odom", "base_link"))
    assert buf.at(6) is None and buf.at(7) == pytest.approx((7.0, 0.0, 0.0))  # 3 kept
    with pytest.raises(ValueError, match="not finite"):
        buf.add(10, (float("nan"), 0.0, 0.0), ("odom", "base_link"))
    assert buf.at(9) == pytest.approx((9.0, 0.0, 0.0))  # the bad pose was not kept


def test_counters_as_dict():
    c = Counters(received=3, dropped=1)
    assert c.as_dict() == {
        "received": 3,
        "processed": 0,
        "dropped": 1,
        "bad": 0,
        "waiting": 0,
        "no_path": 0,
    }


def test_a_goal_in_odometry_lands_in_the_base_frame():
    pose = (2.0, -1.0, 0.5)  # base at (2, -1), turned 0.5 rad left
    gx, gy = goal_in_base((5.0, 1.0), pose)
    c, s = np.cos(0.5), np.sin(0.5)  # back: odom = base position + R(yaw) @ goal_in_base
    assert (2.0 + c * gx - s * gy, -1.0 + s * gx + c * gy) == pytest.approx((5.0, 1.0))
    assert gx > 0 and gy > 0  # ahead, on the left
    assert goal_in_base((5.0, 1.0), None) is None


def test_spans_give_each_stage_s_median_over_the_last_frames_in_ms():
    spans = Spans(keep=3)
    assert spans.medians_ms() == {}
    spans.add({"model": 0.050, "costmap": 0.004})
    spans.add({"model": 0.070, "costmap": 0.002})
    spans.add({"model": 0.060})  # a stage a frame lacks is not counted for it
    assert spans.medians_ms() == {"model": 60.0, "costmap": 3.0}
    spans.add({"model": 0.5, "costmap": 0.006})
    spans.add({"model": 0.6})  # only the last 3 per stage: 0.06, 0.5, 0.6
    assert spans.medians_ms() == {"model": 500.0, "costmap": 4.0}
    spans.add({"wait": 0.00012345})
    assert spans.medians_ms()["wait"] == 0.1
