"""``plan()``: one entry point for every planner, and ``PLANNERS``, the only registry.

Every planner minimises the same path cost J = ∫ (length_weight + c(s)) ds [m] (``cost.py``),
and every reported cost is ``cost.path_cost`` of the returned waypoints, so costs compare
across planners. ``"grid"`` is the exact 8-connected optimum; the others are the OMPL planners
that work through the OMPL 2.x Python bindings with a Python objective (PRM and PRM* deadlock
with one and AORRTC ignores it, so they are left out).

OMPL is imported only when an OMPL planner runs, so the grid planner works without it.
"""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.cost_model import UNSET, Unset, resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning.grid_planner import plan_grid
from sevnav.planning.path import CURVED_SPACES, SPACES, NoPathFound, PlannedPath

__all__ = ["MAX_SEED", "MAX_TIME_LIMIT", "PLANNERS", "PlannerSpec", "plan"]

MAX_TIME_LIMIT = 60.0
"""Largest planner budget [s] that :func:`plan` and the commands accept."""

MAX_SEED = 2**64 - 1
"""Largest seed of OMPL's random generator (an unsigned 64-bit integer); the least is 0."""


@dataclass(frozen=True)
class PlannerSpec:
    """One entry of :data:`PLANNERS`.

    Attributes:
        description: What the planner is, in a few words.
        optimizing: Whether it converges towards the least J (else it stops at a feasible path).
        make_ompl: ``(SpaceInformation, max_step [m], time_limit [s]) -> ompl.base.Planner``;
            ``None`` for the grid planner.
    """

    description: str
    optimizing: bool
    make_ompl: Callable[[Any, float, float], Any] | None = None


def _ranged(class_name: str) -> Callable[[Any, float, float], Any]:
    """Factory of an RRT-family OMPL planner whose tree steps are limited to ``max_step``."""

    def make(si: Any, max_step: float, time_limit: float) -> Any:
        from ompl import geometric as og

        planner = getattr(og, class_name)(si)
        planner.setRange(max_step)
        return planner

    make.__name__ = f"_{class_name.lower()}"
    return make


def _bitstar(si: Any, max_step: float, time_limit: float) -> Any:
    from ompl import geometric as og

    return og.BITstar(si)


def _fmtstar(si: Any, max_step: float, time_limit: float) -> Any:
    from ompl import geometric as og

    planner = og.FMT(si)
    # FMT* is not anytime: size its one batch to the budget (about 300 samples per second
    # with the Python objective on a 2-core machine; its time grows faster than the sample
    # count), and add samples if it finds no path.
    planner.setNumSamples(max(100, round(300 * time_limit)))
    planner.setExtendedFMT(True)
    return planner


PLANNERS: dict[str, PlannerSpec] = {
    "grid": PlannerSpec("exact 8-connected optimum, no corner cutting (Dijkstra)", True),
    "rrtstar": PlannerSpec("OMPL RRT*", True, _ranged("RRTstar")),
    "informed_rrtstar": PlannerSpec("OMPL Informed RRT*", True, _ranged("InformedRRTstar")),
    "sorrtstar": PlannerSpec("OMPL SORRT* (sorted informed RRT*)", True, _ranged("SORRTstar")),
    "bitstar": PlannerSpec("OMPL BIT* (batch informed trees)", True, _bitstar),
    "fmtstar": PlannerSpec("OMPL FMT* (fast marching trees), extended", True, _fmtstar),
    "rrtconnect": PlannerSpec(
        "OMPL RRT-Connect: first feasible path only", False, _ranged("RRTConnect")
    ),
}
"""Planner name → :class:`PlannerSpec`. The only registry of planners."""


def _point(costmap: Costmap, xy: Any, name: str, unknown_cost: float | None) -> tuple[float, float]:
    """Validate a start or goal point and return it as floats."""
    arr = np.asarray(xy, dtype=np.float64).reshape(-1)
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise InputError(f"{name} must be a finite (x, y) [m], got {xy!r}")
    x0, x1, y0, y1 = costmap.extent
    if not costmap.contains(arr)[0]:
        raise InputError(
            f"{name} ({arr[0]:g}, {arr[1]:g}) m lies outside the map "
            f"x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g}) m"
        )
    if costmap.lethal_at(arr)[0]:
        raise InputError(f"{name} ({arr[0]:g}, {arr[1]:g}) m lies in a lethal cell (an obstacle)")
    if unknown_cost is None and np.isnan(costmap.cost_at(arr)[0]):
        raise InputError(
            f"{name} ({arr[0]:g}, {arr[1]:g}) m lies in unknown space, which unknown_cost=None "
            "forbids; give an unknown_cost to allow it"
        )
    return float(arr[0]), float(arr[1])


def _check_options(
    name: str,
    space: str,
    time_limit: float,
    turning_radius: float | None,
    goal_tolerance: float | None,
    smooth: bool,
) -> PlannerSpec:
    if name not in PLANNERS:
        raise InputError(f"unknown planner {name!r}; valid names: {', '.join(PLANNERS)}")
    if space not in SPACES:
        raise InputError(f"unknown space {space!r}; valid spaces: {', '.join(SPACES)}")
    spec = PLANNERS[name]
    if spec.make_ompl is None and space != "r2":
        raise InputError(f"the grid planner plans in space 'r2' only, got space={space!r}")
    if not (isinstance(time_limit, int | float) and 0 < time_limit <= MAX_TIME_LIMIT):
        raise InputError(
            f"time_limit must be a positive number of seconds, at most {MAX_TIME_LIMIT:g}, "
            f"got {time_limit!r}"
        )
    if space in CURVED_SPACES:
        if turning_radius is None:
            raise InputError(f"space {space!r} needs a turning_radius [m] > 0")
        if not (math.isfinite(turning_radius) and turning_radius > 0):
            raise InputError(f"turning_radius must be > 0 m, got {turning_radius!r}")
    elif turning_radius is not None:
        raise InputError(f"turning_radius applies to {CURVED_SPACES} only, not to {space!r}")
    if goal_tolerance is not None and not (math.isfinite(goal_tolerance) and goal_tolerance > 0):
        raise InputError(f"goal_tolerance must be > 0 [m] or None, got {goal_tolerance!r}")
    return spec


def _check_seed(seed: Any) -> int:
    """The seed as an int in [0, :data:`MAX_SEED`] (OMPL's bindings raise TypeError otherwise)."""
    try:
        value = operator.index(seed)
    except TypeError:
        raise InputError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}") from None
    if isinstance(seed, bool) or not 0 <= value <= MAX_SEED:
        raise InputError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return value


def _yaw(value: float | None, default: float, space: str, name: str) -> float:
    if value is None:
        return default
    if space == "r2":
        raise InputError(f"{name} applies to the SE2 spaces only, not to 'r2'")
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite [rad], got {value!r}")
    return float(value)


def plan(
    costmap: Costmap,
    start: tuple[float, float] = (0.0, 0.0),
    goal: tuple[float, float] | None = None,
    *,
    planner: str = "rrtstar",
    space: str = "r2",
    time_limit: float = 0.5,
    seed: int = 0,
    length_weight: float | Unset = UNSET,
    unknown_cost: float | None | Unset = UNSET,
    turning_radius: float | None = None,
    goal_tolerance: float | None = None,
    smooth: bool = False,
    start_yaw: float | None = None,
    goal_yaw: float | None = None,
    robot_radius: float | None = None,
    cost_model: CostModel | None = None,
) -> PlannedPath:
    """Plan a least-J path on a costmap.

    J = ∫ (length_weight + c(s)) ds [m]; c is the cell's severity cost, ``unknown_cost`` on
    unknown cells (``None`` forbids them); lethal cells and leaving the grid are forbidden.

    Args:
        costmap: The cost grid; start, goal and waypoints are in its frame.
        start: World (x, y) [m]; by default the robot at the origin (its own cell is usually
            unobserved, which the default ``unknown_cost`` allows).
        goal: World (x, y) [m]; ``None`` picks one by ``goal.default_goal``.
        planner: A key of :data:`PLANNERS`.
        space: ``"r2"``, ``"se2"``, ``"dubins"`` or ``"reeds_shepp"`` (OMPL planners only).
        time_limit: Budget of an OMPL solve [s], at most :data:`MAX_TIME_LIMIT` (the anytime
            planners use all of it; ``plan()`` returns within about 0.1 s more in r2 / se2 and
            0.2 s more in the curved spaces).
        seed: Seed of OMPL's random generator, an integer in [0, :data:`MAX_SEED`].
        length_weight: Cost per metre added everywhere, ≥ 0; default the cost model's (0.1).
        unknown_cost: Severity cost of unknown cells, or ``None`` to forbid them; default the
            cost model's (1.0).
        turning_radius: Minimum turning radius [m], required for dubins and reeds_shepp.
        goal_tolerance: Goal radius in the space's metric [m] (OMPL); default half a cell.
        smooth: Smooth the path, never raising J (``smoothing.smooth_path``: shortcuts and
            corner cutting; along the space's own curves for dubins and reeds_shepp).
        start_yaw: Start heading [rad] for SE2 spaces; default 0 (facing +x).
        goal_yaw: Goal heading [rad] for SE2 spaces; default the bearing from start to goal.
        robot_radius: If given [m], plan on ``sevnav.costmap.inflation.inflate(costmap,
            inscribed_radius=robot_radius)`` (the ring ends at ``max(0.55 m, robot_radius)``)
            and report J on that inflated costmap; a default goal is chosen on it too.
        cost_model: Length weight and unknown cost of J, and the level bins of the default
            goal (default ``CostModel()``); ``length_weight`` / ``unknown_cost``, when given,
            replace its fields.

    Returns:
        The :class:`PlannedPath`; its cost is ``cost.path_cost`` of its waypoints.

    Raises:
        ValueError: Unknown planner or space, bad time limit or seed, missing turning radius,
            or a start or goal outside the map, in a lethal cell, or in forbidden unknown space
            (an :class:`~sevnav.errors.InputError` for the time limit and the seed).
        NoPathFound: No exact path within the budget (OMPL status in ``.status``).
    """
    spec = _check_options(planner, space, time_limit, turning_radius, goal_tolerance, smooth)
    seed = _check_seed(seed)
    if not isinstance(costmap, Costmap):
        raise TypeError(f"costmap must be a sevnav Costmap, got {type(costmap).__name__}")
    model = resolve_cost_model(cost_model, length_weight=length_weight, unknown_cost=unknown_cost)
    unknown_cost = model.unknown_cost
    if robot_radius is not None:
        from sevnav.costmap.inflation import inflate

        costmap = inflate(costmap, inscribed_radius=robot_radius)
    weights: dict[str, Any] = {"length_weight": model.length_weight, "unknown_cost": unknown_cost}
    s = _point(costmap, start, "start", unknown_cost)
    if goal is None:
        from sevnav.planning.goal import default_goal

        goal = default_goal(costmap, s, cost_model=model)
    g = _point(costmap, goal, "goal", unknown_cost)
    s_yaw = _yaw(start_yaw, 0.0, space, "start_yaw")
    g_yaw = _yaw(goal_yaw, math.atan2(g[1] - s[1], g[0] - s[0]), space, "goal_yaw")
    headings = None
    if spec.make_ompl is None:
        t0 = time.perf_counter()
        waypoints = plan_grid(costmap, s, g, **weights)
        solve_time, status = time.perf_counter() - t0, "Exact solution"
    else:
        from sevnav.planning.ompl_planner import solve_ompl

        try:
            sol = solve_ompl(
                costmap,
                s,
                g,
                make_planner=spec.make_ompl,
                space=space,
                time_limit=time_limit,
                seed=seed,
                turning_radius=turning_radius,
                start_yaw=s_yaw,
                goal_yaw=g_yaw,
                goal_tolerance=goal_tolerance,
                **weights,
            )
        except RuntimeError as exc:
            raise NoPathFound(
                f"{planner}: no exact path from {s} to {g} within {time_limit} s ({exc})",
                status=str(exc),
                planner=planner,
            ) from None
        waypoints, headings, solve_time, status = (
            sol.waypoints,
            sol.headings,
            sol.solve_time,
            sol.status,
        )
    if smooth:
        from sevnav.planning.smoothing import smooth_path

        waypoints, headings = smooth_path(
            costmap, waypoints, headings, space=space, turning_radius=turning_radius, **weights
        )
    return PlannedPath.from_waypoints(
        costmap,
        waypoints,
        headings=headings,
        planner=planner,
        space=space,
        solve_time=solve_time,
        status=status,
        cost_model=model,
        **weights,
    )
