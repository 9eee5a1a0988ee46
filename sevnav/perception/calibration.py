"""Temperature scaling: make a model's level probabilities calibrated posteriors.

A SegNet trained with SORD soft labels learns, at best, the soft label of the true level: a
certain obstacle gives ``P(impossible) ≈ 0.52`` (the SORD target, reference §2), so the
costmap's rule "lethal when ``P(impossible) ≥ 0.5``" would miss most obstacles and severity
costs would span only [0.33, 0.68]. Dividing the logits by one temperature ``T`` fitted on held-out
pixels to minimise the negative log-likelihood of the true level (Guo et al., "On Calibration of
Modern Neural Networks", ICML 2017) turns them into calibrated probabilities. A single positive
``T`` changes no pixel's argmax at the model's input size, so the paper's metrics (R, P, MS,
RMSE, ...) stay the same up to the few boundary pixels that resizing the probabilities back to the
frame's size can move.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from sevnav.errors import InputError
from sevnav.perception.datasets import Frame
from sevnav.perception.segmenter import Segmenter

__all__ = ["collect_logits", "fit_temperature", "lethal_recall", "level_nll", "level_probs"]

_T_BOUNDS = (0.02, 20.0)


def collect_logits(
    segmenter: Segmenter,
    frames: Sequence[Frame],
    *,
    pixels_per_frame: int = 4000,
    seed: int = 0,
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Raw logits and true levels of a random sample of labelled pixels.

    The model runs at its input size (as in :meth:`Segmenter.predict`); ground-truth levels
    are resized to it with nearest-neighbour interpolation; void pixels are skipped.

    Args:
        segmenter: The model (temperature ignored: these are the raw logits).
        frames: Labelled frames.
        pixels_per_frame: Pixels drawn (without replacement) per frame.
        seed: Seed of the pixel sample.

    Returns:
        ``(logits, target)``: ``(N, 3)`` float32 and ``(N,)`` int64 level − 1 (0..2).

    Raises:
        ValueError: No frame or no labelled pixel.
    """
    if len(frames) == 0:
        raise InputError("calibration needs at least one labelled frame")
    rng = np.random.default_rng(seed)
    h, w = segmenter.input_size
    all_logits, all_targets = [], []
    for frame in frames:
        levels = cv2.resize(frame.levels, (w, h), interpolation=cv2.INTER_NEAREST).ravel()
        logits = segmenter.logits(frame.image).reshape(3, -1)
        valid = np.flatnonzero(levels > 0)
        if valid.size == 0:
            continue
        pick = rng.choice(valid, size=min(pixels_per_frame, valid.size), replace=False)
        all_logits.append(logits[:, pick].T)
        all_targets.append(levels[pick].astype(np.int64) - 1)
    if not all_logits:
        raise InputError("calibration frames hold no labelled (non-void) pixel")
    return np.concatenate(all_logits).astype(np.float32), np.concatenate(all_targets)


def level_probs(logits: NDArray[np.float32], temperature: float = 1.0) -> NDArray[np.float32]:
    """``softmax(logits / T)`` over the last axis, numerically stable for any finite logits.

    Args:
        logits: ``(..., 3)`` raw logits.
        temperature: ``T`` > 0.

    Returns:
        ``(..., 3)`` float32 probabilities (each row sums to 1; no NaN for large logits).

    Example:
        >>> level_probs(np.array([[100.0, 0.0, 0.0]], np.float32), 0.15).round(3).tolist()
        [[1.0, 0.0, 0.0]]
    """
    z = torch.from_numpy(np.asarray(logits, dtype=np.float32)) / float(temperature)
    return torch.softmax(z, dim=-1).numpy()


def lethal_recall(
    logits: NDArray[np.float32], target: NDArray[np.int64], temperature: float
) -> float:
    """Share of truly impossible pixels whose ``P(impossible) ≥ 0.5`` at temperature ``T``.

    That is the costmap's per-pixel lethal test (the README: lethal cells), so this is how many
    obstacle pixels it keeps. NaN when no pixel is impossible.
    """
    impossible = np.asarray(target) == 0
    if not impossible.any():
        return float("nan")
    probs = level_probs(np.asarray(logits)[impossible], temperature)
    return float((probs[:, 0] >= 0.5).mean())


def level_nll(logits: NDArray[np.float32], target: NDArray[np.int64], temperature: float) -> float:
    """Mean negative log-likelihood [nats] of the true levels under ``softmax(logits / T)``."""
    z = torch.from_numpy(np.asarray(logits, dtype=np.float32)) / float(temperature)
    t = torch.from_numpy(np.asarray(target, dtype=np.int64))
    return float(torch.nn.functional.cross_entropy(z, t))


def fit_temperature(logits: NDArray[np.float32], target: NDArray[np.int64]) -> float:
    """The temperature ``T`` in [0.02, 20] minimising :func:`level_nll`.

    Args:
        logits: ``(N, 3)`` raw logits.
        target: ``(N,)`` true level − 1.

    Returns:
        ``T`` (> 0); ``T < 1`` sharpens, ``T > 1`` softens.

    Example:
        >>> rng = np.random.default_rng(0)
        >>> t = rng.integers(0, 3, 5000)
        >>> z = np.eye(3, dtype=np.float32)[t] * 0.5 + rng.normal(0, 0.05, (5000, 3))
        >>> fit_temperature(z.astype(np.float32), t) < 0.2   # over-soft logits: sharpen
        True
    """
    if len(logits) == 0 or len(logits) != len(target):
        raise InputError(
            f"need matching non-empty logits and targets, got {len(logits)} and {len(target)}"
        )
    result = minimize_scalar(
        lambda log_t: level_nll(logits, target, math.exp(log_t)),
        bounds=tuple(math.log(b) for b in _T_BOUNDS),
        method="bounded",
        options={"xatol": 1e-4},
    )
    return float(math.exp(result.x))
