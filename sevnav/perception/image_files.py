"""Camera frames from image files or encoded bytes, shrunk for the model as they are decoded.

The model runs at a few hundred pixels (``Segmenter.input_size``) and the costmap needs far fewer,
so :func:`read_frame` and :func:`decode_frame` return a frame with its longer side at most
:data:`MAX_FRAME_SIDE` pixels (aspect ratio kept; a camera model follows with
``CameraModel.scaled_to``). The size comes from the file's header (Pillow, no pixel decoded).
JPEG frames are decoded directly at 1/2, 1/4 or 1/8 of their size (libjpeg's DCT scaling), other
formats at full size; both are then shrunk with area averaging. A frame that would decode to more
than :data:`MAX_DECODED_PIXELS` is refused before anything is decoded: PNG and other formats up
to 100 MP (e.g. 12000 × 8000), JPEG up to 64 times that. Measured on a shared 2-core machine: a
20000 × 20000 JPEG reads in 0.4–0.6 s within 150 MB; the same PNG is refused at once (its full
decode took 11–95 s and 2.4 GB there, depending on the load).

A PNG is checked for completeness (chunk CRCs up to its ``IEND``) before OpenCV decodes it, so a
truncated file is an :class:`~sevnav.errors.InputError` naming it, and libpng never prints its
own "PNG input buffer is incomplete" on stderr.

Convention:
    Sizes are ``(height, width)``; frames are ``(H, W, 3)`` uint8 RGB.
"""

from __future__ import annotations

import io
import math
import os
import warnings
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image, JpegImagePlugin, PngImagePlugin, UnidentifiedImageError

from sevnav.errors import InputError

__all__ = ["MAX_DECODED_PIXELS", "MAX_FRAME_SIDE", "decode_frame", "frame_size", "read_frame"]

MAX_FRAME_SIDE = 2048
"""Longer side [px] of a frame as read: larger frames are shrunk while decoding."""

MAX_DECODED_PIXELS = 100_000_000
"""Most pixels decoded at once (300 MB of RGB): larger frames are refused, JPEG ones after 1/8."""

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"  # the IEND chunk's type and its (constant) CRC
_JPEG_SIGNATURE = b"\xff\xd8\xff"
_REDUCED = {
    2: cv2.IMREAD_REDUCED_COLOR_2,
    4: cv2.IMREAD_REDUCED_COLOR_4,
    8: cv2.IMREAD_REDUCED_COLOR_8,
}


def _header(fp: BinaryIO, name: str) -> tuple[str | None, tuple[int, int] | None]:
    """``(format, (h, w))`` from the header alone; ``(None, None)`` if Pillow cannot tell."""
    prefix = fp.read(8)
    fp.seek(0)
    plugin = (
        PngImagePlugin.PngImageFile
        if prefix.startswith(_PNG_SIGNATURE)
        else JpegImagePlugin.JpegImageFile
        if prefix.startswith(_JPEG_SIGNATURE)
        else None
    )
    fmt: str | None
    try:
        if plugin is not None:  # no decompression-bomb limit: ours is checked below
            header = plugin(fp)
            fmt, (w, h) = header.format, header.size
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                with Image.open(fp) as opened:
                    fmt, (w, h) = opened.format, opened.size
    except Image.DecompressionBombError as exc:
        raise InputError(f"{name} is too large to read as a frame ({exc})") from None
    except (UnidentifiedImageError, SyntaxError, OSError, ValueError):
        if plugin is not None:
            raise InputError(f"cannot decode {name} as an image (corrupt or truncated)") from None
        return None, None
    finally:
        fp.seek(0)
    return fmt, (int(h), int(w))


def _check_png(fp: BinaryIO, name: str) -> None:
    """Refuse a PNG whose chunks are truncated or corrupt (OpenCV would print libpng's error)."""
    try:
        with PngImagePlugin.PngImageFile(fp) as im:
            im.verify()
        fp.seek(0)
        complete = _PNG_END in fp.read()
    except (SyntaxError, OSError, ValueError):
        complete = False
    finally:
        fp.seek(0)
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
        return _header(fp, str(path))[1]


def _reduction(size: tuple[int, int], max_side: int) -> int:
    """The largest of 1, 2, 4, 8 that keeps the longer side at least ``max_side``."""
    ratio = max(size) / max_side
    return 1 if ratio < 2 else min(8, 2 ** int(math.floor(math.log2(ratio))))


def _shrink(image: NDArray[np.uint8], max_side: int) -> NDArray[np.uint8]:
    h, w = image.shape[:2]
    if max(h, w) <= max_side:
        return image
    s = max_side / max(h, w)
    size = (max(1, round(w * s)), max(1, round(h * s)))
    return np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)


def _decode(fp: BinaryIO, name: str, max_side: int) -> NDArray[np.uint8]:
    if max_side < 1:
        raise InputError(f"max_side must be >= 1 [px], got {max_side}")
    fmt, size = _header(fp, name)
    k = _reduction(size, max_side) if fmt == "JPEG" and size is not None else 1
    if size is not None and math.ceil(size[0] / k) * math.ceil(size[1] / k) > MAX_DECODED_PIXELS:
        limit = MAX_DECODED_PIXELS * (64 if fmt == "JPEG" else 1)
        raise InputError(
            f"{name} is {size[1]}×{size[0]} px ({size[0] * size[1] / 1e6:.0f} MP); sevnav reads "
            f"{fmt or 'such'} frames up to {limit / 1e6:.0f} MP"
        )
    if fmt == "PNG":
        _check_png(fp, name)
    flag = _REDUCED[k] if k > 1 else cv2.IMREAD_COLOR  # JPEG: decoded at 1/k by libjpeg
    data = np.frombuffer(fp.read(), dtype=np.uint8)
    decoded = cv2.imdecode(data, flag) if data.size else None
    if decoded is None:
        raise InputError(f"cannot decode {name} as an image (corrupt or not an image file)")
    bgr: NDArray[np.uint8] = np.asarray(decoded, dtype=np.uint8)
    return np.asarray(cv2.cvtColor(_shrink(bgr, max_side), cv2.COLOR_BGR2RGB), dtype=np.uint8)


def read_frame(
    path: str | os.PathLike[str], *, max_side: int = MAX_FRAME_SIDE
) -> NDArray[np.uint8]:
    """Read a camera frame as RGB, shrunk while decoding to a longer side of ``max_side`` px.

    Args:
        path: An image file (any format OpenCV decodes; EXIF orientation applied).
        max_side: Longest side [px] of the returned frame; smaller frames keep their size.

    Returns:
        ``(H, W, 3)`` uint8 RGB, ``max(H, W) <= max_side``, the file's aspect ratio (to a pixel).

    Raises:
        FileNotFoundError: No file at ``path``.
        InputError: Not a decodable image, a truncated PNG, or one that would decode to more
            than :data:`MAX_DECODED_PIXELS`.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"frame not found: {path}")
    with open(path, "rb") as fp:
        return _decode(fp, str(path), int(max_side))


def decode_frame(
    data: bytes, *, max_side: int = MAX_FRAME_SIDE, name: str = "the image"
) -> NDArray[np.uint8]:
    """:func:`read_frame` for encoded bytes (a ROS ``CompressedImage``, a download).

    Args:
        data: The encoded image (PNG, JPEG, ...).
        max_side: Longest side [px] of the returned frame.
        name: What the bytes are, for messages (``"image 12 of /camera/compressed"``).

    Returns:
        ``(H, W, 3)`` uint8 RGB, ``max(H, W) <= max_side``.

    Raises:
        InputError: As :func:`read_frame`.
    """
    return _decode(io.BytesIO(data), name, int(max_side))
