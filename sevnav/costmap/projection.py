"""Inverse-perspective ground projection of per-pixel maps onto a metric bird's-eye grid.

Flat-ground assumption: every pixel below the horizon is taken to see the plane z = 0 of the
base frame. Obstacles with height therefore project long "shadows" away from the camera; that
errs on the safe side (their footprint grows, it never vanishes).

Per cell, the projector chooses by how many image pixels fall in it (their rays hit the ground
inside the cell):

* **many pixels (≥ 1)**: every one of them is aggregated — the cell value is their mean, and
  the cell is lethal when at least the cost model's ``lethal_share`` of them have
  ``P(impossible) ≥ lethal_probability``, so a thin obstacle near the robot cannot vanish in
  the average;
* **no pixel** (the cell is finer than a pixel, far away): the cell centre is projected into
  the image and the map is sampled there with bilinear interpolation (inverse mapping); the
  cell is lethal when the interpolated ``P(impossible) ≥ lethal_probability``;
* cells behind the camera, above the horizon, outside the image or beyond ``max_range`` are
  unknown (NaN; 0 in label grids).

All of this is a fixed linear map from pixels to cells, precomputed once as a sparse matrix;
each frame costs one sparse product per channel.

Convention:
    Grid ``[iy, ix]`` (row = y, column = x), origin = outer corner of cell (0, 0) in the base
    frame (x forward, y left) [m]; pixels ``(u, v) = (column, row)``. See ``grid.py``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap.camera import CameraModel
from sevnav.costmap.cost_model import CostModel, resolve_cost_model
from sevnav.costmap.grid import DEFAULT_GRID, Costmap, GridSpec
from sevnav.errors import InputError

__all__ = ["GroundProjector"]


class GroundProjector:
    """Projects image-aligned maps of one camera onto a fixed base-frame grid.

    Args:
        camera: The camera; inputs must have its ``image_size``.
        resolution: Cell edge [m/cell].
        x_range: ``(x_min, x_max)`` [m] of the grid, forward.
        y_range: ``(y_min, y_max)`` [m] of the grid, left.
        max_range: Cells whose centre is farther than this from the camera's ground point [m]
            are unknown (the flat-ground error grows with the square of distance); None = no limit.
        cost_model: Level costs and lethal rule (``lethal_share``, ``lethal_probability``) of
            :meth:`costmap` (default ``CostModel()``).

    Raises:
        ValueError: Invalid parameters, or the camera sees no ground inside the grid.

    Example:
        >>> cam = CameraModel.from_fov((240, 480), hfov_deg=60.0, height=1.2, pitch_deg=5.0)
        >>> proj = GroundProjector(cam)
        >>> proj.spec.shape
        (200, 200)
    """

    def __init__(
        self,
        camera: CameraModel,
        resolution: float = DEFAULT_GRID.resolution,
        x_range: tuple[float, float] = DEFAULT_GRID.x_range,
        y_range: tuple[float, float] = DEFAULT_GRID.y_range,
        *,
        max_range: float | None = None,
        cost_model: CostModel | None = None,
    ) -> None:
        if not isinstance(camera, CameraModel):
            raise InputError(f"camera must be a CameraModel, got {type(camera).__name__}")
        model = resolve_cost_model(cost_model)
        if max_range is not None and not (max_range > 0):
            raise InputError(f"max_range must be > 0 m or None, got {max_range!r}")
        self.camera = camera
        self.spec = GridSpec.from_ranges(resolution, x_range, y_range)
        self.cost_model = model
        self.max_range = max_range
        self._build()

    # -- precomputation -------------------------------------------------------------------------

    def _build(self) -> None:
        h, w = self.camera.image_size
        ny, nx = self.spec.shape
        n_cells = ny * nx
        res = self.spec.resolution
        ox, oy = self.spec.origin
        cam_xy = self.camera.base_from_camera[:2, 3]

        # Forward: which cell does each pixel's ground point fall in?
        vv, uu = np.mgrid[0:h, 0:w]
        ground = self.camera.pixels_to_ground(np.column_stack((uu.ravel(), vv.ravel())))
        with np.errstate(invalid="ignore"):
            ix = np.floor((ground[:, 0] - ox) / res)
            iy = np.floor((ground[:, 1] - oy) / res)
            hit = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        pix = np.flatnonzero(hit)
        pix_cell = (iy[hit] * nx + ix[hit]).astype(np.int64)
        counts = np.bincount(pix_cell, minlength=n_cells)

        # Inverse: where does each cell centre land in the image?
        cx, cy = self.spec.cell_centres()
        centres = np.column_stack((cx.ravel(), cy.ravel(), np.zeros(n_cells)))
        uv, in_front = self.camera.project(centres)
        with np.errstate(invalid="ignore"):
            inside = (
                in_front
                & (uv[:, 0] >= -0.5)
                & (uv[:, 0] <= w - 0.5)
                & (uv[:, 1] >= -0.5)
                & (uv[:, 1] <= h - 0.5)
            )
        if self.max_range is not None:
            dist = np.hypot(centres[:, 0] - cam_xy[0], centres[:, 1] - cam_xy[1])
            inside &= dist <= self.max_range
            far = np.hypot(ground[pix, 0] - cam_xy[0], ground[pix, 1] - cam_xy[1])
            keep = far <= self.max_range
            pix, pix_cell = pix[keep], pix_cell[keep]
            counts = np.bincount(pix_cell, minlength=n_cells)

        sampled = inside & (counts == 0)
        aggregated = counts > 0
        if not (sampled.any() or aggregated.any()):
            raise InputError(
                "the camera sees no ground inside the grid "
                f"(x {self.spec.origin[0]}..{self.spec.origin[0] + nx * res} m, "
                f"y {self.spec.origin[1]}..{self.spec.origin[1] + ny * res} m): check its height, "
                "pitch (positive looks down) and yaw"
            )

        # Rows of aggregated cells: mean of their pixels.
        rows = [pix_cell]
        cols = [pix]
        vals = [1.0 / counts[pix_cell]]
        # Rows of sampled cells: bilinear weights of the four neighbouring pixels.
        s_cells = np.flatnonzero(sampled)
        u = np.clip(uv[s_cells, 0], 0.0, w - 1.0)
        v = np.clip(uv[s_cells, 1], 0.0, h - 1.0)
        u0 = np.minimum(np.floor(u).astype(np.int64), w - 2 if w > 1 else 0)
        v0 = np.minimum(np.floor(v).astype(np.int64), h - 2 if h > 1 else 0)
        fu, fv = u - u0, v - v0
        du, dv = (1 if w > 1 else 0), (1 if h > 1 else 0)
        for ddu, ddv, weight in (
            (0, 0, (1 - fu) * (1 - fv)),
            (du, 0, fu * (1 - fv)),
            (0, dv, (1 - fu) * fv),
            (du, dv, fu * fv),
        ):
            rows.append(s_cells)
            cols.append((v0 + ddv) * w + (u0 + ddu))
            vals.append(weight)
        matrix = sp.coo_matrix(
            (np.concatenate(vals).astype(np.float32), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n_cells, h * w),
        ).tocsr()
        matrix.sum_duplicates()
        self._matrix = matrix
        self._known = (aggregated | sampled).reshape(ny, nx)
        # 1 in known cells, NaN elsewhere: one multiply marks unknown cells after a product.
        self._known_or_nan = np.where(self._known.ravel(), 1.0, np.nan).astype(np.float32)
        self._aggregated = aggregated.reshape(ny, nx)
        self._counts = counts.reshape(ny, nx).astype(np.int32)
        # Nearest pixel for label maps: the pixel under the cell centre, else the cell's pixel
        # nearest to the centre's projection (for cells whose centre falls just off the image).
        nearest = np.full(n_cells, -1, dtype=np.int64)
        ui = np.clip(np.rint(uv[inside, 0]), 0, w - 1).astype(np.int64)
        vi = np.clip(np.rint(uv[inside, 1]), 0, h - 1).astype(np.int64)
        nearest[inside] = vi * w + ui
        orphan = aggregated & ~inside
        if orphan.any():
            first = np.full(n_cells, -1, dtype=np.int64)
            first[pix_cell[::-1]] = pix[::-1]
            nearest[orphan] = first[orphan]
        self._nearest = nearest

    # -- properties -----------------------------------------------------------------------------

    @property
    def lethal_share(self) -> float:
        """Share of a cell's pixels that makes it lethal (the cost model's)."""
        return self.cost_model.lethal_share

    @property
    def lethal_prob(self) -> float:
        """Per-pixel ``P(impossible)`` threshold of the lethal rule (the cost model's)."""
        return self.cost_model.lethal_probability

    @property
    def image_size(self) -> tuple[int, int]:
        """``(height, width)`` [px] that inputs must have."""
        return self.camera.image_size

    @property
    def known(self) -> NDArray[np.bool_]:
        """``(ny, nx)`` bool: cells the camera observes (all others are unknown)."""
        return self._known

    @property
    def pixel_counts(self) -> NDArray[np.int32]:
        """``(ny, nx)`` int32: number of image pixels whose ground point falls in each cell."""
        return self._counts

    @property
    def aggregated(self) -> NDArray[np.bool_]:
        """``(ny, nx)`` bool: cells computed from their pixels (the rest known are sampled)."""
        return self._aggregated

    # -- per-frame projection -----------------------------------------------------------------

    def _check_image_shape(self, shape: tuple[int, ...], what: str) -> None:
        if tuple(shape) != self.image_size:
            raise InputError(
                f"{what} has image size {tuple(shape)} (h, w) but the camera expects "
                f"{self.image_size}; resize it or use camera.scaled_to({tuple(shape)})"
            )

    def project(self, values: ArrayLike) -> NDArray[np.float32]:
        """Project image-aligned values onto the grid (mean over pixels / bilinear sample).

        Args:
            values: ``(C, H, W)`` or ``(H, W)`` float values at the camera's image size
                (probabilities, expected driveability, ...).

        Returns:
            ``(C, ny, nx)`` or ``(ny, nx)`` float32; NaN in unknown cells.
        """
        arr = np.asarray(values)
        if arr.ndim not in (2, 3) or arr.size == 0:
            raise InputError(f"values must be (H, W) or (C, H, W), got shape {arr.shape}")
        if not np.issubdtype(arr.dtype, np.floating):
            if arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.integer):
                arr = arr.astype(np.float32)
            else:
                raise InputError(f"values must be numeric, got dtype {arr.dtype}")
        self._check_image_shape(arr.shape[-2:], "values")
        flat = np.ascontiguousarray(arr, dtype=np.float32).reshape(
            -1, arr.shape[-2] * arr.shape[-1]
        )
        ny, nx = self.spec.shape
        out = np.empty((flat.shape[0], ny * nx), dtype=np.float32)
        for c in range(flat.shape[0]):
            np.multiply(self._matrix @ flat[c], self._known_or_nan, out=out[c])
        planes = out.reshape(flat.shape[0], ny, nx)
        return planes[0] if arr.ndim == 2 else planes

    def project_labels(self, labels: ArrayLike) -> NDArray[np.uint8]:
        """Project a label map with nearest-pixel lookup (for ground-truth levels).

        Args:
            labels: ``(H, W)`` uint8 labels (levels: 0 void, 1, 2, 3) at the camera's image size.

        Returns:
            ``(ny, nx)`` uint8; 0 in unknown cells (and where the nearest pixel is void).
        """
        arr = np.asarray(labels)
        if arr.ndim != 2:
            raise InputError(f"labels must be a 2-D (H, W) map, got shape {arr.shape}")
        if arr.dtype != np.uint8:
            raise InputError(f"labels must be uint8, got {arr.dtype}")
        self._check_image_shape(arr.shape, "labels")
        flat = arr.ravel()
        out = np.zeros(self._nearest.shape, dtype=np.uint8)
        seen = self._nearest >= 0
        out[seen] = flat[self._nearest[seen]]
        return out.reshape(self.spec.shape)

    def costmap(
        self,
        probs: ArrayLike,
        frame_id: str = "base_link",
        *,
        cost_model: CostModel | None = None,
    ) -> Costmap:
        """Severity costmap of per-pixel driveability probabilities.

        Args:
            probs: ``(3, H, W)`` float probabilities [impossible, possible, preferable] at the
                camera's image size, each pixel summing to 1.
            frame_id: Frame name stored in the costmap.
            cost_model: Level costs and lethal rule; None = the projector's ``cost_model``.

        Returns:
            A :class:`Costmap`: cost ``Σ p·cost`` (``(3 − E) / 2`` with the default level costs)
            of the projected mean probabilities, NaN where unknown; lethal by the share rule
            (aggregated cells) or the interpolated probability (sampled cells).
        """
        model = self.cost_model if cost_model is None else resolve_cost_model(cost_model)
        threshold, min_share = model.lethal_probability, model.lethal_share
        p = np.asarray(probs, dtype=np.float32)
        if p.ndim != 3 or p.shape[0] != 3:
            raise InputError(
                f"probs must be (3, H, W) [impossible, possible, preferable], got shape {p.shape}"
            )
        self._check_image_shape(p.shape[1:], "probs")
        if not np.isfinite(p).all() or p.min() < -1e-4 or p.max() > 1 + 1e-4:
            raise InputError("probs must be finite probabilities in [0, 1]")
        grid = self.project(p)
        cost = model.severity(grid)
        share = self._matrix @ (p[0] >= threshold).astype(np.float32).ravel()
        share = share.reshape(self.spec.shape)
        with np.errstate(invalid="ignore"):
            lethal = np.where(self._aggregated, share >= min_share - 1e-6, grid[0] >= threshold)
        lethal &= self._known
        return Costmap(cost, lethal, self.spec.resolution, self.spec.origin, frame_id)
