"""The node's publishers: one per topic, made on the topic's first message, QoS by its kind.

:class:`Outputs` publishes :class:`sevnav.rosbag.messages.Message` s (the fields the bag writer
writes, converted by :func:`.convert.to_message`): a latched message (the grids, the path, the
overlay, ``/sevnav/info``, ``/tf_static``) on a reliable, transient_local, depth-1 publisher
(:func:`.convert.grid_qos`, as Nav2 publishes its costmaps), ``/tf`` reliable, volatile,
depth 100 (as tf2's broadcaster). A type whose package is not installed (``tf2_msgs`` has no
wheel) is logged once and skipped.
"""

from __future__ import annotations

import logging
from typing import Any

from sevnav.ros2.convert import grid_qos, message_class, to_message
from sevnav.rosbag.messages import Message

__all__ = ["Outputs"]

_log = logging.getLogger(__name__)


class Outputs:
    """The publishers of one rclpy node, by topic.

    Args:
        node: The rclpy node.
    """

    def __init__(self, node: Any) -> None:
        self.node = node
        self._publishers: dict[str, Any] = {}
        self.missing: set[str] = set()
        """Topics skipped because their message package is not installed."""

    def subscribers(self, topic: str) -> int:
        """Subscriptions matched to ``topic``'s publisher (1 before it exists: make it)."""
        publisher = self._publishers.get(topic)
        return 1 if publisher is None else int(publisher.get_subscription_count())

    def _publisher(self, message: Message) -> Any:
        if message.topic in self._publishers:
            return self._publishers[message.topic]
        try:
            cls = message_class(message.msgtype)
        except ImportError:
            if message.topic not in self.missing:
                _log.warning("%s: %s is not installed: not published", *message[:2])
                self.missing.add(message.topic)
            return None
        qos = grid_qos() if message.latched else 100
        publisher = self.node.create_publisher(cls, message.topic, qos)
        self._publishers[message.topic] = publisher
        return publisher

    def publish(self, message: Message) -> None:
        """Publish one message (its publisher made on the topic's first message)."""
        publisher = self._publisher(message)
        if publisher is not None:
            publisher.publish(to_message(publisher.msg_type, message.data))
