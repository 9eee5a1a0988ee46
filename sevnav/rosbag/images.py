"""Decode ``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` messages into RGB frames.

Convention:
    * Frames are ``(H, W, 3)`` uint8 **RGB**, pixels ``(u, v) = (column, row)``, row 0 the top.
    * Messages are any objects with the fields of the ROS messages (``height``, ``width``,
      ``encoding``, ``is_bigendian``, ``step``, ``data``; ``format``, ``data`` for compressed
      images), such as the ones ``rosbags`` deserialises, in ROS 1 and ROS 2 alike.
    * ``step`` is the row stride [bytes]; rows may carry padding beyond ``width`` pixels.
    * 16-bit colour and gray images keep their full range: ``v8 = round(v16 / 257)``
      (65535 → 255). Depth and float images (``16UC1``, ``32FC1``, ...) are no camera frames
      and are refused by name, as is every encoding not listed in :data:`IMAGE_ENCODINGS`.
    * Bayer mosaics are named by their top-left 2×2 block (``bayer_rggb8``: R G / G B) and
      demosaiced with OpenCV's bilinear method; ``yuv422`` is UYVY, ``yuv422_yuy2`` is YUYV.
    * Frames follow the one decode rule of :mod:`sevnav.perception.image_files`: compressed
      images are decoded by it (size from the header, refused beyond the pixel limit, JPEG
      decoded at a reduced size, damaged data refused); raw images beyond the pixel limit are
      refused before any conversion, and every frame comes back with its longer side at most
      ``MAX_FRAME_SIDE`` (the camera model follows with ``CameraModel.scaled_to``).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.perception.image_files import MAX_DECODED_PIXELS, decode_frame, fit_frame, to_8bit

__all__ = ["IMAGE_ENCODINGS", "decode_compressed_image", "decode_image", "encode_rgb8"]

# encoding -> (channels, bytes per channel, OpenCV conversion to RGB or None for RGB already)
_PLAIN: dict[str, tuple[int, int, int | None]] = {
    "rgb8": (3, 1, None),
    "bgr8": (3, 1, cv2.COLOR_BGR2RGB),
    "rgba8": (4, 1, cv2.COLOR_RGBA2RGB),
    "bgra8": (4, 1, cv2.COLOR_BGRA2RGB),
    "mono8": (1, 1, cv2.COLOR_GRAY2RGB),
    "8UC1": (1, 1, cv2.COLOR_GRAY2RGB),  # cv_bridge reads these as mono8 and bgr8
    "8UC3": (3, 1, cv2.COLOR_BGR2RGB),
    "rgb16": (3, 2, None),
    "bgr16": (3, 2, cv2.COLOR_BGR2RGB),
    "rgba16": (4, 2, cv2.COLOR_RGBA2RGB),
    "bgra16": (4, 2, cv2.COLOR_BGRA2RGB),
    "mono16": (1, 2, cv2.COLOR_GRAY2RGB),
}
# ROS Bayer names (top-left 2×2 block) -> OpenCV's names (second row, second and third column)
_BAYER = {
    "rggb": cv2.COLOR_BayerBG2RGB,
    "bggr": cv2.COLOR_BayerRG2RGB,
    "gbrg": cv2.COLOR_BayerGR2RGB,
    "grbg": cv2.COLOR_BayerGB2RGB,
}
_YUV = {
    "yuv422": cv2.COLOR_YUV2RGB_UYVY,
    "uyvy": cv2.COLOR_YUV2RGB_UYVY,
    "yuv422_yuy2": cv2.COLOR_YUV2RGB_YUYV,
    "yuyv": cv2.COLOR_YUV2RGB_YUYV,
}

IMAGE_ENCODINGS: tuple[str, ...] = (
    *_PLAIN,
    *(f"bayer_{p}{bits}" for p in _BAYER for bits in (8, 16)),
    *_YUV,
)
"""Every ``sensor_msgs/Image`` encoding :func:`decode_image` converts."""


def _pixels(msg: Any, channels: int, depth: int) -> NDArray[Any]:
    """``(H, W, C)`` array of the message's pixels, padding dropped, native byte order."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:
        raise InputError(f"image message has no pixels ({w}x{h}, w x h)")
    if h * w > MAX_DECODED_PIXELS:
        raise InputError(
            f"image message of {w}x{h} px ({h * w / 1e6:.0f} MP); sevnav reads frames up to "
            f"{MAX_DECODED_PIXELS / 1e6:.0f} MP"
        )
    row = w * channels * depth
    data = np.frombuffer(
        memoryview(np.ascontiguousarray(msg.data)),  # type: ignore[arg-type]  # numpy<3.12 stubs
        dtype=np.uint8,
    )
    if step < row or data.size < step * (h - 1) + row:
        raise InputError(
            f"image message of {w}x{h} {msg.encoding} needs a row step >= {row} bytes and "
            f"{step * (h - 1) + row} bytes of data, got step {step} and {data.size} bytes"
        )
    rows = np.lib.stride_tricks.as_strided(data, (h, row), (step, 1))
    if depth == 1:
        return rows.reshape(h, w, channels)
    dtype = np.dtype(">u2" if msg.is_bigendian else "<u2")
    return np.ascontiguousarray(rows).view(dtype).astype(np.uint16).reshape(h, w, channels)


_to_8bit = to_8bit  # round(v / 257) for 16 bits, as for every frame source


def decode_image(msg: Any) -> NDArray[np.uint8]:
    """RGB frame of a ``sensor_msgs/Image``.

    Args:
        msg: The message (fields of ``sensor_msgs/Image``).

    Returns:
        ``(H, W, 3)`` uint8 RGB; gray images are replicated to three channels; longer side at
        most ``MAX_FRAME_SIDE`` (larger images are shrunk with area averaging).

    Raises:
        ValueError: An encoding outside :data:`IMAGE_ENCODINGS` (named in the message), a
            message whose ``step`` and ``data`` do not hold ``height × width`` pixels, or one
            of more than ``MAX_DECODED_PIXELS``.
    """
    return fit_frame(_decode_raw(msg))


def _decode_raw(msg: Any) -> NDArray[np.uint8]:
    encoding = str(msg.encoding)
    if encoding in _PLAIN:
        channels, depth, code = _PLAIN[encoding]
        pixels = _to_8bit(_pixels(msg, channels, depth))
        if channels == 1:
            pixels = pixels[..., 0]
        return np.ascontiguousarray(pixels if code is None else cv2.cvtColor(pixels, code))
    if encoding.startswith("bayer_") and encoding[6:10] in _BAYER and encoding[10:] in ("8", "16"):
        raw = _pixels(msg, 1, 1 if encoding.endswith("8") else 2)[..., 0]
        return _to_8bit(cv2.cvtColor(np.ascontiguousarray(raw), _BAYER[encoding[6:10]]))
    if encoding in _YUV:
        if int(msg.width) % 2:
            raise InputError(f"{encoding} image must have an even width, got {msg.width}")
        packed = _pixels(msg, 2, 1)
        return np.asarray(
            cv2.cvtColor(np.ascontiguousarray(packed), _YUV[encoding]), dtype=np.uint8
        )
    raise InputError(
        f"image encoding {encoding!r} is not supported (depth, float and other encodings are "
        f"no camera frames); supported: {', '.join(IMAGE_ENCODINGS)}"
    )


def decode_compressed_image(msg: Any) -> NDArray[np.uint8]:
    """RGB frame of a ``sensor_msgs/CompressedImage`` holding a JPEG or PNG file.

    The format is recognised from the data's signature (``format`` strings vary between
    publishers: ``"jpeg"``, ``"bgr8; jpeg compressed bgr8"``, ...); 16-bit PNGs are reduced to
    8 bits as in :func:`decode_image`. Decoded by ``sevnav.perception.image_files.decode_frame``:
    longer side at most ``MAX_FRAME_SIDE``.

    Raises:
        ValueError: ``compressedDepth`` data, data that is neither JPEG nor PNG, a damaged
            file, or one beyond the pixel limit.
    """
    fmt = str(msg.format)
    data = np.frombuffer(
        memoryview(np.ascontiguousarray(msg.data)),  # type: ignore[arg-type]  # numpy<3.12 stubs
        dtype=np.uint8,
    )
    if "compresseddepth" in fmt.lower():
        raise InputError(f"compressed image format {fmt!r} is a depth image, not a camera frame")
    head = data[:8].tobytes()
    if not (head.startswith(b"\xff\xd8\xff") or head.startswith(b"\x89PNG\r\n\x1a\n")):
        raise InputError(
            f"compressed image (format {fmt!r}) is neither JPEG nor PNG "
            f"(first bytes {head[:4].hex()})"
        )
    return decode_frame(data.tobytes(), name=f"compressed image (format {fmt!r})")


def encode_rgb8(image: NDArray[np.uint8]) -> dict[str, Any]:
    """The pixel fields of a ``sensor_msgs/Image`` holding an ``(H, W, 3)`` uint8 RGB frame.

    Returns:
        ``{"height", "width", "encoding": "rgb8", "is_bigendian": 0, "step", "data"}`` with
        ``data`` a flat uint8 array, rows without padding.
    """
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"expected an (H, W, 3) uint8 RGB image, got {image.shape} {image.dtype}")
    h, w = image.shape[:2]
    return {
        "height": h,
        "width": w,
        "encoding": "rgb8",
        "is_bigendian": 0,
        "step": 3 * w,
        "data": np.ascontiguousarray(image).reshape(-1),
    }
