"""Camera frames from image files or encoded bytes: one decode rule for every frame source.

Image files, dataset images and labels, and the JPEG / PNG data of ROS ``CompressedImage``
messages are all decoded here, from bytes read by Python (a file name never reaches OpenCV, so a
name that is not valid UTF-8 is read like any other):

1. The size comes from the header (Pillow, no pixel decoded); data whose size Pillow cannot
   read is not decoded at all.
2. A frame that would decode to more than :data:`MAX_DECODED_PIXELS` is refused before anything
   is decoded. A baseline JPEG is decoded directly at 1/2, 1/4 or 1/8 of its size (libjpeg's DCT
   scaling), so it may declare up to 64 times that; a progressive JPEG holds the coefficients of
   the full-size image while it decodes, so its full size counts, as for PNG and other formats.
3. The frame is decoded at the reduced size, then shrunk with area averaging to a longer side of
   at most :data:`MAX_FRAME_SIDE` (aspect ratio kept; a camera model follows with
   ``CameraModel.scaled_to``), or resized to a given ``size`` (a dataset image to its label).
4. A damaged file is an :class:`~sevnav.errors.InputError` naming it: a PNG is checked for
   complete chunks (CRCs up to ``IEND``, an ``IDAT``) before it is decoded; a JPEG on which
   libjpeg warns ("Corrupt JPEG data", "Premature end of JPEG file") is refused rather than
   returned part garbage. What libjpeg, libpng and OpenCV print is caught
   (:mod:`~sevnav.perception.native_output`) and logged at debug level.

Measured on a shared 2-core machine: a 20000 × 20000 JPEG reads in 0.4–0.6 s within 150 MB; the
same PNG is refused at once (its full decode took 11–95 s and 2.4 GB there).

Convention:
    Sizes are ``(height, width)``; frames are ``(H, W, 3)`` uint8 RGB; 16-bit images are reduced
    to 8 bits as ``round(v / 257)`` (65535 → 255).
"""

from __future__ import annotations

import io
import logging
import math
import os
import warnings
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image, JpegImagePlugin, PngImagePlugin, UnidentifiedImageError

from sevnav.errors import InputError
from sevnav.perception.native_output import JPEG_DAMAGE, native_messages

__all__ = [
    "MAX_DECODED_PIXELS",
    "MAX_FRAME_SIDE",
    "Header",
    "check_png",
    "decode_frame",
    "decode_pixels",
    "fit_frame",
    "to_8bit",
    "frame_size",
    "image_header",
    "read_frame",
]

MAX_FRAME_SIDE = 2048
"""Longer side [px] of a frame as read: larger frames are shrunk while decoding."""

MAX_DECODED_PIXELS = 100_000_000
"""Most pixels decoded at once (300 MB of RGB); larger frames are refused (baseline JPEG at 1/8)."""

_log = logging.getLogger(__name__)

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"  # the IEND chunk's type and its (constant) CRC
_JPEG_SIGNATURE = b"\xff\xd8\xff"
_REDUCED = {
    2: cv2.IMREAD_REDUCED_COLOR_2,
    4: cv2.IMREAD_REDUCED_COLOR_4,
    8: cv2.IMREAD_REDUCED_COLOR_8,
}


class Header(NamedTuple):
    """What an image file's header says.

    Attributes:
        format: Pillow's format name (``"PNG"``, ``"JPEG"``, ...), None if Pillow cannot tell.
        size: ``(h, w)`` [px], None if Pillow cannot tell.
        progressive: A progressive (multi-scan) JPEG.
    """

    format: str | None
    size: tuple[int, int] | None
    progressive: bool = False


def _header(fp: BinaryIO, name: str) -> Header:
    prefix = fp.read(8)
    fp.seek(0)
    plugin = (
        PngImagePlugin.PngImageFile
        if prefix.startswith(_PNG_SIGNATURE)
        else JpegImagePlugin.JpegImageFile
        if prefix.startswith(_JPEG_SIGNATURE)
        else None
    )
    try:
        with warnings.catch_warnings(record=True) as caught:  # Pillow's: to the debug log
            warnings.simplefilter("always")
            if plugin is not None:  # no decompression-bomb limit: ours is checked by the caller
                header = plugin(fp)
                fmt, (w, h), info = header.format, header.size, header.info
            else:
                with Image.open(fp) as opened:
                    fmt, (w, h), info = opened.format, opened.size, opened.info
        for warning in caught:
            if not issubclass(warning.category, Image.DecompressionBombWarning):
                _log.debug("reading the header of %s: %s", name, warning.message)
    except Image.DecompressionBombError as exc:
        raise InputError(f"{name} is too large to read as a frame ({exc})") from None
    except (UnidentifiedImageError, SyntaxError, OSError, ValueError, IndexError, EOFError):
        if plugin is not None:
            raise InputError(f"cannot decode {name} as an image (corrupt or truncated)") from None
        return Header(None, None)
    finally:
        fp.seek(0)
    progressive = fmt == "JPEG" and bool(info.get("progressive") or info.get("progression"))
    return Header(fmt, (int(h), int(w)), progressive)


def image_header(data: bytes, name: str) -> Header:
    """The header of encoded image bytes (no pixel decoded).

    Raises:
        InputError: A PNG or JPEG whose header is corrupt (named ``name``).
    """
    return _header(io.BytesIO(data), name)


def check_png(data: bytes, name: str) -> None:
    """Refuse a PNG whose chunks are truncated or corrupt, or that holds no image data.

    Raises:
        InputError: Naming ``name``.
    """
    try:
        with PngImagePlugin.PngImageFile(io.BytesIO(data)) as im:
            im.verify()
        complete = _PNG_END in data
    except (SyntaxError, OSError, ValueError, IndexError, EOFError):  # IndexError: no IDAT
        complete = False
    if not complete:
        raise InputError(f"cannot decode {name} as an image (truncated or corrupt PNG)")


def frame_size(path: str | os.PathLike[str]) -> tuple[int, int] | None:
    """``(h, w)`` [px] of an image file from its header, or None if Pillow cannot read it.

    Raises:
        FileNotFoundError: No file at ``path``.
        InputError: A PNG or JPEG whose header is corrupt.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"frame not found: {path}")
    with open(path, "rb") as fp:
        return _header(fp, str(path)).size


def _reduction(size: tuple[int, int], max_side: int) -> int:
    """The largest of 1, 2, 4, 8 that keeps the longer side at least ``max_side``."""
    ratio = max(size) / max_side
    return 1 if ratio < 2 else min(8, 2 ** int(math.floor(math.log2(ratio))))


def _reduction_to(size: tuple[int, int], target: tuple[int, int]) -> int:
    """The largest of 1, 2, 4, 8 that keeps both sides at least ``target``'s."""
    k = 8
    while k > 1 and (math.ceil(size[0] / k) < target[0] or math.ceil(size[1] / k) < target[1]):
        k //= 2
    return k


def to_8bit(values: NDArray[Any]) -> NDArray[np.uint8]:
    """uint8 or uint16 values as uint8: ``round(v / 257)`` for 16 bits (65535 → 255).

    Integer arithmetic in 16 bits (no float copy): ``v / 257`` never ends in exactly one half,
    so rounding is the quotient plus one where the remainder is at least 129.

    Example:
        >>> to_8bit(np.array([0, 128, 129, 32896, 65535], np.uint16)).tolist()
        [0, 0, 1, 128, 255]
    """
    if values.dtype == np.uint8:
        return np.ascontiguousarray(values)
    quotient = values // 257
    remainder = values - quotient * 257
    return (quotient + (remainder >= 129)).astype(np.uint8)


def _to_rgb8(decoded: NDArray[Any], name: str) -> NDArray[np.uint8]:
    """OpenCV's BGR / BGRA / gray, 8 or 16 bits, as ``(H, W, 3)`` uint8 RGB."""
    if decoded.dtype == np.uint16:
        decoded = to_8bit(decoded)
    elif decoded.dtype != np.uint8:
        raise InputError(f"{name}: expected an 8- or 16-bit image, got {decoded.dtype} pixels")
    if decoded.ndim == 2:
        return np.asarray(cv2.cvtColor(decoded, cv2.COLOR_GRAY2RGB), dtype=np.uint8)
    code = cv2.COLOR_BGRA2RGB if decoded.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return np.asarray(cv2.cvtColor(decoded, code), dtype=np.uint8)


def decode_pixels(data: bytes, flag: int, name: str, *, jpeg: bool) -> NDArray[Any]:
    """``cv2.imdecode`` of bytes whose size was checked, with what libraries print caught.

    Raises:
        InputError: Not decodable, or a JPEG on which libjpeg warned (damaged data).
    """
    array = np.frombuffer(data, dtype=np.uint8)
    with native_messages(f"decoding {name}") as lines:
        try:
            decoded = cv2.imdecode(array, flag) if array.size else None
        except cv2.error:  # e.g. beyond OpenCV's own pixel limit
            decoded = None
    if decoded is None:
        raise InputError(f"cannot decode {name} as an image (corrupt or not an image file)")
    damage = [line for line in lines if line.startswith(JPEG_DAMAGE)] if jpeg else []
    if damage:
        raise InputError(f"cannot decode {name} as an image (damaged JPEG: {damage[0]})")
    return np.asarray(decoded)


def _resize(image: NDArray[np.uint8], size: tuple[int, int]) -> NDArray[np.uint8]:
    h, w = size
    if image.shape[:2] == (h, w):
        return image
    shrink = h <= image.shape[0] and w <= image.shape[1]
    interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return np.asarray(cv2.resize(image, (w, h), interpolation=interp), dtype=np.uint8)


def fit_frame(image: NDArray[np.uint8], max_side: int = MAX_FRAME_SIDE) -> NDArray[np.uint8]:
    """A frame whose pixels already exist (a video's, a raw ROS image's) at the frame side.

    Args:
        image: ``(H, W, 3)`` or ``(H, W)`` uint8.
        max_side: Longest side [px] of the result.

    Returns:
        ``image`` itself when it fits, else shrunk with area averaging, aspect ratio kept.
    """
    h, w = image.shape[:2]
    if max(h, w) <= max_side:
        return image
    s = max_side / max(h, w)
    return _resize(image, (max(1, round(h * s)), max(1, round(w * s))))


def _decode(
    data: bytes, name: str, max_side: int, size: tuple[int, int] | None
) -> NDArray[np.uint8]:
    if max_side < 1:
        raise InputError(f"max_side must be >= 1 [px], got {max_side}")
    if size is not None and (len(size) != 2 or min(size) < 1):
        raise InputError(f"size must be (height, width) >= 1 [px], got {size}")
    fmt, full, progressive = _header(io.BytesIO(data), name)
    if full is None:  # no size before decoding, no decoding: the rule has no exception
        raise InputError(
            f"cannot decode {name} as an image (not an image file, or a format whose size "
            "cannot be read before decoding it)"
        )
    k = 1
    if fmt == "JPEG" and not progressive:
        k = _reduction(full, max_side) if size is None else _reduction_to(full, size)
    if math.ceil(full[0] / k) * math.ceil(full[1] / k) > MAX_DECODED_PIXELS:
        kind = "progressive JPEG" if progressive else fmt
        limit = MAX_DECODED_PIXELS * (64 if fmt == "JPEG" and not progressive else 1)
        raise InputError(
            f"{name} is {full[1]}x{full[0]} px ({full[0] * full[1] / 1e6:.0f} MP); sevnav reads "
            f"{kind} frames up to {limit / 1e6:.0f} MP"
        )
    if fmt == "PNG":
        check_png(data, name)
    if fmt == "JPEG":  # decoded at 1/k by libjpeg; EXIF orientation applied
        flag = _REDUCED[k] if k > 1 else cv2.IMREAD_COLOR
    else:
        flag = cv2.IMREAD_COLOR | cv2.IMREAD_ANYDEPTH
    rgb = _to_rgb8(decode_pixels(data, flag, name, jpeg=fmt == "JPEG"), name)
    return fit_frame(rgb, max_side) if size is None else _resize(rgb, (int(size[0]), int(size[1])))


def read_frame(
    path: str | os.PathLike[str],
    *,
    max_side: int = MAX_FRAME_SIDE,
    size: tuple[int, int] | None = None,
) -> NDArray[np.uint8]:
    """Read a camera frame as RGB, shrunk while decoding to a longer side of ``max_side`` px.

    Args:
        path: An image file (any format OpenCV decodes; EXIF orientation applied).
        max_side: Longest side [px] of the returned frame; smaller frames keep their size.
        size: ``(height, width)`` [px] to return instead (``max_side`` then unused): shrunk
            with area averaging, enlarged bilinearly.

    Returns:
        ``(H, W, 3)`` uint8 RGB, ``max(H, W) <= max_side``, the file's aspect ratio (to a pixel).

    Raises:
        FileNotFoundError: No file at ``path``.
        InputError: Not a decodable image, a damaged PNG or JPEG, or one that would decode to
            more than :data:`MAX_DECODED_PIXELS`.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"frame not found: {path}")
    return _decode(path.read_bytes(), str(path), int(max_side), size)


def decode_frame(
    data: bytes,
    *,
    max_side: int = MAX_FRAME_SIDE,
    name: str = "the image",
    size: tuple[int, int] | None = None,
) -> NDArray[np.uint8]:
    """:func:`read_frame` for encoded bytes (a ROS ``CompressedImage``, a download).

    Args:
        data: The encoded image (PNG, JPEG, ...).
        max_side: Longest side [px] of the returned frame.
        name: What the bytes are, for messages (``"image 12 of /camera/compressed"``).
        size: As in :func:`read_frame`.

    Returns:
        ``(H, W, 3)`` uint8 RGB, ``max(H, W) <= max_side``.

    Raises:
        InputError: As :func:`read_frame`.
    """
    return _decode(bytes(data), name, int(max_side), size)
