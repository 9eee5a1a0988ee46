"""Severity cost from driveability probabilities (re-exported from :mod:`sevnav.levels`).

Convention:
    Probabilities are ordered [impossible, possible, preferable] (levels 1, 2, 3). The expected
    driveability is ``E = 1·p1 + 2·p2 + 3·p3 ∈ [1, 3]`` and the severity cost is
    ``c = (3 − E) / 2 ∈ [0, 1]`` (0 = preferable, 1 = impossible). NaN stays NaN (unknown).
    The levels' one home is :mod:`sevnav.levels`; this module keeps the older import path.
"""

from __future__ import annotations

from sevnav.levels import cost_from_levels, expected_driveability, severity_cost

__all__ = ["cost_from_levels", "expected_driveability", "severity_cost"]
