"""The ground-truth world of synthetic scenes: a level map on the ground and vertical obstacles.

Convention:
    * Robot base frame (REP 103): x forward, y left, z up [m]; the ground is the plane z = 0.
      An obstacle occupies its base region (a disc or an axis-aligned rectangle) from z = 0 up
      to ``height``.
    * Grid (Nav2): ``levels[iy, ix]``, row = y, column = x; ``origin`` is the world (x, y) [m]
      of the outer corner of cell (0, 0); world → cell uses floor.
    * Levels: 1 impossible, 2 possible, 3 preferable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap.grid import GridSpec
from sevnav.errors import InputError

__all__ = ["GroundScene", "Obstacle"]

_EPS = 1e-12


@dataclass(frozen=True)
class Obstacle:
    """An upright cylinder (``radius``) or an axis-aligned box (``half_size``) on the ground.

    Attributes:
        x: Centre of the base, forward [m].
        y: Centre of the base, left [m].
        height: Top above the ground [m], > 0.
        radius: Cylinder radius [m]; give exactly one of ``radius`` and ``half_size``.
        half_size: Box half extents ``(along x, along y)`` [m].
        colour: RGB of the obstacle's surface, 0..255.
    """

    x: float
    y: float
    height: float
    radius: float | None = None
    half_size: tuple[float, float] | None = None
    colour: tuple[int, int, int] = (150, 62, 44)

    def __post_init__(self) -> None:
        for name in ("x", "y", "height"):
            if not math.isfinite(float(getattr(self, name))):
                raise InputError(f"obstacle {name} must be finite, got {getattr(self, name)!r}")
        if self.height <= 0:
            raise InputError(f"obstacle height must be > 0 m, got {self.height!r}")
        if (self.radius is None) == (self.half_size is None):
            raise InputError(
                "an obstacle needs exactly one of radius (cylinder) and half_size (box), got "
                f"radius={self.radius!r}, half_size={self.half_size!r}"
            )
        if self.radius is not None and not (math.isfinite(self.radius) and self.radius > 0):
            raise InputError(f"obstacle radius must be > 0 m, got {self.radius!r}")
        if self.half_size is not None:
            hx, hy = (float(v) for v in self.half_size)
            if not (math.isfinite(hx) and math.isfinite(hy) and hx > 0 and hy > 0):
                raise InputError(
                    f"obstacle half_size must be two values > 0 m, got {self.half_size}"
                )
            object.__setattr__(self, "half_size", (hx, hy))
        if len(self.colour) != 3 or not all(0 <= int(c) <= 255 for c in self.colour):
            raise InputError(f"obstacle colour must be RGB in 0..255, got {self.colour!r}")

    def footprint(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether ground points lie inside the obstacle's base.

        Args:
            x: Forward coordinates [m], any shape.
            y: Left coordinates [m], the same shape.

        Returns:
            bool array of that shape.
        """
        dx, dy = np.asarray(x) - self.x, np.asarray(y) - self.y
        if self.radius is not None:
            return dx * dx + dy * dy <= self.radius**2
        hx, hy = self.half_size  # type: ignore[misc]
        return (np.abs(dx) <= hx) & (np.abs(dy) <= hy)

    def ray_entry(
        self, origin: NDArray[np.float64], rays: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Where rays from ``origin`` enter the solid (side wall or top).

        Args:
            origin: ``(3,)`` ray origin in the base frame [m].
            rays: ``(N, 3)`` ray directions in the base frame (unit length: ``t`` is then
                a distance [m]).

        Returns:
            ``(t, normal)``: ``(N,)`` float64 ray parameter of the entry point (``inf`` where the
            ray misses; 0 when the origin is inside), and ``(N, 3)`` float64 outward unit
            normals of the surface entered (zero where missed).
        """
        o = np.asarray(origin, dtype=np.float64)
        r = np.asarray(rays, dtype=np.float64).reshape(-1, 3)
        z_lo, z_hi = _slab(o[2], r[:, 2], 0.0, self.height)
        if self.radius is not None:
            xy_lo, xy_hi = self._disc_interval(o, r)
            side_axis = None
        else:
            hx, hy = self.half_size  # type: ignore[misc]
            x_lo, x_hi = _slab(o[0], r[:, 0], self.x - hx, self.x + hx)
            y_lo, y_hi = _slab(o[1], r[:, 1], self.y - hy, self.y + hy)
            side_axis = np.where(x_lo >= y_lo, 0, 1)
            xy_lo, xy_hi = np.maximum(x_lo, y_lo), np.minimum(x_hi, y_hi)
        entry = np.maximum(z_lo, xy_lo)
        exit_ = np.minimum(z_hi, xy_hi)
        hit = (entry <= exit_) & (exit_ > 0.0)
        t = np.where(hit, np.maximum(entry, 0.0), np.inf)

        normal = np.zeros_like(r)
        top = hit & (z_lo >= xy_lo)
        normal[top, 2] = np.where(r[top, 2] < 0, 1.0, -1.0)
        side = hit & ~top
        if side_axis is None:
            assert self.radius is not None
            p = o[:2] + t[side, None] * r[side, :2]
            normal[side, :2] = (p - (self.x, self.y)) / self.radius
        else:
            rows = np.flatnonzero(side)
            axis = side_axis[rows]
            normal[rows, axis] = -np.sign(r[rows, axis])
        return t, normal

    def _disc_interval(
        self, o: NDArray[np.float64], r: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Ray parameters ``(lo, hi)`` between which the ray's (x, y) is inside the disc."""
        d = o[:2] - (self.x, self.y)
        a = r[:, 0] ** 2 + r[:, 1] ** 2
        b = 2.0 * (r[:, :2] @ d)
        c = float(d @ d) - self.radius**2  # type: ignore[operator]
        lo = np.full(len(r), np.inf)
        hi = np.full(len(r), -np.inf)
        vertical = a < _EPS
        if c <= 0:  # a vertical ray from inside the cylinder's column stays inside
            lo[vertical], hi[vertical] = -np.inf, np.inf
        disc = b * b - 4.0 * a * c
        ok = ~vertical & (disc >= 0)
        root = np.sqrt(disc[ok])
        lo[ok] = (-b[ok] - root) / (2.0 * a[ok])
        hi[ok] = (-b[ok] + root) / (2.0 * a[ok])
        return lo, hi


def _slab(
    o: float, r: NDArray[np.float64], low: float, high: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Ray parameters ``(lo, hi)`` between which ``o + t·r`` lies in ``[low, high]``."""
    lo = np.full(len(r), -np.inf)
    hi = np.full(len(r), np.inf)
    flat = np.abs(r) < _EPS
    if not low <= o <= high:
        lo[flat], hi[flat] = np.inf, -np.inf
    moving = ~flat
    t0 = (low - o) / r[moving]
    t1 = (high - o) / r[moving]
    lo[moving] = np.minimum(t0, t1)
    hi[moving] = np.maximum(t0, t1)
    return lo, hi


@dataclass(frozen=True, eq=False)
class GroundScene:
    """A level map on the ground plane with vertical obstacles, in the base frame.

    Attributes:
        levels: ``(ny, nx)`` uint8 ground levels in {1, 2, 3}, indexed ``[iy, ix]``.
        resolution: Cell edge [m/cell].
        origin: World ``(x, y)`` [m] of the outer corner of cell (0, 0).
        obstacles: Vertical obstacles standing on the ground.
        marking: ``(ny, nx)`` float32 lane-paint coverage in [0, 1], or None; paint is drawn
            white where its bilinear interpolation is >= 0.5 on level-3 cells (levels are
            unchanged).
    """

    levels: NDArray[np.uint8]
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    obstacles: tuple[Obstacle, ...] = ()
    marking: NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        levels = np.asarray(self.levels)
        if levels.ndim != 2 or levels.size == 0:
            raise InputError(f"levels must be a non-empty (ny, nx) array, got shape {levels.shape}")
        bad = ~np.isin(levels, (1, 2, 3))
        if bad.any():
            raise InputError(f"scene levels must be 1, 2 or 3, got value {levels[bad].flat[0]!r}")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"resolution must be positive [m/cell], got {self.resolution!r}")
        levels = levels.astype(np.uint8)
        levels.setflags(write=False)
        marking = None
        if self.marking is not None:
            marking = np.asarray(self.marking, dtype=np.float32)
            if marking.shape != levels.shape:
                raise InputError(
                    f"marking shape {marking.shape} does not match levels shape {levels.shape}"
                )
            if not (np.isfinite(marking).all() and marking.min() >= 0 and marking.max() <= 1):
                raise InputError("marking must hold paint coverage in [0, 1]")
            marking.setflags(write=False)
        obstacles = tuple(self.obstacles)
        if not all(isinstance(o, Obstacle) for o in obstacles):
            raise InputError("obstacles must be Obstacle instances")
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "marking", marking)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "resolution", float(self.resolution))

    @property
    def spec(self) -> GridSpec:
        """The grid's geometry."""
        return GridSpec(self.levels.shape, self.resolution, self.origin)

    def levels_with_obstacles(self) -> NDArray[np.uint8]:
        """``(ny, nx)`` uint8 copy of ``levels`` with obstacle footprints set to 1 (impossible).

        A cell belongs to a footprint when its centre lies inside the obstacle's base.
        """
        out = self.levels.copy()
        x, y = self.spec.cell_centres()
        for obstacle in self.obstacles:
            out[obstacle.footprint(x, y)] = 1
        return out

    def level_at(self, xy: NDArray[np.float64]) -> NDArray[np.uint8]:
        """Ground level under world points, 0 outside the map (obstacles ignored).

        Args:
            xy: ``(N, 2)`` points, columns (x, y) [m], base frame; NaN rows count as outside.

        Returns:
            ``(N,)`` uint8 levels.
        """
        cells, inside = self.cell_index(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        out = np.zeros(len(cells), dtype=np.uint8)
        out[inside] = self.levels[cells[inside, 1], cells[inside, 0]]
        return out

    def cell_index(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """Map cells under world points.

        Args:
            xy: ``(N, 2)`` float64 points, columns (x, y) [m]; NaN rows allowed.

        Returns:
            ``(cells, inside)``: ``(N, 2)`` int64 cell indices (ix, iy) (floor), and ``(N,)``
            bool, True where the point is finite and inside the map (elsewhere the cell index
            is meaningless).
        """
        ny, nx = self.levels.shape
        finite = np.isfinite(xy).all(axis=1)
        cells = np.zeros((len(xy), 2), dtype=np.int64)
        cells[finite] = np.floor((xy[finite] - self.origin) / self.resolution)
        inside = (
            finite
            & (cells[:, 0] >= 0)
            & (cells[:, 0] < nx)
            & (cells[:, 1] >= 0)
            & (cells[:, 1] < ny)
        )
        return cells, inside
