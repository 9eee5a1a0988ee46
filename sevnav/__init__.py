"""sevnav: severity-aware navigation from one camera.

The pipeline is frame → ``sevnav.perception`` (driveability probabilities per pixel) →
``sevnav.costmap`` (ground projection onto a metric grid) → ``sevnav.planning`` (OMPL and exact
grid planners) → ``sevnav.sim_env`` (replay scoring against ground truth).

This module imports no subpackage, so ``import sevnav`` stays light (no torch, no ompl).
"""

__version__ = "0.1.0"
