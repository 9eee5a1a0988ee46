"""The one planning composer: inflate → check start and goal → default goal → plan.

:func:`plan_attempt` is the only place that composes these steps; :func:`plan` (the library's
entry point, which raises when there is no path) and :func:`sevnav.pipeline.plan_from_frame`
(which reports a failure and keeps every intermediate result) both call it:

1. **inflation**: with ``robot_radius > 0`` the lethal cells are inflated
   (:func:`sevnav.costmap.inflate`: lethal within the radius, a graded ring out to
   ``max(0.55 m, robot_radius)``) into the **planning costmap**; otherwise the costmap itself;
2. **start and goal**: each must be a finite point on the map, in known space when the cost
   model forbids unknown cells; a given goal must not be lethal on either costmap (bad input);
   a start that is lethal on the planning costmap is a *failure* (``"Start in obstacle"``);
3. **goal**: the given one, or :func:`~sevnav.planning.goal.default_goal` chosen on the
   planning costmap, so it never lies inside the inflated obstacles;
4. **planning**: :func:`~sevnav.planning.planners.solve` with the :class:`PlannerOptions`;
   J is reported on the planning costmap.

Convention:
    World (x, y) [m] in the costmap's frame (base frame: x forward, y left); timings [s].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning.goal import default_goal
from sevnav.planning.options import DEFAULT_OPTIONS, PlannerOptions
from sevnav.planning.path import NoPathFound, PlannedPath
from sevnav.planning.planners import check_yaw, solve

__all__ = ["START_BLOCKED", "PlanAttempt", "check_robot_radius", "plan", "plan_attempt"]

START_BLOCKED = "Start in obstacle"
"""``PlanAttempt.status`` when the start lies in a (possibly inflated) obstacle."""


@dataclass(frozen=True, eq=False)
class PlanAttempt:
    """What :func:`plan_attempt` made, whether or not it found a path.

    Attributes:
        costmap: The planning costmap: the input inflated by the robot radius (the input
            itself when the radius is 0).
        goal: The goal (x, y) [m], or None when no goal could be chosen.
        path: The plan, or None (see ``failure``).
        failure: Why there is no path (one sentence), or None when ``path`` is set.
        status: ``path.status`` when solved; else ``"No goal"``, the planner's status (such
            as ``"Timeout"``) or :data:`START_BLOCKED`.
        timings: ``inflation_s``, ``goal_s`` (0 for a given goal) and ``planning_s`` [s].
        error: The :class:`NoPathFound` behind ``failure`` (None when solved or when the
            start is blocked).
    """

    costmap: Costmap
    goal: tuple[float, float] | None
    path: PlannedPath | None
    failure: str | None
    status: str
    timings: dict[str, float]
    error: NoPathFound | None = None


def check_robot_radius(robot_radius: Any) -> float:
    """The robot radius [m] as a float ≥ 0.

    Raises:
        ValueError: Not a finite number ≥ 0 (an :class:`~sevnav.errors.InputError`).
    """
    ok = isinstance(robot_radius, int | float) and not isinstance(robot_radius, bool)
    if not (ok and math.isfinite(robot_radius)):
        raise InputError(f"robot_radius must be a finite radius >= 0 m, got {robot_radius!r}")
    if robot_radius < 0:
        raise InputError(f"robot_radius must be >= 0 m, got {robot_radius!r}")
    return float(robot_radius)


def _on_map(costmap: Costmap, xy: Any, name: str, model: CostModel) -> tuple[float, float]:
    """A start or goal as floats: finite, on the map, in known space if unknown is forbidden."""
    arr = np.asarray(xy, dtype=np.float64).reshape(-1)
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise InputError(f"{name} must be a finite (x, y) [m], got {xy!r}")
    x, y = float(arr[0]), float(arr[1])
    if not costmap.contains(arr)[0]:
        x0, x1, y0, y1 = costmap.extent
        raise InputError(
            f"{name} ({x:g}, {y:g}) m lies outside the map x in [{x0:g}, {x1:g}), "
            f"y in [{y0:g}, {y1:g}) m"
        )
    if model.unknown_cost is None and np.isnan(costmap.cost_at(arr)[0]):
        raise InputError(
            f"{name} ({x:g}, {y:g}) m lies in unknown space, which unknown_cost=None "
            "forbids; give an unknown_cost to allow it"
        )
    return x, y


def _obstacle(
    costmap: Costmap, planning: Costmap, xy: tuple[float, float], radius: float
) -> str | None:
    """Where ``xy`` is blocked ("in a lethal cell (an obstacle)", ...); None when it is free."""
    if costmap.lethal_at([xy])[0]:
        return "in a lethal cell (an obstacle)"
    if planning.lethal_at([xy])[0]:
        return f"within the robot radius ({radius:g} m) of an obstacle"
    return None


def plan_attempt(
    costmap: Costmap,
    start: tuple[float, float] = (0.0, 0.0),
    goal: tuple[float, float] | None = None,
    *,
    options: PlannerOptions = DEFAULT_OPTIONS,
    cost_model: CostModel | None = None,
    robot_radius: float = 0.0,
    start_yaw: float | None = None,
    goal_yaw: float | None = None,
) -> PlanAttempt:
    """Compose inflation, start/goal checks, the default goal and the planner (module docstring).

    Args:
        costmap: The cost grid; start, goal and waypoints are in its frame.
        start: World (x, y) [m]; by default the robot at the origin (its own cell is usually
            unobserved, which the default ``unknown_cost`` allows).
        goal: World (x, y) [m]; None picks one by ``goal.default_goal`` on the planning
            costmap.
        options: Planner, budget, seed, space, smoothing (:class:`PlannerOptions`).
        cost_model: Weights of J and the level bins of the default goal (default
            ``CostModel()``).
        robot_radius: Robot radius [m], ≥ 0; > 0 plans on the costmap inflated by it.
        start_yaw: Start heading [rad] for SE2 spaces; default 0 (facing +x).
        goal_yaw: Goal heading [rad] for SE2 spaces; default the bearing from start to goal.

    Returns:
        The :class:`PlanAttempt`; ``path`` None with a ``failure`` when the job had no result
        (the start in an obstacle, no reachable goal, no path within the budget).

    Raises:
        ValueError: Bad options, radius or headings, a start outside the map (or in unknown
            space that the cost model forbids), or a given goal outside the map, in an
            obstacle, within the robot radius of one or in forbidden unknown space.
        TypeError: ``costmap`` is not a :class:`~sevnav.costmap.Costmap`.
    """
    if not isinstance(costmap, Costmap):
        raise TypeError(f"costmap must be a sevnav Costmap, got {type(costmap).__name__}")
    if not isinstance(options, PlannerOptions):
        raise InputError(f"options must be PlannerOptions, got {type(options).__name__}")
    model = resolve_cost_model(cost_model)
    radius = check_robot_radius(robot_radius)
    space = options.space
    s_yaw = check_yaw(start_yaw, 0.0, space, "start_yaw")
    g_yaw = None if goal_yaw is None else check_yaw(goal_yaw, 0.0, space, "goal_yaw")
    timings: dict[str, float] = {"inflation_s": 0.0, "goal_s": 0.0, "planning_s": 0.0}
    t = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t
        now = time.perf_counter()
        timings[name] += now - t
        t = now

    planning = costmap
    if radius > 0:
        from sevnav.costmap.inflation import inflate

        planning = inflate(costmap, inscribed_radius=radius)
    lap("inflation_s")
    s = _on_map(planning, start, "start", model)
    target = None
    if goal is not None:
        target = _on_map(planning, goal, "goal", model)
        where = _obstacle(costmap, planning, target, radius)
        if where is not None:
            raise InputError(f"goal ({target[0]:g}, {target[1]:g}) m lies {where}")

    def failed(
        goal_xy: tuple[float, float] | None,
        failure: str,
        status: str,
        error: NoPathFound | None = None,
    ) -> PlanAttempt:
        lap("planning_s")
        return PlanAttempt(planning, goal_xy, None, failure, status, timings, error)

    where = _obstacle(costmap, planning, s, radius)
    if where is not None:
        where = "in an obstacle" if where.startswith("in a lethal") else where
        return failed(target, f"the start ({s[0]:g}, {s[1]:g}) m lies {where}", START_BLOCKED)
    if target is None:
        try:
            target = default_goal(planning, s, cost_model=model)
        except NoPathFound as exc:
            lap("goal_s")
            return failed(None, str(exc), exc.status, error=exc)
        lap("goal_s")
    if g_yaw is None:  # the bearing from start to goal
        g_yaw = math.atan2(target[1] - s[1], target[0] - s[0])
    try:
        path = solve(
            planning,
            s,
            target,
            options=options,
            cost_model=model,
            start_yaw=s_yaw,
            goal_yaw=g_yaw,
        )
    except NoPathFound as exc:
        return failed(target, str(exc), exc.status, error=exc)
    lap("planning_s")
    return PlanAttempt(planning, target, path, None, path.status, timings)


def plan(
    costmap: Costmap,
    start: tuple[float, float] = (0.0, 0.0),
    goal: tuple[float, float] | None = None,
    *,
    options: PlannerOptions = DEFAULT_OPTIONS,
    cost_model: CostModel | None = None,
    robot_radius: float = 0.0,
    start_yaw: float | None = None,
    goal_yaw: float | None = None,
) -> PlannedPath:
    """Plan a least-J path on a costmap.

    J = ∫ (length_weight + c(s)) ds [m]; c is the cell's severity cost, the cost model's
    ``unknown_cost`` on unknown cells (``None`` forbids them); lethal cells and leaving the
    grid are forbidden. The steps are those of :func:`plan_attempt`.

    Args:
        costmap: The cost grid; start, goal and waypoints are in its frame.
        start: World (x, y) [m]; by default the robot at the origin.
        goal: World (x, y) [m]; None picks one by ``goal.default_goal`` (on the inflated
            costmap with a robot radius).
        options: Planner, budget, seed, space, smoothing; default ``PlannerOptions()``
            (BIT*, 0.25 s, seed 0, r2, no smoothing), the planner every command uses.
        cost_model: Length weight and unknown cost of J, and the level bins of the default
            goal (default ``CostModel()``: 0.1 and 1.0).
        robot_radius: Robot radius [m], ≥ 0; > 0 plans on
            ``sevnav.costmap.inflation.inflate(costmap, inscribed_radius=robot_radius)`` and
            reports J on that inflated costmap.
        start_yaw: Start heading [rad] for SE2 spaces; default 0 (facing +x).
        goal_yaw: Goal heading [rad] for SE2 spaces; default the bearing from start to goal.

    Returns:
        The :class:`PlannedPath`; its cost is ``cost.path_cost`` of its waypoints.

    Raises:
        ValueError: Bad options (at :class:`PlannerOptions`' construction), radius or
            headings, or a start or goal outside the map, in a lethal cell (or within the
            robot radius of one), or in forbidden unknown space.
        NoPathFound: No goal can be chosen, or no exact path within the budget (OMPL status
            in ``.status``).
    """
    attempt = plan_attempt(
        costmap,
        start,
        goal,
        options=options,
        cost_model=cost_model,
        robot_radius=robot_radius,
        start_yaw=start_yaw,
        goal_yaw=goal_yaw,
    )
    if attempt.path is not None:
        return attempt.path
    if attempt.error is not None:
        raise attempt.error
    x, y = (float(v) for v in np.asarray(start, dtype=np.float64).reshape(2))
    where = _obstacle(costmap, attempt.costmap, (x, y), check_robot_radius(robot_radius))
    raise InputError(f"start ({x:g}, {y:g}) m lies {where}")
