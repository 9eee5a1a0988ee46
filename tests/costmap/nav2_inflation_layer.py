"""A line-by-line emulation of Nav2's Jazzy/Kilted ``InflationLayer::updateCosts``.

The brushfire of ``nav2_costmap_2d/plugins/inflation_layer.cpp`` (kilted branch): lethal cells
seed bin 0; cells are popped by increasing integer distance level (``generateIntegerDistances``)
and first come first served within a level; each popped cell takes ``computeCost`` of its
distance to the *source of the chain that reached it first* and enqueues its 4 neighbours with
that source, while the distance stays within ``ceil(inflation_radius / resolution)`` cells.
The whole grid is the update window. Slow (pure Python): for small test grids.
"""

import math

import numpy as np

LETHAL, INSCRIBED, NO_INFO, FREE = 254, 253, 255, 0


def _compute_cost(d, resolution, inscribed_radius, k):
    """``InflationLayer::computeCost`` of a cell distance ``d``."""
    if d == 0:
        return LETHAL
    if d * resolution <= inscribed_radius:
        return INSCRIBED
    factor = math.exp(-1.0 * k * (d * resolution - inscribed_radius))
    return int((INSCRIBED - 1) * factor)


def _caches(resolution, inscribed_radius, R, k):
    """``computeCaches`` and ``generateIntegerDistances``: distances, costs, distance levels."""
    L = R + 2
    dist = [[math.hypot(i, j) for j in range(L)] for i in range(L)]
    cost = [
        [_compute_cost(dist[i][j], resolution, inscribed_radius, k) for j in range(L)]
        for i in range(L)
    ]
    r = L
    pts = [(x, y) for y in range(-r, r + 1) for x in range(-r, r + 1) if x * x + y * y <= r * r]
    pts.sort(key=lambda p: p[0] ** 2 + p[1] ** 2)
    level_of = {}
    level, last = 0, 0
    for x, y in pts:
        d2 = x * x + y * y
        if d2 != last:
            level += 1
            last = d2
        level_of[(x, y)] = level
    return dist, cost, level_of, level


def nav2_inflate(
    master,
    resolution,
    inscribed_radius,
    inflation_radius,
    k,
    inflate_unknown=False,
    inflate_around_unknown=False,
):
    """Nav2's master grid (uint8, ``[iy, ix]``) after its inflation layer."""
    master = np.array(master, dtype=np.uint8).copy()
    ny, nx = master.shape
    R = int(max(0.0, math.ceil(inflation_radius / resolution)))
    if R == 0:
        return master
    dist, cost, level_of, level = _caches(resolution, inscribed_radius, R, k)
    bins = [[] for _ in range(level + 1)]
    seen = np.zeros((ny, nx), bool)
    seeds = (master == LETHAL) | ((master == NO_INFO) & inflate_around_unknown)
    bins[0].extend((i, j, i, j) for j, i in zip(*np.nonzero(seeds), strict=True))

    def enqueue(mx, my, sx, sy):
        if not seen[my, mx]:
            d = dist[abs(mx - sx)][abs(my - sy)]
            if d > R:
                return
            bins[level_of[(mx - sx, my - sy)]].append((mx, my, sx, sy))

    for b in bins:
        i = 0
        while i < len(b):
            mx, my, sx, sy = b[i]
            i += 1
            if seen[my, mx]:
                continue
            seen[my, mx] = True
            c = cost[abs(mx - sx)][abs(my - sy)]
            old = master[my, mx]
            if old == NO_INFO and ((c > FREE) if inflate_unknown else (c >= INSCRIBED)):
                master[my, mx] = c
            else:
                master[my, mx] = max(old, c)
            if mx > 0:
                enqueue(mx - 1, my, sx, sy)
            if my > 0:
                enqueue(mx, my - 1, sx, sy)
            if mx < nx - 1:
                enqueue(mx + 1, my, sx, sy)
            if my < ny - 1:
                enqueue(mx, my + 1, sx, sy)
        b.clear()
    return master
