"""The loss-weight (LW) map: near-range, non-boundary pixels count most (reference §3).

Recipe, per label map of ``H × W`` pixels:

1. Roberts-cross edge magnitude of the level map (``skimage.filters.roberts``); every change of
   level is an edge, void (0) included. The 1-px image border of the edge map is zeroed, as
   scikit-image 0.17 (the paper's version) did.
2. Edge pixels → 0, all others → 255 (uint8), then ``cv2.distanceTransform`` (L2, 5×5 mask):
   ``d`` = distance [px] to the nearest edge pixel.
3. ``h = row / H`` (0 at the top row, (H−1)/H at the bottom row),
   ``w_d = 1 − exp(−d / (1 + β(1 − h²)²))``, ``w = w_d · h``.
4. Per-image min–max to ``out_range``: (0, 10) as training weights, (0.1, 1) as the weights of
   the Rw / Pw metrics.

A map with no edge has ``d`` = FLT_MAX everywhere, so ``w = h``. A map whose ``w`` is constant
(a single row, or edges on every pixel below the top row) carries no preference between pixels:
every pixel then gets ``out_range[1]``, so the weighted loss and metrics reduce to unweighted
ones instead of vanishing.

Only numpy, OpenCV and scikit-image are used (no torch), so the metrics can use this module.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.filters import roberts

from sevnav.errors import InputError

__all__ = ["EVAL_RANGE", "TRAIN_RANGE", "loss_weight_map"]

TRAIN_RANGE = (0.0, 10.0)
"""``out_range`` of the paper's LW training runs (``--lwmap_range 0,10``)."""

EVAL_RANGE = (0.1, 1.0)
"""``out_range`` of the weights of the Rw / Pw metrics (the paper's evaluation default)."""


def _edges(levels: NDArray[np.integer]) -> NDArray[np.bool_]:
    magnitude = roberts(levels.astype(np.float32))
    magnitude[0, :] = magnitude[-1, :] = 0.0
    magnitude[:, 0] = magnitude[:, -1] = 0.0
    return magnitude > 0


def loss_weight_map(
    levels: NDArray[np.integer],
    out_range: tuple[float, float] = TRAIN_RANGE,
    beta: float = 30.0,
) -> NDArray[np.float32]:
    """Per-pixel loss weights of a level map.

    Args:
        levels: ``(H, W)`` uint8 level map (0 void, 1..3); any integer dtype is accepted.
        out_range: ``(low, high)`` of the per-image min–max normalisation, ``low < high``.
        beta: Growth scale of the distance term at the top of the image (30 in the paper).

    Returns:
        ``(H, W)`` float32 weights in ``[low, high]``: ``low`` on the top row and on edges,
        ``high`` at the maximum of ``w`` (all ``high`` when ``w`` is constant).

    Raises:
        ValueError: Not a non-empty 2-D integer map, ``low >= high``, or ``beta < 0``.

    Example:
        >>> lv = np.ones((4, 4), np.uint8)
        >>> [round(float(v), 3) for v in loss_weight_map(lv, (0.0, 1.0))[:, 0]]
        [0.0, 0.333, 0.667, 1.0]
    """
    lv = np.asarray(levels)
    if lv.ndim != 2 or lv.size == 0:
        raise InputError(f"levels must be a non-empty (H, W) map, got shape {lv.shape}")
    if lv.dtype.kind not in "iu":
        raise InputError(f"levels must be an integer (uint8) level map, got dtype {lv.dtype}")
    low, high = (float(v) for v in out_range)
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise InputError(f"out_range must be finite (low, high) with low < high, got {out_range}")
    if not (math.isfinite(beta) and beta >= 0):
        raise InputError(f"beta must be a finite number >= 0, got {beta!r}")
    height = lv.shape[0]
    binary = np.where(_edges(lv), 0, 255).astype(np.uint8)
    dist = cv2.distanceTransform(binary, cv2.DIST_L2, cv2.DIST_MASK_5).astype(np.float64)
    h = (np.arange(height, dtype=np.float64) / height)[:, None]
    w_d = 1.0 - np.exp(-dist / (1.0 + beta * (1.0 - h**2) ** 2))
    w = w_d * h
    w_min, w_max = float(w.min()), float(w.max())
    if w_max == w_min:
        return np.full(lv.shape, high, dtype=np.float32)
    return (low + (w - w_min) * ((high - low) / (w_max - w_min))).astype(np.float32)
