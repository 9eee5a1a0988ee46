"""The default goal: a driveable, reachable cell near the far edge of what the camera sees.

Rule (deterministic, on the grid planner's cost field from the start):

1. **Candidates** are the known (observed), non-lethal cells the start can reach (finite least
   J over 8-connected moves, with the same cost model as the planners) that have room: their
   centre lies at least ``clearance`` from every lethal cell's centre. (If no reachable cell
   has that much room, the room requirement is dropped.) This keeps the goal out of the thin
   tips where the visible driveable area narrows in the distance.
2. **Far band**: keep the candidates whose centre lies at least ``far_fraction`` of the largest
   candidate distance from the start.
3. **Most driveable**: keep those in the best level bin present in the band (preferable
   ``c ≤ 0.25``, else possible ``c ≤ 0.75``, else the rest, with the default level costs;
   see ``CostModel.level_bins``).
4. **Straight ahead**: take the one with the smallest absolute bearing from the start (0 = +x,
   the robot's forward axis); ties go to the farther cell, then to the lower cell index.

The goal is that cell's centre.

Convention:
    World (x, y) [m] in the costmap's frame (base frame: x forward, y left); bearing [rad].
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning.grid_planner import cost_field
from sevnav.planning.path import NoPathFound

__all__ = ["default_goal"]


def default_goal(
    costmap: Costmap,
    start: tuple[float, float] = (0.0, 0.0),
    *,
    far_fraction: float = 0.8,
    clearance: float = 0.5,
    cost_model: CostModel | None = None,
) -> tuple[float, float]:
    """Pick the default goal by the rule of this module.

    Args:
        costmap: The cost grid.
        start: World (x, y) [m] of the start, inside the grid.
        far_fraction: Share of the largest candidate distance that opens the far band, in
            (0, 1].
        clearance: Room [m] a candidate needs around it (centre to the nearest lethal cell's
            centre), ≥ 0.
        cost_model: Weights of J and level bins (default ``CostModel()``), as for the
            planners.

    Returns:
        The goal, world (x, y) [m], the centre of a cell.

    Raises:
        ValueError: ``far_fraction`` outside (0, 1] or a negative ``clearance``.
        NoPathFound: No known, non-lethal cell is reachable from the start.
    """
    if not 0.0 < far_fraction <= 1.0:
        raise InputError(f"far_fraction must be in (0, 1], got {far_fraction!r}")
    if not clearance >= 0.0:
        raise InputError(f"clearance must be >= 0 m, got {clearance!r}")
    model = resolve_cost_model(cost_model)
    field = cost_field(costmap, start, cost_model=model)
    cost = costmap.cost
    candidate = np.isfinite(field) & np.isfinite(cost) & ~costmap.lethal
    if costmap.lethal.any() and clearance > 0.0:
        room = ndimage.distance_transform_edt(~costmap.lethal) * costmap.resolution
        if (candidate & (room >= clearance)).any():
            candidate &= room >= clearance
    iy, ix = np.nonzero(candidate)
    if len(iy) == 0:
        raise NoPathFound(
            f"no known, non-lethal cell is reachable from the start {start}: no default goal",
            status="No goal",
            planner="grid",
        )
    centres = costmap.map_to_world(np.column_stack((ix, iy)))
    rel = centres - np.asarray(start, dtype=np.float64)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    band = dist >= far_fraction * dist.max()
    c = cost[iy, ix]
    for _, low, high in reversed(model.level_bins):  # preferable first
        chosen = band & (c > low) & (c <= high)
        if chosen.any():
            break
    idx = np.flatnonzero(chosen)
    bearing = np.abs(np.arctan2(rel[idx, 1], rel[idx, 0]))
    order = np.lexsort((idx, -dist[idx], bearing))
    best = idx[order[0]]
    return float(centres[best, 0]), float(centres[best, 1])
