"""Nav2 map_server files: a YAML plus a PGM (trinary) or PNG (scale) image.

Files are written as Nav2's map_saver writes the published OccupancyGrid
(:func:`~sevnav.costmap.nav2_io.to_occupancy_grid`) and read back as its ``map_io`` loads them:
the image is flipped vertically (image row 0 = top = max y), trinary mode is a binary PGM (free
254, occupied 0, unknown 205), scale mode a PNG whose alpha channel carries unknown.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from PIL import Image

from sevnav.costmap.grid import Costmap
from sevnav.costmap.nav2_io import OCC_LETHAL, OCC_UNKNOWN, to_occupancy_grid

__all__ = ["MAP_MODES", "MAP_THRESHOLDS", "load_map_server", "save_map_server"]

MAP_MODES = ("trinary", "scale")
"""Modes :func:`save_map_server` writes; :func:`load_map_server` also reads ``raw``."""

MAP_THRESHOLDS = MappingProxyType({"trinary": (0.196, 0.65), "scale": (0.0, 1.0)})
"""``(free_thresh, occupied_thresh)`` written per mode.

Trinary: map_saver's rule on the published values (``v ≤ 20`` → free pixel 254, ``v ≥ 65`` →
occupied pixel 0, else unknown 205, thresholds ×100 rounded), and on loading 254 → p = 0.004 →
free, 0 → p = 1 → occupied, 205 → p = 0.196078 → unknown (Nav2's default free_thresh 0.25 would
load unknown as free). Scale: the loader's ``(p − free) / (occupied − free) · 100`` is then
``p · 100``, which gives back every value 0..100 written as grey ``round((100 − v) · 2.55)``.
On every grey level written, the loaders' strict comparisons (Nav2 ``map_io``: ``p > occupied``,
``p < free``) and non-strict ones (``≥``, ``≤``, as other texts state them) give the same value.
"""

_TRINARY_FREE, _TRINARY_OCCUPIED, _TRINARY_UNKNOWN = 254, 0, 205


def _replace_atomically(path: Path, write: Callable[[Path], object]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _map_image(values: NDArray[np.int64], mode: str) -> Image.Image:
    """The map_saver image of ``(ny, nx)`` occupancy values, row 0 = top = max y."""
    v = values[::-1]
    known = v >= 0
    if mode == "trinary":
        free, occupied = (int(np.rint(t * 100.0)) for t in MAP_THRESHOLDS["trinary"])
        grey = np.full(v.shape, _TRINARY_UNKNOWN, dtype=np.uint8)
        grey[known & (v <= free)] = _TRINARY_FREE
        grey[known & (v > free) & (v >= occupied)] = _TRINARY_OCCUPIED
        return Image.fromarray(grey)
    # RGBA, not grey + alpha: map_saver writes TrueColorMatte because GraphicsMagick may drop
    # the alpha of grey-alpha PNGs on loading.
    rgba = np.empty(v.shape + (4,), dtype=np.uint8)
    rgba[..., :3] = np.where(known, (510 * (100 - v) + 100) // 200, 128)[..., None]
    rgba[..., 3] = np.where(known, 255, 0)
    return Image.fromarray(rgba)


def save_map_server(
    costmap: Costmap,
    yaml_path: str | os.PathLike[str],
    mode: str = "trinary",
    *,
    inscribed: ArrayLike | None = None,
) -> Path:
    """Write the costmap as map_server files: a YAML file and its image, each atomically.

    The occupancy values are those of :func:`to_occupancy_grid`. ``trinary`` writes a binary
    PGM (P5): free 254, occupied 0, unknown 205; graded values between the thresholds of
    :data:`MAP_THRESHOLDS` become unknown, as map_saver does. ``scale`` writes an RGBA PNG with
    grey ``round((100 − v) / 100 · 255)`` and alpha 0 for unknown, which keeps the gradient.
    The image is flipped vertically (its top row is the grid's max-y row) as map_server expects.

    Args:
        costmap: The costmap (unrotated; its origin becomes ``origin: [x, y, 0.0]``).
        yaml_path: Target ``.yaml``/``.yml`` file; the image goes beside it with the same stem
            (``.pgm`` or ``.png``), named relative to the YAML.
        mode: ``"trinary"`` or ``"scale"``.
        inscribed: Optional inscribed mask, see :func:`to_nav2_costmap`.

    Returns:
        The YAML path.

    Raises:
        ValueError: Unknown mode or a path not ending in .yaml/.yml.
        FileNotFoundError: The target folder does not exist.
    """
    if mode not in MAP_MODES:
        raise ValueError(f"map_server mode must be one of {MAP_MODES}, got {mode!r}")
    path = Path(yaml_path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise ValueError(f"map_server metadata must be a .yaml or .yml file, got {path}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"folder for the map files does not exist: {path.parent}")
    values = np.asarray(to_occupancy_grid(costmap, inscribed=inscribed)["data"], dtype=np.int64)
    image = _map_image(values.reshape(costmap.shape), mode)
    image_path = path.with_suffix(".pgm" if mode == "trinary" else ".png")
    fmt = "PPM" if mode == "trinary" else "PNG"
    _replace_atomically(image_path, lambda tmp: image.save(tmp, format=fmt))
    free, occupied = MAP_THRESHOLDS[mode]
    doc = {
        "image": image_path.name,
        "mode": mode,
        "resolution": costmap.resolution,
        "origin": [costmap.origin[0], costmap.origin[1], 0.0],
        "negate": 0,
        "occupied_thresh": occupied,
        "free_thresh": free,
    }
    text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    _replace_atomically(path, lambda tmp: tmp.write_text(text))
    return path


def _read_yaml_params(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"map_server YAML file not found: {path}")
    try:
        doc = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not valid YAML ({exc.__class__.__name__})") from exc
    if not isinstance(doc, dict):
        raise ValueError(f"{path} must hold a YAML mapping, got {type(doc).__name__}")
    missing = [
        k
        for k in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
        if k not in doc
    ]
    if missing:
        raise ValueError(f"map_server YAML {path} lacks fields {missing}")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise ValueError(f"origin in {path} must be [x, y, yaw], got {origin!r}")
    try:
        numbers = [float(doc[k]) for k in ("resolution", "free_thresh", "occupied_thresh")]
        origin = [float(o) for o in origin]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"resolution, thresholds and origin in {path} must be numbers") from exc
    resolution, free, occupied = numbers
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution in {path} must be positive [m/cell], got {resolution}")
    mode = str(doc.get("mode", "trinary")).lower()
    if mode not in ("trinary", "scale", "raw"):
        raise ValueError(f"mode in {path} must be trinary, scale or raw, got {mode!r}")
    if not 0.0 <= free < occupied <= 1.0:
        raise ValueError(
            f"thresholds in {path} must satisfy 0 <= free_thresh < occupied_thresh <= 1, "
            f"got free {free}, occupied {occupied}"
        )
    image = Path(str(doc["image"]))
    return {
        "image": image if image.is_absolute() else path.parent / image,
        "resolution": resolution,
        "origin": origin,
        "negate": bool(doc["negate"]),
        "mode": mode,
        "free": free,
        "occupied": occupied,
    }


def _read_channels(path: Path) -> tuple[NDArray[np.float64], NDArray[np.uint8] | None]:
    """``(h, w, 3)`` colour and ``(h, w)`` alpha (None without alpha) of an 8-bit image."""
    if not path.is_file():
        raise FileNotFoundError(f"map image not found: {path}")
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("P", "PA"):
                im = im.convert("RGBA" if im.mode == "PA" or "transparency" in im.info else "RGB")
            elif im.mode == "1":
                im = im.convert("L")
            mode, arr = im.mode, np.asarray(im)
    except OSError as exc:
        raise ValueError(f"map image {path} is not a readable image ({exc})") from exc
    if mode not in ("L", "LA", "RGB", "RGBA"):
        raise ValueError(f"map image {path} must be 8-bit grey or colour, got mode {mode}")
    arr = arr[..., None] if arr.ndim == 2 else arr
    alpha = arr[..., -1] if arr.shape[-1] in (2, 4) else None
    colour = arr[..., : 3 if arr.shape[-1] >= 3 else 1].astype(np.float64)
    return np.broadcast_to(colour, arr.shape[:2] + (3,)), alpha


def _occupancy_from_image(p: Mapping[str, Any]) -> NDArray[np.int64]:
    """map_io's per-pixel rule; returns values with image rows (row 0 = top)."""
    colour, alpha = _read_channels(p["image"])
    total = colour.sum(axis=-1)
    count = 3
    if p["mode"] == "trinary" and alpha is not None:
        total, count = total + alpha, 4
    shade = total / count / 255.0
    if p["mode"] == "raw":
        raw = np.floor(shade * 255.0 + 0.5)
        return np.where(raw <= 100, raw, OCC_UNKNOWN).astype(np.int64)
    occ = shade if p["negate"] else 1.0 - shade
    free, occupied = p["free"], p["occupied"]
    if p["mode"] == "trinary":
        out = np.full(occ.shape, OCC_UNKNOWN, dtype=np.int64)
    else:
        out = np.rint((occ - free) / (occupied - free) * 100.0).astype(np.int64)
    out[occ < free] = 0
    out[occ > occupied] = OCC_LETHAL
    if p["mode"] == "scale" and alpha is not None:
        out[alpha != 255] = OCC_UNKNOWN
    return out


def load_map_server(yaml_path: str | os.PathLike[str]) -> dict[str, Any]:
    """Load map_server files into an OccupancyGrid dict, re-implementing Nav2's ``map_io``.

    Per pixel: grey = mean of R, G, B (plus alpha in trinary mode, as Nav2 does for images with
    alpha); ``p = 1 − grey/255`` (``grey/255`` with ``negate``). Trinary: ``p > occupied`` →
    100, ``p < free`` → 0, else −1. Scale: alpha < 255 → −1, the same two thresholds, else
    ``rint((p − free) / (occupied − free) · 100)``. Raw: ``round(grey)`` if ≤ 100 else −1. The
    image is flipped so that its bottom row becomes grid row 0.

    Args:
        yaml_path: A map_server YAML file (``image`` relative to it or absolute).

    Returns:
        The OccupancyGrid dict (layout of :func:`to_occupancy_grid`), ``frame_id`` ``"map"``,
        zero stamps, orientation from the origin yaw; read it with
        :func:`occupancy_grid_to_costmap`.

    Raises:
        FileNotFoundError: The YAML or image file does not exist.
        ValueError: Invalid YAML, missing fields, bad thresholds or mode, or an unsupported image.
    """
    p = _read_yaml_params(Path(yaml_path))
    values = _occupancy_from_image(p)[::-1]
    height, width = values.shape
    x, y, yaw = p["origin"]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "map"},
        "info": {
            "map_load_time": {"sec": 0, "nanosec": 0},
            "resolution": p["resolution"],
            "width": width,
            "height": height,
            "origin": {
                "position": {"x": x, "y": y, "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
            },
        },
        "data": values.ravel().tolist(),
    }
