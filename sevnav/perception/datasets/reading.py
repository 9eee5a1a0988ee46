"""Reading image and label files: RGB images, id / palette-index / colour label PNGs.

Files are read as bytes by Python and decoded from memory (a file name never reaches OpenCV),
under the one decode rule of :mod:`sevnav.perception.image_files`: the header's size is checked
before any pixel is decoded, and damaged files are errors naming them.

Label codings:

* ``"id"``: one channel, value = class id. Decoded with OpenCV (``IMREAD_UNCHANGED``, fast);
  a palette PNG (which OpenCV expands to colour) is re-read with Pillow for its indices.
* ``"palette"``: palette PNG, index = class (YCOR, Mapillary v2.0). Read with Pillow, which
  keeps the indices; an RGB file of the same dataset comes back as colours.
* ``"colour"``: RGB colour per class (RUGD, IDD, Freiburg). Decoded with OpenCV, returned as RGB.

Labels are never resized (an interpolated class id is another class): a label of more than
:data:`MAX_LABEL_PIXELS` is refused, and the image is read at the label's size (a large JPEG
decoded at 1/2, 1/4 or 1/8 first).

Convention:
    Sizes are ``(height, width)``; images are ``(H, W, 3)`` uint8 RGB.
"""

from __future__ import annotations

import io
import logging
import warnings
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from sevnav.errors import InputError
from sevnav.perception.image_files import check_png, decode_frame, decode_pixels, image_header

__all__ = ["IMAGE_SUFFIXES", "MAX_LABEL_PIXELS", "LabelCoding", "read_image", "read_label"]

_log = logging.getLogger(__name__)

LabelCoding = Literal["id", "palette", "colour"]
LABEL_CODINGS: tuple[LabelCoding, ...] = ("id", "palette", "colour")

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
"""Image file suffixes tried, in this order, when a dataset's image format varies."""

MAX_LABEL_PIXELS = 25_000_000
"""Most pixels of a label (e.g. 6000 × 4000; every named dataset's labels are smaller)."""

_KEEP_SIZE = 1 << 30  # a longer side no frame reaches: read_image(size=None) keeps the file's


def _read_bytes(path: Path) -> bytes:
    if not path.is_file():
        raise FileNotFoundError(f"expected a file at {path}, found none")
    return path.read_bytes()


def read_image(path: str | Path, size: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    """Read an image as RGB, resized to ``size`` when it differs.

    Args:
        path: Image file (any format OpenCV decodes; gray images are replicated to 3 channels).
        size: ``(height, width)`` to resize to [px], or None to keep the file's size.
            Shrinking uses area averaging (a JPEG decoded at a reduced size first), enlarging
            bilinear interpolation.

    Returns:
        ``(H, W, 3)`` uint8 RGB.

    Raises:
        FileNotFoundError: No file at ``path``.
        InputError: The file is not a readable image, is damaged, or is beyond the pixel limit
            of :mod:`~sevnav.perception.image_files`.
    """
    path = Path(path)
    data = _read_bytes(path)
    if size is None:
        return decode_frame(data, max_side=_KEEP_SIZE, name=str(path))
    return decode_frame(data, name=str(path), size=(int(size[0]), int(size[1])))


def _pil_indices(data: bytes, path: Path, *, allow_rgb: bool) -> NDArray[np.uint8]:
    pixels: NDArray[np.uint8] | None = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # Pillow's warnings go to the debug log
        try:
            with Image.open(io.BytesIO(data)) as im:
                mode = im.mode
                if mode in ("P", "L"):
                    pixels = np.asarray(im, dtype=np.uint8).copy()
                elif allow_rgb and mode in ("RGB", "RGBA"):
                    pixels = np.asarray(im.convert("RGB"), dtype=np.uint8).copy()
        except (OSError, SyntaxError, ValueError, IndexError, EOFError) as exc:
            raise InputError(f"{path}: not a readable label image ({exc})") from None
    for warning in caught:
        _log.debug("reading %s: %s", path, warning.message)
    if pixels is not None:
        return pixels
    kinds = "single-channel, palette or RGB" if allow_rgb else "single-channel or palette"
    raise InputError(f"{path}: expected a {kinds} label PNG, got Pillow mode {mode!r}")


def _checked_label(path: Path) -> bytes:
    """The label file's bytes, once its header is readable and within the pixel limit."""
    data = _read_bytes(path)
    header = image_header(data, str(path))
    if header.size is None:
        raise InputError(f"{path}: not a readable label image")
    h, w = header.size
    if h * w > MAX_LABEL_PIXELS:
        raise InputError(
            f"{path}: label of {w}x{h} px ({h * w / 1e6:.0f} MP); sevnav reads labels up to "
            f"{MAX_LABEL_PIXELS / 1e6:.0f} MP and never resizes them (a resized id is another "
            "class)"
        )
    if header.format == "PNG":
        check_png(data, str(path))
    return data


def _decoded(data: bytes, path: Path, flag: int) -> NDArray[Any]:
    try:
        return decode_pixels(data, flag, str(path), jpeg=data.startswith(b"\xff\xd8\xff"))
    except InputError:
        raise InputError(f"{path}: not a readable label image (corrupt or truncated)") from None


def _read_id(data: bytes, path: Path) -> NDArray[np.uint8]:
    arr = _decoded(data, path, cv2.IMREAD_UNCHANGED)
    if arr.ndim == 3:
        # OpenCV expands palette PNGs to colour; Pillow keeps the indices.
        return _pil_indices(data, path, allow_rgb=False)
    if arr.dtype == np.uint16:
        top = int(arr.max(initial=0))
        if top > 255:
            raise InputError(f"{path}: 16-bit label holds id {top}; ids must be in 0..255")
        return arr.astype(np.uint8)
    if arr.dtype != np.uint8:
        raise InputError(f"{path}: expected an 8-bit id label, got dtype {arr.dtype}")
    return np.asarray(arr, dtype=np.uint8)


def read_label(path: str | Path, coding: LabelCoding) -> NDArray[np.uint8]:
    """Read a label file for a class table to decode.

    Args:
        path: Label file (PNG).
        coding: ``"id"``, ``"palette"`` or ``"colour"`` (see the module docstring).

    Returns:
        ``(H, W)`` uint8 ids / palette indices, or ``(H, W, 3)`` uint8 RGB colours (coding
        ``"colour"``, or ``"palette"`` when the file holds RGB), at the file's size.

    Raises:
        FileNotFoundError: No file at ``path``.
        InputError: Unknown coding, unreadable or damaged file, a file of another kind, or a
            label of more than :data:`MAX_LABEL_PIXELS`.
    """
    path = Path(path)
    if coding not in LABEL_CODINGS:
        raise InputError(f"label coding must be one of {LABEL_CODINGS}, got {coding!r}")
    data = _checked_label(path)
    if coding == "id":
        return _read_id(data, path)
    if coding == "palette":
        return _pil_indices(data, path, allow_rgb=True)
    bgr = _decoded(data, path, cv2.IMREAD_COLOR)
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
