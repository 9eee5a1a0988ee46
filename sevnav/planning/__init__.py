"""Planning on a severity costmap: exact grid search and OMPL planners, one path cost.

J = ∫ (length_weight + c(s)) ds [m], with c the severity cost of the cell under the path
(unknown cells cost ``unknown_cost``, or are forbidden with ``None``), lethal cells forbidden;
the weights travel as one :class:`~sevnav.costmap.CostModel` (``cost_model=``), the planner's
settings as one :class:`PlannerOptions` (``options=``).
Every planner reports J of its final waypoints as :func:`path_cost` integrates it, so costs
compare across planners and with the replay scorer.

Importing this package does not import OMPL; the OMPL planners import it when they run.

Example:
    >>> import numpy as np
    >>> from sevnav.costmap import Costmap
    >>> cm = Costmap(np.zeros((4, 6), np.float32), np.zeros((4, 6), bool), 0.5, (0.0, -1.0))
    >>> path = plan(cm, start=(0.25, 0.25), goal=(2.75, 0.25), options=PlannerOptions("grid"))
    >>> round(path.cost, 6), path.waypoints.shape
    (0.25, (6, 2))
"""

from sevnav.planning.compose import PlanAttempt, plan, plan_attempt
from sevnav.planning.cost import PathMetrics, path_cost, path_metrics
from sevnav.planning.goal import default_goal
from sevnav.planning.options import (
    DEFAULT_OPTIONS,
    DEFAULT_PLANNER,
    DEFAULT_TIME_LIMIT,
    PlannerOptions,
)
from sevnav.planning.path import SPACES, NoPathFound, PlannedPath
from sevnav.planning.planners import MAX_SEED, MAX_TIME_LIMIT, PLANNERS, PlannerSpec

__all__ = [
    "DEFAULT_OPTIONS",
    "DEFAULT_PLANNER",
    "DEFAULT_TIME_LIMIT",
    "MAX_SEED",
    "MAX_TIME_LIMIT",
    "PLANNERS",
    "SPACES",
    "NoPathFound",
    "PathMetrics",
    "PlanAttempt",
    "PlannedPath",
    "PlannerOptions",
    "PlannerSpec",
    "default_goal",
    "path_cost",
    "path_metrics",
    "plan",
    "plan_attempt",
]
