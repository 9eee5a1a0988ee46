"""Read a recording: ROS 1 ``.bag``, rosbag2 folder (sqlite3 or mcap) or a bare ``.mcap`` file.

:class:`BagReader` opens any of them with ``rosbags`` (pure Python, no ROS install) and gives
typed access to what ``sevnav bag`` needs: the topics, the camera frames, ``CameraInfo``
messages, the static and dynamic TF edges and ``nav_msgs/Odometry`` poses.

Convention:
    * Message type names are ROS 2 style (``sensor_msgs/msg/Image``) for ROS 1 bags too.
    * Times are integer nanoseconds; ``stamp_ns`` is the header stamp, ``log_time_ns`` the
      time the recorder stored the message at.
    * Camera frames are ``(H, W, 3)`` uint8 RGB (:mod:`sevnav.rosbag.images`).
"""

from __future__ import annotations

import logging
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.rosbag.images import decode_compressed_image, decode_image
from sevnav.rosbag.transforms import (
    PoseTrack,
    TransformTree,
    frame_name,
    matrix_from_transform,
    planar_pose,
    stamp_ns,
)

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader

__all__ = [
    "CAMERA_INFO",
    "IMAGE",
    "IMAGE_TYPES",
    "ODOMETRY",
    "TF_MESSAGE",
    "BagFrame",
    "BagReader",
    "Odometry",
    "TimedEdge",
]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES = (IMAGE, COMPRESSED_IMAGE)
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_TYPES = (TF_MESSAGE, "tf/msg/tfMessage")  # ROS 1's tf publishes the second


@dataclass(frozen=True, eq=False)
class BagFrame:
    """One camera frame of the bag.

    Attributes:
        index: Position of the message on its topic (0-based, every message counted).
        stamp: Header stamp ``(sec, nanosec)``, exactly as recorded.
        log_time_ns: Recording time [ns].
        frame_id: The image's frame (the camera's optical frame), without a leading ``/``.
        image: ``(H, W, 3)`` uint8 RGB.
    """

    index: int
    stamp: tuple[int, int]
    log_time_ns: int
    frame_id: str
    image: NDArray[np.uint8]

    @property
    def stamp_ns(self) -> int:
        """The header stamp [ns]."""
        return self.stamp[0] * 1_000_000_000 + self.stamp[1]


@dataclass(frozen=True, eq=False)
class TimedEdge:
    """The stamped transforms of one dynamic TF edge (``/tf``), ``parent_from_child``."""

    parent: str
    child: str
    track: PoseTrack


@dataclass(frozen=True, eq=False)
class Odometry:
    """Planar poses of ``base_frame`` in ``odom_frame`` from a ``nav_msgs/Odometry`` topic."""

    topic: str
    odom_frame: str
    base_frame: str
    track: PoseTrack


_DAMAGE = (
    struct.error,  # a truncated or altered record
    EOFError,
    KeyError,  # a connection or type the bag does not define
    IndexError,
    UnicodeDecodeError,  # a name or string that is not UTF-8
    RecursionError,  # a message definition that contains itself
    OverflowError,
    ValueError,
    AssertionError,
)
"""What ``rosbags`` raises on a damaged bag besides its own reader errors."""


def _reader_errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error

    return (AnyReaderError, Reader1Error, Reader2Error, *_DAMAGE)


def _bag_error(path: Path, exc: BaseException) -> InputError:
    text = " ".join(str(exc).split()) or exc.__class__.__name__
    if isinstance(exc, RecursionError):
        text = "a message definition contains itself"
    return InputError(f"cannot read the bag {path} (damaged or not a bag): {text}")


_FIRST_FAILURES = 10
"""Frames that fail before any decodes: the topic's encoding is the problem, not one frame."""

_log = logging.getLogger(__name__)


class BagReader:
    """A recording opened for reading (use as a context manager).

    Args:
        path: A ROS 1 ``.bag`` file, a rosbag2 folder (with ``metadata.yaml``) or an ``.mcap``
            file.

    Raises:
        FileNotFoundError: Nothing at ``path``.
        ValueError: The file is no bag ``rosbags`` can read (on entering the context).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"bag not found: {self.path}")
        self._reader: AnyReader | None = None

    def __enter__(self) -> BagReader:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        try:
            reader = AnyReader([self.path], default_typestore=get_typestore(Stores.LATEST))
            reader.open()
        except _reader_errors() as exc:
            raise _bag_error(self.path, exc) from None
        self._reader = reader
        return self

    def __exit__(self, *exc: object) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    @property
    def reader(self) -> AnyReader:
        """The open ``rosbags`` reader."""
        if self._reader is None:
            raise RuntimeError("BagReader is not open; use it as a context manager")
        return self._reader

    # -- topics ---------------------------------------------------------------------------------

    @property
    def topics(self) -> dict[str, str]:
        """``{topic: message type}`` of every topic in the bag (sorted by name)."""
        return {name: str(info.msgtype) for name, info in sorted(self.reader.topics.items())}

    def topics_of(self, *msgtypes: str) -> list[str]:
        """Topics whose message type is one of ``msgtypes``, sorted."""
        return [t for t, m in self.topics.items() if m in msgtypes]

    def count(self, topic: str) -> int:
        """Number of messages on ``topic``."""
        return int(self.reader.topics[topic].msgcount)

    def messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        """``(log_time_ns, message)`` of every message on ``topic``, in recording order.

        Raises:
            ValueError: A record or message that cannot be read or deserialised (a damaged
                bag: truncated, altered, or with a message definition that contains itself).
        """
        connections = [c for c in self.reader.connections if c.topic == topic]
        messages = self.reader.messages(connections=connections)
        errors = _reader_errors()
        while True:
            try:
                connection, log_time, raw = next(messages)
                message = self.reader.deserialize(raw, connection.msgtype)
            except StopIteration:
                return
            except errors as exc:
                raise _bag_error(self.path, exc) from None
            yield int(log_time), message

    # -- typed readers --------------------------------------------------------------------------

    def frames(self, topic: str, every: int = 1) -> Iterator[BagFrame]:
        """Camera frames 0, ``every``, 2·``every``, … of an image topic, decoded to RGB.

        A frame that cannot be decoded (damaged data, beyond the pixel limit) is skipped and
        counted; once the topic is read, one warning says how many were skipped and why the
        first was.

        Raises:
            ValueError: No frame could be decoded (the first frames all fail, or every frame
                does): an encoding or compressed format that cannot be decoded (named).
        """
        compressed = self.topics[topic] == COMPRESSED_IMAGE
        skipped: list[str] = []
        decoded = 0
        for index, (log_time, msg) in enumerate(self.messages(topic)):
            if index % every:
                continue
            try:
                image = decode_compressed_image(msg) if compressed else decode_image(msg)
            except ValueError as exc:
                skipped.append(f"{topic} message {index}: {exc}")
                _log.debug("skipped %s", skipped[-1])
                if decoded == 0 and len(skipped) >= _FIRST_FAILURES:  # the topic, not damage
                    raise InputError(f"{self.path}: {skipped[0]}") from exc
                continue
            decoded += 1
            stamp = (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
            yield BagFrame(index, stamp, log_time, frame_name(msg.header.frame_id), image)
        if skipped and decoded == 0:
            raise InputError(f"{self.path}: {skipped[0]}")
        if skipped:
            _log.warning(
                "%d of %d frames skipped as unreadable (first: %s)",
                len(skipped),
                len(skipped) + decoded,
                skipped[0],
            )

    def first_frame_id(self, topic: str) -> str:
        """``header.frame_id`` of the first message on ``topic`` (no leading ``/``)."""
        for _, msg in self.messages(topic):
            return frame_name(msg.header.frame_id)
        raise InputError(f"topic {topic} of {self.path} holds no message")

    def camera_infos(self, topic: str) -> list[tuple[int, Any]]:
        """``(stamp_ns, sensor_msgs/CameraInfo)`` of every message on ``topic``."""
        return [(stamp_ns(msg.header.stamp), msg) for _, msg in self.messages(topic)]

    def static_transforms(self) -> TransformTree:
        """The tree of every ``/tf_static`` transform in the bag (empty when none)."""
        tree = TransformTree()
        for topic in self.topics_of(*TF_TYPES):
            if topic.lstrip("/") != "tf_static":
                continue
            for _, msg in self.messages(topic):
                for tf in msg.transforms:
                    matrix = matrix_from_transform(tf.transform.translation, tf.transform.rotation)
                    tree.add(tf.header.frame_id, tf.child_frame_id, matrix)
        return tree

    def dynamic_transforms(self) -> list[TimedEdge]:
        """Every edge of ``/tf`` with its stamped planar poses, sorted by (parent, child)."""
        samples: dict[tuple[str, str], tuple[list[int], list[tuple[float, float, float]]]] = {}
        for topic in self.topics_of(*TF_TYPES):
            if topic.lstrip("/") != "tf":
                continue
            for _, msg in self.messages(topic):
                for tf in msg.transforms:
                    key = (frame_name(tf.header.frame_id), frame_name(tf.child_frame_id))
                    times, poses = samples.setdefault(key, ([], []))
                    times.append(stamp_ns(tf.header.stamp))
                    m = matrix_from_transform(tf.transform.translation, tf.transform.rotation)
                    poses.append(planar_pose(m))
        return [
            TimedEdge(parent, child, PoseTrack(times, poses))
            for (parent, child), (times, poses) in sorted(samples.items())
        ]

    def odometry(self, topic: str) -> Odometry:
        """Planar poses of a ``nav_msgs/Odometry`` topic.

        Raises:
            ValueError: The topic holds no message.
        """
        times, poses, frames = [], [], ("", "")
        for _, msg in self.messages(topic):
            pose = msg.pose.pose
            times.append(stamp_ns(msg.header.stamp))
            poses.append(planar_pose(matrix_from_transform(pose.position, pose.orientation)))
            frames = (frame_name(msg.header.frame_id), frame_name(msg.child_frame_id))
        if not times:
            raise InputError(f"odometry topic {topic} of {self.path} holds no message")
        odom, base = frames
        return Odometry(topic, odom or "odom", base or "base_link", PoseTrack(times, poses))
