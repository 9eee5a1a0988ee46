"""What one bag offers and what sevnav uses from it, resolved once before its frames.

:func:`resolve_setup` applies the rules of :mod:`sevnav.rosbag.sources` (image topic,
calibration, motion) and :mod:`sevnav.rosbag.mounting` (base frame, mounting) to an open bag,
with a camera given beside it (a camera file) for what the bag lacks, and logs each choice.

When nothing gives the camera's pitch (no ``/tf_static`` chain, no sevnav camera file, no
``--pitch``) or the pitch is asked to be estimated (``--pitch auto``), the mounting is first the
level one at the given (or assumed 1.2 m) height, and :func:`estimate_setup_pitch` estimates the
pitch from the first frames' predictions (:class:`~sevnav.costmap.horizon.HorizonTracker`: the
median of the first 5 confident frames) before any frame is written; every frame then uses that
one held pitch, and ``sources["camera"]`` records the estimate.

Convention: frames as in :mod:`sevnav.rosbag.transforms`; intrinsics [px]; sizes
``(height, width)``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

from sevnav.costmap import CameraModel, mounting_transform
from sevnav.costmap.horizon import HorizonTracker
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

__all__ = ["BagSetup", "estimate_setup_pitch", "resolve_setup"]

_log = logging.getLogger(__name__)

ASSUMED_HEIGHT = 1.2
"""Camera height [m] assumed when the pitch is estimated and no ``--height`` is given."""

DEFAULT_PITCH = 5.0
"""Pitch [deg] used when the pitch is to be estimated but no frame gives horizon evidence."""

ESTIMATE_FRAMES = 50
"""Used frames at most that :func:`estimate_setup_pitch` looks at before holding."""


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
        estimate_height: The height [m] of a level mounting whose pitch is still to be
            estimated (:func:`estimate_setup_pitch`), else None.
    """

    image_topic: str
    camera_frame: str
    base_frame: str
    infos: CameraInfoTrack | None
    intrinsics: Intrinsics | None
    mounting: Mounting
    motion: Motion | None
    sources: dict[str, Any]
    estimate_height: float | None = None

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
    estimate: bool = False,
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
        pitch: Camera pitch [deg] with ``height``, or None: estimated from the frames when
            nothing else gives the mounting (see the module docstring).
        estimate: Estimate the pitch (``--pitch auto``; ``pitch`` must be None) unless a
            ``/tf_static`` chain gives the mounting.

    Returns:
        The :class:`BagSetup`.

    Raises:
        ValueError: No image topic, no intrinsics (no CameraInfo and no camera), or no
            mounting (:func:`sevnav.rosbag.mounting.choose_mounting`), or ``estimate`` with
            a pitch or a sevnav camera file (which holds its mounting).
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
    own = camera if camera_has_mounting else None
    chained = camera_frame in tree.frames and tree.chain(base, camera_frame) is not None
    if estimate and (pitch is not None or own is not None):
        raise InputError(
            "--pitch auto estimates the pitch: give no --pitch and no sevnav camera file "
            f"(which holds its mounting; {camera_source})"
        )
    if estimate and chained:
        _log.warning("the mounting comes from /tf_static; --pitch auto ignored")
    estimate_height = None
    if not chained and own is None and pitch is None:
        estimate_height = ASSUMED_HEIGHT if height is None else height
        height, pitch = estimate_height, 0.0  # level, tilted by estimate_setup_pitch
    mounting = choose_mounting(
        tree,
        base,
        camera_frame,
        camera=own,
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
    return BagSetup(
        topic, camera_frame, base, infos, intrinsics, mounting, motion, sources, estimate_height
    )


def estimate_setup_pitch(setup: BagSetup, frames: Iterable[Any], segmenter: Any) -> BagSetup:
    """``setup`` with the pitch estimated from ``frames`` (a no-op unless it is to be estimated).

    Args:
        setup: From :func:`resolve_setup`; only one with ``estimate_height`` changes.
        frames: The used frames in order (``image``, ``stamp_ns``: ``BagFrame``); read until
            the estimate is held or :data:`ESTIMATE_FRAMES` were seen.
        segmenter: Anything with ``predict(image)`` giving ``levels`` and ``probs``.

    Returns:
        The setup with the mounting tilted by the held pitch (or :data:`DEFAULT_PITCH` without
        horizon evidence), ``estimate_height`` None, and ``sources["camera"]`` the tracker's
        record (:meth:`~sevnav.costmap.horizon.HorizonTracker.record`) with the height.
    """
    height = setup.estimate_height
    if height is None:
        return setup
    tracker = HorizonTracker(DEFAULT_PITCH)
    for seen, frame in enumerate(frames):
        if tracker.held or seen >= ESTIMATE_FRAMES:
            break
        _, level = setup.camera(frame.stamp_ns, frame.image.shape[:2])
        prediction = segmenter.predict(frame.image)
        tracker.observe(prediction.levels, level, prediction.probs)
    record = {**tracker.record(), "height": height}
    matrix = mounting_transform(height, tracker.pitch_deg)
    source = f"height {height:g} m, {record['source']} ({tracker.pitch_deg:.2f} deg)"
    edges = tuple((parent, child, matrix) for parent, child, _ in setup.mounting.edges)
    _log.info("mounting: %s", source)
    sources = {**setup.sources, "mounting": source, "camera": record}
    return replace(
        setup, mounting=Mounting(matrix, source, edges), sources=sources, estimate_height=None
    )
