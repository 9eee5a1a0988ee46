"""Video files read under the one decode rule: quiet, bounded, and never a crash on a name.

* **Names.** OpenCV's video functions take a ``str`` file name, convert it to UTF-8 and crash
  (signal 11) on one that does not encode (bytes Python keeps as surrogate escapes): such a path
  is refused by name (:func:`opencv_path`) before OpenCV sees it, for reading and writing.
* **Size.** A video's frame size is read from its container before the first frame is decoded
  and refused beyond ``MAX_DECODED_PIXELS``; each decoded frame is shrunk to ``MAX_FRAME_SIDE``
  (:func:`~sevnav.perception.image_files.fit_frame`), so a video of 8000 × 4500 frames costs
  what a 2048 px one does downstream.
* **Damage.** FFmpeg decodes on one thread, so what it reports on a frame ("header damaged",
  "moov atom not found" for a file cut at its head or tail) is caught within the call that meets
  it (:mod:`~sevnav.perception.native_output`): an input error naming the file, with FFmpeg's
  own lines at debug level (shown with ``-v``), never on the terminal beside it.

Convention:
    Frames are ``(H, W, 3)`` uint8 RGB; indices are frame numbers from 0.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.perception.image_files import MAX_DECODED_PIXELS, fit_frame
from sevnav.perception.native_output import native_messages

__all__ = [
    "open_video",
    "opencv_path",
    "read_video",
    "read_video_timed",
    "video_fps",
    "video_frame_count",
]

_FFMPEG_LINE = re.compile(r"^\[[\w,.-]+ @ (0x)?[0-9a-fA-F]+\]")  # "[mov,mp4,… @ 0x55…] …"


def opencv_path(path: Path, what: str = "the file") -> str:
    """``path`` as the ``str`` OpenCV's video functions take, refused if it is not UTF-8.

    Args:
        path: The file.
        what: What it is, for the message (``"--video-out"``).

    Raises:
        InputError: The name is not valid UTF-8 (the message shows it escaped).
    """
    text = str(path)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        shown = os.fsencode(text).decode("utf-8", errors="backslashreplace")
        raise InputError(
            f"{what} {shown}: OpenCV reads and writes videos only under UTF-8 file names; rename it"
        ) from None
    return text


def _damage(lines: list[str]) -> str | None:
    """The first of FFmpeg's messages (errors at OpenCV's log level), None when none came."""
    found = next((line for line in lines if _FFMPEG_LINE.match(line)), None)
    return None if found is None else _FFMPEG_LINE.sub("", found).strip() or found


def open_video(path: Path) -> Any:
    """An opened ``cv2.VideoCapture`` of a video whose container FFmpeg reads without damage.

    Raises:
        InputError: A name that is not UTF-8, or a file FFmpeg cannot open (named).
    """
    name = opencv_path(path, "the video")
    with native_messages(f"opening {path}") as lines:
        # one decoding thread: FFmpeg reports a damaged frame within the read that meets it
        # (frame threads print later, past the catch), and holds one frame's buffers, not one
        # per core
        capture = cv2.VideoCapture(name, cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, 1])
    damage = _damage(lines)
    if not capture.isOpened() or damage is not None:
        capture.release()
        why = f": {damage}" if damage else " (corrupt, or a codec OpenCV lacks)"
        raise InputError(f"cannot open {path} as a video{why}")
    return capture


def _property(path: Path, prop: int) -> float:
    capture = open_video(path)
    try:
        return float(capture.get(prop))
    finally:
        capture.release()


def video_fps(path: Path) -> float | None:
    """The frame rate [1/s] the container gives, None when it gives none."""
    fps = _property(path, cv2.CAP_PROP_FPS)
    return fps if math.isfinite(fps) and fps > 0 else None


def video_frame_count(path: Path) -> int | None:
    """The number of frames the container gives, None when it gives none."""
    total = _property(path, cv2.CAP_PROP_FRAME_COUNT)
    return int(total) if math.isfinite(total) and total > 0 else None


def _check_size(capture: Any, path: Path) -> None:
    w = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
    h = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
    if w * h > MAX_DECODED_PIXELS:
        raise InputError(
            f"{path} is a video of {w}x{h} px ({w * h / 1e6:.0f} MP) frames; sevnav reads "
            f"frames up to {MAX_DECODED_PIXELS / 1e6:.0f} MP"
        )


def read_video(path: Path, every: int = 1) -> Iterator[tuple[int, NDArray[np.uint8]]]:
    """``(index, frame)`` of frames ``0, every, 2·every, …``: :func:`read_video_timed` untimed."""
    for index, _, frame in read_video_timed(path, every):
        yield index, frame


def read_video_timed(
    path: Path, every: int = 1
) -> Iterator[tuple[int, float | None, NDArray[np.uint8]]]:
    """``(index, time, frame)`` of frames ``0, every, 2·every, …``, decoded one at a time.

    Args:
        path: The video file.
        every: Keep every ``every``-th frame (the others are grabbed, not converted), ≥ 1.

    Yields:
        The frame number, its time [s] from the container's timestamps (FFmpeg's
        presentation time, via ``CAP_PROP_POS_MSEC``; None when it gives none) and the
        ``(H, W, 3)`` uint8 RGB frame, longer side at most ``MAX_FRAME_SIDE``.

    Raises:
        InputError: A name that is not UTF-8, a file FFmpeg cannot open, frames beyond the
            pixel limit, a damaged frame (after the frames before it), or no frame at all.
    """
    capture = open_video(path)
    try:
        _check_size(capture, path)
        index, count = 0, 0
        while True:
            keep = index % every == 0
            with native_messages(f"reading {path} frame {index}") as lines:
                ok, bgr = capture.read() if keep else (capture.grab(), None)
            damage = _damage(lines)
            if damage is not None:
                raise InputError(f"{path}: frame {index} is damaged ({damage})")
            if not ok:
                break
            if keep and bgr is not None:
                count += 1
                if bgr.shape[0] * bgr.shape[1] > MAX_DECODED_PIXELS:  # the container lied
                    raise InputError(f"{path}: frame {index} is beyond the pixel limit")
                msec = float(capture.get(cv2.CAP_PROP_POS_MSEC))
                time_s = msec / 1000.0 if math.isfinite(msec) and msec >= 0 else None
                rgb = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), np.uint8)
                yield index, time_s, fit_frame(rgb)
            index += 1
    finally:
        capture.release()
    if count == 0:
        raise InputError(f"the video {path} has no frame OpenCV can decode")
