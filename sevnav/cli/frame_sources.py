"""The frames of ``plan-from-image``'s inputs: image files, folders of images, video files.

* An **image file** is one frame named by its stem (``frame.png`` → ``frame``), index 0.
* A **folder** holds its image files (by suffix, sorted by name, not recursive); this
  command's own outputs (``*_plan.png``, ``*_costmap.png``) are skipped, so a folder can also be
  the output folder. Frames ``0, N, 2N, …`` of the sorted list with ``--every N``; each keeps
  its own stem as its name and its position in the folder as its index.
* A **video file** (by suffix; whatever OpenCV's ``VideoCapture`` reads) gives frames
  ``0, N, 2N, …`` named ``<stem>_<index:06d>`` (index = frame number in the video).

Every frame follows the one decode rule of :mod:`sevnav.perception.image_files`: image files
are read as bytes (any file name works); a video's frame size is read from the container before
the first frame is decoded and refused beyond ``MAX_DECODED_PIXELS``, and each decoded frame is
shrunk to ``MAX_FRAME_SIDE``. A video whose decoder reports damage (a file cut at its head or
tail, "moov atom not found") is an input error naming it; what FFmpeg prints is caught and
logged at debug level. OpenCV needs a ``str`` file name for videos: a path that is not valid
UTF-8 is refused by name (:func:`opencv_path`) rather than handed to it (where it crashes).

Frames are read one at a time (a video is never held in memory) as ``(H, W, 3)`` uint8 RGB;
:func:`sevnav.stream.predict_ahead` runs the model on the next frames on a background thread
while the caller plans the current one.

Convention:
    Sizes are ``(height, width)`` [px]; indices count from 0.
"""

from __future__ import annotations

import logging
import math
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.perception.datasets.frame import utf8_name
from sevnav.perception.image_files import MAX_DECODED_PIXELS, fit_frame
from sevnav.perception.native_output import native_messages

__all__ = [
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "FrameReader",
    "FrameSource",
    "InputFrame",
    "check_output_names",
    "expand_inputs",
    "opencv_path",
    "read_image",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")
"""Suffixes (lower case) that a folder's listing takes as images."""

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv")
"""Suffixes (lower case) of files read as videos; any other file is decoded as one image."""

_OWN_OUTPUTS = ("_plan", "_costmap")

_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class InputFrame:
    """One frame to plan on.

    Attributes:
        image: ``(H, W, 3)`` uint8 RGB.
        name: Output stem: the image's stem, or ``<video stem>_<index:06d>`` (valid UTF-8:
            the bytes of a file name that is not are written ``%XX``).
        source: The file it came from.
        index: Frame number in its video, position in its folder, or 0 for an image file.
        video: Whether it came from a video.
    """

    image: NDArray[np.uint8]
    name: str
    source: Path
    index: int
    video: bool


@dataclass(frozen=True)
class FrameSource:
    """One input file: an image (``video`` False) or a video read every ``every`` frames.

    Attributes:
        path: The file.
        video: Whether to read it with ``cv2.VideoCapture``.
        index: Position in its folder (images), 0 otherwise.
        every: Keep video frames ``0, every, 2·every, …``.
    """

    path: Path
    video: bool
    index: int = 0
    every: int = 1

    def frames(self) -> Iterator[InputFrame]:
        """The source's frames, read one at a time."""
        if not self.video:
            name = utf8_name(self.path.stem)  # valid UTF-8, for output names, CSV and JSON
            yield InputFrame(read_image(self.path), name, self.path, self.index, False)
            return
        yield from _video_frames(self.path, self.every)

    def fps(self) -> float | None:
        """A video's frame rate [1/s] from its container (None for an image, or unknown)."""
        if not self.video:
            return None
        capture = _open_video(self.path)
        try:
            fps = float(capture.get(cv2.CAP_PROP_FPS))
        finally:
            capture.release()
        return fps if math.isfinite(fps) and fps > 0 else None

    def expected_count(self) -> int | None:
        """How many frames :meth:`frames` will give (a video's container may not say: None)."""
        if not self.video:
            return 1
        capture = _open_video(self.path)
        try:
            total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        finally:
            capture.release()
        return -(-total // self.every) if total > 0 else None


class FrameReader:
    """The frames of every source in order; in a sequence a damaged input is skipped.

    With one source, a frame that cannot be decoded raises (the command exits 2 naming it).
    With several, it is counted in :attr:`skipped` (and logged at debug level) and the next
    source follows (a damaged video: its frames from the damage on); :meth:`report` sums them
    up in one line.

    Attributes:
        sources: The frame sources.
        skipped: ``(file, reason)`` of every input skipped so far.
    """

    def __init__(self, sources: Sequence[FrameSource]) -> None:
        self.sources = list(sources)
        self.skipped: list[tuple[Path, str]] = []

    def __iter__(self) -> Iterator[InputFrame]:
        for source in self.sources:
            try:
                yield from source.frames()
            except InputError as exc:
                if len(self.sources) == 1:
                    raise
                self.skipped.append((source.path, str(exc)))
                _log.debug("skipped: %s", exc)  # the caller reports them all in one line

    def report(self) -> str | None:
        """One line saying how many inputs were skipped (None when none was)."""
        if not self.skipped:
            return None
        n, first = len(self.skipped), self.skipped[0][1]
        return f"{n} of {len(self.sources)} inputs skipped as unreadable (first: {first})"


def read_image(path: Path) -> NDArray[np.uint8]:
    """Decode an image file to ``(H, W, 3)`` uint8 RGB, bounded in size.

    The frame is shrunk while decoding to a longer side of at most
    ``sevnav.perception.image_files.MAX_FRAME_SIDE`` px (``read_frame``), so an oversized file
    costs bounded time and memory.

    Raises:
        ValueError: The file is not a decodable image, or is beyond the hard size limit.
    """
    from sevnav.perception.image_files import read_frame

    return read_frame(path)


def opencv_path(path: Path, what: str = "the file") -> str:
    """``path`` as the ``str`` OpenCV's video functions take, refused if it is not UTF-8.

    OpenCV converts a file name to UTF-8 and crashes (signal 11) on one that does not encode
    (a name of non-UTF-8 bytes, surrogate-escaped by Python).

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


_FFMPEG_LINE = re.compile(r"^\[[\w,.-]+ @ (0x)?[0-9a-fA-F]+\]")  # "[mov,mp4,… @ 0x55…] …"


def _damage(lines: list[str]) -> str | None:
    """The first of FFmpeg's messages (errors at OpenCV's log level), None when none came."""
    found = next((line for line in lines if _FFMPEG_LINE.match(line)), None)
    return None if found is None else _FFMPEG_LINE.sub("", found).strip() or found


def _open_video(path: Path) -> Any:
    """An opened ``cv2.VideoCapture`` of a video whose container FFmpeg reads without damage."""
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


def _check_video_size(capture: Any, path: Path) -> None:
    w = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
    h = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
    if w * h > MAX_DECODED_PIXELS:
        raise InputError(
            f"{path} is a video of {w}×{h} px ({w * h / 1e6:.0f} MP) frames; sevnav reads "
            f"frames up to {MAX_DECODED_PIXELS / 1e6:.0f} MP"
        )


def _video_frames(path: Path, every: int) -> Iterator[InputFrame]:
    capture = _open_video(path)
    try:
        _check_video_size(capture, path)
        index, count = 0, 0
        while True:
            with native_messages(f"reading {path} frame {index}") as lines:
                keep = index % every == 0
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
                rgb = fit_frame(np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), np.uint8))
                yield InputFrame(rgb, f"{path.stem}_{index:06d}", path, index, True)
            index += 1
    finally:
        capture.release()
    if count == 0:
        raise InputError(f"the video {path} has no frame OpenCV can decode")


def _folder_images(folder: Path) -> list[Path]:
    images = [
        p
        for p in sorted(folder.iterdir())
        if p.is_file()
        and p.suffix.lower() in IMAGE_SUFFIXES
        and not p.stem.endswith(_OWN_OUTPUTS)
        and not p.name.startswith(".")
    ]
    if not images:
        raise InputError(
            f"the folder {folder} holds no image files ({', '.join(IMAGE_SUFFIXES)}); "
            "for a video give the video file itself"
        )
    return images


def expand_inputs(inputs: Sequence[Path], every: int = 1) -> list[FrameSource]:
    """The frame sources of the command line's inputs, in order.

    Args:
        inputs: Image files, folders of images and video files.
        every: Keep frames ``0, every, 2·every, …`` of each video and each folder, ≥ 1.

    Returns:
        One source per image file (folders expanded) or video.

    Raises:
        FileNotFoundError: An input does not exist.
        ValueError: ``every < 1``, or an empty folder.
    """
    if every < 1:
        raise InputError(f"--every must be >= 1, got {every}")
    sources: list[FrameSource] = []
    for path in inputs:
        if path.is_dir():
            kept = _folder_images(path)[::every]
            sources += [FrameSource(p, False, i * every) for i, p in enumerate(kept)]
        elif path.is_file():
            video = path.suffix.lower() in VIDEO_SUFFIXES
            if video:
                opencv_path(path, "the video")
            sources.append(FrameSource(path, video, 0, every if video else 1))
        else:
            raise FileNotFoundError(f"frame not found: {path}")
    _log.debug("%d input source(s)", len(sources))
    return sources


def check_output_names(sources: Sequence[FrameSource], out: Path | None) -> None:
    """Refuse inputs whose frames would write the same output files.

    Args:
        sources: The frame sources.
        out: The output folder; None = beside each input.

    Raises:
        ValueError: Two sources with one stem and one output folder (the message names both).
    """
    seen: dict[tuple[Path, str], Path] = {}
    for source in sources:
        folder = (out if out is not None else source.path.parent).resolve()
        stem = utf8_name(source.path.stem)
        key = (folder, f"{stem}_*" if source.video else stem)
        if key in seen:
            raise InputError(
                f"{seen[key]} and {source.path} would write the same output files "
                f"({source.path.stem}_plan.*) in {folder}; rename one or plan them separately"
            )
        seen[key] = source.path
