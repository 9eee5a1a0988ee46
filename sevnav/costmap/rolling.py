"""A rolling odometry-frame grid that fuses successive single-frame observations.

Convention:
    * The window lives in the odometry frame (``frame_id`` ``"odom"``), axis-aligned, in the
      grid conventions of :mod:`sevnav.costmap.grid`. Its cells lie on the fixed lattice
      ``k · resolution`` of the odom frame, so the window moves by whole cells and a cell keeps
      its evidence while it stays inside (Nav2's rolling window; grid_map's ``move``).
    * Each update re-centres the window on the robot (to the nearest cell), then fuses the new
      observation. Cells uncovered by the move start unknown; cells that leave are forgotten.
    * The robot pose is ``(x, y, yaw)`` [m, m, rad] of ``base_link`` in odom:
      ``p_odom = (x, y) + R(yaw) · p_base`` (yaw = +90° maps base x onto odom y).
    * Observations are base-frame grids (``GridSpec``, e.g. a ``GroundProjector``'s): ``(3, ny,
      nx)`` probabilities [impossible, possible, preferable] with NaN = unseen, a per-cell
      weight (e.g. the number of image pixels in the cell; default 1 where seen) and a per-cell
      lethal share in [0, 1] (default: 1 where P(impossible) ≥ the cost model's
      ``lethal_probability``, else 0).
    * The lethal rule is the cost model's (:class:`~sevnav.costmap.CostModel`), the one the
      single-frame projection applies: :meth:`RollingCostmap.update_from_image` takes a frame's
      per-pixel probabilities and its ``GroundProjector`` and derives the lethal evidence by
      the projection's rule, so a fused cell is lethal where the weighted share of
      lethal evidence reaches ``lethal_share``; one frame fused alone gives the single-frame
      costmap's lethal cells.
    * Fusion is a weighted running mean with exponential forgetting: at every update all
      accumulated sums are multiplied by ``decay`` (per update, not per second; for a half-life
      of ``h`` seconds at ``f`` updates per second use ``decay = 0.5 ** (1 / (h · f))``), then
      ``Σw += w``, ``Σw·p += w·p``, ``Σw·l += w·l``. The fused probabilities are ``Σw·p / Σw``,
      the fused lethal share ``Σw·l / Σw``. A cell whose decayed weight falls below
      ``min_weight`` is forgotten (unknown again). Unknown is NaN, never 0.
    * Resampling into the window is a single inverse affine warp (``cv2.warpAffine``) of the
      weighted sums, so it is NaN-aware by construction: unseen cells carry weight 0.
      ``"nearest"`` samples one base cell per window cell; ``"linear"`` blends the weighted sums
      (normalised interpolation). Use base grids at least as fine as the window.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap.cost_model import DEFAULT_COST_MODEL, CostModel
from sevnav.costmap.grid import Costmap, GridSpec
from sevnav.costmap.projection import GroundProjector
from sevnav.errors import InputError

__all__ = ["RollingCostmap"]

_INTERPOLATION = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR}
_W, _L = 3, 4  # channels of the accumulator: 0..2 Σw·p, 3 Σw, 4 Σw·lethal
_SHARE_TOLERANCE = 1e-6  # the projection's: a mean of pixel indicators may round below a share


class RollingCostmap:
    """Odometry-frame window that fuses single-frame driveability grids as the robot moves.

    Args:
        size_m: Window size ``(width along x, height along y)`` [m].
        resolution: Cell edge [m/cell].
        decay: Factor in (0, 1] applied to all old evidence at each update (1 = never fades).
        cost_model: Level costs of the fused cost and the lethal rule (default ``CostModel()``):
            a cell is lethal where its fused lethal share is at least ``lethal_share``; the
            default lethal evidence is ``P(impossible) >= lethal_probability``. Give the model
            the single-frame costmaps were projected with.
        min_weight: Decayed weights below this [weight units] are forgotten, >= 0.
        interpolation: ``"nearest"`` or ``"linear"`` resampling of observations.
        frame_id: Name of the window's frame.

    With a ``GroundProjector`` ``proj`` and the per-pixel probabilities ``probs`` a frame's
    costmap was projected from, one frame is fused with ``rc.update_from_image(probs, proj,
    pose)``.

    Example:
        >>> spec = GridSpec.from_ranges(0.5, (0.0, 2.0), (-1.0, 1.0))
        >>> probs = np.zeros((3, 4, 4), np.float32); probs[2] = 1.0
        >>> rc = RollingCostmap((4.0, 4.0), 0.5)
        >>> rc.update(probs, spec, (0.0, 0.0, 0.0))
        >>> int(rc.window().known.sum())
        16
    """

    def __init__(
        self,
        size_m: tuple[float, float] = (20.0, 20.0),
        resolution: float = 0.1,
        *,
        decay: float = 0.9,
        cost_model: CostModel | None = None,
        min_weight: float = 1e-3,
        interpolation: str = "nearest",
        frame_id: str = "odom",
    ) -> None:
        if not (math.isfinite(resolution) and resolution > 0):
            raise InputError(f"resolution must be positive [m/cell], got {resolution!r}")
        nx, ny = (int(round(float(s) / resolution)) for s in size_m)
        if nx < 1 or ny < 1:
            raise InputError(f"size_m {size_m} holds no cell at {resolution} m/cell")
        if not 0.0 < decay <= 1.0:
            raise InputError(f"decay must be in (0, 1] per update, got {decay!r}")
        if cost_model is None:
            cost_model = DEFAULT_COST_MODEL
        elif not isinstance(cost_model, CostModel):
            raise InputError(f"cost_model must be a CostModel, got {type(cost_model).__name__}")
        if not (math.isfinite(min_weight) and min_weight >= 0.0):
            raise InputError(f"min_weight must be >= 0, got {min_weight!r}")
        if interpolation not in _INTERPOLATION:
            raise InputError(
                f"interpolation must be one of {sorted(_INTERPOLATION)}, got {interpolation!r}"
            )
        self.resolution = float(resolution)
        self.decay = float(decay)
        self.cost_model = cost_model
        self.min_weight = float(min_weight)
        self.interpolation = interpolation
        self.frame_id = frame_id
        self._shape = (ny, nx)
        self._acc = np.zeros((ny, nx, 5), dtype=np.float32)
        self._corner = self._corner_for(0.0, 0.0)

    # -- geometry -------------------------------------------------------------------------------

    @property
    def spec(self) -> GridSpec:
        """Current geometry of the window in the odom frame."""
        origin = (self._corner[0] * self.resolution, self._corner[1] * self.resolution)
        return GridSpec(self._shape, self.resolution, origin)

    def _corner_for(self, x: float, y: float) -> tuple[int, int]:
        """Lattice index of cell (0, 0) for a window centred on ``(x, y)`` [m]."""
        ny, nx = self._shape
        return (
            math.floor(x / self.resolution - nx / 2 + 0.5),
            math.floor(y / self.resolution - ny / 2 + 0.5),
        )

    def _recentre(self, x: float, y: float) -> None:
        new = self._corner_for(x, y)
        dx, dy = new[0] - self._corner[0], new[1] - self._corner[1]
        self._corner = new
        if dx == 0 and dy == 0:
            return
        ny, nx = self._shape
        moved = np.zeros_like(self._acc)
        if abs(dx) < nx and abs(dy) < ny:
            # new cell (i, j) is old cell (i + dx, j + dy)
            moved[max(0, -dy) : ny - max(0, dy), max(0, -dx) : nx - max(0, dx)] = self._acc[
                max(0, dy) : ny - max(0, -dy), max(0, dx) : nx - max(0, -dx)
            ]
        self._acc = moved

    def _window_to_base(
        self, spec: GridSpec, pose: tuple[float, float, float]
    ) -> NDArray[np.float64]:
        """2×3 affine from window pixel (ix, iy) to base-grid pixel (u, v), centres at integers."""
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        r, rb = self.resolution, spec.resolution
        ox, oy = self.spec.origin
        # odom cell centre: (ox + (i + 0.5)·r, oy + (j + 0.5)·r); base = R(−yaw)·(odom − t)
        tx, ty = ox + 0.5 * r - x, oy + 0.5 * r - y
        a = np.array([[c * r, s * r, c * tx + s * ty], [-s * r, c * r, -s * tx + c * ty]])
        a[:, 2] -= spec.origin
        return a / rb - np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])

    # -- fusion ---------------------------------------------------------------------------------

    def update(
        self,
        probs: ArrayLike,
        spec: GridSpec,
        pose: tuple[float, float, float],
        *,
        weight: ArrayLike | None = None,
        lethal: ArrayLike | None = None,
    ) -> None:
        """Fuse one base-frame observation taken at ``pose``.

        Args:
            probs: ``(3, ny, nx)`` float probabilities on ``spec`` (base frame), NaN = unseen.
            spec: Geometry of the observation grid in the base frame.
            pose: Robot pose ``(x, y, yaw)`` [m, m, rad] in the odom frame.
            weight: ``(ny, nx)`` weights >= 0 (e.g. pixel counts); default 1 where seen.
            lethal: ``(ny, nx)`` lethal share in [0, 1] or bool; default
                ``P(impossible) >= cost_model.lethal_probability``.

        Raises:
            ValueError: Shapes that do not match ``spec``, a non-finite pose, negative weights
                or lethal shares outside [0, 1].
        """
        values = np.asarray(pose, dtype=np.float64).ravel()
        if values.shape != (3,) or not np.isfinite(values).all():
            raise InputError(f"pose must be 3 finite numbers (x [m], y [m], yaw [rad]), got {pose}")
        x, y, yaw = (float(v) for v in values)
        src = self._observation(probs, spec, weight, lethal)
        self._recentre(x, y)
        ny, nx = self._shape
        warped = cv2.warpAffine(
            src,
            self._window_to_base(spec, (x, y, yaw)),
            (nx, ny),
            flags=_INTERPOLATION[self.interpolation] | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        # fade old evidence; forget cells whose faded weight drops below min_weight
        decay = np.float32(self.decay)
        keep = self._acc[..., _W] * decay >= np.float32(self.min_weight)
        self._acc *= np.where(keep, decay, np.float32(0.0))[..., None]
        self._acc += warped.reshape(self._acc.shape)

    def update_from_image(
        self, probs: ArrayLike, projector: GroundProjector, pose: tuple[float, float, float]
    ) -> None:
        """Fuse one camera frame by the single-frame projection's rule, taken at ``pose``.

        The frame's probabilities are projected by ``projector`` (its mean per cell), weighted by
        the pixels in each cell (at least 1), and each cell's lethal evidence is the share of its
        pixels with ``P(impossible) >= lethal_probability`` (cells that aggregate pixels) or
        whether the interpolated ``P(impossible)`` reaches it (cells finer than a pixel), as
        :meth:`GroundProjector.costmap` decides lethal cells with the same cost model.

        Args:
            probs: ``(3, H, W)`` per-pixel probabilities [impossible, possible, preferable] at
                the projector's image size: those the frame's costmap was projected from (the
                cautious ones with MC dropout).
            projector: The frame camera's ground projector (base frame).
            pose: Robot pose ``(x, y, yaw)`` [m, m, rad] in the odom frame.

        Raises:
            ValueError: ``probs`` not of the projector's image size, or a bad pose.
        """
        if not isinstance(projector, GroundProjector):
            raise InputError(f"projector must be a GroundProjector, got {type(projector).__name__}")
        p = np.asarray(probs, dtype=np.float32)
        if p.ndim != 3 or p.shape[0] != 3:
            raise InputError(f"probs must be (3, H, W), got shape {p.shape}")
        threshold = np.float32(self.cost_model.lethal_probability)
        grid = projector.project(p)
        with np.errstate(invalid="ignore"):
            sampled = (grid[0] >= threshold).astype(np.float32)
        share = np.where(projector.aggregated, projector.project(p[0] >= threshold), sampled)
        # the mean of ones may round above 1 in float32: clip to valid shares (NaN stays)
        share = np.clip(share, 0.0, 1.0)
        weight = np.maximum(projector.pixel_counts, 1)
        self.update(grid, projector.spec, pose, weight=weight, lethal=share)

    def _observation(
        self,
        probs: ArrayLike,
        spec: GridSpec,
        weight: ArrayLike | None,
        lethal: ArrayLike | None,
    ) -> NDArray[np.float32]:
        """``(ny, nx, 5)`` float32 weighted sums of one observation, 0 where unseen."""
        p = np.ascontiguousarray(probs, dtype=np.float32)
        shape = tuple(spec.shape)
        if p.shape != (3, *shape):
            raise InputError(
                f"probs must have shape (3, ny, nx) = {(3, *shape)} of the grid spec, got {p.shape}"
            )
        seen = np.isfinite(p[0] + p[1] + p[2])
        if weight is None:
            w = seen.astype(np.float32)
        else:
            w = np.asarray(weight, dtype=np.float32)
            if w.shape != shape or not np.isfinite(w).all() or (w < 0).any():
                raise InputError(f"weight must be finite, >= 0 and of shape {shape}")
            w = np.where(seen, w, np.float32(0.0))
        if lethal is None:
            share = (p[0] >= np.float32(self.cost_model.lethal_probability)).astype(np.float32)
        else:
            share = np.asarray(lethal, dtype=np.float32)
            if share.shape != shape:
                raise InputError(f"lethal must have shape {shape}, got {share.shape}")
            share = np.where(seen, share, np.float32(0.0))
            if not ((share >= 0.0) & (share <= 1.0)).all():
                raise InputError("lethal must hold shares in [0, 1] where the cell is seen")
        wp = np.where(seen, p, np.float32(0.0)) * w
        return cv2.merge([wp[0], wp[1], wp[2], w, w * share])

    def reset(self) -> None:
        """Forget all evidence (the window stays where it is)."""
        self._acc[...] = 0.0

    # -- read-out -------------------------------------------------------------------------------

    def weight(self) -> NDArray[np.float32]:
        """``(ny, nx)`` float32 accumulated (decayed) weight; 0 = unknown."""
        return self._acc[..., _W].copy()

    def probabilities(self) -> NDArray[np.float32]:
        """``(3, ny, nx)`` float32 fused probabilities; NaN where unknown."""
        w = self._acc[..., _W]
        known = w > 0
        out = np.full((3, *self._shape), np.nan, dtype=np.float32)
        out[:, known] = (self._acc[known, :_W] / w[known, None]).T
        return out

    def lethal_evidence(self) -> NDArray[np.float32]:
        """``(ny, nx)`` float32 fused lethal share in [0, 1]; NaN where unknown."""
        w = self._acc[..., _W]
        out = np.full(self._shape, np.nan, dtype=np.float32)
        known = w > 0
        out[known] = self._acc[known, _L] / w[known]
        return out

    def window(self) -> Costmap:
        """The current fused grid as a costmap in the odom frame.

        Returns:
            Costmap with the cost model's severity cost of the fused probabilities (``(3 − E) / 2``
            with the default level costs), lethal where the fused lethal share is at least the
            cost model's ``lethal_share`` (cost 1 there), NaN where unknown.
        """
        cost = self.cost_model.severity(self.probabilities())
        share = self.lethal_evidence()
        with np.errstate(invalid="ignore"):
            lethal = share >= np.float32(self.cost_model.lethal_share - _SHARE_TOLERANCE)
        cost = np.where(lethal, np.float32(1.0), np.clip(cost, 0.0, 1.0))
        spec = self.spec
        return Costmap(cost, lethal, self.resolution, spec.origin, self.frame_id)
