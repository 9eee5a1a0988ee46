"""Inflation of lethal cells by the robot radius, with Nav2's inflation-layer semantics.

Nav2's inflation layer (``nav2_costmap_2d::InflationLayer``) writes, around every lethal cell,
a cost that depends only on the Euclidean distance ``d`` [m] between cell centres:

    * ``d = 0`` (the lethal cell itself): 254 ``LETHAL_OBSTACLE``;
    * ``d ≤ inscribed_radius``: 253 ``INSCRIBED_INFLATED_OBSTACLE`` (the robot centre there
      means collision);
    * ``inscribed_radius < d ≤ inflation_radius``: ``⌊252 · exp(−k · (d − inscribed_radius))⌋``
      with ``k = cost_scaling_factor``;
    * farther: untouched.

Translated to our float cost (``sevnav.costmap.grid``):

    * Inflation is seeded by **lethal cells only**; a high graded cost or an unknown cell seeds
      nothing (our "possible" level is not an obstacle).
    * Cells within ``inscribed_radius`` become lethal (cost 1): our planners forbid lethal
      cells, so planning the robot centre on the inflated map accounts for the robot radius.
    * Cells in the ring up to ``inflation_radius`` get ``max(cost, exp(−k · (d − r)))``, the
      graded inflation cost in [0, 1] combined with the severity cost by max (Nav2's ``Max``
      combination).
    * Unknown (NaN) cells stay unknown in the ring and become lethal within the inscribed
      radius. This is what Nav2 does with its default ``inflate_unknown: false``: an unknown
      cell is overwritten only by the inscribed cost, since a robot centred there would hit
      the known obstacle whatever the cell holds.

Distances are exact Euclidean distances between cell centres (``cv2.distanceTransform`` with
``DIST_L2`` and ``DIST_MASK_PRECISE``). Radius comparisons allow 1e-6 m, so a cell exactly at a
radius counts as inside. Nav2 rounds the inflation radius up to whole cells
(``ceil(inflation_radius / resolution)``); here the ring ends at ``inflation_radius`` itself.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap.grid import Costmap
from sevnav.costmap.nav2_io import (
    FREE_SPACE,
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    MAX_NON_OBSTACLE,
)

__all__ = [
    "DEFAULT_INFLATION_RADIUS",
    "inflate",
    "inflation_cost",
    "inscribed_mask",
    "lethal_distance",
]

_RADIUS_TOL_M = 1e-6
"""Tolerance [m] of radius comparisons (float32 distance transform, cell-multiple radii)."""

DEFAULT_INFLATION_RADIUS = 0.55
"""Nav2's default ``inflation_radius`` [m]; the default ring ends at it or at the inscribed
radius, whichever is larger (so any robot radius can be inflated with the defaults)."""


def _ring_radius(inscribed_radius: float, inflation_radius: float | None) -> float:
    """The given inflation radius, or the default: ``max(0.55 m, inscribed_radius)``."""
    if inflation_radius is not None:
        return inflation_radius
    if not math.isfinite(inscribed_radius):
        return DEFAULT_INFLATION_RADIUS  # _check_radii names the bad inscribed radius
    return max(DEFAULT_INFLATION_RADIUS, inscribed_radius)


def _check_radii(
    inscribed_radius: float, inflation_radius: float, cost_scaling_factor: float
) -> None:
    if not (math.isfinite(inscribed_radius) and inscribed_radius >= 0.0):
        raise ValueError(
            f"inscribed_radius must be a finite radius >= 0 m, got {inscribed_radius!r}"
        )
    if not (math.isfinite(inflation_radius) and inflation_radius >= inscribed_radius):
        raise ValueError(
            f"inflation_radius must be finite and >= inscribed_radius ({inscribed_radius} m), "
            f"got {inflation_radius!r}"
        )
    if not (math.isfinite(cost_scaling_factor) and cost_scaling_factor >= 0.0):
        raise ValueError(
            f"cost_scaling_factor must be a finite number >= 0 [1/m], got {cost_scaling_factor!r}"
        )


def lethal_distance(lethal: ArrayLike, resolution: float) -> NDArray[np.float64]:
    """Distance from every cell centre to the nearest lethal cell centre.

    Args:
        lethal: ``(ny, nx)`` bool, True at lethal cells.
        resolution: Cell edge [m/cell].

    Returns:
        ``(ny, nx)`` float64 distance [m]; 0 at lethal cells, ``inf`` everywhere when no cell
        is lethal.

    Example:
        >>> lethal_distance(np.array([[True, False, False]]), 0.5).tolist()
        [[0.0, 0.5, 1.0]]
    """
    mask = np.asarray(lethal, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"lethal must be a 2-D (ny, nx) mask, got shape {mask.shape}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be positive [m/cell], got {resolution!r}")
    if not mask.any():
        return np.full(mask.shape, np.inf)
    free = np.where(mask, 0, 255).astype(np.uint8)
    cells = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return cells.astype(np.float64) * resolution


def inflation_cost(
    distance_m: ArrayLike,
    *,
    inscribed_radius: float,
    inflation_radius: float | None = None,
    cost_scaling_factor: float = 10.0,
) -> NDArray[np.uint8]:
    """Nav2's inflation cost (``InflationLayer::computeCost``) of distances to a lethal cell.

    Args:
        distance_m: Distances [m] of any shape, >= 0 (``inf`` allowed).
        inscribed_radius: Robot inscribed radius [m].
        inflation_radius: Radius [m] beyond which the layer writes nothing (cost 0 here), >=
            ``inscribed_radius``; None = ``max(0.55, inscribed_radius)``.
        cost_scaling_factor: Exponential decay rate ``k`` [1/m].

    Returns:
        uint8 Nav2 costs of the same shape: 254 at distance 0, 253 up to ``inscribed_radius``,
        ``⌊252 · exp(−k · (d − inscribed_radius))⌋`` up to ``inflation_radius``, 0 beyond.

    Raises:
        ValueError: Negative or NaN distances, or radii out of order.

    Example:
        >>> inflation_cost([0.0, 0.1, 0.4, 1.0], inscribed_radius=0.3).tolist()
        [254, 253, 92, 0]
    """
    inflation_radius = _ring_radius(inscribed_radius, inflation_radius)
    _check_radii(inscribed_radius, inflation_radius, cost_scaling_factor)
    d = np.asarray(distance_m, dtype=np.float64)
    if np.isnan(d).any() or (d < 0).any():
        raise ValueError("distance_m must hold distances >= 0 m (inf allowed), got NaN or < 0")
    out = np.full(d.shape, FREE_SPACE, dtype=np.uint8)
    ring = d <= inflation_radius + _RADIUS_TOL_M
    factor = np.exp(-cost_scaling_factor * (d[ring] - inscribed_radius))
    out[ring] = np.floor(MAX_NON_OBSTACLE * np.minimum(factor, 1.0)).astype(np.uint8)
    out[d <= inscribed_radius + _RADIUS_TOL_M] = INSCRIBED_INFLATED_OBSTACLE
    out[d == 0.0] = LETHAL_OBSTACLE
    return out


def inscribed_mask(costmap: Costmap, inscribed_radius: float) -> NDArray[np.bool_]:
    """Cells within ``inscribed_radius`` of a lethal cell, the lethal cells excluded.

    These are the cells Nav2 marks 253 (``INSCRIBED_INFLATED_OBSTACLE``). Export the inflated
    costmap with ``to_nav2_costmap(inflate(cm, ...), inscribed=inscribed_mask(cm, r))``
    (:mod:`sevnav.costmap.nav2_io`) to keep Nav2's 253/254 distinction.

    Args:
        costmap: The costmap before inflation.
        inscribed_radius: Robot inscribed radius [m], >= 0.

    Returns:
        ``(ny, nx)`` bool.
    """
    _check_radii(inscribed_radius, inscribed_radius, 0.0)
    d = lethal_distance(costmap.lethal, costmap.resolution)
    return (d <= inscribed_radius + _RADIUS_TOL_M) & ~costmap.lethal


def inflate(
    costmap: Costmap,
    *,
    inscribed_radius: float,
    inflation_radius: float | None = None,
    cost_scaling_factor: float = 10.0,
) -> Costmap:
    """Inflate the lethal cells of a costmap by the robot radius (Nav2 inflation layer).

    Args:
        costmap: Severity costmap; only its ``lethal`` cells seed inflation.
        inscribed_radius: Robot inscribed radius [m]; cells whose centre lies within it of a
            lethal cell centre become lethal (cost 1), unknown ones included.
        inflation_radius: Outer radius [m] of the graded ring, >= ``inscribed_radius``; None =
            ``max(0.55, inscribed_radius)`` (Nav2's default, or no ring beyond a larger robot).
        cost_scaling_factor: Decay rate ``k`` [1/m] of the ring cost
            ``exp(−k · (d − inscribed_radius))``.

    Returns:
        A new costmap on the same grid and frame: lethal = old lethal ∪ inscribed disc; in the
        ring, known cells take ``max(cost, ring cost)`` and unknown cells stay NaN. Without any
        lethal cell the input costmap itself is returned (costmaps are immutable).

    Raises:
        ValueError: Radii out of order, negative or not finite.
    """
    inflation_radius = _ring_radius(inscribed_radius, inflation_radius)
    _check_radii(inscribed_radius, inflation_radius, cost_scaling_factor)
    if not costmap.lethal.any():
        return costmap
    d = lethal_distance(costmap.lethal, costmap.resolution)
    inside = d <= inscribed_radius + _RADIUS_TOL_M
    ring = ~inside & (d <= inflation_radius + _RADIUS_TOL_M) & np.isfinite(costmap.cost)
    cost = costmap.cost.copy()
    ring_cost = np.exp(-cost_scaling_factor * (d[ring] - inscribed_radius)).astype(np.float32)
    cost[ring] = np.maximum(cost[ring], np.minimum(ring_cost, np.float32(1.0)))
    lethal = costmap.lethal | inside
    cost[lethal] = 1.0
    return Costmap(cost, lethal, costmap.resolution, costmap.origin, costmap.frame_id)
