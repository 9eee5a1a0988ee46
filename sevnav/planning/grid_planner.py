"""Exact 8-connected grid planner: the optimum of J over paths through cell centres.

Each cell costs ``length_weight + c`` per metre (unknown: ``length_weight + unknown_cost``, or
forbidden when ``unknown_cost`` is None; lethal: forbidden). A move between neighbouring cell
centres costs the mean of the two cells times its length (``resolution`` or ``√2·resolution``),
which is the exact line integral of J along that move (``skimage.graph.MCP_Geometric``). The
returned polyline runs from the exact start point through the cell centres to the exact goal
point, and its cost is ``cost.path_cost`` of those waypoints.

Convention:
    Grid ``cost[iy, ix]`` (row = y, column = x); skimage indices are ``(row, col) = (iy, ix)``.
    Points are world (x, y) [m].
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from skimage.graph import MCP_Geometric

from sevnav.costmap import Costmap
from sevnav.planning.cost import segment_costs
from sevnav.planning.path import NoPathFound

__all__ = ["cell_costs", "cost_field", "plan_grid", "shortcut_indices"]


def cell_costs(
    costmap: Costmap, *, length_weight: float = 0.1, unknown_cost: float | None = 1.0
) -> NDArray[np.float64]:
    """Cost per metre of every cell: ``length_weight + c``; ``inf`` where the cell is forbidden.

    Returns:
        ``(ny, nx)`` float64 [1], indexed ``[iy, ix]``.

    Example:
        >>> cm = Costmap(np.array([[0.5, np.nan]]), np.array([[False, False]]), 1.0)
        >>> cell_costs(cm, unknown_cost=None).tolist()
        [[0.6, inf]]
    """
    out = length_weight + costmap.cost.astype(np.float64)
    unknown = np.isnan(out)
    out[unknown] = math.inf if unknown_cost is None else length_weight + unknown_cost
    out[costmap.lethal] = math.inf
    return out


def _cell(costmap: Costmap, xy: tuple[float, float]) -> tuple[int, int]:
    """``(iy, ix)`` of a point, as skimage indexes."""
    ix, iy = costmap.world_to_map([xy])[0]
    return int(iy), int(ix)


def cost_field(
    costmap: Costmap,
    start: tuple[float, float],
    *,
    length_weight: float = 0.1,
    unknown_cost: float | None = 1.0,
) -> NDArray[np.float64]:
    """Least J [m] from the start cell's centre to every cell centre (8-connected).

    Args:
        costmap: The cost grid.
        start: World (x, y) [m] inside the grid.
        length_weight: Cost per metre added everywhere.
        unknown_cost: Severity cost of unknown cells; ``None`` forbids them.

    Returns:
        ``(ny, nx)`` float64 [m], ``inf`` where unreachable (and on forbidden cells).
    """
    costs = cell_costs(costmap, length_weight=length_weight, unknown_cost=unknown_cost)
    cumulative, _ = MCP_Geometric(costs).find_costs([_cell(costmap, start)])
    return np.asarray(cumulative, dtype=np.float64) * costmap.resolution


def plan_grid(
    costmap: Costmap,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    length_weight: float = 0.1,
    unknown_cost: float | None = 1.0,
) -> NDArray[np.float64]:
    """Least-J 8-connected path from ``start`` to ``goal``.

    The caller checks that both points lie on allowed cells (see ``planning.plan``).

    Args:
        costmap: The cost grid.
        start: World (x, y) [m].
        goal: World (x, y) [m].
        length_weight: Cost per metre added everywhere.
        unknown_cost: Severity cost of unknown cells; ``None`` forbids them.

    Returns:
        ``(N, 2)`` float64 waypoints (x, y) [m]: start, the centres of the cells on the optimal
        8-connected path (start and goal cells included, unless a centre equals the end point),
        goal.

    Raises:
        NoPathFound: The goal cell cannot be reached (status ``"Unreachable"``).
    """
    costs = cell_costs(costmap, length_weight=length_weight, unknown_cost=unknown_cost)
    s, g = _cell(costmap, start), _cell(costmap, goal)
    if s == g:
        return np.array([start, goal], dtype=np.float64)
    mcp = MCP_Geometric(costs)
    cumulative, _ = mcp.find_costs([s], [g])
    if not math.isfinite(cumulative[g]):
        raise NoPathFound(
            f"grid planner: the goal {goal} cannot be reached from {start} without crossing "
            "forbidden cells",
            status="Unreachable",
            planner="grid",
        )
    cells = np.asarray(mcp.traceback(g), dtype=np.int64)  # (iy, ix) rows
    centres = costmap.map_to_world(cells[:, ::-1])
    pts = np.vstack(([start], centres, [goal]))
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.diff(pts, axis=0) != 0.0, axis=1)  # drop repeated points
    return pts[keep]


def shortcut_indices(
    costmap: Costmap,
    waypoints: NDArray[np.float64],
    *,
    length_weight: float = 0.1,
    unknown_cost: float | None = 1.0,
) -> NDArray[np.intp]:
    """Greedy shortcut smoothing that never raises J.

    From each kept waypoint, the path jumps straight to the farthest following waypoint for
    which the straight segment costs no more than the stretch of path it replaces (both
    integrated exactly by ``cost.segment_costs``). Since J is additive over segments, the
    result's J is at most the input's.

    Args:
        costmap: The cost grid.
        waypoints: ``(N, 2)`` float64 world (x, y) [m].
        length_weight: Cost per metre added everywhere.
        unknown_cost: Severity cost of unknown cells; ``None`` forbids them.

    Returns:
        ``(M,)`` increasing indices of the waypoints to keep, first and last included.
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    if len(pts) < 3:
        return np.arange(len(pts))
    kw = {"length_weight": length_weight, "unknown_cost": unknown_cost}
    cumulative = np.concatenate(([0.0], np.cumsum(segment_costs(costmap, pts, **kw))))
    kept, i = [0], 0
    while i < len(pts) - 1:
        j = i + 1
        while j + 1 < len(pts):
            direct = segment_costs(costmap, pts[[i, j + 1]], **kw)[0]
            if not direct <= cumulative[j + 1] - cumulative[i]:
                break
            j += 1
        kept.append(j)
        i = j
    return np.asarray(kept, dtype=np.intp)
