"""Nav2 map_server files: a YAML plus a PGM (trinary) or PNG (scale) image.

Files are written as Nav2's map_saver writes the published OccupancyGrid
(:func:`~sevnav.costmap.nav2_io.to_occupancy_grid`) and read back as its ``map_io`` loads them:
the image is flipped vertically (image row 0 = top = max y), trinary mode is a binary PGM (free
254, occupied 0, unknown 205), scale mode a PNG whose alpha channel carries unknown.

Loading follows one of two versions of Nav2's ``map_io.cpp`` (:data:`MAP_SEMANTICS`):

* ``"jazzy"`` (the default; jazzy and later): grey is the image's luminance (GraphicsMagick's
  ``GrayscaleType``, Rec. 601: ``0.299·R + 0.587·G + 0.114·B``, rounded to 8 bits; its integer
  rounding may differ by one grey level on ties); ``p = 1 − grey/255`` (``grey/255`` with
  ``negate``), computed in float32 as Nav2's Eigen code does; ``p ≥ occupied`` → 100,
  ``p ≤ free`` → 0, else −1 (trinary) or ``round((p − free)/(occupied − free)·100)`` (scale);
  any alpha < 255 → −1 in both modes; raw: the grey value if ≤ 100, else −1.
* ``"humble"``: grey is the mean of R, G, B (plus alpha in trinary mode, when the image has
  one); strict comparisons ``p > occupied`` → 100, ``p < free`` → 0; alpha < 255 → −1 in scale
  mode only; ``rint`` in scale mode; raw: ``round(mean · 255)`` if ≤ 100, else −1.

On every grey level :func:`save_map_server` writes, both give the same values.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from PIL import Image

from sevnav.costmap.grid import Costmap
from sevnav.costmap.nav2_io import OCC_LETHAL, OCC_UNKNOWN, to_occupancy_grid
from sevnav.errors import InputError
from sevnav.files import atomic_path, write_atomic

__all__ = [
    "MAP_MODES",
    "MAP_SAVER_THRESHOLDS",
    "MAP_SEMANTICS",
    "MAP_THRESHOLDS",
    "load_map_server",
    "save_map_server",
]

MAP_MODES = ("trinary", "scale")
"""Modes :func:`save_map_server` writes; :func:`load_map_server` also reads ``raw``."""

MAP_SEMANTICS = ("jazzy", "humble")
"""Versions of Nav2's ``map_io`` loader :func:`load_map_server` follows (module docstring)."""

MAP_SAVER_THRESHOLDS = (0.25, 0.65)
"""``(free_thresh, occupied_thresh)`` map_saver classifies trinary pixels with (its defaults
``free_thresh_default`` and ``occupied_thresh_default``): occupancy ``v ≤ 25`` → free pixel
254, ``v ≥ 65`` → occupied pixel 0, else unknown 205 (thresholds ×100, rounded)."""

MAP_THRESHOLDS = MappingProxyType({"trinary": (0.196, 0.65), "scale": (0.0, 1.0)})
"""``(free_thresh, occupied_thresh)`` the YAML records per mode, for the loader.

Trinary: 254 → p = 0.004 → free, 0 → p = 1 → occupied, 205 → p = 0.196078 → unknown. map_saver
itself records the 0.25 it classified with, and then its own loader reads every unknown pixel
(p = 0.196 ≤ 0.25) as free space, so a planner with ``allow_unknown: false`` would drive into
the unseen; 0.196 (ROS 1's map_saver value) keeps unknown unknown. Scale: the loader's
``(p − free) / (occupied − free) · 100`` is then ``p · 100``, which gives back every value
0..100 written as grey ``round((100 − v) · 2.55)``.
"""

_TRINARY_FREE, _TRINARY_OCCUPIED, _TRINARY_UNKNOWN = 254, 0, 205


def _map_image(values: NDArray[np.int64], mode: str) -> Image.Image:
    """The map_saver image of ``(ny, nx)`` occupancy values, row 0 = top = max y."""
    v = values[::-1]
    known = v >= 0
    if mode == "trinary":
        free, occupied = (int(np.rint(t * 100.0)) for t in MAP_SAVER_THRESHOLDS)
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

    Each file goes through :mod:`sevnav.files`: a temporary file with a unique name beside the
    target, then one ``os.replace``; so two writers into one folder never share a temporary
    file, and a failed write leaves the old file (or none) and no temporary file behind.

    The occupancy values are those of :func:`to_occupancy_grid`. ``trinary`` writes a binary
    PGM (P5) as map_saver does with its default thresholds :data:`MAP_SAVER_THRESHOLDS`:
    occupancy ≤ 25 → free 254, ≥ 65 → occupied 0, unknown and graded values between → 205;
    the YAML records :data:`MAP_THRESHOLDS`, which keep 205 unknown on loading. ``scale``
    writes an RGBA PNG with grey ``round((100 − v) / 100 · 255)`` and alpha 0 for unknown,
    which keeps the gradient.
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
        OSError: A write failed (full disk, permission); see :func:`sevnav.files.write_atomic`.
    """
    if mode not in MAP_MODES:
        raise InputError(f"map_server mode must be one of {MAP_MODES}, got {mode!r}")
    path = Path(yaml_path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"map_server metadata must be a .yaml or .yml file, got {path}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"folder for the map files does not exist: {path.parent}")
    values = np.asarray(to_occupancy_grid(costmap, inscribed=inscribed)["data"], dtype=np.int64)
    image = _map_image(values.reshape(costmap.shape), mode)
    image_path = path.with_suffix(".pgm" if mode == "trinary" else ".png")
    fmt = "PPM" if mode == "trinary" else "PNG"
    with atomic_path(image_path) as tmp:
        image.save(tmp, format=fmt)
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
    write_atomic(path, text)
    return path


def _read_yaml_params(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"map_server YAML file not found: {path}")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as exc:
        raise InputError(f"{path} is not valid YAML ({exc.__class__.__name__})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path} must hold a YAML mapping, got {type(doc).__name__}")
    missing = [
        k
        for k in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
        if k not in doc
    ]
    if missing:
        raise InputError(f"map_server YAML {path} lacks fields {missing}")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise InputError(f"origin in {path} must be [x, y, yaw], got {origin!r}")
    try:
        numbers = [float(doc[k]) for k in ("resolution", "free_thresh", "occupied_thresh")]
        origin = [float(o) for o in origin]
    except (TypeError, ValueError) as exc:
        raise InputError(f"resolution, thresholds and origin in {path} must be numbers") from exc
    resolution, free, occupied = numbers
    if not (math.isfinite(resolution) and resolution > 0):
        raise InputError(f"resolution in {path} must be positive [m/cell], got {resolution}")
    mode = str(doc.get("mode", "trinary")).lower()
    if mode not in ("trinary", "scale", "raw"):
        raise InputError(f"mode in {path} must be trinary, scale or raw, got {mode!r}")
    if not 0.0 <= free < occupied <= 1.0:
        raise InputError(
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


def _read_channels(path: Path) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    """``(h, w, 3)`` uint8 colour and ``(h, w)`` alpha (None without alpha) of an 8-bit image."""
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
        raise InputError(f"map image {path} is not a readable image ({exc})") from exc
    if mode not in ("L", "LA", "RGB", "RGBA"):
        raise InputError(f"map image {path} must be 8-bit grey or colour, got mode {mode}")
    arr = arr[..., None] if arr.ndim == 2 else arr
    alpha = arr[..., -1] if arr.shape[-1] in (2, 4) else None
    colour = arr[..., : 3 if arr.shape[-1] >= 3 else 1]
    return np.broadcast_to(colour, arr.shape[:2] + (3,)), alpha


def _occupancy_humble(p: Mapping[str, Any]) -> NDArray[np.int64]:
    """Humble's ``map_io`` per-pixel rule; returns values with image rows (row 0 = top)."""
    colour, alpha = _read_channels(p["image"])
    total = colour.astype(np.float64).sum(axis=-1)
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


def _luminance(colour: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Rec. 601 luma of ``(h, w, 3)`` uint8 RGB, rounded to 8 bits (exact for grey pixels)."""
    rgb = colour.astype(np.float64)
    luma = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    return np.clip(np.floor(luma + 0.5), 0, 255).astype(np.uint8)


def _occupancy_jazzy(p: Mapping[str, Any]) -> NDArray[np.int64]:
    """Jazzy's ``map_io`` per-pixel rule; returns values with image rows (row 0 = top)."""
    colour, alpha = _read_channels(p["image"])
    grey = _luminance(colour)
    if p["mode"] == "raw":
        return np.where(grey <= 100, grey.astype(np.int64), OCC_UNKNOWN)
    f32 = np.float32
    occ = grey.astype(f32) / f32(255.0)
    if not p["negate"]:
        occ = f32(1.0) - occ
    free, occupied = f32(p["free"]), f32(p["occupied"])
    out = np.full(occ.shape, OCC_UNKNOWN, dtype=np.int64)
    out[occ >= occupied] = OCC_LETHAL
    out[occ <= free] = 0
    if p["mode"] == "scale":
        between = (occ > free) & (occ < occupied)
        scaled = (occ[between] - free) / (occupied - free) * f32(100.0)
        out[between] = np.copysign(np.floor(np.abs(scaled) + f32(0.5)), scaled).astype(np.int64)
    if alpha is not None:
        out[alpha < 255] = OCC_UNKNOWN
    return out


def load_map_server(yaml_path: str | os.PathLike[str], semantics: str = "jazzy") -> dict[str, Any]:
    """Load map_server files into an OccupancyGrid dict, re-implementing Nav2's ``map_io``.

    ``semantics="jazzy"`` (the default) follows Nav2 jazzy and later: luminance grey,
    ``p ≥ occupied`` → 100 and ``p ≤ free`` → 0 in float32, scale mode
    ``round((p − free) / (occupied − free) · 100)`` between, alpha < 255 → −1 in trinary and
    scale mode, raw: the grey value if ≤ 100. ``semantics="humble"`` follows humble: the mean
    of R, G, B (plus alpha in trinary mode), strict ``p > occupied`` / ``p < free``, alpha
    only in scale mode. Both: ``p = 1 − grey/255`` (``grey/255`` with ``negate``), and the
    image is flipped so that its bottom row becomes grid row 0. The module docstring has the
    details.

    Args:
        yaml_path: A map_server YAML file (``image`` relative to it or absolute).
        semantics: ``"jazzy"`` or ``"humble"`` (:data:`MAP_SEMANTICS`).

    Returns:
        The OccupancyGrid dict (layout of :func:`to_occupancy_grid`), ``frame_id`` ``"map"``,
        zero stamps, orientation from the origin yaw; read it with
        :func:`occupancy_grid_to_costmap`.

    Raises:
        FileNotFoundError: The YAML or image file does not exist.
        ValueError: Invalid YAML, missing fields, bad thresholds or mode, an unsupported image,
            or an unknown ``semantics``.
    """
    if semantics not in MAP_SEMANTICS:
        raise InputError(f"semantics must be one of {MAP_SEMANTICS}, got {semantics!r}")
    p = _read_yaml_params(Path(yaml_path))
    occupancy = _occupancy_jazzy(p) if semantics == "jazzy" else _occupancy_humble(p)
    values = occupancy[::-1]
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
