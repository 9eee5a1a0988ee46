"""How costmaps and paths travel through the replay environment's gymnasium spaces.

Observation (``Dict``):
    * ``cost``: ``(ny, nx)`` float32 predicted severity cost; unknown cells hold
      the cost model's ``unknown_cost`` (the price the scorer charges there) — see ``known``;
    * ``lethal``: ``(ny, nx)`` int8 (``MultiBinary``), 1 where the prediction says impossible;
    * ``known``: ``(ny, nx)`` int8 (``MultiBinary``), 1 where the prediction observed the cell;
    * ``start``, ``goal``: ``(2,)`` float64 (x, y) [m].

Action (``Dict``):
    * ``waypoints``: ``(max_waypoints, 2)`` float64 (x, y) [m], bounded by the grid's extent;
    * ``count``: ``Discrete(max_waypoints + 1)``, how many leading waypoints form the path;
      ``count < 2`` means "no path" (the planner gave up).

Convention:
    Points (x, y) [m] in the base frame (x forward, y left); grids ``[iy, ix]``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import Costmap, CostModel, GridSpec
from sevnav.errors import InputError

__all__ = ["decode_path", "encode_observation", "encode_path", "make_spaces", "no_path_action"]


def _unknown_cost(cost_model: CostModel) -> float:
    if cost_model.unknown_cost is None:
        raise InputError("the replay environment needs a finite unknown_cost, got None")
    return cost_model.unknown_cost


def make_spaces(
    grid: GridSpec, max_waypoints: int, cost_model: CostModel
) -> tuple[spaces.Dict, spaces.Dict]:
    """``(observation_space, action_space)`` for a grid, a waypoint capacity and a cost model.

    Raises:
        ValueError: The cost model forbids unknown cells (``unknown_cost`` None).
    """
    unknown_cost = _unknown_cost(cost_model)
    ny, nx = grid.shape
    low = np.asarray(grid.origin, dtype=np.float64)
    high = low + np.array([nx, ny]) * grid.resolution
    point = spaces.Box(low, high, shape=(2,), dtype=np.float64)
    cost_high = np.float32(max(1.0, unknown_cost))
    observation = spaces.Dict(
        {
            "cost": spaces.Box(np.float32(0.0), cost_high, shape=(ny, nx), dtype=np.float32),
            "lethal": spaces.MultiBinary((ny, nx)),
            "known": spaces.MultiBinary((ny, nx)),
            "start": point,
            "goal": point,
        }
    )
    action = spaces.Dict(
        {
            "waypoints": spaces.Box(
                np.broadcast_to(low, (max_waypoints, 2)).copy(),
                np.broadcast_to(high, (max_waypoints, 2)).copy(),
                dtype=np.float64,
            ),
            "count": spaces.Discrete(max_waypoints + 1),
        }
    )
    return observation, action


def encode_observation(
    costmap: Costmap, start: ArrayLike, goal: ArrayLike, cost_model: CostModel
) -> dict[str, NDArray]:
    """The observation of a predicted costmap (fresh arrays on every call)."""
    known = costmap.known
    unknown = np.float32(_unknown_cost(cost_model))
    return {
        "cost": np.where(known, costmap.cost, unknown).astype(np.float32),
        "lethal": costmap.lethal.astype(np.int8),
        "known": known.astype(np.int8),
        "start": np.array(start, dtype=np.float64).reshape(2),
        "goal": np.array(goal, dtype=np.float64).reshape(2),
    }


def encode_path(waypoints: ArrayLike, max_waypoints: int) -> dict[str, NDArray]:
    """The action for a path of at most ``max_waypoints`` points.

    A longer path first loses its repeated points and the interior points of its straight runs
    (the polyline, hence J, is unchanged up to rounding); unused slots repeat the last point.

    Raises:
        ValueError: Not ``(N, 2)`` with N ≥ 1, or still more than ``max_waypoints`` points.

    Example:
        >>> a = encode_path([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], max_waypoints=2)
        >>> int(a["count"]), a["waypoints"].tolist()
        (2, [[0.0, 0.0], [2.0, 0.0]])
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise InputError(f"waypoints must have shape (N, 2) with N >= 1, got {pts.shape}")
    if len(pts) > max_waypoints:
        pts = _drop_collinear(pts)
    if len(pts) > max_waypoints:
        raise InputError(
            f"the path has {len(pts)} waypoints after dropping those on straight runs, "
            f"more than max_waypoints={max_waypoints}"
        )
    out = np.empty((max_waypoints, 2))
    out[: len(pts)] = pts
    out[len(pts) :] = pts[-1]
    return {"waypoints": out, "count": np.int64(len(pts))}


def no_path_action(max_waypoints: int) -> dict[str, NDArray]:
    """The action that reports "no path found"."""
    return {"waypoints": np.zeros((max_waypoints, 2)), "count": np.int64(0)}


def decode_path(action: Mapping[str, ArrayLike]) -> NDArray[np.float64]:
    """``(count, 2)`` float64 waypoints of an action (fewer than 2 rows: no path).

    Raises:
        ValueError: The action lacks ``waypoints`` or ``count``, or ``count`` exceeds them.
    """
    try:
        count = int(np.asarray(action["count"]))
        waypoints = np.asarray(action["waypoints"], dtype=np.float64)
    except (KeyError, TypeError) as exc:
        raise InputError(
            f"an action is a dict with 'waypoints' (M, 2) and 'count', got {action!r:.80}"
        ) from exc
    if waypoints.ndim != 2 or waypoints.shape[1] != 2 or not 0 <= count <= len(waypoints):
        raise InputError(
            f"action count {count} must be within 0..{len(waypoints)} and waypoints (M, 2), "
            f"got shape {waypoints.shape}"
        )
    return waypoints[:count]


def _drop_collinear(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop repeated points and interior points where ``(N, 2)`` ``pts`` run straight on."""
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.diff(pts, axis=0) != 0.0, axis=1)
    pts = pts[keep]
    if len(pts) < 3:
        return pts
    d = np.diff(pts, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.sum(d[:-1] * d[1:], axis=1)
    scale = np.hypot(d[:-1, 0], d[:-1, 1]) * np.hypot(d[1:, 0], d[1:, 1])
    straight = (np.abs(cross) <= 1e-12 * scale) & (dot > 0)
    return pts[np.concatenate(([True], ~straight, [True]))]
