"""The three driveability levels: names, ranks, default costs, expected value and severity.

The one home of these facts; ``sevnav.costmap`` and ``sevnav.perception`` may import this
module and it imports nothing of ours (numpy only).

Convention:
    Level maps are uint8: 0 void/unknown, 1 impossible, 2 possible, 3 preferable. Probabilities
    are ordered [impossible, possible, preferable] along their first axis. The expected
    driveability is ``E = Σ r·p ∈ [1, 3]`` with ranks ``r = (1, 2, 3)``; the severity cost is
    ``c = (3 − E) / 2 ∈ [0, 1]`` (0 preferable, 1 impossible), which equals ``Σ p·cost`` with
    the default level costs (1, 0.5, 0). NaN stays NaN (unknown).

Example:
    >>> LEVEL_NAMES[IMPOSSIBLE - 1], LEVEL_RANKS, DEFAULT_LEVEL_COSTS
    ('impossible', (1, 2, 3), (1.0, 0.5, 0.0))
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DEFAULT_LEVEL_COSTS",
    "IMPOSSIBLE",
    "LEVEL_BINS",
    "LEVEL_NAMES",
    "LEVEL_RANKS",
    "POSSIBLE",
    "PREFERABLE",
    "VOID",
    "cost_from_levels",
    "expected_driveability",
    "level_bins",
    "severity_cost",
    "severity_from_expected",
]

VOID = 0
"""Label value of void / unknown pixels and cells."""
IMPOSSIBLE, POSSIBLE, PREFERABLE = 1, 2, 3
"""Label values (= ranks) of the three levels."""

LEVEL_NAMES: tuple[str, str, str] = ("impossible", "possible", "preferable")
"""Level names in probability order (index ``level − 1``)."""

LEVEL_RANKS: tuple[int, int, int] = (IMPOSSIBLE, POSSIBLE, PREFERABLE)
"""Rank ``r`` of each level in probability order; ``E = Σ r·p``."""

DEFAULT_LEVEL_COSTS: tuple[float, float, float] = (1.0, 0.5, 0.0)
"""Severity cost of each level in probability order: ``(3 − r) / 2``."""


def level_bins(
    level_costs: Sequence[float] = DEFAULT_LEVEL_COSTS,
) -> tuple[tuple[str, float, float], ...]:
    """Severity-cost bins of the nearest level: ``(name, low, high)``, ``low < c ≤ high``.

    The bin edges lie halfway between consecutive level costs, so a cell is in the bin of the
    level whose cost is nearest to its own.

    Args:
        level_costs: Cost of [impossible, possible, preferable], non-increasing.

    Returns:
        ``(("impossible", lo, inf), ("possible", lo, hi), ("preferable", -1, hi))``.

    Example:
        >>> level_bins()
        (('impossible', 0.75, inf), ('possible', 0.25, 0.75), ('preferable', -1.0, 0.25))
    """
    c1, c2, c3 = (float(c) for c in level_costs)
    high = (c1 + c2) / 2.0
    low = (c2 + c3) / 2.0
    return (
        (LEVEL_NAMES[0], high, math.inf),
        (LEVEL_NAMES[1], low, high),
        (LEVEL_NAMES[2], -1.0, low),
    )


LEVEL_BINS = level_bins()
"""Bins of the default level costs: impossible ``c > 0.75``, possible, preferable ``c ≤ 0.25``."""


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
    r1, r2, r3 = (float(r) for r in LEVEL_RANKS)
    # Element-wise, not np.tensordot: BLAS threads left spinning slow a model run that follows.
    return (r1 * p[0] + r2 * p[1] + r3 * p[2]).astype(np.float32, copy=False)


def severity_from_expected(expected: ArrayLike) -> NDArray[np.float32]:
    """Severity cost ``(3 − E) / 2`` of expected driveability, clipped to [0, 1]; NaN stays NaN.

    Example:
        >>> severity_from_expected([3.0, 2.0, 1.0, float("nan")]).tolist()
        [0.0, 0.5, 1.0, nan]
    """
    e = np.asarray(expected, dtype=np.float32)
    cost = (np.float32(LEVEL_RANKS[-1]) - e) / np.float32(LEVEL_RANKS[-1] - LEVEL_RANKS[0])
    return np.clip(cost, 0.0, 1.0).astype(np.float32)  # float rounding; NaN stays NaN


def severity_cost(
    probs: ArrayLike, level_costs: Sequence[float] = DEFAULT_LEVEL_COSTS
) -> NDArray[np.float32]:
    """Severity cost ``Σ p·cost`` of probabilities ``(3, ...)``, in [0, 1]; NaN stays NaN.

    With the default level costs this is ``(3 − E) / 2``.

    Args:
        probs: ``(3, ...)`` probabilities [impossible, possible, preferable].
        level_costs: Cost of each level in the same order, in [0, 1].

    Example:
        >>> severity_cost([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]).tolist()
        [1.0, 0.0]
    """
    p = _as_probs(probs)
    if tuple(level_costs) == DEFAULT_LEVEL_COSTS:
        return severity_from_expected(expected_driveability(p))
    c1, c2, c3 = (np.float32(c) for c in level_costs)
    return np.clip(c1 * p[0] + c2 * p[1] + c3 * p[2], 0.0, 1.0).astype(np.float32)


def cost_from_levels(
    levels: ArrayLike, level_costs: Sequence[float] = DEFAULT_LEVEL_COSTS
) -> NDArray[np.float32]:
    """Severity cost of hard level labels: 1 → 1.0, 2 → 0.5, 3 → 0.0 (default), 0 → NaN.

    Args:
        levels: uint8 level map of any shape, values in {0, 1, 2, 3}.
        level_costs: Cost of [impossible, possible, preferable].

    Raises:
        ValueError: A value outside {0, 1, 2, 3}.

    Example:
        >>> cost_from_levels([[3, 2], [1, 0]]).tolist()
        [[0.0, 0.5], [1.0, nan]]
    """
    lv = np.asarray(levels)
    bad = ~np.isin(lv, (VOID, *LEVEL_RANKS))
    if bad.any():
        raise ValueError(f"level maps hold 0..3, got value {lv[bad].flat[0].item()!r}")
    table = np.array([np.nan, *level_costs], dtype=np.float32)
    return table[lv.astype(np.intp)]
