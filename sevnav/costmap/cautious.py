"""A cautious costmap from the model's predictive uncertainty (Monte-Carlo dropout).

MC dropout gives, per pixel, the mean ``p̄`` and the standard deviation ``σ`` over the samples
of the probabilities [impossible, possible, preferable]. The cautious rule moves probability
towards the worse levels by ``k`` standard deviations, on the cumulative probabilities
``F1 = P(level ≤ 1) = p1`` and ``F2 = P(level ≤ 2) = p1 + p2``:

* ``F1* = min(1, p̄1 + k·σ1)``: an upper bound of P(impossible);
* ``F2* = min(1, max(F1*, p̄1 + p̄2 + k·σ3))`` (each sample sums to 1, so the standard deviation
  of ``p1 + p2`` is that of ``p3``);
* cautious probabilities ``q = (F1*, F2* − F1*, 1 − F2*)``: a distribution again.

:meth:`GroundProjector.costmap` of ``q`` then applies its ordinary rules, which gives:

* **lethal** where the upper bound ``p̄1 + k·σ1`` reaches the lethal probability (on the share
  of a cell's pixels as always);
* **cost** ``c(q) = (F1* + F2*) / 2``, that is (before the clip to 1) the mean severity
  ``c̄ = (3 − E[p̄]) / 2`` plus ``k·(σ1 + σ3) / 2``, which is at least ``k`` times the MC standard
  deviation of the severity (``c = (F1 + F2) / 2`` per sample, and the standard deviation of a
  sum is at most the sum of the standard deviations).

With ``σ = 0`` (or ``k = 0``) ``q = p̄``: without uncertainty the costmap is the ordinary one.
The rule works per pixel, before the projection; a cell's value is the mean of its pixels'
cautious values, which is at least as cautious as the rule applied to the cell's mean.

Convention:
    ``(3, H, W)`` float arrays ordered [impossible, possible, preferable], image-aligned.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.errors import InputError

__all__ = ["DEFAULT_CAUTION", "cautious_probs"]

DEFAULT_CAUTION = 1.0
"""Default ``k``: standard deviations of caution (a one-sided 84 % bound for a normal spread)."""


def _check(name: str, a: ArrayLike) -> NDArray[np.float32]:
    arr = np.asarray(a, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[0] != 3:
        raise InputError(
            f"{name} must be (3, H, W) [impossible, possible, preferable], got shape {arr.shape}"
        )
    if not np.isfinite(arr).all() or arr.min() < -1e-4:
        raise InputError(f"{name} must be finite and >= 0")
    return arr


def cautious_probs(
    probs: ArrayLike, std: ArrayLike, k: float = DEFAULT_CAUTION
) -> NDArray[np.float32]:
    """Cautious probabilities of MC-dropout samples, for ``GroundProjector.costmap``.

    Args:
        probs: ``(3, H, W)`` mean probabilities over the samples (they sum to 1 per pixel).
        std: ``(3, H, W)`` standard deviations over the samples (``Driveability.std``).
        k: Standard deviations of caution, ≥ 0.

    Returns:
        ``(3, H, W)`` float32 probabilities summing to 1 per pixel (see the module docstring).

    Raises:
        ValueError: Shapes that are not ``(3, H, W)`` alike, negative or non-finite values, or
            a bad ``k``.

    Example:
        >>> q = cautious_probs([[[0.3]], [[0.3]], [[0.4]]], [[[0.25]], [[0.1]], [[0.2]]], k=1.0)
        >>> [round(float(v), 3) for v in q[:, 0, 0]]  # F1* = 0.55, F2* = 0.6 + 0.2 = 0.8
        [0.55, 0.25, 0.2]
    """
    p = _check("probs", probs)
    s = _check("std", std)
    if s.shape != p.shape:
        raise InputError(f"std has shape {s.shape}, probs {p.shape}: they must match")
    if not (isinstance(k, int | float) and math.isfinite(k) and k >= 0):
        raise InputError(f"k must be a finite number >= 0, got {k!r}")
    f1 = np.minimum(p[0] + k * s[0], 1.0)
    f2 = np.minimum(np.maximum(p[0] + p[1] + k * s[2], f1), 1.0)
    return np.stack((f1, f2 - f1, 1.0 - f2)).astype(np.float32)
