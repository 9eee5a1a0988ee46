"""Inflation of lethal cells by the robot radius, with Nav2's inflation-layer semantics.

Nav2's inflation layer (``nav2_costmap_2d::InflationLayer``, ``computeCost`` and its cached
distance matrix) writes, around every lethal cell, a cost that depends only on the Euclidean
distance ``d`` [cells] between cell centres, ``hypot(dx, dy)`` of the integer cell offsets:

    * ``d == 0`` (the lethal cell itself): 254 ``LETHAL_OBSTACLE``;
    * ``d · resolution <= inscribed_radius``: 253 ``INSCRIBED_INFLATED_OBSTACLE`` (the robot
      centre there means collision). The product is the floating-point one, with no tolerance:
      at 0.1 m cells and a 0.3 m radius, the cell 3 cells away has ``3 · 0.1 =
      0.30000000000000004 > 0.3`` and is *outside* (it gets 251, not 253);
    * otherwise, while ``d <= ceil(inflation_radius / resolution)`` (the ring is built out to
      the inflation radius rounded up to whole cells, ``Costmap2D::cellDistance``):
      ``⌊252 · exp(−k · (d · resolution − inscribed_radius))⌋`` with ``k = cost_scaling_factor``;
    * farther: untouched.

Each cell takes the cost of its nearest lethal cell (exact nearest, where Nav2's wavefront may
on rare ties take a farther one). Nav2's newest releases read the ring cost from a table at
1/100-cell steps, which differs from the formula by ±1 in places; this module follows the
formula.

Translated to our float cost (``sevnav.costmap.grid``):

    * Inflation is seeded by **lethal cells only**; a high graded cost or an unknown cell seeds
      nothing (our "possible" level is not an obstacle).
    * Cells with Nav2 cost 253 become lethal (cost 1): our planners forbid lethal cells, so
      planning the robot centre on the inflated map accounts for the robot radius.
    * Cells in the ring get ``max(cost, n / 252)`` with ``n`` Nav2's integer ring cost, so the
      export ``to_nav2_costmap(inflate(cm, ...), inscribed=inscribed_mask(cm, r))``
      (:mod:`sevnav.costmap.nav2_io`) gives exactly Nav2's master grid for a static layer
      holding ``cm``'s costs (Nav2's ``Max`` combination).
    * Unknown (NaN) cells stay unknown in the ring and become lethal within the inscribed
      radius. This is what Nav2 does with its default ``inflate_unknown: false``: an unknown
      cell is overwritten only by the inscribed or lethal cost, since a robot centred there
      would hit the known obstacle whatever the cell holds.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sevnav.costmap.grid import Costmap
from sevnav.costmap.nav2_io import (
    FREE_SPACE,
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    MAX_NON_OBSTACLE,
)
from sevnav.errors import InputError

__all__ = [
    "DEFAULT_INFLATION_RADIUS",
    "inflate",
    "inflation_cost",
    "inscribed_mask",
    "lethal_distance",
    "ring_cells",
]

_RING_TOL_CELLS = 1e-9
"""Tolerance [cells] of the ring bound when distances come in metres: ``d / resolution``
recovers an integer cell distance only up to rounding, and non-integer cell distances are at
least ``1 / (2·d)`` away from the next integer."""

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
        raise InputError(
            f"inscribed_radius must be a finite radius >= 0 m, got {inscribed_radius!r}"
        )
    if not (math.isfinite(inflation_radius) and inflation_radius >= inscribed_radius):
        raise InputError(
            f"inflation_radius must be finite and >= inscribed_radius ({inscribed_radius} m), "
            f"got {inflation_radius!r}"
        )
    if not (math.isfinite(cost_scaling_factor) and cost_scaling_factor >= 0.0):
        raise InputError(
            f"cost_scaling_factor must be a finite number >= 0 [1/m], got {cost_scaling_factor!r}"
        )


def ring_cells(inflation_radius: float, resolution: float) -> int:
    """Nav2's ring extent [cells]: ``ceil(inflation_radius / resolution)`` (``cellDistance``).

    Example:
        >>> ring_cells(0.55, 0.1), ring_cells(0.3, 0.1)
        (6, 3)
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise InputError(f"resolution must be positive [m/cell], got {resolution!r}")
    return max(0, math.ceil(inflation_radius / resolution))


def _cell_distance(lethal: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``hypot(dx, dy)`` [cells] to the nearest lethal cell, from exact integer offsets."""
    nearest = ndimage.distance_transform_edt(~lethal, return_distances=False, return_indices=True)
    iy, ix = np.indices(lethal.shape)
    return np.hypot(ix - nearest[1], iy - nearest[0])


def lethal_distance(lethal: ArrayLike, resolution: float) -> NDArray[np.float64]:
    """Distance from every cell centre to the nearest lethal cell centre.

    Args:
        lethal: ``(ny, nx)`` bool, True at lethal cells.
        resolution: Cell edge [m/cell].

    Returns:
        ``(ny, nx)`` float64 distance [m] as Nav2 computes it: the cell distance
        ``hypot(dx, dy)`` times ``resolution``; 0 at lethal cells, ``inf`` everywhere when no
        cell is lethal.

    Example:
        >>> lethal_distance(np.array([[True, False, False]]), 0.5).tolist()
        [[0.0, 0.5, 1.0]]
    """
    mask = np.asarray(lethal, dtype=bool)
    if mask.ndim != 2:
        raise InputError(f"lethal must be a 2-D (ny, nx) mask, got shape {mask.shape}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise InputError(f"resolution must be positive [m/cell], got {resolution!r}")
    if not mask.any():
        return np.full(mask.shape, np.inf)
    return _cell_distance(mask) * resolution


def inflation_cost(
    distance_m: ArrayLike,
    *,
    inscribed_radius: float,
    inflation_radius: float | None = None,
    cost_scaling_factor: float = 10.0,
    resolution: float | None = None,
) -> NDArray[np.uint8]:
    """Nav2's inflation cost (``InflationLayer::computeCost``) of distances to a lethal cell.

    Args:
        distance_m: Distances [m] of any shape, >= 0 (``inf`` allowed): for Nav2's values, the
            cell distance times the resolution, as :func:`lethal_distance` returns it.
        inscribed_radius: Robot inscribed radius [m].
        inflation_radius: Radius [m] beyond which the layer writes nothing (cost 0 here), >=
            ``inscribed_radius``; None = ``max(0.55, inscribed_radius)``.
        cost_scaling_factor: Exponential decay rate ``k`` [1/m].
        resolution: Cell edge [m/cell]. When given, the ring reaches Nav2's
            :func:`ring_cells` (``inflation_radius`` rounded up to whole cells); when None,
            it ends at ``inflation_radius``.

    Returns:
        uint8 Nav2 costs of the same shape: 254 at distance 0, 253 where
        ``d <= inscribed_radius`` (exactly, no tolerance), ``⌊252 · exp(−k · (d −
        inscribed_radius))⌋`` in the ring, 0 beyond.

    Raises:
        ValueError: Negative or NaN distances, or radii out of order.

    Example:
        >>> inflation_cost([0.0, 0.1, 0.4, 1.0], inscribed_radius=0.3).tolist()
        [254, 253, 92, 0]
        >>> inflation_cost([3 * 0.1], inscribed_radius=0.3).tolist()  # 0.30000000000000004
        [251]
    """
    inflation_radius = _ring_radius(inscribed_radius, inflation_radius)
    _check_radii(inscribed_radius, inflation_radius, cost_scaling_factor)
    d = np.asarray(distance_m, dtype=np.float64)
    if np.isnan(d).any() or (d < 0).any():
        raise InputError("distance_m must hold distances >= 0 m (inf allowed), got NaN or < 0")
    if resolution is None:
        ring = d <= inflation_radius
    else:
        ring = d / resolution <= ring_cells(inflation_radius, resolution) + _RING_TOL_CELLS
    return _nav2_cost(d, ring, inscribed_radius, cost_scaling_factor)


def _nav2_cost(
    d: NDArray[np.float64], ring: NDArray[np.bool_], inscribed_radius: float, k: float
) -> NDArray[np.uint8]:
    """``computeCost`` of distances ``d`` [m] (cells × resolution) inside ``ring``; 0 outside."""
    out = np.full(d.shape, FREE_SPACE, dtype=np.uint8)
    factor = np.exp(-k * (d[ring] - inscribed_radius))
    out[ring] = np.floor(MAX_NON_OBSTACLE * np.minimum(factor, 1.0)).astype(np.uint8)
    out[ring & (d <= inscribed_radius)] = INSCRIBED_INFLATED_OBSTACLE
    out[d == 0.0] = LETHAL_OBSTACLE
    return out


def _layer_costs(
    lethal: NDArray[np.bool_],
    resolution: float,
    inscribed_radius: float,
    inflation_radius: float,
    cost_scaling_factor: float,
) -> NDArray[np.uint8]:
    """The inflation layer's own uint8 costs around ``lethal`` (0 outside the ring)."""
    cells = _cell_distance(lethal)
    ring = cells <= ring_cells(inflation_radius, resolution)
    return _nav2_cost(cells * resolution, ring, inscribed_radius, cost_scaling_factor)


def inscribed_mask(costmap: Costmap, inscribed_radius: float) -> NDArray[np.bool_]:
    """Cells Nav2 marks 253 (``INSCRIBED_INFLATED_OBSTACLE``): lethal cells excluded.

    A cell is inscribed when ``d · resolution <= inscribed_radius`` for its cell distance
    ``d`` to the nearest lethal cell, compared exactly as Nav2 does. Export the inflated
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
    return (d <= inscribed_radius) & ~costmap.lethal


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
        inscribed_radius: Robot inscribed radius [m]; cells with Nav2's inscribed cost 253
            (``d · resolution <= inscribed_radius``) become lethal (cost 1), unknown ones
            included.
        inflation_radius: Outer radius [m] of the graded ring, >= ``inscribed_radius``; None =
            ``max(0.55, inscribed_radius)`` (Nav2's default, or no ring beyond a larger robot).
            The ring reaches ``ceil(inflation_radius / resolution)`` cells, as in Nav2.
        cost_scaling_factor: Decay rate ``k`` [1/m] of the ring cost
            ``exp(−k · (d − inscribed_radius))``.

    Returns:
        A new costmap on the same grid and frame: lethal = old lethal ∪ inscribed disc; in the
        ring, known cells take ``max(cost, n / 252)`` with ``n = ⌊252 · exp(−k · (d −
        inscribed_radius))⌋`` Nav2's ring cost, and unknown cells stay NaN. Without any lethal
        cell the input costmap itself is returned (costmaps are immutable).

    Raises:
        ValueError: Radii out of order, negative or not finite.
    """
    inflation_radius = _ring_radius(inscribed_radius, inflation_radius)
    _check_radii(inscribed_radius, inflation_radius, cost_scaling_factor)
    if not costmap.lethal.any():
        return costmap
    layer = _layer_costs(
        costmap.lethal, costmap.resolution, inscribed_radius, inflation_radius, cost_scaling_factor
    )
    inside = layer >= INSCRIBED_INFLATED_OBSTACLE
    ring = ~inside & (layer > FREE_SPACE) & np.isfinite(costmap.cost)
    cost = costmap.cost.copy()
    ring_cost = layer[ring].astype(np.float32) / np.float32(MAX_NON_OBSTACLE)
    cost[ring] = np.maximum(cost[ring], ring_cost)
    lethal = costmap.lethal | inside
    cost[lethal] = 1.0
    return Costmap(cost, lethal, costmap.resolution, costmap.origin, costmap.frame_id)
