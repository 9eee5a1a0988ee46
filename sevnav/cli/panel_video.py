"""``--video-out``: the panels of ``plan-from-image`` as one video file.

:class:`PanelVideo` writes the panels under a temporary name in the target folder and renames
the file into place on :meth:`PanelVideo.close`; :func:`panel_fps` is its frame rate, the
first input video's (divided by ``--every``) or :data:`PANEL_FPS_OF_IMAGES` for images.

Convention:
    Panels ``(H, W, 3)`` uint8 RGB; frame rates [1/s].
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

__all__ = ["PANEL_FPS_OF_IMAGES", "VIDEO_CODECS", "PanelVideo", "panel_fps"]

VIDEO_CODECS = {".mp4": "mp4v", ".avi": "MJPG"}
"""``--video-out`` suffix → FourCC that OpenCV's bundled FFmpeg writes."""

PANEL_FPS_OF_IMAGES = 5.0
"""Frame rate [1/s] of ``--video-out`` when the first input is not a video."""


def panel_fps(sources: Sequence[Any], every: int) -> float:
    """Frame rate [1/s] of the panel video: the first source's (a video) over ``every``.

    Args:
        sources: The inputs (``frame_sources.FrameSource``: ``path``, ``video``), first first.
        every: Every how many frames of a video are planned (``--every``).
    """
    first = sources[0]
    if not first.video:
        return PANEL_FPS_OF_IMAGES
    capture = cv2.VideoCapture(str(first.path))
    try:
        fps = float(capture.get(cv2.CAP_PROP_FPS))
    finally:
        capture.release()
    return fps / every if math.isfinite(fps) and fps > 0 else PANEL_FPS_OF_IMAGES


class PanelVideo:
    """A video of the panels, opened at the first panel's size (later panels are resized).

    Written under a temporary name in the target folder and renamed on :meth:`close`;
    :meth:`discard` removes it.

    Args:
        path: Target ``.mp4`` or ``.avi`` file.
        fps: Frame rate [1/s], > 0.

    Raises:
        ValueError: Another suffix, or a frame rate that is not positive.
    """

    def __init__(self, path: Path, fps: float) -> None:
        suffix = path.suffix.lower()
        if suffix not in VIDEO_CODECS:
            raise InputError(
                f"--video-out must end in {' or '.join(VIDEO_CODECS)}, got {path.name!r}"
            )
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"the panel video needs a frame rate > 0, got {fps!r}")
        self.path = path
        self.fps = float(fps)
        self._tmp = path.with_name(f".{path.stem}.{os.getpid()}.partial{suffix}")
        self._writer: Any = None
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def write(self, panel: NDArray[np.uint8]) -> None:
        """Append one RGB panel."""
        h, w = panel.shape[:2]
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._size = (w - w % 2, h - h % 2)  # even sizes for the codecs' chroma planes
            fourcc = cv2.VideoWriter.fourcc(*VIDEO_CODECS[self.path.suffix.lower()])
            self._writer = cv2.VideoWriter(str(self._tmp), fourcc, self.fps, self._size)
            if not self._writer.isOpened():
                self._writer = None
                raise InputError(f"OpenCV cannot write the video {self.path}")
        assert self._size is not None
        bgr = cv2.cvtColor(panel, cv2.COLOR_RGB2BGR)
        if (w, h) != self._size:
            bgr = cv2.resize(bgr, self._size, interpolation=cv2.INTER_AREA)
        self._writer.write(bgr)
        self.frames += 1

    def close(self) -> Path | None:
        """Finish the file and move it into place; None when no panel was written."""
        if self._writer is None:
            return None
        self._writer.release()
        self._writer = None
        os.replace(self._tmp, self.path)
        return self.path

    def discard(self) -> None:
        """Drop a partly written video."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._tmp.unlink(missing_ok=True)
