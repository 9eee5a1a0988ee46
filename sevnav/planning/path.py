"""The result of a plan, and the one domain exception.

Convention:
    Waypoints are ``(N, 2)`` float64 (x, y) [m] in the costmap's frame (``frame_id``, the robot
    base frame for a single camera frame: x forward, y left). Headings are yaw [rad],
    counter-clockwise from +x. Consecutive waypoints are joined by straight segments; curved
    motions (Dubins, Reeds-Shepp) are sampled densely enough that the chords follow the curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import Costmap, CostModel
from sevnav.errors import InputError
from sevnav.planning.cost import PathMetrics, path_metrics

__all__ = ["CURVED_SPACES", "NoPathFound", "PlannedPath", "SPACES"]

SPACES = ("r2", "se2", "dubins", "reeds_shepp")
"""State spaces: the plane, the plane with heading, car-like curves forward only (Dubins) and
forward and backward (Reeds-Shepp)."""

CURVED_SPACES = ("dubins", "reeds_shepp")
"""Spaces whose motions are curves of bounded curvature (they need a turning radius)."""


class NoPathFound(RuntimeError):
    """No exact path from start to goal was found within the budget.

    Attributes:
        status: The planner's status string (OMPL's ``PlannerStatus.asString()``, e.g.
            ``"Approximate solution"`` or ``"Timeout"``; ``"Unreachable"`` for the grid planner).
        planner: Name of the planner that failed.
    """

    def __init__(self, message: str, *, status: str, planner: str) -> None:
        super().__init__(message)
        self.status = status
        self.planner = planner


@dataclass(frozen=True, eq=False)
class PlannedPath:
    """A path and how good it is on the costmap it was planned on.

    Attributes:
        waypoints: ``(N, 2)`` float64 (x, y) [m], from the start to the goal.
        headings: ``(N,)`` float64 yaw [rad] for SE2 spaces, ``None`` for ``r2``.
        frame_id: Frame of the waypoints (the costmap's).
        planner: Planner name (a key of ``PLANNERS``).
        space: State space: ``"r2"``, ``"se2"``, ``"dubins"`` or ``"reeds_shepp"``.
        solve_time: Wall time of the search [s] (set-up and metrics excluded).
        cost: J = ∫ (length_weight + c) ds [m] of the waypoints, from ``cost.path_cost``.
        length: Polyline length [m].
        max_cost: Largest severity cost of the known cells crossed (NaN if none).
        level_shares: Share of the length per level bin: ``impossible``, ``possible``,
            ``preferable`` (see ``cost.LEVEL_BINS``).
        unknown_share: Share of the length on unknown cells.
        min_clearance: Smallest distance [m] to a lethal cell (``inf`` if there is none).
        status: The planner's status string (``"Exact solution"`` for OMPL).
    """

    waypoints: NDArray[np.float64]
    headings: NDArray[np.float64] | None
    frame_id: str
    planner: str
    space: str
    solve_time: float
    cost: float
    length: float
    max_cost: float
    level_shares: dict[str, float] = field(default_factory=dict)
    unknown_share: float = 0.0
    min_clearance: float = math.inf
    status: str = "Exact solution"

    def __post_init__(self) -> None:
        pts = np.array(self.waypoints, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1:
            raise InputError(f"waypoints must have shape (N, 2), got {pts.shape}")
        pts.setflags(write=False)
        object.__setattr__(self, "waypoints", pts)
        if self.headings is not None:
            yaw = np.array(self.headings, dtype=np.float64)
            if yaw.shape != (len(pts),):
                raise InputError(
                    f"headings must have shape ({len(pts)},) like the waypoints, got {yaw.shape}"
                )
            yaw.setflags(write=False)
            object.__setattr__(self, "headings", yaw)
        object.__setattr__(self, "level_shares", dict(self.level_shares))

    @classmethod
    def from_waypoints(
        cls,
        costmap: Costmap,
        waypoints: ArrayLike,
        *,
        headings: ArrayLike | None,
        planner: str,
        space: str,
        solve_time: float,
        cost_model: CostModel,
        status: str = "Exact solution",
    ) -> PlannedPath:
        """Build a path whose cost and metrics come from ``cost.path_metrics`` on ``costmap``.

        ``cost_model`` gives the weights of J and the level bins of ``level_shares``.
        """
        pts = np.asarray(waypoints, dtype=np.float64)
        m: PathMetrics = path_metrics(costmap, pts, cost_model=cost_model)
        return cls(
            waypoints=pts,
            headings=None if headings is None else np.asarray(headings, dtype=np.float64),
            frame_id=costmap.frame_id,
            planner=planner,
            space=space,
            solve_time=float(solve_time),
            cost=m.cost,
            length=m.length,
            max_cost=m.max_cost,
            level_shares=m.level_shares,
            unknown_share=m.unknown_share,
            min_clearance=m.min_clearance,
            status=status,
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (lists and floats; non-finite numbers become ``None``)."""

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "planner": self.planner,
            "space": self.space,
            "frame_id": self.frame_id,
            "status": self.status,
            "solve_time_s": self.solve_time,
            "cost": num(self.cost),
            "length_m": self.length,
            "max_cost": num(self.max_cost),
            "level_shares": dict(self.level_shares),
            "unknown_share": self.unknown_share,
            "min_clearance_m": num(self.min_clearance),
            "waypoints_m": self.waypoints.tolist(),
            "headings_rad": None if self.headings is None else self.headings.tolist(),
        }
