"""Score a planned path against the ground-truth costmap of a frame.

The ground-truth costmap is the frame's ground-truth levels projected with the same camera and
projector as the prediction (``GroundProjector.project_labels``, nearest pixel), with the
cost model's level costs (by default 3 → 0, 2 → 0.5, 1 → 1), level 1 lethal, and cells the
camera does not see (or void pixels) unknown.

Every cost here is the one integral of :func:`sevnav.planning.cost.path_cost`,
``J = ∫ (length_weight + c(s)) ds`` [m] with unknown cells at ``unknown_cost``; regret is
``J_gt(path) / J_gt(optimum)`` where the optimum is the exact 8-connected grid planner's path on
the ground-truth costmap, integrated the same way. A continuous planner can therefore beat the
grid optimum slightly (regret < 1); the grid planner on the ground truth scores exactly 1.

A path is the robot's: it must begin at the episode's start, within ``start_tolerance``
(default :data:`START_TOLERANCE`, 0.1 m, one cell of the default grid; every planner of
``sevnav.planning`` begins exactly there). A path that begins farther away fails (it would
otherwise skip the ground between the robot and its first waypoint; ``[goal, goal]`` would score
a perfect 0). One that begins within the tolerance is scored from the start: the piece from the
start to its first waypoint is prepended, so every metre the robot drives is scored, along
every segment.

Convention:
    Waypoints ``(N, 2)`` float (x, y) [m] in the base frame (x forward, y left); grid
    ``[iy, ix]`` as in ``sevnav.costmap.grid``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import Costmap, CostModel, GridSpec
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.levels import IMPOSSIBLE
from sevnav.planning.cost import path_metrics

__all__ = ["START_TOLERANCE", "PathScore", "ground_truth_costmap", "regret", "score_path"]

START_TOLERANCE = 0.1
"""Largest distance [m] of a path's first waypoint from the start that still starts there."""


def ground_truth_costmap(
    levels: NDArray[np.uint8],
    spec: GridSpec,
    frame_id: str = "base_link",
    *,
    cost_model: CostModel | None = None,
) -> Costmap:
    """The costmap of a ground-truth level grid.

    Args:
        levels: ``(ny, nx)`` uint8 levels on the grid (0 unknown, 1 impossible, 2, 3).
        spec: Geometry of the grid; ``spec.shape`` must equal ``levels.shape``.
        frame_id: Frame of the grid.
        cost_model: Its ``level_costs`` give each level's cost (default ``CostModel()``).

    Returns:
        The model's cost per level (default 1 / 0.5 / 0 for levels 1 / 2 / 3), NaN where 0;
        lethal where the level is 1.

    Raises:
        ValueError: Shape mismatch or a value outside 0..3.
    """
    lv = np.asarray(levels)
    if lv.shape != tuple(spec.shape):
        raise InputError(f"levels shape {lv.shape} does not match the grid shape {spec.shape}")
    cost = resolve_cost_model(cost_model).level_cost_map(lv)
    return Costmap(cost, lv == IMPOSSIBLE, spec.resolution, spec.origin, frame_id)


def regret(cost: float, optimal_cost: float) -> float:
    """``cost / optimal_cost``; ``inf`` for an infeasible path, 1 when both are 0.

    Example:
        >>> regret(3.0, 2.0), regret(math.inf, 2.0), regret(0.0, 0.0)
        (1.5, inf, 1.0)
    """
    if not math.isfinite(cost):
        return math.inf
    if optimal_cost <= 0.0:
        return 1.0 if cost <= 0.0 else math.inf
    return cost / optimal_cost


@dataclass(frozen=True)
class PathScore:
    """How a path fares on the ground truth.

    Attributes:
        reached_goal: The last waypoint is within the goal tolerance.
        success: Started at the start, reached the goal, and never entered a ground-truth
            impossible cell or left the grid (``gt_cost`` finite).
        gt_cost: J of the path on the ground-truth costmap [m]; ``inf`` when it enters an
            impossible cell or leaves the grid.
        optimal_cost: J of the ground-truth optimum [m].
        regret: ``gt_cost / optimal_cost`` (``inf`` when infeasible).
        length: Path length [m].
        impossible_length: Length inside ground-truth impossible cells [m].
        share_impossible: Share of the length on ground-truth level 1.
        share_possible: Share of the length on ground-truth level 2.
        share_preferable: Share of the length on ground-truth level 3.
        share_gt_unknown: Share of the length on cells without ground truth (or off the grid).
        unknown_share: Share of the length on cells the prediction did not see (NaN when no
            prediction was given).
        goal_error: Distance from the last waypoint to the goal [m].
        started_at_start: The first waypoint is within the start tolerance of the start.
        start_error: Distance from the first waypoint to the start [m] (NaN without a path).
    """

    reached_goal: bool
    success: bool
    gt_cost: float
    optimal_cost: float
    regret: float
    length: float
    impossible_length: float
    share_impossible: float
    share_possible: float
    share_preferable: float
    share_gt_unknown: float
    unknown_share: float
    goal_error: float
    started_at_start: bool
    start_error: float

    @classmethod
    def no_path(cls, optimal_cost: float, goal_distance: float) -> PathScore:
        """The score of an episode in which the planner gave no path.

        Args:
            optimal_cost: J of the ground-truth optimum [m].
            goal_distance: Distance from the start to the goal [m] (the goal error).
        """
        nan = math.nan
        return cls(
            reached_goal=False,
            success=False,
            gt_cost=math.inf,
            optimal_cost=float(optimal_cost),
            regret=math.inf,
            length=0.0,
            impossible_length=0.0,
            share_impossible=nan,
            share_possible=nan,
            share_preferable=nan,
            share_gt_unknown=nan,
            unknown_share=nan,
            goal_error=float(goal_distance),
            started_at_start=False,
            start_error=nan,
        )

    def to_dict(self) -> dict[str, float | bool]:
        """The fields as a flat dict (for ``info`` and CSV rows)."""
        return asdict(self)


def score_path(
    ground_truth: Costmap,
    waypoints: ArrayLike,
    goal: ArrayLike,
    *,
    optimal_cost: float,
    start: ArrayLike = (0.0, 0.0),
    predicted: Costmap | None = None,
    goal_tolerance: float = 0.3,
    start_tolerance: float = START_TOLERANCE,
    cost_model: CostModel | None = None,
) -> PathScore:
    """Score ``waypoints`` on the ground-truth costmap.

    Args:
        ground_truth: The ground-truth costmap (see :func:`ground_truth_costmap`).
        waypoints: ``(N, 2)`` float path (x, y) [m], start first, N ≥ 1.
        goal: ``(2,)`` goal (x, y) [m].
        start: ``(2,)`` start (x, y) [m] of the episode, the robot (default the origin).
        optimal_cost: J of the ground-truth optimum [m] (grid planner, same integral).
        predicted: The costmap the planner saw, for the share of the path through cells it
            did not observe; None leaves ``unknown_share`` NaN.
        goal_tolerance: Largest distance [m] of the last waypoint from the goal that counts
            as reaching it.
        start_tolerance: Largest distance [m] of the first waypoint from ``start`` that counts
            as starting there; the piece between them is scored as part of the path.
        cost_model: Weights and level bins of the score (default ``CostModel()``), the same
            value the planner used.

    Returns:
        The :class:`PathScore`; a path that does not start at ``start`` is scored as given
        and fails (``success`` False).

    Raises:
        ValueError: Malformed waypoints, goal or start, bad tolerances, or ``cost_model`` not a
            ``CostModel``.
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    target = _point(goal, "goal")
    origin = _point(start, "start")
    for name, value in (("goal_tolerance", goal_tolerance), ("start_tolerance", start_tolerance)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{name} must be >= 0 m, got {value!r}")
    if pts.ndim != 2 or pts.shape[1:] != (2,) or len(pts) == 0:
        raise InputError(f"waypoints must have shape (N, 2) with N >= 1, got {pts.shape}")
    start_error = float(np.hypot(*(pts[0] - origin)))
    started = start_error <= start_tolerance
    if started and start_error > 0.0:
        pts = np.vstack((origin, pts))  # the robot drives from the start: score that piece too
    model = resolve_cost_model(cost_model)
    gt = path_metrics(ground_truth, pts, cost_model=model)
    seen = math.nan
    if predicted is not None:
        seen = path_metrics(predicted, pts, cost_model=model).unknown_share
    goal_error = float(np.hypot(*(pts[-1] - target)))
    reached = goal_error <= goal_tolerance
    return PathScore(
        reached_goal=bool(reached),
        success=bool(started and reached and math.isfinite(gt.cost)),
        gt_cost=gt.cost,
        optimal_cost=float(optimal_cost),
        regret=regret(gt.cost, optimal_cost),
        length=gt.length,
        impossible_length=gt.lethal_length,
        share_impossible=gt.level_shares["impossible"],
        share_possible=gt.level_shares["possible"],
        share_preferable=gt.level_shares["preferable"],
        share_gt_unknown=gt.unknown_share,
        unknown_share=float(seen),
        goal_error=goal_error,
        started_at_start=bool(started),
        start_error=start_error,
    )


def _point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    point = np.asarray(value, dtype=np.float64).reshape(-1)
    if point.shape != (2,) or not np.isfinite(point).all():
        raise InputError(f"{name} must be a finite (x, y) [m], got {value!r}")
    return point
