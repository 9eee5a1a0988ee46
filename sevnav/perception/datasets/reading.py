"""Reading image and label files: RGB images, id / palette-index / colour label PNGs.

Label codings:

* ``"id"``: one channel, value = class id. Read with OpenCV (``IMREAD_UNCHANGED``, fast);
  a palette PNG (which OpenCV expands to colour) is re-read with Pillow for its indices.
* ``"palette"``: palette PNG, index = class (YCOR, Mapillary v2.0). Read with Pillow, which
  keeps the indices; an RGB file of the same dataset comes back as colours.
* ``"colour"``: RGB colour per class (RUGD, IDD, Freiburg). Read with OpenCV, returned as RGB.

Convention:
    Sizes are ``(height, width)``; images are ``(H, W, 3)`` uint8 RGB.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from sevnav.errors import InputError

__all__ = ["IMAGE_SUFFIXES", "LabelCoding", "read_image", "read_label"]

LabelCoding = Literal["id", "palette", "colour"]
LABEL_CODINGS: tuple[LabelCoding, ...] = ("id", "palette", "colour")

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
"""Image file suffixes tried, in this order, when a dataset's image format varies."""


def _require_file(path: Path) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"expected a file at {path}, found none")


def read_image(path: str | Path, size: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    """Read an image as RGB, resized to ``size`` when it differs.

    Args:
        path: Image file (any format OpenCV reads; gray images are replicated to 3 channels).
        size: ``(height, width)`` to resize to [px], or None to keep the file's size.
            Shrinking uses area averaging, enlarging bilinear interpolation.

    Returns:
        ``(H, W, 3)`` uint8 RGB.

    Raises:
        FileNotFoundError: No file at ``path``.
        ValueError: The file is not a readable image.
    """
    path = Path(path)
    _require_file(path)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"{path}: not a readable image file")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    if size is None or rgb.shape[:2] == tuple(size):
        return np.asarray(rgb, dtype=np.uint8)
    h, w = size
    shrink = h <= rgb.shape[0] and w <= rgb.shape[1]
    interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return np.asarray(cv2.resize(rgb, (w, h), interpolation=interp), dtype=np.uint8)


def _pil_indices(path: Path, *, allow_rgb: bool) -> NDArray[np.uint8]:
    try:
        with Image.open(path) as im:
            mode = im.mode
            if mode in ("P", "L"):
                return np.asarray(im, dtype=np.uint8).copy()
            if allow_rgb and mode in ("RGB", "RGBA"):
                return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{path}: not a readable label image ({exc})") from None
    kinds = "single-channel, palette or RGB" if allow_rgb else "single-channel or palette"
    raise InputError(f"{path}: expected a {kinds} label PNG, got Pillow mode {mode!r}")


def _read_id(path: Path) -> NDArray[np.uint8]:
    arr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise InputError(f"{path}: not a readable label image")
    if arr.ndim == 3:
        # OpenCV expands palette PNGs to colour; Pillow keeps the indices.
        return _pil_indices(path, allow_rgb=False)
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
        ``"colour"``, or ``"palette"`` when the file holds RGB).

    Raises:
        FileNotFoundError: No file at ``path``.
        ValueError: Unknown coding, unreadable file, or a file of another kind.
    """
    path = Path(path)
    if coding not in LABEL_CODINGS:
        raise InputError(f"label coding must be one of {LABEL_CODINGS}, got {coding!r}")
    _require_file(path)
    if coding == "id":
        return _read_id(path)
    if coding == "palette":
        return _pil_indices(path, allow_rgb=True)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"{path}: not a readable label image")
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
