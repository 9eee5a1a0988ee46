"""What one bag offers and what sevnav uses from it, resolved once before its frames.

:func:`resolve_setup` applies the rules of :mod:`sevnav.rosbag.sources` (image topic,
calibration, motion) and :mod:`sevnav.rosbag.mounting` (base frame, mounting) to an open bag,
with a camera given beside it (a camera file) for what the bag lacks, and logs each choice.

Convention: frames as in :mod:`sevnav.rosbag.transforms`; intrinsics [px]; sizes
``(height, width)``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

from sevnav.costmap import CameraModel
from sevnav.errors import InputError
from sevnav.rosbag.mounting import Mounting, base_frame_for, choose_mounting
from sevnav.rosbag.reading import BagReader
from sevnav.rosbag.sources import (
    CameraInfoTrack,
    Intrinsics,
    Motion,
    camera_info_topic_for,
    choose_camera_info_topic,
    choose_image_topic,
    find_motion,
)

__all__ = ["BagSetup", "resolve_setup"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class BagSetup:
    """What the bag offers and what is used.

    Attributes:
        image_topic: The camera topic.
        camera_frame: The images' ``frame_id`` (their optical frame).
        base_frame: The robot's base frame.
        infos: The CameraInfo track, or None (the given camera's intrinsics are used).
        intrinsics: The given camera's intrinsics (used without CameraInfo), or None.
        mounting: The mounting as used and its ``/tf_static`` edges.
        motion: The robot's motion (odometry or ``/tf``), or None.
        sources: Where each part came from, for the logs and the settings (JSON-ready).
    """

    image_topic: str
    camera_frame: str
    base_frame: str
    infos: CameraInfoTrack | None
    intrinsics: Intrinsics | None
    mounting: Mounting
    motion: Motion | None
    sources: dict[str, Any]

    def camera(self, stamp_ns: int, image_size: tuple[int, int]) -> tuple[Any, CameraModel]:
        """``(key, camera)`` of a frame: its nearest CameraInfo (else the given camera's).

        Equal keys give equal cameras, so a caller can keep one projector per key.
        """
        intrinsics = self.infos.nearest(stamp_ns) if self.infos is not None else self.intrinsics
        assert intrinsics is not None  # resolve_setup refuses a bag without any intrinsics
        camera = intrinsics.camera(self.mounting.base_from_optical, image_size)
        return (intrinsics, tuple(image_size)), camera

    def pose(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The base frame's planar pose in the odometry frame at ``stamp_ns`` (None: no motion)."""
        return None if self.motion is None else self.motion.track.at(stamp_ns)


def resolve_setup(
    bag: BagReader,
    *,
    image_topic: str | None = None,
    camera_info_topic: str | None = None,
    odom_topic: str | None = None,
    camera: CameraModel | None = None,
    camera_has_mounting: bool = False,
    camera_source: str = "--camera",
    height: float | None = None,
    pitch: float | None = None,
) -> BagSetup:
    """Resolve the topics, calibration, motion and mounting of ``bag``.

    Args:
        bag: The open bag.
        image_topic: The image topic asked for, or None (the only one).
        camera_info_topic: The CameraInfo topic asked for, or None (beside the images).
        odom_topic: The odometry topic asked for, or None (the only one, else ``/tf``).
        camera: A camera given beside the bag (its intrinsics when the bag has no usable
            CameraInfo), or None.
        camera_has_mounting: Whether ``camera`` holds a mounting (a sevnav camera file; a ROS
            camera_info file does not).
        camera_source: How to name ``camera`` in logs and messages (the option and file).
        height: Camera height [m] for the mounting without ``/tf_static``, or None.
        pitch: Camera pitch [deg] with ``height``, or None (0).

    Returns:
        The :class:`BagSetup`.

    Raises:
        ValueError: No image topic, no intrinsics (no CameraInfo and no camera), or no
            mounting (:func:`sevnav.rosbag.mounting.choose_mounting`).
    """
    topic = choose_image_topic(bag, image_topic)
    camera_frame = bag.first_frame_id(topic)
    tree = bag.static_transforms()
    motion = find_motion(bag, tree, camera_frame, odom_topic)
    base = base_frame_for(tree, camera_frame, motion.base_frame if motion else None)
    info_topic = choose_camera_info_topic(bag, topic, camera_info_topic)
    infos = None
    if info_topic is not None:
        try:
            infos = CameraInfoTrack.read(bag, info_topic, topic)
        except ValueError as exc:
            if camera is None:
                raise InputError(f"{exc}; give the intrinsics with --camera") from exc
            _log.warning("%s: using the intrinsics of %s", exc, camera_source)
    if infos is None and camera is None:
        raise InputError(
            f"no camera: {bag.path} has no sensor_msgs/CameraInfo on "
            f"{camera_info_topic or camera_info_topic_for(topic)} (pick one with "
            "--camera-info-topic) and no --camera was given"
        )
    mounting = choose_mounting(
        tree,
        base,
        camera_frame,
        camera=camera if camera_has_mounting else None,
        camera_source=camera_source,
        height=height,
        pitch=pitch,
    )
    sources = {
        "image_topic": topic,
        "calibration": f"CameraInfo on {infos.topic}" if infos else camera_source,
        "mounting": mounting.source,
        "motion": motion.source if motion else None,
        "base_frame": base,
        "odom_frame": motion.odom_frame if motion else None,
        "camera_frame": camera_frame,
    }
    for key, value in sources.items():
        _log.info("%s: %s", key.replace("_", " "), value or "none (no fused costmap)")
    intrinsics = None if camera is None else Intrinsics.of_camera(camera)
    return BagSetup(topic, camera_frame, base, infos, intrinsics, mounting, motion, sources)
