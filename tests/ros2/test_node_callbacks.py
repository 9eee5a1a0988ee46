"""LiveNode's message callbacks on their own (no rclpy node): guarded, frames checked, goals."""

import logging
from types import SimpleNamespace as NS

import pytest

from sevnav.ros2.frames import OdometryBuffer
from sevnav.ros2.node import LiveNode


def _odometry(x=1.0, qw=1.0, frame="odom", child="base_link", sec=1):
    pose = NS(position=NS(x=x, y=2.0, z=0.0), orientation=NS(x=0.0, y=0.0, z=0.0, w=qw))
    header = NS(stamp=NS(sec=sec, nanosec=0), frame_id=frame)
    return NS(header=header, child_frame_id=child, pose=NS(pose=pose))


def _live():
    """The attributes of a LiveNode its callbacks use."""
    live = NS(
        odometry=OdometryBuffer(),
        stream=NS(odom_frame="odom", base_frame="base_link"),
        config=NS(odom_topic="/odom"),
        _odometry_frames_told=None,
        _last_message_log={},
    )
    live._on_odometry = lambda msg: LiveNode._on_odometry(live, msg)
    return live


def test_a_message_the_callback_cannot_take_is_logged_and_skipped(caplog):
    live = _live()
    guarded = LiveNode._guarded(live, live._on_odometry, "/odom")
    with caplog.at_level(logging.WARNING, logger="sevnav.ros2.node"):
        guarded(_odometry(x=float("nan"), sec=1))  # raised out of a callback it ends the node
        guarded(_odometry(qw=0.0, sec=2))  # a zero quaternion: said once in 2 s, with the first
        guarded(_odometry(x=3.0, sec=3))
    skipped = [r.getMessage() for r in caplog.records if "skipped" in r.getMessage()]
    assert len(skipped) == 1 and skipped[0].startswith("message on /odom skipped: odometry pose")
    assert live.odometry.at(3_000_000_000) == pytest.approx((3.0, 2.0, 0.0))


def test_odometry_of_other_frames_is_said_once(caplog):
    live = _live()
    with caplog.at_level(logging.WARNING, logger="sevnav.ros2.node"):
        live._on_odometry(_odometry(sec=1))  # the node's own frames: nothing said
        for sec in (2, 3):
            live._on_odometry(_odometry(frame="map", child="base_footprint", sec=sec))
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1
    assert "map -> base_footprint, but the node's frames are odom -> base_link" in said[0]
