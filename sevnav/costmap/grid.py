"""The metric bird's-eye cost grid, in Nav2 conventions.

Convention:
    * ``cost[iy, ix]``: row = y, column = x (Nav2 ``getIndex``).
    * ``origin`` is the world (x, y) [m] of the outer corner of cell (0, 0); the centre of cell
      ``(ix, iy)`` is ``origin + (i + 0.5) * resolution``.
    * world → cell uses ``floor`` (not ``round``).
    * ``xy`` arrays have columns (x, y) [m]; ``ixy`` arrays have columns (ix, iy).
    * Cost is float32, lower is better, severity cost in [0, 1]; unknown cells are NaN;
      lethal cells are flagged in ``lethal`` (their ``cost`` keeps the severity value; planners
      never enter them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.errors import InputError
from sevnav.files import open_atomic

__all__ = ["DEFAULT_GRID", "Costmap", "GridSpec"]

_DEFAULT_RESOLUTION = 0.1
_DEFAULT_X_RANGE = (0.0, 20.0)
_DEFAULT_Y_RANGE = (-10.0, 10.0)


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a grid: size, resolution and origin.

    Attributes:
        shape: ``(ny, nx)`` cells.
        resolution: Cell edge [m/cell].
        origin: World ``(x, y)`` [m] of the outer corner of cell (0, 0).
    """

    shape: tuple[int, int]
    resolution: float
    origin: tuple[float, float]

    @classmethod
    def from_ranges(
        cls,
        resolution: float = _DEFAULT_RESOLUTION,
        x_range: tuple[float, float] = _DEFAULT_X_RANGE,
        y_range: tuple[float, float] = _DEFAULT_Y_RANGE,
    ) -> GridSpec:
        """Build the spec covering ``x_range`` × ``y_range`` [m] with square cells.

        The defaults are :data:`DEFAULT_GRID`'s.

        Example:
            >>> GridSpec.from_ranges(0.5, (0.0, 2.0), (-1.0, 1.0))
            GridSpec(shape=(4, 4), resolution=0.5, origin=(0.0, -1.0))
        """
        if not (np.isfinite(resolution) and resolution > 0):
            raise InputError(f"resolution must be a positive number of metres, got {resolution!r}")
        for name, (lo, hi) in (("x_range", x_range), ("y_range", y_range)):
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise InputError(f"{name} must be (low, high) with high > low [m], got {(lo, hi)}")
        nx = int(round((x_range[1] - x_range[0]) / resolution))
        ny = int(round((y_range[1] - y_range[0]) / resolution))
        if nx < 1 or ny < 1:
            raise InputError(
                f"grid of {x_range} x {y_range} m at {resolution} m/cell has no cells; "
                "use a finer resolution"
            )
        return cls((ny, nx), float(resolution), (float(x_range[0]), float(y_range[0])))

    @property
    def x_range(self) -> tuple[float, float]:
        """``(x_min, x_max)`` [m] the grid covers: its outer cell edges along x."""
        return self.origin[0], self.origin[0] + self.shape[1] * self.resolution

    @property
    def y_range(self) -> tuple[float, float]:
        """``(y_min, y_max)`` [m] the grid covers: its outer cell edges along y."""
        return self.origin[1], self.origin[1] + self.shape[0] * self.resolution

    def cell_centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World coordinates of every cell centre.

        Returns:
            ``(x, y)``, each ``(ny, nx)`` float64 [m], indexed ``[iy, ix]``.
        """
        ny, nx = self.shape
        xs = self.origin[0] + (np.arange(nx) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(ny) + 0.5) * self.resolution
        x, y = np.meshgrid(xs, ys)
        return x, y


DEFAULT_GRID = GridSpec.from_ranges(_DEFAULT_RESOLUTION, _DEFAULT_X_RANGE, _DEFAULT_Y_RANGE)
"""The default single-frame grid of every part: 0.1 m cells, x ∈ [0, 20) m, y ∈ [-10, 10) m.

Base frame (x forward, y left), 200 × 200 cells. ``GroundProjector``, the commands, the replay
environment and the grid metrics default to it; ``DEFAULT_GRID.x_range`` /
``DEFAULT_GRID.y_range`` give the ranges back exactly.
"""


def _as_xy(xy: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(xy, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name} must have shape (N, 2) with columns (x, y), got {arr.shape}")
    return arr


@dataclass(frozen=True, eq=False)
class Costmap:
    """A severity cost grid with its lethal mask and geometry.

    Attributes:
        cost: ``(ny, nx)`` float32 severity cost in [0, 1], lower is better; NaN = unknown.
        lethal: ``(ny, nx)`` bool, True where the cell must never be entered.
        resolution: Cell edge [m/cell].
        origin: World ``(x, y)`` [m] of the outer corner of cell (0, 0).
        frame_id: Name of the frame the grid lives in (``base_link`` for a single frame).
    """

    cost: NDArray[np.float32]
    lethal: NDArray[np.bool_]
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    frame_id: str = "base_link"
    _spec: GridSpec = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Own copies: the arrays are frozen, and the caller's arrays must stay writable.
        cost = np.array(self.cost, dtype=np.float32)
        lethal = np.array(self.lethal, dtype=bool)
        if cost.ndim != 2:
            raise InputError(f"cost must be a 2-D (ny, nx) array, got shape {cost.shape}")
        if lethal.shape != cost.shape:
            raise InputError(
                f"lethal mask shape {lethal.shape} does not match cost shape {cost.shape}"
            )
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"resolution must be positive [m/cell], got {self.resolution!r}")
        finite = cost[np.isfinite(cost)]
        if finite.size and (finite.min() < 0.0):
            raise InputError(f"cost must be >= 0 (lower is better), got minimum {finite.min()}")
        if np.isinf(cost).any():
            raise InputError("cost contains infinite values; use NaN for unknown and `lethal`")
        origin = (float(self.origin[0]), float(self.origin[1]))
        cost.setflags(write=False)
        lethal.setflags(write=False)
        object.__setattr__(self, "cost", cost)
        object.__setattr__(self, "lethal", lethal)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "_spec", GridSpec(cost.shape, self.resolution, origin))

    # -- geometry ---------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)`` [cells]."""
        return self._spec.shape

    @property
    def spec(self) -> GridSpec:
        """The grid's geometry."""
        return self._spec

    @property
    def known(self) -> NDArray[np.bool_]:
        """``(ny, nx)`` bool, True where the cost is observed (not NaN)."""
        return np.isfinite(self.cost)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` [m] of the grid's outer edges."""
        ny, nx = self.shape
        x0, y0 = self.origin
        return (x0, x0 + nx * self.resolution, y0, y0 + ny * self.resolution)

    def world_to_map(self, xy: ArrayLike) -> NDArray[np.int64]:
        """Cell indices of world points (floor), whether or not they lie inside the grid.

        Args:
            xy: ``(N, 2)`` or ``(2,)`` world points, columns (x, y) [m].

        Returns:
            ``(N, 2)`` int64, columns (ix, iy). Use :meth:`contains` to test for inside.

        Example:
            >>> cm = Costmap(np.zeros((2, 3)), np.zeros((2, 3), bool), 0.5, origin=(1.0, -0.5))
            >>> cm.world_to_map([[1.6, 0.2]]).tolist()
            [[1, 1]]
        """
        pts = _as_xy(xy, "xy")
        return np.floor((pts - np.asarray(self.origin)) / self.resolution).astype(np.int64)

    def map_to_world(self, ixy: ArrayLike) -> NDArray[np.float64]:
        """World coordinates of cell centres.

        Args:
            ixy: ``(N, 2)`` or ``(2,)`` cell indices, columns (ix, iy).

        Returns:
            ``(N, 2)`` float64 cell centres, columns (x, y) [m].

        Example:
            >>> cm = Costmap(np.zeros((2, 3)), np.zeros((2, 3), bool), 0.5, origin=(1.0, -0.5))
            >>> cm.map_to_world([[2, 0]]).tolist()
            [[2.25, -0.25]]
        """
        idx = _as_xy(ixy, "ixy")
        return np.asarray(self.origin) + (idx + 0.5) * self.resolution

    def contains(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)`` bool: whether each world point (x, y) [m] falls inside the grid."""
        ixy = self.world_to_map(xy)
        ny, nx = self.shape
        return (ixy[:, 0] >= 0) & (ixy[:, 0] < nx) & (ixy[:, 1] >= 0) & (ixy[:, 1] < ny)

    def cost_at(self, xy: ArrayLike) -> NDArray[np.float32]:
        """Cost of the cells under world points.

        Args:
            xy: ``(N, 2)`` or ``(2,)`` world points, columns (x, y) [m].

        Returns:
            ``(N,)`` float32 cost; NaN for unknown cells and points outside the grid.
        """
        ixy = self.world_to_map(xy)
        inside = self.contains(xy)
        out = np.full(len(ixy), np.nan, dtype=np.float32)
        out[inside] = self.cost[ixy[inside, 1], ixy[inside, 0]]
        return out

    def lethal_at(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)`` bool: whether world points (x, y) [m] fall in lethal cells (False outside)."""
        ixy = self.world_to_map(xy)
        inside = self.contains(xy)
        out = np.zeros(len(ixy), dtype=bool)
        out[inside] = self.lethal[ixy[inside, 1], ixy[inside, 0]]
        return out

    def with_cost(self, cost: ArrayLike, lethal: ArrayLike | None = None) -> Costmap:
        """A copy with a new cost layer (and optionally lethal mask) on the same geometry."""
        return Costmap(
            np.asarray(cost, dtype=np.float32),
            self.lethal if lethal is None else np.asarray(lethal, dtype=bool),
            self.resolution,
            self.origin,
            self.frame_id,
        )

    # -- files --------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the costmap to a ``.npz`` file atomically and return its path."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        with open_atomic(path, "wb") as f:
            np.savez_compressed(
                f,
                cost=self.cost,
                lethal=self.lethal,
                resolution=np.float64(self.resolution),
                origin=np.asarray(self.origin, dtype=np.float64),
                frame_id=np.asarray(self.frame_id),
            )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Costmap:
        """Read a costmap written by :meth:`save`.

        Raises:
            FileNotFoundError: The file does not exist.
            ValueError: The file is not a sevnav costmap.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"costmap file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(
                    data["cost"],
                    data["lethal"],
                    float(data["resolution"]),
                    tuple(data["origin"].tolist()),
                    str(data["frame_id"]),
                )
        except (KeyError, OSError, ValueError) as exc:
            raise InputError(f"{path} is not a sevnav costmap .npz file ({exc})") from exc
