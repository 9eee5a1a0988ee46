"""``PLANNERS``, the only registry, :class:`PlannerOptions` and the solve between two points.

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
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sevnav.costmap import Costmap, CostModel
from sevnav.errors import InputError
from sevnav.planning.grid_planner import plan_grid
from sevnav.planning.path import CURVED_SPACES, SPACES, NoPathFound, PlannedPath

__all__ = [
    "DEFAULT_PLANNER",
    "DEFAULT_TIME_LIMIT",
    "MAX_SEED",
    "MAX_TIME_LIMIT",
    "PLANNERS",
    "DEFAULT_OPTIONS",
    "PlannerOptions",
    "PlannerSpec",
    "check_yaw",
    "solve",
]

MAX_TIME_LIMIT = 60.0
"""Largest planner budget [s] that :func:`plan` and the commands accept."""

MAX_SEED = 2**64 - 1
"""Largest seed of OMPL's random generator (an unsigned 64-bit integer); the least is 0."""

DEFAULT_PLANNER = "bitstar"
"""The planner of every command and of :func:`~sevnav.planning.plan` (best median J at
0.1-0.5 s in ``benchmarks/bench_planning.py``)."""

DEFAULT_TIME_LIMIT = 0.25
"""The planner budget [s] of every command and of :func:`~sevnav.planning.plan`."""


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


@dataclass(frozen=True)
class PlannerOptions:
    """How to plan: planner, budget, seed, state space and smoothing, validated on construction.

    One value that :func:`~sevnav.planning.plan`, :func:`sevnav.pipeline.plan_from_frame` and
    the commands pass on as a unit; ``dataclasses.replace`` derives variants.

    Attributes:
        planner: A key of :data:`PLANNERS` (default :data:`DEFAULT_PLANNER`).
        time_limit: Budget of an OMPL solve [s], in (0, :data:`MAX_TIME_LIMIT`] (the anytime
            planners use all of it; ``plan()`` returns within about 0.1 s more in r2 / se2 and
            0.2 s more in the curved spaces).
        seed: Seed of OMPL's random generator, an integer in [0, :data:`MAX_SEED`].
        space: ``"r2"``, ``"se2"``, ``"dubins"`` or ``"reeds_shepp"`` (OMPL planners only for
            the SE2 spaces).
        turning_radius: Minimum turning radius [m], required for (and only for) dubins and
            reeds_shepp.
        smooth: Smooth the path, never raising J (``smoothing.smooth_path``: shortcuts and
            corner cutting; along the space's own curves for dubins and reeds_shepp).
        goal_tolerance: Goal radius in the space's metric [m] (OMPL); None = half a cell.

    Raises:
        ValueError: An unknown planner or space, the grid planner outside ``r2``, a bad
            budget, seed, turning radius or goal tolerance (an
            :class:`~sevnav.errors.InputError`).

    Example:
        >>> PlannerOptions("grid").time_limit
        0.25
    """

    planner: str = DEFAULT_PLANNER
    time_limit: float = DEFAULT_TIME_LIMIT
    seed: int = 0
    space: str = "r2"
    turning_radius: float | None = None
    smooth: bool = False
    goal_tolerance: float | None = None

    def __post_init__(self) -> None:
        name, space = self.planner, self.space
        if not isinstance(name, str) or name not in PLANNERS:
            raise InputError(f"unknown planner {name!r}; valid names: {', '.join(PLANNERS)}")
        if not isinstance(space, str) or space not in SPACES:
            raise InputError(f"unknown space {space!r}; valid spaces: {', '.join(SPACES)}")
        if PLANNERS[name].make_ompl is None and space != "r2":
            raise InputError(f"the grid planner plans in space 'r2' only, got space={space!r}")
        limit = self.time_limit
        if isinstance(limit, bool) or not (
            isinstance(limit, int | float) and 0 < limit <= MAX_TIME_LIMIT
        ):
            raise InputError(
                f"time_limit must be a positive number of seconds, at most {MAX_TIME_LIMIT:g}, "
                f"got {limit!r}"
            )
        object.__setattr__(self, "seed", _check_seed(self.seed))
        radius = self.turning_radius
        if space in CURVED_SPACES:
            if radius is None:
                raise InputError(f"space {space!r} needs a turning_radius [m] > 0")
            if not (_is_number(radius) and math.isfinite(radius) and radius > 0):
                raise InputError(f"turning_radius must be > 0 m, got {radius!r}")
        elif radius is not None:
            raise InputError(f"turning_radius applies to {CURVED_SPACES} only, not to {space!r}")
        tol = self.goal_tolerance
        if tol is not None and not (_is_number(tol) and math.isfinite(tol) and tol > 0):
            raise InputError(f"goal_tolerance must be > 0 [m] or None, got {tol!r}")
        if not isinstance(self.smooth, bool):
            raise InputError(f"smooth must be True or False, got {self.smooth!r}")

    @property
    def spec(self) -> PlannerSpec:
        """The planner's :class:`PlannerSpec`."""
        return PLANNERS[self.planner]

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of the fields (as the plan JSON records them)."""
        return {
            "planner": self.planner,
            "time_limit_s": self.time_limit,
            "seed": self.seed,
            "space": self.space,
            "turning_radius_m": self.turning_radius,
            "smooth": self.smooth,
            "goal_tolerance_m": self.goal_tolerance,
        }


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_seed(seed: Any) -> int:
    """The seed as an int in [0, :data:`MAX_SEED`] (OMPL's bindings raise TypeError otherwise)."""
    try:
        value = operator.index(seed)
    except TypeError:
        raise InputError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}") from None
    if isinstance(seed, bool) or not 0 <= value <= MAX_SEED:
        raise InputError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return value


DEFAULT_OPTIONS = PlannerOptions()
"""``PlannerOptions()``: BIT*, 0.25 s, seed 0, r2, no smoothing."""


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
