"""Where the camera, its calibration, its mounting and the robot's motion come from in a bag.

Rules (the ROS conventions ``sevnav bag`` follows):
    * **Image topic**: the one ``sensor_msgs/Image`` or ``CompressedImage`` topic of the bag, or
      the one asked for.
    * **Calibration**: ``sensor_msgs/CameraInfo`` on the topic beside the image by the
      image_transport convention (``/ns/image_raw`` and ``/ns/image_raw/compressed`` →
      ``/ns/camera_info``), or the one asked for; each frame takes the message nearest to its
      header stamp (before or after it). ``K`` and ``D`` are used for raw images; for images
      whose topic names them rectified (``image_rect...``), ``P`` without distortion.
    * **Motion**: a ``nav_msgs/Odometry`` topic (asked for, or the only one in the bag), else
      the ``/tf`` edge into the camera's static tree (``odom → base_link``; an edge whose parent
      is ``odom`` is preferred when several qualify). Its child is the **base frame**.
    * **Mounting**: ``base_from_optical`` composed along ``/tf_static`` from the base frame to
      the image's ``frame_id``, else from the options (:mod:`sevnav.rosbag.mounting`, which
      also picks the base frame without motion: the root of the camera's static tree). The
      ground is the plane z = 0 of the base frame (REP 105's ``base_footprint``).

Convention: frames as in :mod:`sevnav.rosbag.transforms`; intrinsics [px] with pixel
``(u, v) = (column, row)``; sizes ``(height, width)``.
"""

from __future__ import annotations

import bisect
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import CameraModel
from sevnav.costmap.camera_info import camera_info_from_message
from sevnav.errors import InputError
from sevnav.rosbag.reading import CAMERA_INFO, IMAGE_TYPES, ODOMETRY, BagReader
from sevnav.rosbag.transforms import PoseTrack, TransformTree

__all__ = [
    "CameraInfoTrack",
    "Intrinsics",
    "Motion",
    "camera_info_topic_for",
    "choose_camera_info_topic",
    "choose_image_topic",
    "find_motion",
]

_log = logging.getLogger(__name__)

_TRANSPORTS = {"compressed", "compressedDepth", "theora", "zstd", "ffmpeg"}


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of one ``CameraInfo`` (hashable, so cameras can be cached).

    Attributes:
        image_size: ``(height, width)`` [px].
        fx: Focal length along u [px].
        fy: Focal length along v [px].
        cx: Principal point u [px].
        cy: Principal point v [px].
        distortion: OpenCV coefficients (empty = none).
        distortion_model: How ``distortion`` is read (``plumb_bob``, ``rational_polynomial``
            or ``equidistant``).
    """

    image_size: tuple[int, int]
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()
    distortion_model: str = "plumb_bob"

    @classmethod
    def from_camera_info(
        cls, msg: Any, *, rectified: bool = False, source: str = "CameraInfo"
    ) -> Intrinsics:
        """Intrinsics of a ``sensor_msgs/CameraInfo`` (ROS 1 ``K``/``D``/``P`` or ROS 2 ``k``...).

        Read by :func:`sevnav.costmap.camera_info.camera_info_from_message`, the rules of a
        camera_info file (``plumb_bob``, ``rational_polynomial``, ``equidistant``). For
        rectified frames, ``P``'s intrinsics without distortion; ``R`` is not applied (the
        mounting comes from the images' own frame in TF).

        Raises:
            ValueError: An uncalibrated message (``K`` all zero), or a distortion model or
                coefficients the camera_info rules refuse.
        """
        if not np.asarray(_field(msg, "k"), dtype=np.float64).any():
            raise InputError("the CameraInfo is uncalibrated (K = 0)")
        info = camera_info_from_message(msg, source, rectified=rectified)
        k = info.K
        return cls(
            info.image_size,
            k[0, 0],
            k[1, 1],
            k[0, 2],
            k[1, 2],
            info.distortion,
            info.distortion_model,
        )

    @classmethod
    def of_camera(cls, camera: CameraModel) -> Intrinsics:
        """The intrinsics of a camera model."""
        return cls(
            camera.image_size,
            camera.fx,
            camera.fy,
            camera.cx,
            camera.cy,
            camera.distortion,
            camera.distortion_model,
        )

    def camera(
        self, base_from_camera: NDArray[np.float64], image_size: tuple[int, int]
    ) -> CameraModel:
        """The camera model with this calibration and mounting, for frames of ``image_size``."""
        camera = CameraModel(
            self.image_size,
            self.fx,
            self.fy,
            self.cx,
            self.cy,
            base_from_camera,
            self.distortion,
            self.distortion_model,
        )
        return camera if camera.image_size == tuple(image_size) else camera.scaled_to(image_size)


def _field(msg: Any, name: str) -> Any:
    """A CameraInfo matrix field by its ROS 2 name, or its ROS 1 upper-case name."""
    return getattr(msg, name) if hasattr(msg, name) else getattr(msg, name.upper())


class CameraInfoTrack:
    """The calibrations of a CameraInfo topic by stamp; each frame takes the nearest one.

    Args:
        topic: The topic (for messages).
        infos: ``(stamp_ns, Intrinsics)`` pairs, at least one.
    """

    def __init__(self, topic: str, infos: Sequence[tuple[int, Intrinsics]]) -> None:
        if not infos:
            raise InputError(f"camera info topic {topic} holds no message")
        ordered = sorted(infos, key=lambda item: item[0])
        self.topic = topic
        self._times = [t for t, _ in ordered]
        self._values = [v for _, v in ordered]

    def nearest(self, stamp_ns: int) -> Intrinsics:
        """The calibration whose stamp is nearest to ``stamp_ns`` (the earlier one on a tie)."""
        i = bisect.bisect_left(self._times, stamp_ns)
        if i == 0:
            return self._values[0]
        if i == len(self._times):
            return self._values[-1]
        before, after = self._times[i - 1], self._times[i]
        return self._values[i] if after - stamp_ns < stamp_ns - before else self._values[i - 1]

    @classmethod
    def read(cls, reader: BagReader, topic: str, image_topic: str) -> CameraInfoTrack:
        """Read every CameraInfo of ``topic``; rectified when the image topic says so."""
        rectified = "rect" in _image_name(image_topic)
        infos = []
        for stamp, msg in reader.camera_infos(topic):
            try:
                intrinsics = Intrinsics.from_camera_info(
                    msg, rectified=rectified, source=f"{topic} of {reader.path}"
                )
            except ValueError as exc:
                text = str(exc)
                named = str(reader.path) in text
                raise InputError(text if named else f"{reader.path}: {topic}: {text}") from exc
            infos.append((stamp, intrinsics))
        return cls(topic, infos)


def _image_name(image_topic: str) -> str:
    """Last name of an image topic, its transport dropped (``image_rect`` of ``.../compressed``)."""
    parts = image_topic.split("/")
    return parts[-2] if len(parts) > 2 and parts[-1] in _TRANSPORTS else parts[-1]


def camera_info_topic_for(image_topic: str) -> str:
    """The CameraInfo topic beside an image topic (image_transport convention).

    Example:
        >>> camera_info_topic_for("/cam/front/image_raw/compressed")
        '/cam/front/camera_info'
    """
    parts = image_topic.split("/")
    if len(parts) > 2 and parts[-1] in _TRANSPORTS:
        parts = parts[:-1]
    return "/".join([*parts[:-1], "camera_info"])


def choose_image_topic(reader: BagReader, requested: str | None) -> str:
    """The image topic to read: ``requested`` (checked) or the only one of the bag.

    Raises:
        ValueError: No image topic, several without a choice, or a requested topic that is
            missing or holds no images (the message lists the bag's image topics).
    """
    found = reader.topics_of(*IMAGE_TYPES)
    listed = ", ".join(found) or "none"
    if requested is not None:
        if requested not in reader.topics:
            raise InputError(f"{reader.path} has no topic {requested}; image topics: {listed}")
        if requested not in found:
            raise InputError(
                f"topic {requested} of {reader.path} holds {reader.topics[requested]}, not "
                f"sensor_msgs/Image or CompressedImage; image topics: {listed}"
            )
        return requested
    if not found:
        raise InputError(
            f"{reader.path} holds no images (no sensor_msgs/Image or CompressedImage topic)"
        )
    if len(found) > 1:
        raise InputError(
            f"{reader.path} has several image topics ({listed}); pick one with --image-topic"
        )
    return found[0]


def choose_camera_info_topic(
    reader: BagReader, image_topic: str, requested: str | None
) -> str | None:
    """The CameraInfo topic of the image topic, ``requested`` (checked), or None when absent.

    Raises:
        ValueError: A requested topic that is missing or not ``sensor_msgs/CameraInfo``.
    """
    if requested is None:
        topic = camera_info_topic_for(image_topic)
        return topic if reader.topics.get(topic) == CAMERA_INFO else None
    if reader.topics.get(requested) != CAMERA_INFO:
        infos = ", ".join(reader.topics_of(CAMERA_INFO)) or "none"
        what = "no topic" if requested not in reader.topics else "no CameraInfo topic"
        raise InputError(f"{reader.path} has {what} {requested}; CameraInfo topics: {infos}")
    return requested


@dataclass(frozen=True, eq=False)
class Motion:
    """The robot's planar motion: poses of ``base_frame`` in ``odom_frame`` over time."""

    source: str
    odom_frame: str
    base_frame: str
    track: PoseTrack


def find_motion(
    reader: BagReader, tree: TransformTree, camera_frame: str, odom_topic: str | None
) -> Motion | None:
    """The motion of the robot by the rules of this module, or None when the bag has none.

    Raises:
        ValueError: A requested odometry topic that is missing or not ``nav_msgs/Odometry``,
            or several Odometry topics and no choice.
    """
    found = reader.topics_of(ODOMETRY)
    if odom_topic is not None and odom_topic not in found:
        what = "no topic" if odom_topic not in reader.topics else "no nav_msgs/Odometry topic"
        listed = ", ".join(found) or "none"
        raise InputError(f"{reader.path} has {what} {odom_topic}; Odometry topics: {listed}")
    if odom_topic is None and len(found) > 1:
        raise InputError(
            f"{reader.path} has several odometry topics ({', '.join(found)}); pick one with "
            "--odom-topic"
        )
    if odom_topic is not None or found:
        odometry = reader.odometry(odom_topic or found[0])
        source = f"nav_msgs/Odometry on {odometry.topic}"
        return Motion(source, odometry.odom_frame, odometry.base_frame, odometry.track)
    edges = reader.dynamic_transforms()
    component = tree.connected(camera_frame)
    candidates = [e for e in edges if e.child in component] or [
        e for e in edges if e.parent == "odom"
    ]
    if len(candidates) > 1:
        candidates = [e for e in candidates if e.parent == "odom"] or candidates
        if len(candidates) > 1:
            _log.warning(
                "several /tf edges could be the odometry (%s); using the first",
                ", ".join(f"{e.parent} -> {e.child}" for e in candidates),
            )
    if not candidates:
        return None
    edge = candidates[0]
    return Motion(f"/tf {edge.parent} -> {edge.child}", edge.parent, edge.child, edge.track)
