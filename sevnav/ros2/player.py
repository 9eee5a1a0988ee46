"""The player of ``sevnav ros2 play``: a bag's camera, CameraInfo and odometry topics, live.

:func:`play` publishes the messages of the chosen topics of a ROS 1 bag, rosbag2 folder or
``.mcap`` (read with :class:`sevnav.rosbag.BagReader`, as ``sevnav bag`` reads them) in
recording order, paced by their recording times divided by ``rate``, each on its recorded
topic and with its recorded type (ROS 1 messages copied into their ROS 2 counterparts).

Convention:
    Times [ns]; ``restamp`` replaces every ``header.stamp`` by the time the message is sent
    (the node's clock); without it the recorded stamps are sent unchanged.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from sevnav.ros2.convert import message_class, to_message
from sevnav.rosbag.reading import BagReader

__all__ = ["PLAYED_TYPES", "play"]

_log = logging.getLogger(__name__)

PLAYED_TYPES = (
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "nav_msgs/msg/Odometry",
)
"""The message types the player publishes."""


def play(
    node: Any,
    bag: BagReader,
    *,
    rate: float = 1.0,
    loop: bool = False,
    restamp: bool = False,
    running: Callable[[], bool] = lambda: True,
    discovery: float = 3.0,
) -> int:
    """Publish the bag's camera, CameraInfo and odometry messages, paced as recorded.

    Args:
        node: The rclpy node that publishes.
        bag: The open bag.
        rate: Speed factor (2 = twice as fast), > 0.
        loop: Start over at the end, until ``running()`` is false.
        restamp: Stamp each message with the time it is sent.
        running: Checked before each message; playing stops when it is false.
        discovery: At most this long [s], wait until the image and CameraInfo topics have a
            subscriber (a node started beside the player gets the first frames, and their
            CameraInfo with them).

    Returns:
        The number of messages published.

    Raises:
        ValueError: The bag has none of :data:`PLAYED_TYPES`, or a message cannot be read.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    topics = {t: m for t, m in bag.topics.items() if m in PLAYED_TYPES}
    if not topics:
        from sevnav.errors import InputError

        raise InputError(f"{bag.path} holds no {', '.join(PLAYED_TYPES)} topic to play")
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    classes = {t: message_class(m) for t, m in topics.items()}
    publishers = {t: node.create_publisher(classes[t], t, qos) for t in topics}
    for topic, msgtype in sorted(topics.items()):
        _log.info("playing %s (%s, %d messages)", topic, msgtype, bag.count(topic))
    camera = [publishers[t] for t, m in topics.items() if "Image" in m or "CameraInfo" in m]
    deadline = time.monotonic() + discovery
    while running() and time.monotonic() < deadline:  # let a listening node discover us
        if all(p.get_subscription_count() > 0 for p in camera or publishers.values()):
            break
        time.sleep(0.05)
    reader = bag.reader
    connections = [c for c in reader.connections if c.topic in topics]
    sent = 0
    while running():
        start_wall, start_log = time.monotonic(), None
        for connection, log_time, raw in reader.messages(connections=connections):
            if not running():
                return sent
            start_log = log_time if start_log is None else start_log
            due = start_wall + (log_time - start_log) / 1e9 / rate
            while running() and (delay := due - time.monotonic()) > 0:
                time.sleep(min(delay, 0.1))  # a long gap still ends at once on a signal
            if not running():
                return sent
            msg = to_message(classes[connection.topic], reader.deserialize(raw, connection.msgtype))
            if restamp:
                sec, nanosec = node.get_clock().now().seconds_nanoseconds()
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            publishers[connection.topic].publish(msg)
            sent += 1
        if not loop:
            break
    return sent
