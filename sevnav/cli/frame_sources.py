"""The frames of ``plan-from-image``'s inputs: image files, folders of images, video files.

* An **image file** is one frame named by its stem (``frame.png`` → ``frame``), index 0.
* A **folder** holds its image files (by suffix, sorted by name, not recursive); this
  command's own outputs (``*_plan.png``, ``*_costmap.png``) are skipped, so a folder can also be
  the output folder. Frames ``0, N, 2N, …`` of the sorted list with ``--every N``; each keeps
  its own stem as its name and its position in the folder as its index.
* A **video file** (by suffix; whatever OpenCV's ``VideoCapture`` reads) gives frames
  ``0, N, 2N, …`` named ``<stem>_<index:06d>`` (index = frame number in the video).

Every frame follows the one decode rule of :mod:`sevnav.perception.image_files`: image files
are read as bytes (any file name works), videos by :mod:`sevnav.cli.video_files` (size from the
container, frames shrunk, damage an input error, a name that is not UTF-8 refused by name). In a
sequence, an input that cannot be read is skipped and counted (:class:`FrameReader`).

Frames are read one at a time (a video is never held in memory) as ``(H, W, 3)`` uint8 RGB;
:func:`sevnav.stream.predict_ahead` runs the model on the next frames on a background thread
while the caller plans the current one.

Convention:
    Sizes are ``(height, width)`` [px]; indices count from 0.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sevnav.cli.video_files import opencv_path, read_video_timed, video_fps, video_frame_count
from sevnav.errors import InputError
from sevnav.perception.datasets.frame import utf8_name

__all__ = [
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "FrameReader",
    "FrameSource",
    "InputFrame",
    "check_output_names",
    "expand_inputs",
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
        time_s: A video frame's time [s] from the container's timestamps (None for images).
        in_folder: Whether it is one of a folder's images (its index: the position there).
    """

    image: NDArray[np.uint8]
    name: str
    source: Path
    index: int
    video: bool
    time_s: float | None = None
    in_folder: bool = False

    @property
    def in_sequence(self) -> bool:
        """Whether it is one of a video's or a folder's frames (a lone image file is not)."""
        return self.video or self.in_folder


@dataclass(frozen=True)
class FrameSource:
    """One input file: an image (``video`` False) or a video read every ``every`` frames.

    Attributes:
        path: The file.
        video: Whether to read it with ``cv2.VideoCapture``.
        index: Position in its folder (images), 0 otherwise.
        every: Keep video frames ``0, every, 2·every, …``.
        in_folder: An image listed from a folder given as INPUT.
    """

    path: Path
    video: bool
    index: int = 0
    every: int = 1
    in_folder: bool = False

    def frames(self) -> Iterator[InputFrame]:
        """The source's frames, read one at a time."""
        if not self.video:
            name = utf8_name(self.path.stem)  # valid UTF-8, for output names, CSV and JSON
            image = read_image(self.path)
            yield InputFrame(image, name, self.path, self.index, False, in_folder=self.in_folder)
            return
        for index, time_s, rgb in read_video_timed(self.path, self.every):
            name = f"{self.path.stem}_{index:06d}"
            yield InputFrame(rgb, name, self.path, index, True, time_s)

    def fps(self) -> float | None:
        """A video's frame rate [1/s] from its container (None for an image, or unknown)."""
        return video_fps(self.path) if self.video else None

    def expected_count(self) -> int | None:
        """How many frames :meth:`frames` will give (a video's container may not say: None)."""
        if not self.video:
            return 1
        total = video_frame_count(self.path)
        return -(-total // self.every) if total is not None else None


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
            sources += [
                FrameSource(p, False, i * every, in_folder=True) for i, p in enumerate(kept)
            ]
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
