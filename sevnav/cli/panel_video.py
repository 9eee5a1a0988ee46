"""``--video-out``: the panels of ``plan-from-image`` as one video a browser plays.

:class:`PanelVideo` encodes with PyAV (FFmpeg's libraries, bundled in its wheels): ``.mp4`` is
H.264 (libx264) in MPEG-4 with the index at the front (``faststart``), ``.webm`` is VP9
(libvpx-vp9) in WebM; both yuv420p at even sizes, which Chrome, Firefox and Safari play. It
writes under a temporary name in the target folder (``.<stem>.<pid>.partial<suffix>``) and
renames the file into place on :meth:`PanelVideo.close` once the file is whole (a full disk is
an error naming the video, never a video reported that no frame of decodes); the temporary file
of a killed run is removed by the next run writing the same video; :func:`panel_fps` is its
frame rate, the first input video's (divided by ``--every``) or :data:`PANEL_FPS_OF_IMAGES`
for images.

Convention:
    Panels ``(H, W, 3)`` uint8 RGB; frame rates [1/s].
"""

from __future__ import annotations

import errno
import math
import os
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.files import partial_path, remove_stale_partials

__all__ = ["PANEL_FPS_OF_IMAGES", "VIDEO_CODECS", "PanelVideo", "VideoCodec", "panel_fps"]


class VideoCodec(NamedTuple):
    """How one ``--video-out`` suffix is encoded: FFmpeg encoder, its and the muxer's options."""

    encoder: str
    options: dict[str, str]
    container_options: dict[str, str]


VIDEO_CODECS = {
    ".mp4": VideoCodec("libx264", {"crf": "20", "preset": "veryfast"}, {"movflags": "+faststart"}),
    ".webm": VideoCodec("libvpx-vp9", {"crf": "32", "b": "0", "deadline": "realtime"}, {}),
}
"""``--video-out`` suffix → the codec PyAV writes (H.264 in mp4, VP9 in WebM; yuv420p)."""

_SPC_SMPTE170M, _RANGE_MPEG, _PRI_BT709, _TRC_SRGB = 6, 1, 1, 13  # FFmpeg's AVCOL_* values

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


def _ebml_number(data: bytes, pos: int, keep_marker: bool) -> tuple[int, int, bool]:
    """An EBML variable-length number at ``pos``: (value, its length, whether "unknown")."""
    first = data[pos]
    length = 9 - first.bit_length() if first else 9
    if length > 8 or pos + length > len(data):
        raise ValueError("not an EBML number")
    value = int.from_bytes(data[pos : pos + length], "big")
    if keep_marker:
        return value, length, False
    value &= (1 << (7 * length)) - 1
    return value, length, value == (1 << (7 * length)) - 1


def _top_level_whole(path: Path) -> bool:
    """Whether the file's top-level boxes (mp4) or EBML elements (WebM) tile it exactly.

    A video cut short (a full disk, a killed writer) fails this: its index (``moov``; WebM's
    segment of a known size) is missing or its last box runs past the end. Read without a
    decoder, so no FFmpeg message reaches stderr.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        if f.read(4) == b"\x1a\x45\xdf\xa3":  # EBML: the header, then one Segment
            f.seek(0)
            pos, ids = 0, set()
            while pos < size:
                f.seek(pos)
                head = f.read(12)
                try:
                    ident, id_len, _ = _ebml_number(head, 0, keep_marker=True)
                    length, size_len, unknown = _ebml_number(head, id_len, keep_marker=False)
                except (ValueError, IndexError):
                    return False
                if unknown:
                    return False
                ids.add(ident)
                pos += id_len + size_len + length
            return pos == size and 0x18538067 in ids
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


def _utf8_name(path: Path) -> None:
    """Refuse a name that is not UTF-8: it could not be printed or recorded as written."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        shown = os.fsencode(str(path)).decode("utf-8", errors="backslashreplace")
        raise InputError(
            f"--video-out {shown}: sevnav writes videos only under UTF-8 file names; rename it"
        ) from None


def _why(exc: BaseException) -> str:
    """An encoder's or file's error in a few words (the temporary file's name left out)."""
    return str(getattr(exc, "strerror", None) or exc)


class PanelVideo:
    """A video of the panels, opened at the first panel's size (later panels are resized).

    Written under a temporary name in the target folder (``.<stem>.<pid>.partial<suffix>``)
    and renamed on :meth:`close` once the file is whole; :meth:`discard` removes it, and so
    does the next run writing the same video when a run was killed.

    Args:
        path: Target ``.mp4`` (H.264) or ``.webm`` (VP9) file.
        fps: Frame rate [1/s], > 0.

    Raises:
        ValueError: Another suffix, a frame rate that is not positive, a name that is not
            UTF-8, or a PyAV build without the suffix's encoder.
    """

    def __init__(self, path: Path, fps: float) -> None:
        suffix = path.suffix.lower()
        if suffix not in VIDEO_CODECS:
            raise InputError(
                f"--video-out must end in {' or '.join(VIDEO_CODECS)}, got {path.name!r}"
            )
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"the panel video needs a frame rate > 0, got {fps!r}")
        _utf8_name(path)
        import av

        self.codec = VIDEO_CODECS[suffix]
        try:
            av.Codec(self.codec.encoder, "w")
        except av.error.FFmpegError:  # UnknownCodecError; a PyAV build without it
            raise InputError(
                f"--video-out {path.name}: this PyAV build has no {self.codec.encoder} encoder"
            ) from None
        self.path = path
        self.fps = float(fps)
        self._tmp = partial_path(path)
        self._container: Any = None
        self._stream: Any = None
        self._failure: str | None = None  # why encoding stopped (a full disk), for close()
        self.frames = 0

    def _open(self, width: int, height: int) -> None:
        import av

        self.path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(self.path)
        container = av.open(str(self._tmp), "w", options=self.codec.container_options)
        stream: Any = container.add_stream(  # a VideoStream
            self.codec.encoder, rate=Fraction(self.fps).limit_denominator(100_000)
        )
        stream.width, stream.height = width, height  # even: the chroma planes are halved
        stream.pix_fmt = "yuv420p"
        stream.options = dict(self.codec.options)
        # say how the pixels were converted, so a player does not guess: FFmpeg's RGB → YUV is
        # the BT.601 matrix in limited range; the panels are sRGB (BT.709 primaries)
        ctx = stream.codec_context
        ctx.colorspace, ctx.color_range = _SPC_SMPTE170M, _RANGE_MPEG
        ctx.color_primaries, ctx.color_trc = _PRI_BT709, _TRC_SRGB
        self._container, self._stream = container, stream

    def write(self, panel: NDArray[np.uint8]) -> None:
        """Append one RGB panel."""
        import av

        h, w = panel.shape[:2]
        if self._container is None and self._failure is None:
            self._open(w - w % 2, h - h % 2)
        self.frames += 1
        if self._failure is not None:  # the frames' own files go on; close() raises
            return
        size = (self._stream.width, self._stream.height)
        if (w, h) != size:
            panel = np.asarray(cv2.resize(panel, size, interpolation=cv2.INTER_AREA), np.uint8)
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(panel), format="rgb24")
        try:
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
        except (OSError, av.error.FFmpegError) as exc:
            self._failure = _why(exc)
            self.discard()

    def _finish(self) -> None:
        """Flush the encoder and write the container's index (the moov box, WebM's cues)."""
        container, self._container = self._container, None
        try:
            for packet in self._stream.encode():
                container.mux(packet)
        finally:
            container.close()

    def close(self) -> Path | None:
        """Finish the file and move it into place; None when no panel was written.

        Raises:
            OSError: The file could not be finished or is not whole (a full disk): it is
                removed, never reported.
        """
        if self._container is None and self._failure is None:
            return None
        import av

        why = self._failure
        if why is None:
            try:
                self._finish()
                if not _top_level_whole(self._tmp):
                    why = "cut short"
            except (OSError, av.error.FFmpegError) as exc:
                why = _why(exc)
        if why is not None:
            self._tmp.unlink(missing_ok=True)
            raise OSError(
                errno.EIO,
                f"the video could not be written whole ({self.frames} panels; disk full?): {why}",
                str(self.path),
            )
        os.replace(self._tmp, self.path)
        return self.path

    def discard(self) -> None:
        """Drop a partly written video."""
        if self._container is not None:
            container, self._container = self._container, None
            try:
                container.close()
            except Exception:  # noqa: BLE001 - the file is removed either way
                pass
        self._tmp.unlink(missing_ok=True)
