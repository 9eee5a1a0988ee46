"""Exact 8-connected grid planner: the optimum of J over paths through cell centres.

Each cell costs ``length_weight + c`` per metre (unknown: ``length_weight + unknown_cost``, or
forbidden when ``unknown_cost`` is None; lethal: forbidden). A move between neighbouring cell
centres costs the mean of the two cells times its length (``resolution`` or ``√2·resolution``),
which is the exact line integral of J along that move. A diagonal move is allowed only when
both cells beside it are allowed too, so a path never squeezes between two obstacles that
touch at a corner (nor touches a forbidden cell at all, as the OMPL planners' motion check
demands). Dijkstra runs on that graph (``scipy.sparse.csgraph``). The returned polyline runs
from the exact start point through the cell centres to the exact goal point, and its cost is
``cost.path_cost`` of those waypoints.

Convention:
    Grid ``cost[iy, ix]`` (row = y, column = x); node ``iy * nx + ix``. Points are world
    (x, y) [m].
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.planning.cost import segment_costs
from sevnav.planning.path import NoPathFound

__all__ = ["cell_costs", "cost_field", "plan_grid", "shortcut_indices"]


def cell_costs(costmap: Costmap, cost_model: CostModel | None = None) -> NDArray[np.float64]:
    """Cost per metre of every cell: ``length_weight + c``; ``inf`` where the cell is forbidden.

    Args:
        costmap: The cost grid.
        cost_model: ``length_weight`` and ``unknown_cost`` (``None``: unknown is forbidden);
            default ``CostModel()``.

    Returns:
        ``(ny, nx)`` float64 [1], indexed ``[iy, ix]``.

    Example:
        >>> cm = Costmap(np.array([[0.5, np.nan]]), np.array([[False, False]]), 1.0)
        >>> cell_costs(cm, CostModel(unknown_cost=None)).tolist()
        [[0.6, inf]]
    """
    model = resolve_cost_model(cost_model)
    length_weight, unknown_cost = model.length_weight, model.unknown_cost
    out = length_weight + costmap.cost.astype(np.float64)
    unknown = np.isnan(out)
    out[unknown] = math.inf if unknown_cost is None else length_weight + unknown_cost
    out[costmap.lethal] = math.inf
    return out


def _node(costmap: Costmap, xy: tuple[float, float]) -> int:
    ix, iy = costmap.world_to_map([xy])[0]
    return int(iy) * costmap.shape[1] + int(ix)


# (dy, dx) of the moves to the "forward" half of the 8 neighbours; the graph is undirected
_MOVES = ((0, 1), (1, 0), (1, 1), (1, -1))


def _graph(costs: NDArray[np.float64], resolution: float) -> sparse.csr_matrix:
    """Undirected 8-connected graph of the allowed cells, edge weight = J of the move [m]."""
    ny, nx = costs.shape
    allowed = np.isfinite(costs)
    node = np.arange(ny * nx).reshape(ny, nx)
    src, dst, weight = [], [], []
    for dy, dx in _MOVES:
        ys, yd = slice(0, ny - dy), slice(dy, ny)
        xs = slice(max(0, -dx), nx - max(0, dx))
        xd = slice(max(0, dx), nx + min(0, dx))
        ok = allowed[ys, xs] & allowed[yd, xd]
        if dy and dx:  # diagonal: both cells beside the move must be allowed
            ok &= allowed[yd, xs] & allowed[ys, xd]
        step = resolution * (np.sqrt(2.0) if dy and dx else 1.0)
        src.append(node[ys, xs][ok])
        dst.append(node[yd, xd][ok])
        weight.append(0.5 * (costs[ys, xs][ok] + costs[yd, xd][ok]) * step)
    return sparse.csr_matrix(
        (np.concatenate(weight), (np.concatenate(src), np.concatenate(dst))),
        shape=(ny * nx, ny * nx),
    )


def cost_field(
    costmap: Costmap,
    start: tuple[float, float],
    *,
    cost_model: CostModel | None = None,
) -> NDArray[np.float64]:
    """Least J [m] from the start cell's centre to every cell centre (8-connected).

    Args:
        costmap: The cost grid.
        start: World (x, y) [m] inside the grid.
        cost_model: The weights of J (default ``CostModel()``).

    Returns:
        ``(ny, nx)`` float64 [m], ``inf`` where unreachable (and on forbidden cells).
    """
    costs = cell_costs(costmap, cost_model)
    field = dijkstra(
        _graph(costs, costmap.resolution), directed=False, indices=_node(costmap, start)
    )
    return np.asarray(field, dtype=np.float64).reshape(costmap.shape)


def plan_grid(
    costmap: Costmap,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    cost_model: CostModel | None = None,
) -> NDArray[np.float64]:
    """Least-J 8-connected path from ``start`` to ``goal``.

    The caller checks that both points lie on allowed cells (see ``planning.plan``).

    Args:
        costmap: The cost grid.
        start: World (x, y) [m].
        goal: World (x, y) [m].
        cost_model: The weights of J (default ``CostModel()``).

    Returns:
        ``(N, 2)`` float64 waypoints (x, y) [m]: start, the centres of the cells on the optimal
        8-connected path (start and goal cells included, unless a centre equals the end point),
        goal.

    Raises:
        NoPathFound: The goal cell cannot be reached (status ``"Unreachable"``).
    """
    costs = cell_costs(costmap, cost_model)
    s, g = _node(costmap, start), _node(costmap, goal)
    if s == g:
        return np.array([start, goal], dtype=np.float64)
    field, pred = dijkstra(
        _graph(costs, costmap.resolution), directed=False, indices=s, return_predecessors=True
    )
    if not math.isfinite(field[g]):
        raise NoPathFound(
            f"grid planner: the goal {goal} cannot be reached from {start} without crossing "
            "forbidden cells",
            status="Unreachable",
            planner="grid",
        )
    nodes = [g]
    while nodes[-1] != s:
        nodes.append(int(pred[nodes[-1]]))
    iy, ix = np.divmod(np.asarray(nodes[::-1]), costmap.shape[1])
    centres = costmap.map_to_world(np.column_stack((ix, iy)))
    pts = np.vstack(([start], centres, [goal]))
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.diff(pts, axis=0) != 0.0, axis=1)  # drop repeated points
    return pts[keep]


def shortcut_indices(
    costmap: Costmap,
    waypoints: NDArray[np.float64],
    *,
    cost_model: CostModel | None = None,
) -> NDArray[np.intp]:
    """Greedy shortcut smoothing that never raises J.

    From each kept waypoint, the path jumps straight to the farthest following waypoint for
    which the straight segment costs no more than the stretch of path it replaces (both
    integrated exactly by ``cost.segment_costs``). Since J is additive over segments, the
    result's J is at most the input's.

    Args:
        costmap: The cost grid.
        waypoints: ``(N, 2)`` float64 world (x, y) [m].
        cost_model: The weights of J (default ``CostModel()``).

    Returns:
        ``(M,)`` increasing indices of the waypoints to keep, first and last included.
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    if len(pts) < 3:
        return np.arange(len(pts))
    model = resolve_cost_model(cost_model)
    cumulative = np.concatenate(([0.0], np.cumsum(segment_costs(costmap, pts, cost_model=model))))
    kept, i = [0], 0
    while i < len(pts) - 1:
        j = i + 1
        while j + 1 < len(pts):
            direct = segment_costs(costmap, pts[[i, j + 1]], cost_model=model)[0]
            if not direct <= cumulative[j + 1] - cumulative[i]:
                break
            j += 1
        kept.append(j)
        i = j
    return np.asarray(kept, dtype=np.intp)
