"""Paths a controller can follow: smoothing that never makes J worse, and a smoothness figure.

Every step replaces a stretch of the path by another between the same two points, and is taken
only when the new stretch is allowed (as strictly as the planners' motion check: it touches no
forbidden cell, not even at a corner) and costs no more J than the stretch it replaces, both
integrated exactly. Since J is additive along the path, J never rises; a last check with
:func:`~sevnav.planning.cost.path_cost` returns the input unchanged should rounding say otherwise.

* ``r2`` and ``se2`` (straight motions):

  1. **shortcuts**: on the path with points added every cell along its segments (so a shortcut
     may start or end inside a segment), from each kept point the path jumps straight to the
     farthest following point it may (scanning on past a few refusals), in passes until none is
     found;
  2. **corner cutting** (Chaikin): an interior corner ``v`` between ``a`` and ``b`` becomes the
     two points ``v + α(a − v)`` and ``v + α(b − v)`` when the straight cut is allowed and costs
     no more than the corner (the widest of ``CORNER_FRACTIONS`` that is); each pass roughly
     halves the largest turn. It spreads a turn over two; the total heading change stays.

* ``dubins`` and ``reeds_shepp``: **shortcuts along the space's own curves** (OMPL's state
  space, sampled every quarter cell as the planners' solutions are), between two states of the
  path; a curve is allowed when every sample keeps a quarter cell off forbidden cells (the
  planners' validity for curves). The curves are the space's, so the turning radius holds by
  construction; there is no corner cutting (a polyline corner would break it).

OMPL's ``PathSimplifier`` is not used: in the 2.0.1 bindings its ``reduceVertices``,
``collapseCloseVertices``, ``smoothBSpline``, ``ropeShortcutPath`` and ``simplify`` check
validity only and ignore the objective (on a map where the cheap way is a detour they replace it
by the straight, dearer one: J 1.0 → 3.35), the cost-aware ``shortcutPath`` is not bound, and
``perturbPath`` (cost-aware) only nudges single states.

Convention:
    Waypoints ``(N, 2)`` float64 world (x, y) [m]; headings yaw [rad] counter-clockwise from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning.cell_walk import SUBCELLS, CellGrid
from sevnav.planning.cost import path_cost, segment_costs
from sevnav.planning.path import CURVED_SPACES

__all__ = ["Smoothness", "smooth_path", "smoothness"]

CORNER_FRACTIONS = (0.25, 0.1, 0.04)
"""α of the corner cutting, widest first: the cut starts α of each side away from the corner."""

CORNER_PASSES = 3
"""Rounds of corner cutting."""

_PATIENCE = 8  # refused shortcuts in a row before the scan from a waypoint stops
_STRAIGHT = 1e-9  # |sin| of a turn [rad] below which a point is not a corner


@dataclass(frozen=True)
class Smoothness:
    """How much a polyline turns.

    Attributes:
        heading_change: Total absolute heading change [rad]: the sum over interior waypoints of
            the angle between the incoming and the outgoing segment (zero-length segments
            skipped; a reversal counts π).
        per_metre: ``heading_change`` per metre of length [rad/m] (0 for a path of no length).
        max_turn: Largest single turn [rad] (0 for a straight path).
    """

    heading_change: float
    per_metre: float
    max_turn: float


def smoothness(waypoints: ArrayLike) -> Smoothness:
    """Total and largest heading change of the polyline through ``waypoints``.

    Args:
        waypoints: ``(N, 2)`` float (x, y) [m], N ≥ 1.

    Returns:
        The :class:`Smoothness`.

    Example:
        >>> s = smoothness([[0, 0], [1, 0], [1, 1], [2, 2]])  # left 90°, then right 45°
        >>> round(math.degrees(s.heading_change)), round(math.degrees(s.max_turn))
        (135, 90)
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise InputError(f"waypoints must have shape (N, 2) with N >= 1, got {pts.shape}")
    d = np.diff(pts, axis=0)
    step = np.hypot(d[:, 0], d[:, 1])
    length = float(step.sum())
    d = d[step > 0]
    if len(d) < 2:
        return Smoothness(0.0, 0.0, 0.0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))  # wrapped to [0, π]
    total = float(turn.sum())
    return Smoothness(total, total / length if length > 0 else 0.0, float(turn.max()))


def smooth_path(
    costmap: Costmap,
    waypoints: ArrayLike,
    headings: ArrayLike | None = None,
    *,
    space: str = "r2",
    turning_radius: float | None = None,
    cost_model: CostModel | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Smooth a planned path without raising its J (see the module docstring).

    Args:
        costmap: The costmap the path was planned on.
        waypoints: ``(N, 2)`` float world (x, y) [m], start to goal.
        headings: ``(N,)`` yaw [rad] for the SE2 spaces (required for the curved ones), or None.
        space: ``"r2"``, ``"se2"``, ``"dubins"`` or ``"reeds_shepp"``.
        turning_radius: Turning radius [m] of the curved spaces.
        cost_model: The weights of J, as planned (default ``CostModel()``).

    Returns:
        ``(waypoints, headings)``: same start and end, J (``path_cost``) at most the input's;
        headings None when none were given.

    Raises:
        ValueError: Shapes that do not match, or a curved space without headings or radius.
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise InputError(f"waypoints must have shape (N, 2) with N >= 1, got {pts.shape}")
    yaw = None if headings is None else np.asarray(headings, dtype=np.float64)
    if yaw is not None and yaw.shape != (len(pts),):
        raise InputError(f"headings must have shape ({len(pts)},), got {yaw.shape}")
    if space in CURVED_SPACES and (yaw is None or turning_radius is None):
        raise InputError(f"smoothing in space {space!r} needs the headings and turning_radius")
    model = resolve_cost_model(cost_model)
    if len(pts) < 3 or not math.isfinite(path_cost(costmap, pts, cost_model=model)):
        return pts, yaw
    grid = CellGrid(costmap, model)
    new_yaw: NDArray[np.float64] | None
    if space in CURVED_SPACES:
        assert yaw is not None and turning_radius is not None
        new_pts, new_yaw = _curve_shortcuts(costmap, grid, pts, yaw, space, turning_radius, model)
    else:
        dense_pts, dense_yaw = _densify(pts, yaw, costmap.resolution)
        new_pts, new_yaw = _straight_shortcuts(costmap, grid, dense_pts, dense_yaw, model)
        new_pts, new_yaw = _cut_corners(grid, new_pts, new_yaw)
        new_cost = path_cost(costmap, new_pts, cost_model=model)
        keep = _not_collinear(new_pts)  # points left on straight runs (rounding refused a jump)
        if not keep.all() and path_cost(costmap, new_pts[keep], cost_model=model) <= new_cost:
            new_pts, new_yaw = new_pts[keep], None if new_yaw is None else new_yaw[keep]
    if path_cost(costmap, new_pts, cost_model=model) > path_cost(costmap, pts, cost_model=model):
        return pts, yaw  # rounding disagreed with the step-wise comparison: keep the input
    return new_pts, new_yaw


def _not_collinear(pts: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Mask of the points to keep: the ends and every point where the path turns."""
    keep = np.ones(len(pts), dtype=bool)
    d = np.diff(pts, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.einsum("ij,ij->i", d[:-1], d[1:])
    scale = np.hypot(d[:-1, 0], d[:-1, 1]) * np.hypot(d[1:, 0], d[1:, 1])
    keep[1:-1] = ~((np.abs(cross) <= _STRAIGHT * scale) & (dot > 0))
    return keep


def _densify(
    pts: NDArray[np.float64], yaw: NDArray[np.float64] | None, step: float
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Points every ``step`` [m] or closer along each segment, the original ones kept.

    Shortcuts may then start and end inside a segment (a planner's few vertices alone leave
    little to choose from).
    """
    d = np.diff(pts, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / step).astype(np.int64))
    seg = np.repeat(np.arange(len(d)), n)
    t = (np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)) / n[seg]
    out = np.vstack((pts[seg] + t[:, None] * d[seg], pts[-1:]))
    if yaw is None:
        return out, None
    turn = np.angle(np.exp(1j * np.diff(yaw)))  # the shorter way, as OMPL's SE2 interpolates
    out_yaw = np.append(np.angle(np.exp(1j * (yaw[seg] + t * turn[seg]))), yaw[-1])
    out_yaw[np.concatenate(([0], np.cumsum(n)))] = yaw  # the original states exactly
    return out, out_yaw


def _straight_shortcuts(
    costmap: Costmap,
    grid: CellGrid,
    pts: NDArray[np.float64],
    yaw: NDArray[np.float64] | None,
    model: CostModel,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    seg = grid.segment_cost
    while len(pts) >= 3:
        cumulative = np.concatenate(
            ([0.0], np.cumsum(segment_costs(costmap, pts, cost_model=model)))
        )
        kept, i, n = [0], 0, len(pts)
        while i < n - 1:
            best, refused = i + 1, 0
            for j in range(i + 2, n):
                direct = seg(pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1])
                if direct <= cumulative[j] - cumulative[i]:
                    best, refused = j, 0
                else:
                    refused += 1
                    if refused >= _PATIENCE:
                        break
            kept.append(best)
            i = best
        if len(kept) == n:
            break
        pts = pts[kept]
        yaw = None if yaw is None else yaw[kept]
    return pts, yaw


def _cut_corners(
    grid: CellGrid, pts: NDArray[np.float64], yaw: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    seg = grid.segment_cost
    for _ in range(CORNER_PASSES):
        out, out_yaw, changed = [pts[0]], [] if yaw is None else [yaw[0]], False
        straight = ~_not_collinear(pts)
        for k in range(1, len(pts) - 1):
            prev, v, nxt = out[-1], pts[k], pts[k + 1]
            if straight[k]:  # not a corner
                out.append(v)
                if yaw is not None:
                    out_yaw.append(yaw[k])
                continue
            for a in CORNER_FRACTIONS:  # the widest cut that is allowed and no dearer
                p, q = v + a * (prev - v), v + a * (nxt - v)
                cut = seg(p[0], p[1], q[0], q[1])
                corner = seg(p[0], p[1], v[0], v[1]) + seg(v[0], v[1], q[0], q[1])
                if cut <= corner and cut < math.inf:
                    break
            else:
                p = q = None
            if p is not None and q is not None:
                out += [p, q]
                if yaw is not None:
                    out_yaw += [yaw[k], yaw[k]]
                changed = True
            else:
                out.append(v)
                if yaw is not None:
                    out_yaw.append(yaw[k])
        out.append(pts[-1])
        if yaw is not None:
            out_yaw.append(yaw[-1])
        pts, yaw = np.array(out), None if yaw is None else np.array(out_yaw)
        if not changed:
            break
    return pts, yaw


def _curve_shortcuts(
    costmap: Costmap,
    grid: CellGrid,
    pts: NDArray[np.float64],
    yaw: NDArray[np.float64],
    space: str,
    turning_radius: float,
    model: CostModel,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    from sevnav.planning.ompl_planner import _make_space

    sp = _make_space(costmap, space, turning_radius)
    a, b, tmp = sp.allocState(), sp.allocState(), sp.allocState()
    step = grid.res / SUBCELLS
    cumulative = np.concatenate(([0.0], np.cumsum(segment_costs(costmap, pts, cost_model=model))))

    def curve(i: int, j: int) -> NDArray[np.float64] | None:
        """States (x, y, yaw) along the space's curve from state i to state j, or None."""
        a.setXY(float(pts[i, 0]), float(pts[i, 1]))
        a.setYaw(float(yaw[i]))
        b.setXY(float(pts[j, 0]), float(pts[j, 1]))
        b.setYaw(float(yaw[j]))
        n = max(2, math.ceil(sp.distance(a, b) / step) + 1)
        out = np.empty((n, 3))
        for k in range(n):
            sp.interpolate(a, b, k / (n - 1), tmp)
            if not grid.clear_of_forbidden(tmp):
                return None
            out[k] = tmp.getX(), tmp.getY(), tmp.getYaw()
        out[0, :2], out[-1, :2] = pts[i], pts[j]  # exactly the path's own end points
        return out

    out_xy, out_yaw, i, n = [pts[:1]], [yaw[:1]], 0, len(pts)
    while i < n - 1:
        found = None
        span = n - 1 - i
        while span >= 2 and found is None:  # the farthest first, then halving the jump
            j = i + span
            c = curve(i, j)
            if c is not None and path_cost(costmap, c[:, :2], cost_model=model) <= (
                cumulative[j] - cumulative[i]
            ):
                found = j, c
            span //= 2
        if found is None:
            j = min(i + SUBCELLS, n - 1)  # keep the planner's own curve over about a cell
            out_xy.append(pts[i + 1 : j + 1])
            out_yaw.append(yaw[i + 1 : j + 1])
        else:
            j, c = found
            out_xy.append(c[1:, :2])
            out_yaw.append(c[1:, 2])
        i = j
    return np.vstack(out_xy), np.concatenate(out_yaw)
