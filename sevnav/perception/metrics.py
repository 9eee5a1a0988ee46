"""Driveability metrics of the paper, summed per pixel over a whole dataset (reference §4).

Over the valid (non-void) ground-truth pixels of all images, with ranks 1, 2, 3:

* ``R``  red recall:       Σ[gt=1 ∧ pred=1] / Σ[gt=1]
* ``Rw`` weighted R:       Σ w[gt=1 ∧ pred=1] / Σ w[gt=1]
* ``P``  green precision:  Σ[gt=3 ∧ pred=3] / Σ[pred=3]
* ``Pw`` weighted P:       Σ w[gt=3 ∧ pred=3] / Σ w[pred=3]
* ``MS`` mistake severity: mean over misclassified pixels of (|pred − gt| − 1) / (2 − 1), i.e. the
  share of errors that confuse impossible with preferable
* ``RMSE``:                √(mean (pred − gt)²) in rank units

``w`` is the LW map of the ground truth normalised to (0.1, 1), as in the paper's evaluation.
Sums are global (not a mean of per-image ratios). A ratio whose denominator is 0 is NaN.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.perception.loss_weights import EVAL_RANGE, loss_weight_map

__all__ = ["DriveabilityMetrics"]


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 else math.nan


class DriveabilityMetrics:
    """Accumulates per-pixel sums over a dataset; :meth:`compute` gives R, Rw, P, Pw, MS, RMSE.

    Example:
        >>> m = DriveabilityMetrics()
        >>> gt = np.array([[1, 1, 3, 0]], np.uint8)
        >>> m.update(np.array([[1, 3, 3, 2]], np.uint8), gt, weights=np.ones((1, 4)))
        >>> r = m.compute()
        >>> r["R"], r["P"], r["MS"], r["n_pixels"]
        (0.5, 0.5, 1.0, 3)
    """

    def __init__(self) -> None:
        self.n_images = 0
        self.n_pixels = 0
        self._red_hit = 0  # Σ[gt=1 ∧ pred=1]
        self._red_gt = 0  # Σ[gt=1]
        self._green_hit = 0  # Σ[gt=3 ∧ pred=3]
        self._green_pred = 0  # Σ[pred=3]
        self._w_red_hit = 0.0
        self._w_red_gt = 0.0
        self._w_green_hit = 0.0
        self._w_green_pred = 0.0
        self._errors = 0  # Σ[pred≠gt]
        self._severe = 0  # Σ[|pred−gt| = 2]
        self._sq_error = 0  # Σ (pred−gt)²

    @staticmethod
    def _check(
        pred_levels: NDArray[np.integer],
        gt_levels: NDArray[np.integer],
        weights: NDArray[np.floating] | None,
    ) -> None:
        for name, a in (("pred_levels", pred_levels), ("gt_levels", gt_levels)):
            if not isinstance(a, np.ndarray) or a.ndim != 2 or a.dtype.kind not in "iu":
                desc = (a.shape, a.dtype) if isinstance(a, np.ndarray) else type(a).__name__
                raise InputError(f"{name} must be an (H, W) integer (uint8) array, got {desc}")
        if pred_levels.shape != gt_levels.shape:
            raise InputError(
                f"pred_levels {pred_levels.shape} and gt_levels {gt_levels.shape} differ in shape"
            )
        if pred_levels.size and (pred_levels.min() < 1 or pred_levels.max() > 3):
            raise InputError(
                f"pred_levels must hold 1..3, got range [{pred_levels.min()}, {pred_levels.max()}]"
            )
        if gt_levels.size and (gt_levels.min() < 0 or gt_levels.max() > 3):
            raise InputError(
                f"gt_levels must hold 0 (void)..3, got range [{gt_levels.min()}, {gt_levels.max()}]"
            )
        if weights is not None and np.shape(weights) != gt_levels.shape:
            raise InputError(
                f"weights must have the labels' shape {gt_levels.shape}, got {np.shape(weights)}"
            )

    def update(
        self,
        pred_levels: NDArray[np.integer],
        gt_levels: NDArray[np.integer],
        weights: NDArray[np.floating] | None = None,
    ) -> None:
        """Add one image.

        Args:
            pred_levels: ``(H, W)`` uint8 predicted levels 1..3.
            gt_levels: ``(H, W)`` uint8 ground-truth levels, 0 = void (excluded).
            weights: ``(H, W)`` weights of Rw / Pw; None computes the paper's
                ``loss_weight_map(gt_levels, (0.1, 1.0))``.

        Raises:
            ValueError: Shapes, dtypes or values outside the stated ranges, or non-finite
                weights on valid pixels.
        """
        self._check(pred_levels, gt_levels, weights)
        if weights is None:
            weights = loss_weight_map(gt_levels, EVAL_RANGE)
        valid = gt_levels > 0
        pred = pred_levels[valid].astype(np.int64)
        gt = gt_levels[valid].astype(np.int64)
        w = np.asarray(weights, dtype=np.float64)[valid]
        if not np.isfinite(w).all():
            raise InputError("weights must be finite on valid (non-void) pixels")
        red_gt, green_pred = gt == 1, pred == 3
        red_hit, green_hit = red_gt & (pred == 1), green_pred & (gt == 3)
        diff = np.abs(pred - gt)
        self.n_images += 1
        self.n_pixels += int(gt.size)
        self._red_hit += int(red_hit.sum())
        self._red_gt += int(red_gt.sum())
        self._green_hit += int(green_hit.sum())
        self._green_pred += int(green_pred.sum())
        self._w_red_hit += float(w[red_hit].sum())
        self._w_red_gt += float(w[red_gt].sum())
        self._w_green_hit += float(w[green_hit].sum())
        self._w_green_pred += float(w[green_pred].sum())
        self._errors += int((diff > 0).sum())
        self._severe += int((diff == 2).sum())
        self._sq_error += int((diff * diff).sum())

    def merge(self, other: DriveabilityMetrics) -> None:
        """Add the sums ``other`` accumulated (e.g. over another chunk of the dataset).

        The counts add exactly; the weighted sums are float sums, so a merged result may differ
        from one accumulator fed every image in turn by float rounding only (~1e-15 relative).
        """
        for key, value in vars(other).items():
            setattr(self, key, getattr(self, key) + value)

    def compute(self) -> dict[str, float | int]:
        """The metrics over everything added so far.

        Returns:
            ``{"R", "Rw", "P", "Pw", "MS", "RMSE", "n_images", "n_pixels"}``: R, Rw, P, Pw and
            MS as fractions in [0, 1]; RMSE in rank units; NaN where a denominator is 0 (MS is
            NaN when no pixel is misclassified); the counts as ints.
        """
        return {
            "R": _ratio(self._red_hit, self._red_gt),
            "Rw": _ratio(self._w_red_hit, self._w_red_gt),
            "P": _ratio(self._green_hit, self._green_pred),
            "Pw": _ratio(self._w_green_hit, self._w_green_pred),
            "MS": _ratio(self._severe, self._errors),
            "RMSE": math.sqrt(self._sq_error / self.n_pixels) if self.n_pixels else math.nan,
            "n_images": self.n_images,
            "n_pixels": self.n_pixels,
        }
