"""Grid metrics of a prediction: what the planner gets wrong on the ground, pooled over frames.

Pixel metrics (R, P, RMSE) are dominated by sky and walls; the planner needs the ground, and
most of all the obstacles where they meet it. Two cell counts on the costmap grid measure that:

* ``far_lethal``: of the ground-truth level-2/3 cells whose centre has x in ``far_band``
  (default [10, 20) m), the share the predicted costmap makes lethal (free road turned into a
  wall far ahead);
* ``near_missed``: of the ground-truth level-1 cells whose centre has x in ``near_band``
  (default [3, 10) m), the share the predicted costmap does *not* make lethal (obstacles the
  planner would drive into).

Cells are pooled over all frames (a sum of counts, not a mean of per-frame shares); a share is
NaN when its band holds no ground-truth cell (JSON writers turn NaN into ``null``). The ground
truth is ``GroundProjector.project_labels`` of the label map, the prediction
``GroundProjector.costmap(probs)`` with its default lethal rule, both with the same projector.
Only the x coordinate of the centre decides the band; y is the whole grid width.

With the frames' class maps, :class:`ProjectedGridMetrics` also splits both counts by the
dataset class of each ground-truth cell (``project_labels`` of the class map): which obstacles
the planner would drive into, and which free ground it loses.

Convention:
    Grid ``[iy, ix]``, origin = outer corner of cell (0, 0) in the base frame (x forward,
    y left) [m] (``sevnav.costmap.grid``). Bands are half-open ``[low, high)`` [m].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import DEFAULT_GRID, CameraModel, Costmap, GroundProjector
from sevnav.errors import InputError

__all__ = [
    "FAR_BAND",
    "GRID_COUNT_KEYS",
    "GRID_METRIC_KEYS",
    "NEAR_BAND",
    "ClassGridCounts",
    "GridCounts",
    "GridMetrics",
    "ProjectedGridMetrics",
    "class_grid_counts",
    "grid_counts",
]

GRID_METRIC_KEYS = ("far_lethal", "near_missed")
"""Keys of :meth:`GridMetrics.compute`, in the order they are reported."""

FAR_BAND = (10.0, 20.0)
"""x band [m] of ``far_lethal``: half-open ``[10, 20)``."""

NEAR_BAND = (3.0, 10.0)
"""x band [m] of ``near_missed``: half-open ``[3, 10)``."""

GridCounts = tuple[int, int, int, int]
"""``(far_free, far_lethal, near_impossible, near_missed)`` cell counts of one frame."""

GRID_COUNT_KEYS = (
    "far_free_cells",
    "far_lethal_cells",
    "near_impossible_cells",
    "near_missed_cells",
)
"""Names of the :data:`GridCounts` fields (the benchmark's CSV columns), in order."""


def _check_band(name: str, band: tuple[float, float]) -> tuple[float, float]:
    lo, hi = float(band[0]), float(band[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"{name} must be (low, high) [m] with low < high, got {band!r}")
    return lo, hi


def grid_counts(
    gt_levels: ArrayLike,
    costmap: Costmap,
    *,
    far_band: tuple[float, float] = FAR_BAND,
    near_band: tuple[float, float] = NEAR_BAND,
) -> GridCounts:
    """The four cell counts of one frame.

    Args:
        gt_levels: ``(ny, nx)`` uint8 ground-truth levels on the grid (0 unknown, 1 impossible,
            2 possible, 3 preferable), e.g. ``GroundProjector.project_labels(levels)``.
        costmap: The predicted costmap on the same grid (its geometry places the cells).
        far_band: ``[low, high)`` x band [m] of the far free cells.
        near_band: ``[low, high)`` x band [m] of the near impossible cells.

    Returns:
        ``(far_free, far_lethal, near_impossible, near_missed)``: ground-truth level-2/3 cells
        in the far band and how many of them the prediction makes lethal; ground-truth level-1
        cells in the near band and how many of them it does not make lethal.

    Raises:
        ValueError: ``gt_levels`` is not a uint8 grid of the costmap's shape, or a bad band.

    Example:
        >>> from sevnav.costmap import Costmap
        >>> lethal = np.array([[False, True, True]])
        >>> cm = Costmap(np.zeros((1, 3), np.float32), lethal, 5.0, (0.0, 0.0))
        >>> grid_counts(np.array([[1, 1, 2]], np.uint8), cm)  # centres x = 2.5, 7.5, 12.5 m
        (1, 1, 1, 0)
    """
    free, lethal, impossible, missed = _cell_masks(gt_levels, costmap, far_band, near_band)
    return int(free.sum()), int(lethal.sum()), int(impossible.sum()), int(missed.sum())


def _cell_masks(
    gt_levels: ArrayLike,
    costmap: Costmap,
    far_band: tuple[float, float],
    near_band: tuple[float, float],
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """``(ny, nx)`` masks of the cells that :data:`GridCounts` counts, in its order.

    Raises:
        ValueError: ``gt_levels`` is not a uint8 grid of the costmap's shape, or a bad band.
    """
    levels = np.asarray(gt_levels)
    if levels.shape != costmap.shape:
        raise InputError(
            f"ground-truth level grid has shape {levels.shape}, the costmap {costmap.shape}"
        )
    if levels.dtype != np.uint8:
        raise InputError(f"ground-truth levels must be uint8 (0..3), got {levels.dtype}")
    far_lo, far_hi = _check_band("far_band", far_band)
    near_lo, near_hi = _check_band("near_band", near_band)
    x_centres = costmap.origin[0] + (np.arange(costmap.shape[1]) + 0.5) * costmap.resolution
    far_cols = (x_centres >= far_lo) & (x_centres < far_hi)
    near_cols = (x_centres >= near_lo) & (x_centres < near_hi)
    free = far_cols[None, :] & ((levels == 2) | (levels == 3))
    impossible = near_cols[None, :] & (levels == 1)
    return free, free & costmap.lethal, impossible, impossible & ~costmap.lethal


ClassGridCounts = dict[int, GridCounts]
"""Per dataset class index, the :data:`GridCounts` of the ground-truth cells of that class."""

_VOID_CLASS = 255


def class_grid_counts(
    gt_levels: ArrayLike,
    gt_classes: ArrayLike,
    costmap: Costmap,
    *,
    far_band: tuple[float, float] = FAR_BAND,
    near_band: tuple[float, float] = NEAR_BAND,
) -> ClassGridCounts:
    """:func:`grid_counts` of one frame, split by the ground-truth class of each cell.

    Args:
        gt_levels: ``(ny, nx)`` uint8 ground-truth levels on the grid (0 unknown, 1..3).
        gt_classes: ``(ny, nx)`` uint8 ground-truth dataset class index on the grid, 255 void
            (e.g. ``GroundProjector.project_labels(frame.classes)``). Cells whose class is void
            or whose level is unknown are not counted.
        costmap: The predicted costmap on the same grid.
        far_band: ``[low, high)`` x band [m] of the far free cells.
        near_band: ``[low, high)`` x band [m] of the near impossible cells.

    Returns:
        ``{class index: (far_free, far_lethal, near_impossible, near_missed)}`` for every class
        with a known-level cell on the grid; the counts of all classes sum to at most the
        frame's :func:`grid_counts` (void-class cells are left out).

    Raises:
        ValueError: Grids that do not fit the costmap, or a bad band.

    Example:
        >>> from sevnav.costmap import Costmap
        >>> cm = Costmap(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], bool), 5.0, (0, 0))
        >>> levels = np.array([[1, 1, 2]], np.uint8)  # centres x = 2.5, 7.5, 12.5 m
        >>> class_grid_counts(levels, np.array([[4, 7, 4]], np.uint8), cm)
        {4: (1, 1, 0, 0), 7: (0, 0, 1, 1)}
    """
    classes = np.asarray(gt_classes)
    if classes.shape != np.shape(gt_levels):
        raise InputError(
            f"ground-truth class grid has shape {classes.shape}, "
            f"the level grid {np.shape(gt_levels)}"
        )
    if classes.dtype != np.uint8:
        raise InputError(f"ground-truth classes must be uint8 (255 void), got {classes.dtype}")
    masks = _cell_masks(gt_levels, costmap, far_band, near_band)
    known = (np.asarray(gt_levels) > 0) & (classes != _VOID_CLASS)
    free, lethal, impossible, missed = (
        np.bincount(classes[m & known], minlength=256) for m in masks
    )
    return {
        int(c): (int(free[c]), int(lethal[c]), int(impossible[c]), int(missed[c]))
        for c in np.unique(classes[known])
    }


class GridMetrics:
    """Accumulates ``far_lethal`` and ``near_missed`` over frames (cells pooled).

    Args:
        far_band: ``[low, high)`` x band [m] of the far free cells.
        near_band: ``[low, high)`` x band [m] of the near impossible cells.

    Example:
        >>> from sevnav.costmap import Costmap
        >>> cm = Costmap(np.zeros((1, 3), np.float32), np.array([[0, 1, 1]], bool), 5.0, (0, 0))
        >>> m = GridMetrics()
        >>> m.update(np.array([[1, 1, 2]], np.uint8), cm)
        >>> m.compute()
        {'far_lethal': 1.0, 'near_missed': 0.0}
    """

    def __init__(
        self,
        *,
        far_band: tuple[float, float] = FAR_BAND,
        near_band: tuple[float, float] = NEAR_BAND,
    ) -> None:
        self.far_band = _check_band("far_band", far_band)
        self.near_band = _check_band("near_band", near_band)
        self.far_free = 0
        self.far_lethal = 0
        self.near_impossible = 0
        self.near_missed = 0
        self.n_frames = 0

    def add_counts(self, counts: Sequence[int]) -> None:
        """Add the counts of one frame (see :func:`grid_counts`)."""
        far_free, far_lethal, near_impossible, near_missed = (int(c) for c in counts)
        if not (0 <= far_lethal <= far_free and 0 <= near_missed <= near_impossible):
            raise InputError(f"inconsistent grid counts {tuple(counts)}")
        self.far_free += far_free
        self.far_lethal += far_lethal
        self.near_impossible += near_impossible
        self.near_missed += near_missed
        self.n_frames += 1

    def merge(self, other: GridMetrics) -> None:
        """Add the counts ``other`` accumulated (e.g. over another chunk of frames).

        Raises:
            ValueError: ``other`` counts other bands.
        """
        if (other.far_band, other.near_band) != (self.far_band, self.near_band):
            raise InputError(
                f"cannot merge grid metrics of bands {other.far_band}, {other.near_band} into "
                f"{self.far_band}, {self.near_band}"
            )
        self.far_free += other.far_free
        self.far_lethal += other.far_lethal
        self.near_impossible += other.near_impossible
        self.near_missed += other.near_missed
        self.n_frames += other.n_frames

    def update(self, gt_levels: ArrayLike, costmap: Costmap) -> None:
        """Add one frame: its ground-truth level grid and the predicted costmap on that grid.

        Args:
            gt_levels: ``(ny, nx)`` uint8 ground-truth levels (0 unknown, 1..3).
            costmap: The predicted costmap, same shape.
        """
        self.add_counts(
            grid_counts(gt_levels, costmap, far_band=self.far_band, near_band=self.near_band)
        )

    def compute(self) -> dict[str, float]:
        """``{"far_lethal", "near_missed"}``: fractions in [0, 1], NaN where a band is empty."""
        return {
            "far_lethal": self.far_lethal / self.far_free if self.far_free else math.nan,
            "near_missed": (
                self.near_missed / self.near_impossible if self.near_impossible else math.nan
            ),
        }


class ProjectedGridMetrics:
    """:class:`GridMetrics` fed with image-space labels and probabilities.

    Each frame is projected on the grid with the camera for its image size (one
    :class:`~sevnav.costmap.GroundProjector` per size, built once): ground truth by
    ``project_labels``, prediction by ``costmap(probs)`` with the default lethal rule. Frames
    given with their class maps are also counted per class (:meth:`compute_per_class`).

    Args:
        camera_for_size: The camera of frames of a given ``(height, width)`` [px], e.g.
            ``functools.partial(default_camera, "camvid")``.
        resolution: Cell edge [m/cell].
        x_range: Grid extent forward ``(low, high)`` [m].
        y_range: Grid extent left ``(low, high)`` [m].
    """

    def __init__(
        self,
        camera_for_size: Callable[[tuple[int, int]], CameraModel],
        *,
        resolution: float = DEFAULT_GRID.resolution,
        x_range: tuple[float, float] = DEFAULT_GRID.x_range,
        y_range: tuple[float, float] = DEFAULT_GRID.y_range,
    ) -> None:
        self.camera_for_size = camera_for_size
        self.resolution = float(resolution)
        self.x_range = x_range
        self.y_range = y_range
        self.metrics = GridMetrics()
        self.per_class: dict[int, GridMetrics] = {}
        self._projectors: dict[tuple[int, int], GroundProjector] = {}

    def empty_like(self) -> ProjectedGridMetrics:
        """A new accumulator with no frames, the same grid, sharing this one's projectors."""
        fresh = ProjectedGridMetrics(
            self.camera_for_size,
            resolution=self.resolution,
            x_range=self.x_range,
            y_range=self.y_range,
        )
        fresh._projectors = self._projectors
        return fresh

    def merge(self, other: ProjectedGridMetrics) -> None:
        """Add the counts ``other`` accumulated, overall and per class (exact: integers)."""
        self.metrics.merge(other.metrics)
        for c, m in other.per_class.items():
            self.per_class.setdefault(c, GridMetrics()).merge(m)

    def __getstate__(self) -> dict[str, object]:
        state = dict(self.__dict__)
        state["_projectors"] = {}  # a cache: rebuilt where the object is used
        return state

    def projector(self, image_size: tuple[int, int]) -> GroundProjector:
        """The projector of frames of ``image_size = (h, w)`` [px] (built once per size)."""
        size = (int(image_size[0]), int(image_size[1]))
        if size not in self._projectors:
            self._projectors[size] = GroundProjector(
                self.camera_for_size(size), self.resolution, self.x_range, self.y_range
            )
        return self._projectors[size]

    def update(
        self,
        levels: NDArray[np.uint8],
        probs: ArrayLike,
        classes: NDArray[np.uint8] | None = None,
    ) -> None:
        """Add one frame.

        Args:
            levels: ``(H, W)`` uint8 ground-truth levels (0 void, 1..3).
            probs: ``(3, H, W)`` float probabilities [impossible, possible, preferable] at the
                same size.
            classes: ``(H, W)`` uint8 dataset class map (255 void), or None: the frame is then
                left out of the per-class counts.
        """
        projector = self.projector(np.shape(levels))
        gt = projector.project_labels(levels)
        costmap = projector.costmap(probs)
        self.metrics.update(gt, costmap)
        if classes is None:
            return
        counts = class_grid_counts(
            gt,
            projector.project_labels(classes),
            costmap,
            far_band=self.metrics.far_band,
            near_band=self.metrics.near_band,
        )
        for c, frame_counts in counts.items():
            self.per_class.setdefault(c, GridMetrics()).add_counts(frame_counts)

    def compute(self) -> dict[str, float]:
        """See :meth:`GridMetrics.compute`."""
        return self.metrics.compute()

    def compute_per_class(self, class_names: Sequence[str]) -> dict[str, dict[str, float | int]]:
        """Per dataset class, its cells and grid metrics, in class order.

        Args:
            class_names: Name of each class index.

        Returns:
            ``{name: {"far_free_cells", "far_lethal", "near_impossible_cells", "near_missed"}}``
            for the classes that had a ground-truth cell: the cell counts, and the shares of
            :meth:`GridMetrics.compute` (NaN where the class has no cell in the band).

        Raises:
            ValueError: A class index beyond ``class_names``.
        """
        out: dict[str, dict[str, float | int]] = {}
        for c in sorted(self.per_class):
            if c >= len(class_names):
                raise InputError(f"class index {c} on the grid, but only {len(class_names)} names")
            m = self.per_class[c]
            shares = m.compute()
            out[class_names[c]] = {
                "far_free_cells": m.far_free,
                "far_lethal": shares["far_lethal"],
                "near_impossible_cells": m.near_impossible,
                "near_missed": shares["near_missed"],
            }
        return out
