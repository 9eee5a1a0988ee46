"""``--video-out``: the panels of ``plan-from-image`` as one video file.

:class:`PanelVideo` writes the panels under a temporary name in the target folder
(``.<stem>.<pid>.partial<suffix>``) and renames the file into place on :meth:`PanelVideo.close`
once the file is whole (a full disk is an error naming the video, never a video reported that
no frame of decodes); the temporary file of a killed run is removed by the next run writing the
same video; :func:`panel_fps` is its frame rate, the
first input video's (divided by ``--every``) or :data:`PANEL_FPS_OF_IMAGES` for images.

Convention:
    Panels ``(H, W, 3)`` uint8 RGB; frame rates [1/s].
"""

from __future__ import annotations

import errno
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.cli.video_files import opencv_path
from sevnav.errors import InputError
from sevnav.files import partial_path, remove_stale_partials

__all__ = ["PANEL_FPS_OF_IMAGES", "VIDEO_CODECS", "PanelVideo", "panel_fps"]

VIDEO_CODECS = {".mp4": "mp4v", ".avi": "MJPG"}
"""``--video-out`` suffix → FourCC that OpenCV's bundled FFmpeg writes."""

PANEL_FPS_OF_IMAGES = 5.0
"""Frame rate [1/s] of ``--video-out`` when the first input is not a video."""


def panel_fps(sources: Sequence[Any], every: int) -> float:
    """Frame rate [1/s] of the panel video: the first source's (a video) over ``every``.

    Args:
        sources: The inputs (``frame_sources.FrameSource``, with ``fps()``), first first.
        every: Every how many frames of a video are planned (``--every``).
    """
    fps = sources[0].fps()  # opened quietly: a damaged video's FFmpeg messages are caught
    return fps / every if fps is not None else PANEL_FPS_OF_IMAGES


def _video_is_whole(path: Path) -> bool:
    """Whether the file's top-level boxes (mp4) or chunks (avi) tile it exactly.

    A video cut short (a full disk, a killed writer) fails this: its index (``moov``,
    ``idx1``) is missing or its last box runs past the end. Read without a decoder, so no
    FFmpeg message reaches stderr.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(12)
        if head[:4] == b"RIFF":  # AVI: RIFF chunks (OpenDML adds RIFF AVIX ones)
            pos, kinds = 0, set()
            while pos + 12 <= size:
                f.seek(pos)
                chunk = f.read(12)  # "RIFF", length, form type
                length, kind = int.from_bytes(chunk[4:8], "little"), chunk[8:12]
                kinds.add(kind)
                pos += 8 + length + (length & 1)
            return pos == size and b"AVI " in kinds
        pos, boxes = 0, set()
        while pos + 8 <= size:
            f.seek(pos)
            length, kind = int.from_bytes(f.read(4), "big"), f.read(4)
            if length == 1:
                length = int.from_bytes(f.read(8), "big")
            elif length == 0:
                length = size - pos
            if length < 8:
                return False
            boxes.add(kind)
            pos += length
        return pos == size and {b"moov", b"mdat"} <= boxes


class PanelVideo:
    """A video of the panels, opened at the first panel's size (later panels are resized).

    Written under a temporary name in the target folder (``.<stem>.<pid>.partial<suffix>``)
    and renamed on :meth:`close` once the file is whole; :meth:`discard` removes it, and so
    does the next run writing the same video when a run was killed.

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
        opencv_path(path, "--video-out")  # OpenCV crashes on a name that is not UTF-8
        self.path = path
        self.fps = float(fps)
        self._tmp = partial_path(path)
        self._writer: Any = None
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def write(self, panel: NDArray[np.uint8]) -> None:
        """Append one RGB panel."""
        h, w = panel.shape[:2]
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_partials(self.path)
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
        """Finish the file and move it into place; None when no panel was written.

        Raises:
            OSError: The file is not whole (a full disk): it is removed, never reported.
        """
        if self._writer is None:
            return None
        self._writer.release()
        self._writer = None
        if not _video_is_whole(self._tmp):  # OpenCV does not report failed writes
            self._tmp.unlink(missing_ok=True)
            raise OSError(
                errno.EIO,
                f"the video could not be written whole ({self.frames} panels; disk full?)",
                str(self.path),
            )
        os.replace(self._tmp, self.path)
        return self.path

    def discard(self) -> None:
        """Drop a partly written video."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._tmp.unlink(missing_ok=True)
