"""sevnav: severity-aware navigation from one camera.

The pipeline is frame → ``sevnav.perception`` (driveability probabilities per pixel) →
``sevnav.costmap`` (ground projection onto a metric grid) → ``sevnav.planning`` (OMPL and exact
grid planners) → ``sevnav.sim_env`` (replay scoring against ground truth).

This module imports no subpackage, so ``import sevnav`` stays light (no torch, no ompl); the
frame → plan pipeline, :func:`sevnav.plan_from_frame` (with its result :class:`FramePlan`), is
loaded on first access.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sevnav.pipeline import FramePlan, plan_from_frame

__version__ = "0.1.0"

__all__ = ["FramePlan", "__version__", "plan_from_frame"]

_LAZY = {"FramePlan", "plan_from_frame"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from sevnav import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
