"""Export a costmap to a Nav2 navigation stack: uint8 Nav2 costs and OccupancyGrid messages.

Convention:
    * Nav2 costs (uint8): ``round(c · 252)`` for a graded cost ``c ∈ [0, 1]`` (0..252),
      253 inscribed (only from an explicit ``inscribed`` mask), 254 lethal, 255 unknown (NaN).
    * ``nav_msgs/OccupancyGrid`` as Nav2's ``Costmap2DPublisher`` fills it: 0 → 0,
      1..252 → ``1 + 97·(v − 1) // 251`` (1..98), 253 → 99, 254 → 100, 255 → −1; ``data`` is
      row-major from cell (0, 0), so cell ``(ix, iy)`` is at index ``iy · width + ix``.
    * Reading an OccupancyGrid back follows Nav2's static layer with ``trinary_costmap: false``
      and ``track_unknown_space: true``: −1 → unknown, 100 → lethal, 99 → inscribed (Nav2's
      ``inscribed_obstacle_cost_value``; here lethal, as :func:`~sevnav.costmap.inflation.inflate`
      treats the inscribed disc), 0..98 → ``⌊v / 100 · 254⌋`` graded. With the default
      ``trinary_costmap: true`` a Nav2 consumer turns every graded cell into free space.
    * map_server files: see :mod:`sevnav.costmap.map_server`.

Messages are plain dicts with the exact field names of the ROS 2 messages, so they convert to
``nav_msgs.msg.OccupancyGrid`` with ``rosidl_runtime_py.set_message_fields`` (no ROS needed here).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap.grid import Costmap
from sevnav.errors import InputError

__all__ = [
    "FREE_SPACE",
    "INSCRIBED_INFLATED_OBSTACLE",
    "LETHAL_OBSTACLE",
    "MAX_NON_OBSTACLE",
    "NO_INFORMATION",
    "OCCUPANCY_FROM_COST",
    "OCC_INSCRIBED",
    "OCC_LETHAL",
    "OCC_UNKNOWN",
    "cost_from_occupancy",
    "occupancy_grid_to_costmap",
    "to_nav2_costmap",
    "to_occupancy_grid",
]

FREE_SPACE = 0
MAX_NON_OBSTACLE = 252
INSCRIBED_INFLATED_OBSTACLE = 253
LETHAL_OBSTACLE = 254
NO_INFORMATION = 255

OCC_INSCRIBED = 99
OCC_LETHAL = 100
OCC_UNKNOWN = -1


def _cost_translation_table() -> NDArray[np.int8]:
    table = np.empty(256, dtype=np.int8)
    table[0] = 0
    v = np.arange(1, MAX_NON_OBSTACLE + 1)
    table[1 : MAX_NON_OBSTACLE + 1] = 1 + (97 * (v - 1)) // 251
    table[INSCRIBED_INFLATED_OBSTACLE] = OCC_INSCRIBED
    table[LETHAL_OBSTACLE] = OCC_LETHAL
    table[NO_INFORMATION] = OCC_UNKNOWN
    table.setflags(write=False)
    return table


OCCUPANCY_FROM_COST = _cost_translation_table()
"""``(256,)`` int8: Nav2 cost → OccupancyGrid value, as ``Costmap2DPublisher`` translates."""


def to_nav2_costmap(costmap: Costmap, *, inscribed: ArrayLike | None = None) -> NDArray[np.uint8]:
    """Nav2 uint8 costs of a costmap.

    Args:
        costmap: Costmap with graded cost in [0, 1], NaN unknown, and a lethal mask.
        inscribed: Optional ``(ny, nx)`` bool mask of inscribed cells (253), e.g.
            :func:`sevnav.costmap.inflation.inscribed_mask` of the un-inflated costmap. Masked
            cells are written 253 whatever they hold, lethal included (``inflate`` makes the
            inscribed disc lethal; the mask leaves out the obstacle cells themselves).

    Returns:
        ``(ny, nx)`` uint8 indexed ``[iy, ix]``: ``round(c · 252)``, 253, 254 or 255.

    Raises:
        ValueError: A known cost above 1, or a mask of the wrong shape.

    Example:
        >>> cm = Costmap(np.array([[0.0, 0.5, np.nan, 1.0]]), np.array([[0, 0, 0, 1]], bool), 0.1)
        >>> to_nav2_costmap(cm).tolist()
        [[0, 126, 255, 254]]
    """
    cost = costmap.cost
    known = np.isfinite(cost)
    if known.any() and float(cost[known].max()) > 1.0 + 1e-6:
        raise InputError(
            f"Nav2 export needs graded costs in [0, 1], got maximum {float(cost[known].max())}"
        )
    out = np.full(cost.shape, NO_INFORMATION, dtype=np.uint8)
    graded = np.floor(np.clip(cost[known], 0.0, 1.0).astype(np.float64) * MAX_NON_OBSTACLE + 0.5)
    out[known] = graded.astype(np.uint8)
    out[costmap.lethal] = LETHAL_OBSTACLE
    if inscribed is not None:
        mask = np.asarray(inscribed, dtype=bool)
        if mask.shape != cost.shape:
            raise InputError(f"inscribed mask shape {mask.shape} does not match grid {cost.shape}")
        out[mask] = INSCRIBED_INFLATED_OBSTACLE
    return out


def _time_msg(stamp: float) -> dict[str, int]:
    if not (math.isfinite(stamp) and stamp >= 0.0):
        raise InputError(f"stamp must be a time >= 0 s, got {stamp!r}")
    sec = math.floor(stamp)
    nanosec = min(round((stamp - sec) * 1e9), 999_999_999)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def to_occupancy_grid(
    costmap: Costmap,
    *,
    inscribed: ArrayLike | None = None,
    stamp: float = 0.0,
    as_array: bool = False,
) -> dict[str, Any]:
    """A ``nav_msgs/OccupancyGrid`` of the costmap, with values as Nav2 publishes them.

    Args:
        costmap: The costmap; its ``frame_id`` becomes the header's.
        inscribed: Optional inscribed mask, see :func:`to_nav2_costmap`.
        stamp: Header time [s] (``builtin_interfaces/Time``); ``map_load_time`` is left zero,
            as Nav2's publisher leaves it.
        as_array: ``data`` as a ``(width · height,)`` int8 numpy array instead of a list (for
            message builders: a list of ints costs milliseconds to turn back into an array).

    Returns:
        ``{"header": {"stamp", "frame_id"}, "info": {"map_load_time", "resolution", "width",
        "height", "origin": {"position": {x, y, z}, "orientation": {x, y, z, w}}},
        "data": list[int]}``; ``data`` has ``width · height`` int8 values in −1..100, row-major
        from cell (0, 0); the origin pose is the outer corner of cell (0, 0), unrotated.
    """
    values = OCCUPANCY_FROM_COST[to_nav2_costmap(costmap, inscribed=inscribed)]
    ny, nx = costmap.shape
    return {
        "header": {"stamp": _time_msg(stamp), "frame_id": costmap.frame_id},
        "info": {
            "map_load_time": {"sec": 0, "nanosec": 0},
            "resolution": costmap.resolution,
            "width": nx,
            "height": ny,
            "origin": {
                "position": {"x": costmap.origin[0], "y": costmap.origin[1], "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            },
        },
        "data": values.ravel() if as_array else values.ravel().tolist(),
    }


def cost_from_occupancy(values: ArrayLike) -> NDArray[np.uint8]:
    """Nav2 costs of OccupancyGrid values, as the static layer reads them (graded kept).

    ``StaticLayer::interpretValue`` with ``track_unknown_space: true``,
    ``trinary_costmap: false``, ``lethal_cost_threshold: 100`` and
    ``inscribed_obstacle_cost_value: 99``.

    Args:
        values: OccupancyGrid values of any shape, integers in −1..100.

    Returns:
        uint8 of the same shape: −1 → 255, 100 → 254, 99 → 253, v → ``⌊v / 100 · 254⌋``.

    Raises:
        ValueError: A value outside −1..100.

    Example:
        >>> cost_from_occupancy([-1, 0, 49, 99, 100]).tolist()
        [255, 0, 124, 253, 254]
    """
    v = np.asarray(values)
    if v.size and (not np.issubdtype(v.dtype, np.integer) or v.min() < -1 or v.max() > 100):
        raise InputError(
            f"OccupancyGrid values must be integers in -1..100, got dtype {v.dtype} with range "
            f"[{v.min()}, {v.max()}]"
        )
    v = v.astype(np.int64)
    out = np.floor(np.clip(v, 0, 100) / 100.0 * LETHAL_OBSTACLE).astype(np.uint8)
    out[v == OCC_INSCRIBED] = INSCRIBED_INFLATED_OBSTACLE
    out[v >= OCC_LETHAL] = LETHAL_OBSTACLE
    out[v == OCC_UNKNOWN] = NO_INFORMATION
    return out


def _field(msg: Mapping[str, Any], *keys: str) -> Any:
    node: Any = msg
    for i, key in enumerate(keys):
        if not isinstance(node, Mapping) or key not in node:
            raise InputError(f"OccupancyGrid message lacks field {'.'.join(keys[: i + 1])!r}")
        node = node[key]
    return node


def occupancy_grid_to_costmap(msg: Mapping[str, Any]) -> Costmap:
    """Read a ``nav_msgs/OccupancyGrid`` dict (as :func:`to_occupancy_grid` writes) into a costmap.

    Values are read as Nav2's static layer reads them with ``trinary_costmap: false``
    (:func:`cost_from_occupancy`); the graded cost is the Nav2 cost / 252. So
    ``to_occupancy_grid`` → ``occupancy_grid_to_costmap`` keeps lethal and unknown cells and
    graded costs within 6.5/252 (the 98-level quantisation of the message and the static
    layer's truncation).

    Args:
        msg: Mapping with ``info`` (``resolution``, ``width``, ``height``, ``origin``),
            ``data`` and optionally ``header.frame_id`` (default ``"map"``).

    Returns:
        Costmap with lethal = values 99 and 100, NaN = −1.

    Raises:
        ValueError: Missing fields, a data length other than width · height, values out of
            range, or a rotated origin (only axis-aligned grids are supported).
    """
    width = int(_field(msg, "info", "width"))
    height = int(_field(msg, "info", "height"))
    resolution = float(_field(msg, "info", "resolution"))
    x0 = float(_field(msg, "info", "origin", "position", "x"))
    y0 = float(_field(msg, "info", "origin", "position", "y"))
    quat = _field(msg, "info", "origin", "orientation")
    qx, qy, qz, qw = (float(quat.get(k, 0.0)) for k in ("x", "y", "z", "w"))
    if abs(qx) + abs(qy) + abs(qz) > 1e-9 or abs(abs(qw) - 1.0) > 1e-9:
        raise InputError(
            "only unrotated grids are supported: origin orientation must be the identity "
            f"quaternion, got (x, y, z, w) = {(qx, qy, qz, qw)}"
        )
    data = np.asarray(_field(msg, "data"))
    if data.ndim != 1 or data.size != width * height:
        raise InputError(
            f"OccupancyGrid data must hold width * height = {width * height} values, "
            f"got shape {data.shape}"
        )
    nav2 = cost_from_occupancy(data).reshape(height, width)
    lethal = (nav2 == INSCRIBED_INFLATED_OBSTACLE) | (nav2 == LETHAL_OBSTACLE)
    cost = np.where(nav2 == NO_INFORMATION, np.nan, nav2 / MAX_NON_OBSTACLE).astype(np.float32)
    cost[lethal] = 1.0
    frame_id = str(msg.get("header", {}).get("frame_id") or "map")
    return Costmap(cost, lethal, resolution, (x0, y0), frame_id)
