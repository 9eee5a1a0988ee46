"""The live node's camera: calibration from CameraInfo, the mounting, one projector per size.

:class:`LiveCamera` keeps the newest ``sensor_msgs/CameraInfo``'s intrinsics (else those of a
camera file), the mounting chosen once by :func:`sevnav.rosbag.mounting.choose_mounting` (no
``/tf_static`` live: the file's mounting or ``--height``/``--pitch``), and builds each
calibration's ground projector once, as ``sevnav bag`` does.

Without a pitch (no sevnav camera file, no ``--pitch``) the pitch is estimated from the first
frames as ``sevnav bag`` does (:class:`~sevnav.costmap.horizon.HorizonTracker`: the median of
the first 5 confident frames, at most :data:`~sevnav.rosbag.setup.ESTIMATE_FRAMES` looked at;
the default 5° without evidence) at ``--height`` or the assumed 1.2 m. Those first frames are
only predicted (counted as waiting); the mounting is chosen once the estimate is held, so
``/tf_static`` and every grid use the one held pitch, and ``/sevnav/info`` records it.

Convention: sizes ``(height, width)`` [px]; intrinsics [px].
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np

from sevnav.costmap import CameraModel, GroundProjector, mounting_transform
from sevnav.costmap.horizon import HorizonTracker
from sevnav.rosbag.mounting import Mounting, choose_mounting
from sevnav.rosbag.setup import ASSUMED_HEIGHT, DEFAULT_PITCH, ESTIMATE_FRAMES
from sevnav.rosbag.sources import Intrinsics
from sevnav.rosbag.transforms import TransformTree, frame_name

if TYPE_CHECKING:
    from sevnav.ros2.node import LiveConfig
    from sevnav.stream import FrameStream

__all__ = ["LiveCamera"]

_log = logging.getLogger(__name__)


class LiveCamera:
    """Calibration, mounting and projectors of the node's camera.

    Args:
        stream: The per-frame work (its base frame, grid and segmenter).
        config: The node's configuration (camera file, height, pitch, CameraInfo topic).
    """

    def __init__(self, stream: FrameStream, config: LiveConfig) -> None:
        self.stream, self.config = stream, config
        self.intrinsics: Intrinsics | None = None
        self.info_error: str | None = None
        self.mounting: Mounting | None = None
        self._info_frame = ""
        self._warm: Intrinsics | None = None  # the calibration warmed up for
        self._projectors: dict[tuple[Any, ...], tuple[CameraModel, GroundProjector]] = {}
        estimate = not config.camera_has_mounting and config.pitch is None
        self.tracker = HorizonTracker(DEFAULT_PITCH) if estimate else None
        self.height = ASSUMED_HEIGHT if config.height is None else config.height

    def _estimating(self) -> bool:
        """Whether the pitch is still being estimated (frames are not published yet)."""
        t = self.tracker
        return t is not None and not t.held and t.frames < ESTIMATE_FRAMES

    def estimate_from(self, image: Any) -> None:
        """While the pitch is estimated: predict ``image`` ``(H, W, 3)`` and observe it."""
        intrinsics = self.known()
        if not self._estimating() or intrinsics is None or self.tracker is None:
            return
        size = (int(image.shape[0]), int(image.shape[1]))
        # the calibration scaled to the decoded frame (ValueError: another aspect ratio)
        level = intrinsics.camera(mounting_transform(self.height, 0.0), size)
        prediction = self.stream.segmenter.predict(image)
        self.tracker.observe(prediction.levels, level, prediction.probs)

    def pitch_record(self) -> dict[str, Any]:
        """``{"camera": the estimate's record}`` when the pitch is estimated, else ``{}``."""
        if self.tracker is None:
            return {}
        return {"camera": {**self.tracker.record(), "height": self.height}}

    def on_camera_info(self, msg: Any) -> None:
        """Take a ``sensor_msgs/CameraInfo`` (an uncalibrated one is remembered as the reason)."""
        try:
            intrinsics = Intrinsics.from_camera_info(msg, rectified=self.config.rectified)
        except ValueError as exc:
            self.info_error = f"{self.config.camera_info_topic}: {exc}"
            return
        self.info_error = None
        self._info_frame = frame_name(msg.header.frame_id)
        if intrinsics != self.intrinsics:
            _log.info("camera intrinsics from %s", self.config.camera_info_topic)
        self.intrinsics = intrinsics

    def known(self) -> Intrinsics | None:
        """The CameraInfo's intrinsics, else the camera file's, else None (waiting)."""
        if self.intrinsics is None and self.config.camera is not None:
            return Intrinsics.of_camera(self.config.camera)
        return self.intrinsics

    def mount(self, camera_frame: str) -> None:
        """Choose the mounting once (the camera frame names its ``/tf_static`` edge).

        While the pitch is estimated, not yet (:meth:`camera` then gives None).
        """
        if self.mounting is None and not self._estimating():
            c = self.config
            pitch = c.pitch if self.tracker is None else self.tracker.pitch_deg
            self.mounting = choose_mounting(
                TransformTree(),
                self.stream.base_frame,
                camera_frame,
                camera=c.camera if c.camera_has_mounting else None,
                camera_source=c.camera_source,
                height=self.height,  # --height, else the assumed one (it scales the grid only)
                pitch=pitch,
            )
            if self.tracker is None and not c.camera_has_mounting and c.height is None:
                source = f"height {self.height:g} m (assumed), --pitch {pitch:g}"
                self.mounting = Mounting(
                    self.mounting.base_from_optical, source, self.mounting.edges
                )
                _log.info("mounting: %s", source)
            if self.tracker is not None:
                record = self.tracker.record()
                source = f"height {self.height:g} m, {record['source']} ({pitch:.2f} deg)"
                self.mounting = Mounting(
                    self.mounting.base_from_optical, source, self.mounting.edges
                )
                _log.info("mounting: %s", source)

    def camera(self, image_size: tuple[int, int]) -> tuple[CameraModel, GroundProjector] | None:
        """``(camera, projector)`` for frames of ``image_size``, or None while waiting.

        The calibration is scaled to the frame's size when the frame was resized uniformly
        (a frame over the 2,048 px frame side is shrunk when it is decoded). Only the newest
        calibration's projectors are kept.

        Raises:
            ValueError: The frame's aspect ratio is not the calibration's (also while waiting
                for the mounting, so the reason is said at once).
        """
        intrinsics = self.known()
        if intrinsics is None:
            return None
        size = (int(image_size[0]), int(image_size[1]))
        key = (intrinsics, size)
        if key not in self._projectors:
            mounting = self.mounting
            base_from_optical = (  # without a mounting yet: a level one, to check the size
                mounting.base_from_optical if mounting else mounting_transform(self.height, 0.0)
            )
            try:
                camera = intrinsics.camera(base_from_optical, size)
            except ValueError as exc:
                ih, iw = intrinsics.image_size
                raise ValueError(
                    f"image of {size[1]}x{size[0]} px does not fit the camera's calibration "
                    f"({iw}x{ih}): {exc}"
                ) from None
            if self.mounting is None:
                return None
            self._projectors = {k: v for k, v in self._projectors.items() if k[0] == intrinsics}
            self._projectors[key] = (camera, self.stream.projector(camera))
        return self._projectors[key]

    def prepare(self) -> None:
        """Warm up between frames: the projector and one model pass, once per calibration.

        So that the first frame after the CameraInfo is not the slow one.
        """
        intrinsics = self.known()
        if intrinsics is None or intrinsics == self._warm:
            return
        self._warm = intrinsics
        try:
            if self._info_frame:  # else the first image's frame id names the mounting
                self.mount(self._info_frame)
            self.camera(intrinsics.image_size)
            h, w = intrinsics.image_size
            self.stream.segmenter.predict(np.zeros((h, w, 3), np.uint8))
        except ValueError as exc:  # the frames will say it again
            _log.debug("warm-up: %s", exc)
