"""Severity cost from driveability probabilities.

Convention:
    Probabilities are ordered [impossible, possible, preferable] (levels 1, 2, 3). The expected
    driveability is ``E = 1·p1 + 2·p2 + 3·p3 ∈ [1, 3]`` and the severity cost is
    ``c = (3 − E) / 2 ∈ [0, 1]`` (0 = preferable, 1 = impossible). NaN stays NaN (unknown).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["cost_from_levels", "expected_driveability", "severity_cost"]


def _as_probs(probs: ArrayLike) -> NDArray[np.float32]:
    p = np.asarray(probs, dtype=np.float32)
    if p.ndim < 1 or p.shape[0] != 3:
        raise ValueError(
            f"probabilities must have 3 channels first (impossible, possible, preferable), "
            f"got shape {p.shape}"
        )
    return p


def expected_driveability(probs: ArrayLike) -> NDArray[np.float32]:
    """Expected driveability ``E = Σ r·p`` of probabilities shaped ``(3, ...)``.

    Example:
        >>> float(expected_driveability([0.5, 0.0, 0.5]))
        2.0
    """
    p = _as_probs(probs)
    # Element-wise, not np.tensordot: BLAS threads left spinning slow a model run that follows.
    return (p[0] + 2.0 * p[1] + 3.0 * p[2]).astype(np.float32)


def severity_cost(probs: ArrayLike) -> NDArray[np.float32]:
    """Severity cost ``(3 − E) / 2`` of probabilities ``(3, ...)``, in [0, 1]; NaN stays NaN.

    Example:
        >>> severity_cost([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]).tolist()
        [1.0, 0.0]
    """
    cost = (3.0 - expected_driveability(probs)) / 2.0
    return np.clip(cost, 0.0, 1.0).astype(np.float32)  # float rounding; NaN stays NaN


def cost_from_levels(levels: ArrayLike) -> NDArray[np.float32]:
    """Severity cost of hard level labels: 1 → 1.0, 2 → 0.5, 3 → 0.0, 0 (unknown) → NaN.

    Args:
        levels: uint8 level map of any shape, values in {0, 1, 2, 3}.

    Raises:
        ValueError: A value outside {0, 1, 2, 3}.
    """
    lv = np.asarray(levels)
    bad = ~np.isin(lv, (0, 1, 2, 3))
    if bad.any():
        raise ValueError(f"level maps hold 0..3, got value {lv[bad].flat[0]!r}")
    table = np.array([np.nan, 1.0, 0.5, 0.0], dtype=np.float32)
    return table[lv.astype(np.intp)]
