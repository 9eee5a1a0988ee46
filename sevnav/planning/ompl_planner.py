"""Sampling-based planning with OMPL 2.x on a costmap, minimising J = ∫ (length_weight + c) ds.

Objects of the OMPL bindings (nanobind) are created and freed inside :func:`solve_ompl`, so
nothing leaks at interpreter exit. What the bindings allow and how this module uses it:

* **Objective**: a Python subclass of ``ob.OptimizationObjective`` (a subclass of
  ``StateCostIntegralObjective`` would be silently ignored by C++). ``motionCost`` integrates
  the cell cost *exactly* along straight motions by walking the cells the segment crosses
  (Amanatides–Woo), over precomputed Python lists; along Dubins / Reeds-Shepp curves it takes
  the midpoint rule with about one sample per cell. ``motionCostHeuristic`` is
  ``min cell cost × distance``, which is admissible.
* **Validity**: forbidden cells (lethal, unknown when forbidden, outside the grid) are invalid.
  For straight motions (``r2``, ``se2``) a Python ``ob.MotionValidator`` checks every cell the
  segment crosses, so a path never cuts the corner of a lethal cell. For curves the stock
  Dubins / Reeds-Shepp validators check states every quarter cell along the curve, and a state
  is valid only a quarter cell away from forbidden cells, so the curve between checks stays
  clear as well; a curve too long to stay on the map is invalid before any check.
* Validity checkers return Python ``bool`` (``numpy.bool_`` makes ``solve`` fail);
  ``solve()`` holds the GIL; PRM / PRM* deadlock with a Python objective and are not offered.
* **Time bound**: OMPL checks its termination condition between iterations only, and cannot
  interrupt a Python callback. So the motion callbacks check the clock themselves: after the
  budget every motion is invalid, and costs the pessimistic bound
  ``max cell cost × length`` instead of its integral (finite: FMT* crashes on an infinite cost
  of a valid motion), which ends a planner's last iteration (FMT*'s batch in particular) at
  once; a curve's cost integral stops at its first forbidden sample (a turning radius far
  larger than the map sends curves off the grid). Measured with
  ``benchmarks/bench_time_bound.py``: ``plan()`` ends within the budget + 0.1 s in r2 / se2 and
  + 0.2 s in Dubins / Reeds–Shepp.
* **Messages**: OMPL's own messages go into this module's logger (``ompl_messages``): errors
  as warnings, and everything at DEBUG when the logger shows DEBUG (the command line's ``-v``);
  never on stdout.

Convention:
    World (x, y) [m] in the costmap's frame, yaw [rad] counter-clockwise from +x. Grid units
    inside the callbacks: ``g = (xy − origin) / resolution``, cell ``(int(gx), int(gy))``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from sevnav.costmap import Costmap, CostModel
from sevnav.planning.cell_walk import SUBCELLS, CellGrid
from sevnav.planning.ompl_messages import ompl_messages, quiet_level
from sevnav.planning.path import CURVED_SPACES

__all__ = ["OmplSolution", "solve_ompl"]

_INF = math.inf
_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OmplSolution:
    """Raw result of one OMPL solve.

    Attributes:
        waypoints: ``(N, 2)`` float64 world (x, y) [m]; curves sampled every quarter cell.
        headings: ``(N,)`` float64 yaw [rad] for SE2 spaces, else ``None``.
        status: OMPL's status string.
        solve_time: Wall time of ``planner.solve`` [s].
    """

    waypoints: NDArray[np.float64]
    headings: NDArray[np.float64] | None
    status: str
    solve_time: float


def _make_space(costmap: Costmap, space: str, turning_radius: float | None) -> Any:
    x0, x1, y0, y1 = costmap.extent
    shrink = 1e-6 * costmap.resolution  # keep int(g) < n on the upper edges
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1 - shrink)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1 - shrink)
    if space == "r2":
        sp = ob.RealVectorStateSpace(2)
    elif space == "se2":
        sp = ob.SE2StateSpace()
    elif space == "dubins":
        sp = ob.DubinsStateSpace(turning_radius, False)
    else:
        sp = ob.ReedsSheppStateSpace(turning_radius)
    sp.setBounds(bounds)
    return sp


def _make_state(sp: Any, space: str, xy: tuple[float, float], yaw: float) -> Any:
    state = sp.allocState()
    if space == "r2":
        state[0], state[1] = float(xy[0]), float(xy[1])
    else:
        state.setXY(float(xy[0]), float(xy[1]))
        state.setYaw(float(yaw))
    return state


class _Deadline:
    """The wall-clock end of a solve [s, ``time.perf_counter``]; ``inf`` until started."""

    def __init__(self) -> None:
        self.at = _INF

    def start(self, budget: float) -> None:
        self.at = time.perf_counter() + budget


class _StraightObjective(ob.OptimizationObjective):
    """J of straight motions, exact; ``getxy`` reads (x, y) [m] from a state."""

    def __init__(
        self,
        si: Any,
        grid: CellGrid,
        getxy: Callable[[Any], tuple[float, float]],
        deadline: _Deadline,
    ):
        super().__init__(si)
        self._grid, self._xy, self._seg, self._deadline = grid, getxy, grid.segment_cost, deadline

    def stateCost(self, s: Any) -> Any:  # noqa: N802 - OMPL's names
        return ob.Cost(self._grid.cost_at(*self._xy(s)))

    def motionCost(self, s1: Any, s2: Any) -> Any:  # noqa: N802
        (x0, y0), (x1, y1) = self._xy(s1), self._xy(s2)
        if time.perf_counter() > self._deadline.at:  # past the budget: the cheap upper bound
            return ob.Cost(self._grid.max_cost * math.hypot(x1 - x0, y1 - y0))
        return ob.Cost(self._seg(x0, y0, x1, y1))

    def motionCostHeuristic(self, s1: Any, s2: Any) -> Any:  # noqa: N802
        (x0, y0), (x1, y1) = self._xy(s1), self._xy(s2)
        return ob.Cost(self._grid.min_cost * math.hypot(x1 - x0, y1 - y0))


class _CurveObjective(ob.OptimizationObjective):
    """J along Dubins / Reeds-Shepp curves: midpoint rule, about one sample per cell.

    The integral stops at the first forbidden sample, and a curve longer than
    :func:`_max_curve_length` leaves the map (J ``inf`` for both); after
    the deadline (checked every 64 samples) a motion costs the upper bound
    ``max cell cost × length``.
    """

    def __init__(self, si: Any, grid: CellGrid, sp: Any, max_length: float, deadline: _Deadline):
        super().__init__(si)
        self._grid, self._sp, self._tmp, self._deadline = grid, sp, sp.allocState(), deadline
        self._max_length = max_length

    def stateCost(self, s: Any) -> Any:  # noqa: N802
        return ob.Cost(self._grid.cost_at(s.getX(), s.getY()))

    def motionCost(self, s1: Any, s2: Any) -> Any:  # noqa: N802
        clock, end = time.perf_counter, self._deadline.at
        length = self._sp.distance(s1, s2)
        if not length <= self._max_length:  # leaves the map (or NaN)
            return ob.Cost(_INF)
        if clock() > end:
            return ob.Cost(self._grid.max_cost * length)
        n = max(1, math.ceil(length / self._grid.res))
        cost_at, interpolate, tmp, acc = self._grid.cost_at, self._sp.interpolate, self._tmp, 0.0
        for k in range(n):
            interpolate(s1, s2, (k + 0.5) / n, tmp)
            c = cost_at(tmp.getX(), tmp.getY())
            if c == _INF:
                return ob.Cost(_INF)
            if k & 63 == 63 and clock() > end:
                return ob.Cost(self._grid.max_cost * length)
            acc += c
        return ob.Cost(acc * length / n)

    def motionCostHeuristic(self, s1: Any, s2: Any) -> Any:  # noqa: N802
        chord = math.hypot(s2.getX() - s1.getX(), s2.getY() - s1.getY())
        return ob.Cost(self._grid.min_cost * chord)


class _CurveMotionValidator(ob.MotionValidator):
    """OMPL's Dubins / Reeds-Shepp validator, guarded by the curve's length and the deadline.

    A curve that stays on the map is shorter than :func:`_max_curve_length`, so a longer one is
    invalid without checking its states. (OMPL counts those checks in 32 bits: a curve of 1e8 m,
    which a huge turning radius makes, wraps the count and would pass unchecked.) After the
    deadline every motion is invalid.
    """

    def __init__(self, si: Any, sp: Any, space: str, max_length: float, deadline: _Deadline):
        super().__init__(si)
        stock = ob.DubinsMotionValidator if space == "dubins" else ob.ReedsSheppMotionValidator
        self._stock, self._distance = stock(si), sp.distance
        self._max_length, self._deadline = max_length, deadline

    def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802
        if time.perf_counter() > self._deadline.at:
            return False
        if not self._distance(s1, s2) <= self._max_length:
            return False
        return bool(self._stock.checkMotion(s1, s2))


def _max_curve_length(costmap: Costmap) -> float:
    """Upper bound [m] on the length of a Dubins / Reeds-Shepp curve that stays on the map.

    A curve is at most four arcs and one straight (Reeds-Shepp); a straight inside the map is at
    most its diagonal ``D`` long, an arc at most ``π·D`` (a circle inside the map has ``2r ≤ D``;
    a shorter arc of a larger circle is at most ``π/2`` times its chord). So ``(4π + 1)·D``,
    rounded up to ``16·D``.
    """
    ny, nx = costmap.shape
    return 16.0 * math.hypot(nx, ny) * costmap.resolution


class _StraightMotionValidator(ob.MotionValidator):
    """Checks every cell a straight motion crosses (exact: it never cuts a corner).

    After the deadline every motion is invalid, so a planner's last iteration ends at once.
    """

    def __init__(
        self,
        si: Any,
        grid: CellGrid,
        getxy: Callable[[Any], tuple[float, float]],
        deadline: _Deadline,
    ):
        super().__init__(si)
        self._xy, self._seg, self._deadline = getxy, grid.segment_cost, deadline

    def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802
        if time.perf_counter() > self._deadline.at:
            return False
        return bool(self._seg(*self._xy(s1), *self._xy(s2)) < _INF)


def _xy_r2(s: Any) -> tuple[float, float]:
    return s[0], s[1]


def _xy_se2(s: Any) -> tuple[float, float]:
    return s.getX(), s.getY()


def _space_information(
    costmap: Costmap, grid: CellGrid, sp: Any, space: str, deadline: _Deadline
) -> tuple[Any, Any, Any]:
    """``(si, objective, motion validator)``; keep all three alive while planning."""
    si = ob.SpaceInformation(sp)
    if space in CURVED_SPACES:
        si.setStateValidityChecker(grid.clear_of_forbidden)
        si.setStateValidityCheckingResolution(grid.res / SUBCELLS / sp.getMaximumExtent())
        max_length = _max_curve_length(costmap)
        validator = _CurveMotionValidator(si, sp, space, max_length, deadline)
        objective = _CurveObjective(si, grid, sp, max_length, deadline)
    else:
        getxy = _xy_r2 if space == "r2" else _xy_se2
        cost_at = grid.cost_at
        si.setStateValidityChecker(lambda s: bool(cost_at(*getxy(s)) < _INF))
        validator = _StraightMotionValidator(si, grid, getxy, deadline)
        objective = _StraightObjective(si, grid, getxy, deadline)
    si.setMotionValidator(validator)
    si.setup()
    return si, objective, validator


def _solution_states(pdef: Any, space: str, res: float) -> tuple[NDArray, NDArray | None]:
    path = og.PathGeometric(pdef.getSolutionPath())
    if space in CURVED_SPACES:  # sample the curves every quarter cell
        path.interpolate(max(2, math.ceil(path.length() / (res / SUBCELLS)) + 1))
    states = path.getStates()
    if space == "r2":
        return np.array([(s[0], s[1]) for s in states], dtype=np.float64), None
    xyyaw = np.array([(s.getX(), s.getY(), s.getYaw()) for s in states], dtype=np.float64)
    return xyyaw[:, :2], xyyaw[:, 2]


def _seed(seed: int) -> None:
    """Seed OMPL; quietly unless verbose (it logs an error when a process seeds it again)."""
    if not quiet_level(_log):
        ou.RNG.setSeed(int(seed))
        return
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed))
    ou.setLogLevel(level)


def solve_ompl(
    costmap: Costmap,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    make_planner: Callable[[Any, float, float], Any],
    space: str = "r2",
    time_limit: float = 0.5,
    seed: int = 0,
    cost_model: CostModel,
    turning_radius: float | None = None,
    start_yaw: float = 0.0,
    goal_yaw: float = 0.0,
    goal_tolerance: float | None = None,
) -> OmplSolution:
    """Run one OMPL planner on the costmap (inputs already validated by ``planning.plan``).

    Args:
        costmap: The cost grid.
        start: World (x, y) [m] on an allowed cell.
        goal: World (x, y) [m] on an allowed cell.
        make_planner: ``(SpaceInformation, max_step [m], time_limit [s]) -> ob.Planner``,
            from ``PLANNERS``.
        space: One of ``path.SPACES``.
        time_limit: Budget of ``solve`` [s].
        seed: Seed of OMPL's random generator, set before the planner is made (OMPL replaces
            0 by 1 and honours a new seed fully only in a fresh process).
        cost_model: The weights of J (``length_weight``, ``unknown_cost``).
        turning_radius: Minimum turning radius [m] of the curved spaces.
        start_yaw: Heading at the start [rad] (SE2 spaces).
        goal_yaw: Heading at the goal [rad] (SE2 spaces).
        goal_tolerance: Goal radius in the space's metric [m]; default half a cell.

    Returns:
        The :class:`OmplSolution`. When the planner stops within the goal radius and the
        straight segment to the exact goal is allowed (``r2`` and ``se2``), the goal is
        appended.

    Raises:
        RuntimeError: OMPL found no exact solution; the message is its status string
            (``planning.plan`` turns this into ``NoPathFound``).
    """
    grid = CellGrid(costmap, cost_model)
    with ompl_messages(_log):
        _seed(seed)
        sp = _make_space(costmap, space, turning_radius)
        deadline = _Deadline()
        si, objective, validator = _space_information(costmap, grid, sp, space, deadline)
        pdef = ob.ProblemDefinition(si)
        radius = 0.5 * grid.res if goal_tolerance is None else goal_tolerance
        pdef.setStartAndGoalStates(
            _make_state(sp, space, start, start_yaw), _make_state(sp, space, goal, goal_yaw), radius
        )
        pdef.setOptimizationObjective(objective)
        planner = make_planner(si, _max_step(costmap), float(time_limit))
        planner.setProblemDefinition(pdef)
        planner.setup()
        t0 = time.perf_counter()
        deadline.start(float(time_limit))
        status = planner.solve(float(time_limit)).asString()
        solve_time = time.perf_counter() - t0
        if not pdef.hasExactSolution():
            raise RuntimeError(status)
        xy, yaw = _solution_states(pdef, space, grid.res)
        del planner, pdef, objective, validator, si, sp  # free OMPL objects in this scope
    end = (float(xy[-1, 0]), float(xy[-1, 1]))
    goal = (float(goal[0]), float(goal[1]))
    if space not in CURVED_SPACES and end != goal and grid.segment_cost(*end, *goal) < _INF:
        xy = np.vstack((xy, [goal]))
        yaw = None if yaw is None else np.append(yaw, goal_yaw)
    return OmplSolution(xy, yaw, status, solve_time)


def _max_step(costmap: Costmap) -> float:
    """Steering range [m] of the tree planners: 20 % of the grid's diagonal.

    That is OMPL's default for the plane; shorter ranges converged more slowly in
    ``benchmarks/bench_planning.py``.
    """
    ny, nx = costmap.shape
    return 0.2 * math.hypot(nx, ny) * costmap.resolution
