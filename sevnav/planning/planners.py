"""``PLANNERS``, the only registry, and the solve between two points.

Every planner minimises the same path cost J = ∫ (length_weight + c(s)) ds [m] (``cost.py``),
and every reported cost is ``cost.path_cost`` of the returned waypoints, so costs compare
across planners. ``"grid"`` is the exact 8-connected optimum; the others are the OMPL planners
that work through the OMPL 2.x Python bindings with a Python objective (PRM and PRM* deadlock
with one and AORRTC ignores it, so they are left out).

:func:`solve` runs one planner between two validated points (and smooths when asked);
:func:`sevnav.planning.compose.plan` is the public entry point that composes inflation,
start/goal checks and the default goal around it. OMPL is imported only when an OMPL planner
runs, so the grid planner works without it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sevnav.costmap import Costmap, CostModel
from sevnav.errors import InputError
from sevnav.planning.grid_planner import plan_grid
from sevnav.planning.path import NoPathFound, PlannedPath

if TYPE_CHECKING:
    from sevnav.planning.options import PlannerOptions

__all__ = ["MAX_SEED", "MAX_TIME_LIMIT", "PLANNERS", "PlannerSpec", "check_yaw", "solve"]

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


def check_yaw(value: float | None, default: float, space: str, name: str) -> float:
    """A start or goal heading [rad]: ``default`` when None; only the SE2 spaces take one."""
    if value is None:
        return default
    if space == "r2":
        raise InputError(f"{name} applies to the SE2 spaces only, not to 'r2'")
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite [rad], got {value!r}")
    return float(value)


def solve(
    costmap: Costmap,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    options: PlannerOptions,
    cost_model: CostModel,
    start_yaw: float,
    goal_yaw: float,
) -> PlannedPath:
    """Run the planner of ``options`` between two validated points, then smooth if asked.

    The caller (:func:`sevnav.planning.compose.plan_attempt`) has checked that both points
    lie on allowed cells of ``costmap`` and resolved the headings.

    Args:
        costmap: The costmap to plan on (already inflated, if at all).
        start: World (x, y) [m].
        goal: World (x, y) [m].
        options: Planner, budget, seed, space, smoothing.
        cost_model: The weights of J.
        start_yaw: Start heading [rad] (SE2 spaces; ignored in r2).
        goal_yaw: Goal heading [rad] (SE2 spaces; ignored in r2).

    Returns:
        The :class:`PlannedPath`; its cost is ``cost.path_cost`` of its waypoints on
        ``costmap``.

    Raises:
        NoPathFound: No exact path within the budget (OMPL status in ``.status``).
    """
    spec, space, name = options.spec, options.space, options.planner
    headings = None
    if spec.make_ompl is None:
        t0 = time.perf_counter()
        waypoints = plan_grid(costmap, start, goal, cost_model=cost_model)
        solve_time, status = time.perf_counter() - t0, "Exact solution"
    else:
        from sevnav.planning.ompl_planner import solve_ompl

        try:
            sol = solve_ompl(
                costmap,
                start,
                goal,
                make_planner=spec.make_ompl,
                space=space,
                time_limit=options.time_limit,
                seed=options.seed,
                cost_model=cost_model,
                turning_radius=options.turning_radius,
                start_yaw=start_yaw,
                goal_yaw=goal_yaw,
                goal_tolerance=options.goal_tolerance,
            )
        except RuntimeError as exc:
            raise NoPathFound(
                f"{name}: no exact path from {start} to {goal} within {options.time_limit} s "
                f"({exc})",
                status=str(exc),
                planner=name,
            ) from None
        waypoints, headings, solve_time, status = (
            sol.waypoints,
            sol.headings,
            sol.solve_time,
            sol.status,
        )
    if options.smooth:
        from sevnav.planning.smoothing import smooth_path

        waypoints, headings = smooth_path(
            costmap,
            waypoints,
            headings,
            space=space,
            turning_radius=options.turning_radius,
            cost_model=cost_model,
        )
    return PlannedPath.from_waypoints(
        costmap,
        waypoints,
        headings=headings,
        planner=name,
        space=space,
        solve_time=solve_time,
        status=status,
        cost_model=cost_model,
    )
