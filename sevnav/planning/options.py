"""``PlannerOptions``: how to plan (planner, budget, seed, space, smoothing) as one frozen value.

:func:`sevnav.planning.plan`, :func:`sevnav.pipeline.plan_from_frame`, the replay benchmark,
``sevnav.stream`` and the commands pass it on as a unit; its defaults (BIT*, 0.25 s, seed 0)
are the commands' defaults.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any

from sevnav.errors import InputError
from sevnav.planning.path import CURVED_SPACES, SPACES
from sevnav.planning.planners import MAX_SEED, MAX_TIME_LIMIT, PLANNERS, PlannerSpec

__all__ = ["DEFAULT_OPTIONS", "DEFAULT_PLANNER", "DEFAULT_TIME_LIMIT", "PlannerOptions"]

DEFAULT_PLANNER = "bitstar"
"""The planner of every command and of :func:`~sevnav.planning.plan` (best median J at
0.1-0.5 s in ``benchmarks/bench_planning.py``)."""

DEFAULT_TIME_LIMIT = 0.25
"""The planner budget [s] of every command and of :func:`~sevnav.planning.plan`."""


@dataclass(frozen=True)
class PlannerOptions:
    """How to plan: planner, budget, seed, state space and smoothing, validated on construction.

    One value that :func:`~sevnav.planning.plan`, :func:`sevnav.pipeline.plan_from_frame` and
    the commands pass on as a unit; ``dataclasses.replace`` derives variants.

    Attributes:
        planner: A key of :data:`PLANNERS` (default :data:`DEFAULT_PLANNER`).
        time_limit: Budget of an OMPL solve [s], in (0, :data:`MAX_TIME_LIMIT`] (the anytime
            planners use all of it; ``plan()`` returns within about 0.1 s more in r2 / se2 and
            0.2 s more in the curved spaces).
        seed: Seed of OMPL's random generator, an integer in [0, :data:`MAX_SEED`].
        space: ``"r2"``, ``"se2"``, ``"dubins"`` or ``"reeds_shepp"`` (OMPL planners only for
            the SE2 spaces).
        turning_radius: Minimum turning radius [m], required for (and only for) dubins and
            reeds_shepp.
        smooth: Smooth the path, never raising J (``smoothing.smooth_path``: shortcuts and
            corner cutting; along the space's own curves for dubins and reeds_shepp).
        goal_tolerance: Goal radius in the space's metric [m] (OMPL); None = half a cell.

    Raises:
        ValueError: An unknown planner or space, the grid planner outside ``r2``, a bad
            budget, seed, turning radius or goal tolerance (an
            :class:`~sevnav.errors.InputError`).

    Example:
        >>> PlannerOptions("grid").time_limit
        0.25
    """

    planner: str = DEFAULT_PLANNER
    time_limit: float = DEFAULT_TIME_LIMIT
    seed: int = 0
    space: str = "r2"
    turning_radius: float | None = None
    smooth: bool = False
    goal_tolerance: float | None = None

    def __post_init__(self) -> None:
        name, space = self.planner, self.space
        if not isinstance(name, str) or name not in PLANNERS:
            raise InputError(f"unknown planner {name!r}; valid names: {', '.join(PLANNERS)}")
        if not isinstance(space, str) or space not in SPACES:
            raise InputError(f"unknown space {space!r}; valid spaces: {', '.join(SPACES)}")
        if PLANNERS[name].make_ompl is None and space != "r2":
            raise InputError(f"the grid planner plans in space 'r2' only, got space={space!r}")
        limit = self.time_limit
        if isinstance(limit, bool) or not (
            isinstance(limit, int | float) and 0 < limit <= MAX_TIME_LIMIT
        ):
            raise InputError(
                f"time_limit must be a positive number of seconds, at most {MAX_TIME_LIMIT:g}, "
                f"got {limit!r}"
            )
        object.__setattr__(self, "seed", _check_seed(self.seed))
        radius = self.turning_radius
        if space in CURVED_SPACES:
            if radius is None:
                raise InputError(f"space {space!r} needs a turning_radius [m] > 0")
            if not (_is_number(radius) and math.isfinite(radius) and radius > 0):
                raise InputError(f"turning_radius must be > 0 m, got {radius!r}")
        elif radius is not None:
            raise InputError(f"turning_radius applies to {CURVED_SPACES} only, not to {space!r}")
        tol = self.goal_tolerance
        if tol is not None and not (_is_number(tol) and math.isfinite(tol) and tol > 0):
            raise InputError(f"goal_tolerance must be > 0 [m] or None, got {tol!r}")
        if not isinstance(self.smooth, bool):
            raise InputError(f"smooth must be True or False, got {self.smooth!r}")

    @property
    def spec(self) -> PlannerSpec:
        """The planner's :class:`PlannerSpec`."""
        return PLANNERS[self.planner]

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of the fields (as the plan JSON records them)."""
        return {
            "planner": self.planner,
            "time_limit_s": self.time_limit,
            "seed": self.seed,
            "space": self.space,
            "turning_radius_m": self.turning_radius,
            "smooth": self.smooth,
            "goal_tolerance_m": self.goal_tolerance,
        }


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_seed(seed: Any) -> int:
    """The seed as an int in [0, :data:`MAX_SEED`] (OMPL's bindings raise TypeError otherwise)."""
    try:
        value = operator.index(seed)
    except TypeError:
        raise InputError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}") from None
    if isinstance(seed, bool) or not 0 <= value <= MAX_SEED:
        raise InputError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return value


DEFAULT_OPTIONS = PlannerOptions()
"""``PlannerOptions()``: BIT*, 0.25 s, seed 0, r2, no smoothing."""
