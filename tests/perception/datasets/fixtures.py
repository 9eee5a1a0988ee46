"""Writers of tiny label and image files in the datasets' real on-disk formats."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

H, W = 8, 12  # label size of the synthetic frames
# the palette of YCOR (yamaha_v0) label PNGs: index = class
YCOR_PALETTE = [
    (255, 255, 255),
    (178, 176, 153),
    (128, 255, 0),
    (156, 76, 30),
    (255, 0, 128),
    (255, 0, 0),
    (0, 160, 0),
    (40, 80, 0),
    (1, 88, 255),
]


def pattern(values: Sequence[int], h: int = H, w: int = W) -> np.ndarray:
    """(h, w) uint8 with ``values`` cycling in row-major order (asymmetric in rows and columns)."""
    flat = np.resize(np.asarray(values, dtype=np.uint8), h * w)
    return flat.reshape(h, w)


def colour_pattern(colours: Sequence[tuple[int, int, int]], h: int = H, w: int = W) -> np.ndarray:
    """(h, w, 3) uint8 RGB with ``colours`` cycling in row-major order."""
    idx = pattern(range(len(colours)), h, w)
    return np.asarray(colours, dtype=np.uint8)[idx]


def expected(label: np.ndarray, table: dict) -> np.ndarray:
    """Per-pixel lookup of ``table`` (value or RGB tuple → int), written without LUTs."""
    if label.ndim == 2:
        return np.array([[table[int(v)] for v in row] for row in label], dtype=np.uint8)
    return np.array([[table[tuple(int(c) for c in px)] for px in row] for row in label], np.uint8)


def _mkdir(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_ids(path: Path, ids: np.ndarray) -> Path:
    """Single-channel 8-bit (or 16-bit) PNG of ids."""
    assert cv2.imwrite(str(_mkdir(path)), ids)
    return path


def write_palette(path: Path, idx: np.ndarray, palette: Sequence[tuple[int, int, int]]) -> Path:
    """Palette ("P" mode) PNG whose indices are ``idx``."""
    h, w = idx.shape
    im = Image.frombytes("P", (w, h), np.ascontiguousarray(idx, dtype=np.uint8).tobytes())
    flat = [v for rgb in palette for v in rgb]
    im.putpalette(flat + [0] * (768 - len(flat)))
    im.save(_mkdir(path))
    return path


def write_rgb(path: Path, rgb: np.ndarray) -> Path:
    """Lossless RGB PNG (or any format by suffix) of an (H, W, 3) RGB array."""
    assert cv2.imwrite(str(_mkdir(path)), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


def photo(h: int = H, w: int = W, seed: int = 0) -> np.ndarray:
    """A smooth (JPEG-friendly) asymmetric RGB image: red grows with column, green with row."""
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    r = 255 * u / max(w - 1, 1)
    g = 255 * v / max(h - 1, 1)
    b = np.full_like(r, 40 + seed)
    return np.stack([r, g, b], axis=-1).round().astype(np.uint8)


def write_photo(path: Path, h: int = H, w: int = W) -> Path:
    """An image file (PNG or JPEG by suffix) of ``photo(h, w)``."""
    return write_rgb(path, photo(h, w))


def assert_unknown_value(ds, index: int, value_text: str) -> None:
    """Reading frame ``index`` fails naming the value, the dataset and the label file."""
    import pytest

    with pytest.raises(ValueError) as err:
        ds[index]
    msg = str(err.value)
    assert value_text in msg, msg
    assert f"'{ds.name}'" in msg, msg
    assert str(ds.label_path(index)) in msg, msg
