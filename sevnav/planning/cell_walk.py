"""Pure-Python views of a costmap for callbacks that run millions of times (OMPL's).

Lookups go through nested Python lists (about 2× faster than numpy scalar indexing, and
callbacks must return Python types anyway). :func:`segment_cost_fn` walks the cells a straight
segment crosses (Amanatides–Woo) and integrates J exactly, like ``cost.path_cost``, but stricter:
a segment that touches a forbidden cell even at a single corner point is rejected.

Convention:
    Grid ``rows[iy][ix]`` (row = y, column = x); world (x, y) [m]; grid units
    ``g = (xy − origin) / resolution``, cell ``(int(gx), int(gy))`` (non-negative inside).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sevnav.costmap import Costmap, CostModel
from sevnav.planning.grid_planner import cell_costs

__all__ = ["SUBCELLS", "CellGrid", "segment_cost_fn"]

SUBCELLS = 4
"""Sub-cells per cell edge of the clearance raster (states of curved motions)."""

_INF = math.inf


def segment_cost_fn(
    rows: list[list[float]], origin: tuple[float, float], res: float
) -> Callable[[float, float, float, float], float]:
    """Exact J [m] of straight segments, walking the cells they cross (Amanatides–Woo).

    Args:
        rows: Cost per metre of each cell, ``rows[iy][ix]``, ``inf`` where forbidden.
        origin: World (x, y) [m] of the corner of cell (0, 0).
        res: Cell edge [m].

    Returns:
        ``segment_cost(x0, y0, x1, y1)`` for world end points [m] inside the grid: J [m], or
        ``inf`` if the segment meets a forbidden cell, even one it only touches at a corner
        (which ``cost.path_cost`` lets pass, so the planners are the stricter of the two).
    """
    ox, oy, inv = origin[0], origin[1], 1.0 / res

    def segment_cost(x0: float, y0: float, x1: float, y1: float) -> float:
        x0, y0, x1, y1 = (x0 - ox) * inv, (y0 - oy) * inv, (x1 - ox) * inv, (y1 - oy) * inv
        ix, iy, ex, ey = int(x0), int(y0), int(x1), int(y1)
        c = rows[iy][ix]
        if c == _INF:
            return _INF
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy) * res
        n = abs(ex - ix) + abs(ey - iy)  # cell edges to cross
        if n == 0:
            return c * length
        sx, tdx, tx = _first_crossing(x0, dx, ix)
        sy, tdy, ty = _first_crossing(y0, dy, iy)
        acc, t = 0.0, 0.0
        while n > 0:
            if iy == ey or (ix != ex and tx < ty):
                acc += c * (tx - t)
                t, tx, ix, n = tx, tx + tdx, ix + sx, n - 1
            elif ix == ex or ty < tx:
                acc += c * (ty - t)
                t, ty, iy, n = ty, ty + tdy, iy + sy, n - 1
            else:  # exactly through a corner: both cells beside it must be allowed
                if rows[iy][ix + sx] == _INF or rows[iy + sy][ix] == _INF:
                    return _INF
                acc += c * (tx - t)
                t, tx, ty, ix, iy, n = tx, tx + tdx, ty + tdy, ix + sx, iy + sy, n - 2
            c = rows[iy][ix]
            if c == _INF:
                return _INF
        return (acc + c * (1.0 - t)) * length

    return segment_cost


def _first_crossing(a: float, d: float, i: int) -> tuple[int, float, float]:
    """Step, parameter increment per cell and parameter of the first cell edge along one axis."""
    if d > 0.0:
        return 1, 1.0 / d, (i + 1 - a) / d
    if d < 0.0:
        return -1, -1.0 / d, (a - i) / -d
    return 0, _INF, _INF


def _clearance_rows(forbidden: NDArray[np.bool_]) -> list[list[bool]]:
    """Sub-cell raster (``SUBCELLS``× finer), True within a quarter cell of a forbidden cell."""
    fine = np.kron(forbidden, np.ones((SUBCELLS, SUBCELLS), dtype=bool))
    return ndimage.binary_dilation(fine, np.ones((3, 3), dtype=bool)).tolist()


class CellGrid:
    """The costmap as Python lists for fast lookups from OMPL callbacks.

    Args:
        costmap: The cost grid.
        cost_model: The weights of J (``grid_planner.cell_costs``).

    Attributes:
        res: Cell edge [m].
        min_cost: Least cost per metre of any allowed cell (for admissible heuristics).
        max_cost: Largest cost per metre of any allowed cell (for pessimistic bounds).
        segment_cost: Exact J [m] of a straight segment, see :func:`segment_cost_fn`.
    """

    def __init__(self, costmap: Costmap, cost_model: CostModel):
        costs = cell_costs(costmap, cost_model)
        self.res = costmap.resolution
        allowed = costs[np.isfinite(costs)]
        self.min_cost, self.max_cost = float(allowed.min()), float(allowed.max())
        self._rows = costs.tolist()
        self._forbidden = ~np.isfinite(costs)
        self._clear: list[list[bool]] | None = None
        self._origin = costmap.origin
        self._inv = 1.0 / self.res
        self._ny, self._nx = costmap.shape
        self.segment_cost = segment_cost_fn(self._rows, costmap.origin, self.res)

    def cost_at(self, x: float, y: float) -> float:
        """Cost per metre of the cell under world (x, y) [m]; ``inf`` off the grid."""
        gx, gy = (x - self._origin[0]) * self._inv, (y - self._origin[1]) * self._inv
        if 0.0 <= gx < self._nx and 0.0 <= gy < self._ny:
            return self._rows[int(gy)][int(gx)]
        return _INF

    def clear_of_forbidden(self, s: Any) -> bool:
        """Validity of an SE2 state for curved motions: a quarter cell off forbidden cells."""
        if self._clear is None:
            self._clear = _clearance_rows(self._forbidden)
        fine = self._inv * SUBCELLS
        gx, gy = (s.getX() - self._origin[0]) * fine, (s.getY() - self._origin[1]) * fine
        if 0.0 <= gx < self._nx * SUBCELLS and 0.0 <= gy < self._ny * SUBCELLS:
            return not self._clear[int(gy)][int(gx)]
        return False
