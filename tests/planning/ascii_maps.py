"""ASCII-drawn costmaps for planner tests (skimage ``test_mcp`` style).

Rows are drawn top to bottom as they appear on screen, but the grid's row 0 is y = origin_y,
so the *first text row is iy = 0*: what you read is ``cost[iy, ix]`` with iy growing downwards.

    ``.`` cost 0   ``o`` cost 0.5   ``x`` cost 1 (not lethal)   ``#`` lethal   ``?`` unknown
    ``S`` / ``G`` cost 0, and mark the start / goal cell
"""

from __future__ import annotations

import numpy as np

from sevnav.costmap import Costmap

_COST = {".": 0.0, "o": 0.5, "x": 1.0, "#": 1.0, "?": np.nan, "S": 0.0, "G": 0.0}


def ascii_costmap(text: str, resolution: float = 1.0, origin=(0.0, 0.0)) -> Costmap:
    rows = [line.strip() for line in text.strip().splitlines()]
    cost = np.array([[_COST[ch] for ch in row] for row in rows], dtype=np.float32)
    lethal = np.array([[ch == "#" for ch in row] for row in rows])
    return Costmap(cost, lethal, resolution, origin)


def marked_cell(text: str, mark: str) -> tuple[int, int]:
    """``(ix, iy)`` of the cell drawn as ``mark``."""
    rows = [line.strip() for line in text.strip().splitlines()]
    for iy, row in enumerate(rows):
        if mark in row:
            return row.index(mark), iy
    raise ValueError(f"no {mark!r} in the map")


def centre(costmap: Costmap, ixy: tuple[int, int]) -> tuple[float, float]:
    x, y = costmap.map_to_world([ixy])[0]
    return float(x), float(y)


def cells_of(costmap: Costmap, waypoints) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in c) for c in costmap.world_to_map(waypoints)]


def dense(waypoints, step: float) -> np.ndarray:
    """Points every ``step`` [m] along the polyline (ends included)."""
    pts = np.asarray(waypoints, dtype=np.float64)
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)
