"""The path cost J shared by every planner and by the replay scorer.

``J = ∫ (length_weight + c(s)) ds`` [m] along the polyline through the waypoints, where ``c`` is
the severity cost of the cell under the point. The integral is computed **exactly** for the
piecewise-constant cost field: every straight segment is cut where it crosses a cell edge, and
each piece contributes its length times the cost of the cell that holds its midpoint. So the
8-connected grid optimum (a polyline through cell centres) is integrated exactly, and any two
planners' costs compare.

Conventions:
    * Waypoints are ``(N, 2)`` float (x, y) [m] in the costmap's frame.
    * Unknown cells (NaN cost) cost ``unknown_cost``; ``unknown_cost=None`` forbids them.
    * Lethal cells and points outside the grid are forbidden: a path with a piece of positive
      length (more than :data:`MIN_PIECE` [m]) there costs ``math.inf``. A segment that only
      touches a forbidden cell at a corner or runs along its edge does not cross it (a point on
      a cell edge belongs to the cell above it, as ``floor`` decides).
    * Level bins of the severity cost follow the nearest level cost (``sevnav.levels``); with
      the default costs: preferable ``c ≤ 0.25``, possible ``0.25 < c ≤ 0.75``, impossible
      ``c > 0.75`` or lethal.
    * The weights (``length_weight``, ``unknown_cost``) come from a
      :class:`~sevnav.costmap.CostModel`, the ``cost_model=`` argument (default ``CostModel()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.levels import LEVEL_BINS

__all__ = ["LEVEL_BINS", "MIN_PIECE", "PathMetrics", "path_cost", "path_metrics", "segment_costs"]

MIN_PIECE = 1e-9
"""Pieces shorter than this [m] (corner touches, rounding) are ignored."""

# LEVEL_BINS (from sevnav.levels): ``(name, low, high)``, a known, non-lethal cell with
# ``low < c ≤ high`` is in the bin (default level costs); CostModel.level_bins for others.


@dataclass(frozen=True)
class PathMetrics:
    """Summary of a path on a costmap.

    Attributes:
        cost: J = ∫ (length_weight + c) ds [m]; ``math.inf`` when the path crosses a lethal
            cell, leaves the grid, or enters unknown space while unknown is forbidden.
        length: Polyline length [m].
        max_cost: Largest severity cost of the known cells the path crosses (lethal counts as
            1.0); NaN when it crosses no known cell.
        level_shares: Share of the length on known cells in each level bin (``impossible`` —
            lethal cells included —, ``possible``, ``preferable``; see :data:`LEVEL_BINS`).
        unknown_share: Share of the length on unknown cells or outside the grid. The level
            shares and this sum to 1 for a path of positive length (all 0 otherwise).
        lethal_length: Length [m] inside lethal cells (0 for any valid plan).
        min_clearance: Smallest distance [m] from the path to a lethal cell, sampled at least
            every 0.75 cell; 0 inside one; ``math.inf`` when the grid has no lethal cell.
    """

    cost: float
    length: float
    max_cost: float
    level_shares: dict[str, float]
    unknown_share: float
    lethal_length: float
    min_clearance: float


@dataclass(frozen=True)
class _Pieces:
    """Straight pieces of a polyline, each inside one cell."""

    length: NDArray[np.float64]  # (M,) [m]
    segment: NDArray[np.int64]  # (M,) index of the waypoint segment the piece belongs to
    ix: NDArray[np.int64]  # (M,) cell column of the piece's midpoint
    iy: NDArray[np.int64]  # (M,) cell row
    inside: NDArray[np.bool_]  # (M,) whether the cell is in the grid
    points: NDArray[np.float64]  # (2M + 1, 2) piece ends and midpoints, world (x, y) [m]


def _as_waypoints(waypoints: ArrayLike) -> NDArray[np.float64]:
    pts = np.asarray(waypoints, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise InputError(f"waypoints must have shape (N, 2) with N >= 1, got {pts.shape}")
    if not np.isfinite(pts).all():
        raise InputError("waypoints must be finite (x, y) [m]")
    return pts


def _crossings(a: NDArray[np.float64], d: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """Parameters ``t ∈ (0, 1)`` where segments ``a + t·d`` (one axis, grid units) cross integers.

    Returns:
        ``(segment index, t)`` of every crossing, both ``(K,)``.
    """
    b = a + d
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    first = np.floor(lo) + 1.0
    last = np.ceil(hi) - 1.0
    count = np.maximum(last - first + 1.0, 0.0).astype(np.int64)
    seg = np.repeat(np.arange(len(a)), count)
    offsets = np.cumsum(count) - count
    k = first[seg] + (np.arange(len(seg)) - offsets[seg])
    return seg, (k - a[seg]) / d[seg]


def _pieces(costmap: Costmap, pts: NDArray[np.float64]) -> _Pieces:
    res = costmap.resolution
    g = (pts - np.asarray(costmap.origin)) / res  # grid units
    a, d = g[:-1], np.diff(g, axis=0)
    seg_len = np.hypot(d[:, 0], d[:, 1]) * res
    sx, tx = _crossings(a[:, 0], d[:, 0])
    sy, ty = _crossings(a[:, 1], d[:, 1])
    n = len(a)
    seg = np.concatenate((np.arange(n), np.arange(n), sx, sy))
    t = np.concatenate((np.zeros(n), np.ones(n), tx, ty))
    order = np.lexsort((t, seg))
    seg, t = seg[order], t[order]
    same = seg[:-1] == seg[1:]
    s, t0, t1 = seg[:-1][same], t[:-1][same], t[1:][same]
    mid = a[s] + (0.5 * (t0 + t1))[:, None] * d[s]
    cell = np.floor(mid).astype(np.int64)
    ny, nx = costmap.shape
    inside = (cell[:, 0] >= 0) & (cell[:, 0] < nx) & (cell[:, 1] >= 0) & (cell[:, 1] < ny)
    start = a[s] + t0[:, None] * d[s]
    sample = np.empty((2 * len(s) + 1, 2))
    sample[0:-1:2], sample[1::2] = start, mid
    sample[-1] = g[-1]
    return _Pieces(
        length=(t1 - t0) * seg_len[s],
        segment=s,
        ix=cell[:, 0],
        iy=cell[:, 1],
        inside=inside,
        points=sample * res + np.asarray(costmap.origin),
    )


def _piece_costs(
    costmap: Costmap, pieces: _Pieces, model: CostModel
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Severity cost per piece (inf where forbidden), and the unknown and lethal masks."""
    unknown_cost = model.unknown_cost
    c = np.full(len(pieces.length), np.inf)
    ix, iy = pieces.ix[pieces.inside], pieces.iy[pieces.inside]
    c[pieces.inside] = costmap.cost[iy, ix]
    lethal = np.zeros(len(c), dtype=bool)
    lethal[pieces.inside] = costmap.lethal[iy, ix]
    unknown = ~pieces.inside | (np.isnan(c) & ~lethal)
    c[pieces.inside & unknown] = math.inf if unknown_cost is None else unknown_cost
    c[lethal] = math.inf
    return c, unknown, lethal


def path_cost(
    costmap: Costmap,
    waypoints: ArrayLike,
    *,
    cost_model: CostModel | None = None,
) -> float:
    """Integrate ``(length_weight + c(s)) ds`` exactly along the polyline through ``waypoints``.

    Args:
        costmap: The cost grid.
        waypoints: ``(N, 2)`` float world points (x, y) [m], N ≥ 1, in ``costmap.frame_id``.
        cost_model: The weights: ``length_weight`` (cost per metre added everywhere) and
            ``unknown_cost`` (of unknown cells; ``None`` forbids them); default
            ``CostModel()`` (0.1 and 1.0).

    Returns:
        J [m]; ``math.inf`` when the path crosses a lethal cell, leaves the grid, or enters
        unknown space while it is forbidden.

    Raises:
        ValueError: Waypoints not ``(N, 2)`` finite, or ``cost_model`` not a ``CostModel``.

    Example:
        >>> cm = Costmap(np.array([[0.0, 0.5]]), np.zeros((1, 2), bool), 1.0)
        >>> path_cost(cm, [[0.0, 0.5], [2.0, 0.5]], cost_model=CostModel(length_weight=0.1))
        0.7
    """
    model = resolve_cost_model(cost_model)
    pts = _as_waypoints(waypoints)
    if len(pts) == 1:
        return 0.0
    pieces = _pieces(costmap, pts)
    c, _, _ = _piece_costs(costmap, pieces, model)
    used = pieces.length > MIN_PIECE
    if not np.isfinite(c[used]).all():
        return math.inf
    return float(np.sum(pieces.length[used] * (model.length_weight + c[used])))


def segment_costs(
    costmap: Costmap,
    waypoints: ArrayLike,
    *,
    cost_model: CostModel | None = None,
) -> NDArray[np.float64]:
    """J [m] of each straight segment between consecutive waypoints (they sum to ``path_cost``).

    Args:
        costmap: The cost grid.
        waypoints: ``(N, 2)`` float world points (x, y) [m], N ≥ 1.
        cost_model: The weights of J (default ``CostModel()``).

    Returns:
        ``(N − 1,)`` float64 [m]; ``inf`` for a segment that crosses a forbidden cell.
    """
    model = resolve_cost_model(cost_model)
    pts = _as_waypoints(waypoints)
    if len(pts) == 1:
        return np.zeros(0)
    pieces = _pieces(costmap, pts)
    c, _, _ = _piece_costs(costmap, pieces, model)
    used = pieces.length > MIN_PIECE
    out = np.zeros(len(pts) - 1)
    np.add.at(out, pieces.segment[used], pieces.length[used] * (model.length_weight + c[used]))
    return out


def _clearance(costmap: Costmap, points: NDArray[np.float64]) -> float:
    """Smallest distance [m] from ``points`` (world, (K, 2)) to the union of lethal cells."""
    lethal = costmap.lethal
    if not lethal.any():
        return math.inf
    _, (near_y, near_x) = ndimage.distance_transform_edt(~lethal, return_indices=True)
    ny, nx = costmap.shape
    res, origin = costmap.resolution, np.asarray(costmap.origin)
    cell = np.floor((points - origin) / res).astype(np.int64)
    best = np.full(len(points), np.inf)
    for oy in (-1, 0, 1):  # the nearest lethal cell of the point's cell and of its neighbours
        for ox in (-1, 0, 1):
            cx = np.clip(cell[:, 0] + ox, 0, nx - 1)
            cy = np.clip(cell[:, 1] + oy, 0, ny - 1)
            lo = origin + np.column_stack((near_x[cy, cx], near_y[cy, cx])) * res
            gap = np.maximum(np.maximum(lo - points, points - (lo + res)), 0.0)
            best = np.minimum(best, np.hypot(gap[:, 0], gap[:, 1]))
    return float(best.min())


def path_metrics(
    costmap: Costmap,
    waypoints: ArrayLike,
    *,
    cost_model: CostModel | None = None,
) -> PathMetrics:
    """Cost, length, level shares and clearance of the polyline through ``waypoints``.

    Args:
        costmap: The cost grid.
        waypoints: ``(N, 2)`` float world points (x, y) [m], N ≥ 1.
        cost_model: The weights of J and the level bins (default ``CostModel()``).

    Returns:
        The :class:`PathMetrics`; ``cost`` equals :func:`path_cost` of the same arguments.

    Raises:
        ValueError: Waypoints not ``(N, 2)`` finite, or ``cost_model`` not a ``CostModel``.
    """
    model = resolve_cost_model(cost_model)
    bins = LEVEL_BINS if cost_model is None else model.level_bins
    pts = _as_waypoints(waypoints)
    if len(pts) == 1:
        shares = {name: 0.0 for name, _, _ in bins}
        clearance = _clearance(costmap, pts)
        return PathMetrics(0.0, 0.0, math.nan, shares, 0.0, 0.0, clearance)
    pieces = _pieces(costmap, pts)
    c, unknown, lethal = _piece_costs(costmap, pieces, model)
    used = pieces.length > MIN_PIECE
    length = float(pieces.length.sum())
    cost = (
        float(np.sum(pieces.length[used] * (model.length_weight + c[used])))
        if np.isfinite(c[used]).all()
        else math.inf
    )
    known = used & ~unknown
    severity = np.where(lethal, 1.0, c)
    max_cost = float(severity[known].max()) if known.any() else math.nan
    total = length if length > 0 else 1.0
    shares = {}
    for name, low, high in bins:
        in_bin = known & (severity > low) & (severity <= high)  # lethal: severity 1
        shares[name] = float(pieces.length[in_bin].sum() / total)
    return PathMetrics(
        cost=cost,
        length=length,
        max_cost=max_cost,
        level_shares=shares,
        unknown_share=float(pieces.length[used & unknown].sum() / total),
        lethal_length=float(pieces.length[used & lethal].sum()),
        min_clearance=_clearance(costmap, pieces.points),
    )
