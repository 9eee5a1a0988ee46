"""``--planner``, ``--time-limit`` and ``--seed``: checked once for every command that plans.

``plan-from-image`` and ``sevnav bag --plan`` check them before the model loads
(:func:`check_planner_options`), so a typo costs no start-up; they become one
:class:`sevnav.planning.PlannerOptions` (:func:`planner_options_from_args`), whose defaults
(BIT*, 0.25 s, seed 0) are the commands' defaults.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from sevnav.errors import InputError

if TYPE_CHECKING:
    from sevnav.planning import PlannerOptions

__all__ = ["check_planner_options", "planner_options_from_args"]


def check_planner_options(args: argparse.Namespace) -> None:
    """Validate ``args.planner``, ``args.time_limit`` [s] and ``args.seed``.

    Raises:
        InputError: An unknown planner, a budget outside (0, ``MAX_TIME_LIMIT``] or a seed
            outside [0, ``MAX_SEED``].
    """
    from sevnav.planning import MAX_SEED, MAX_TIME_LIMIT, PLANNERS

    if args.planner not in PLANNERS:
        raise InputError(f"unknown planner {args.planner!r}; valid names: {', '.join(PLANNERS)}")
    if not 0 < args.time_limit <= MAX_TIME_LIMIT:
        raise InputError(
            f"--time-limit must be a positive number of seconds, at most {MAX_TIME_LIMIT:g}, "
            f"got {args.time_limit}"
        )
    if not 0 <= args.seed <= MAX_SEED:
        raise InputError(f"--seed must be an integer in [0, {MAX_SEED}], got {args.seed}")


def planner_options_from_args(args: argparse.Namespace, *, smooth: bool) -> PlannerOptions:
    """The :class:`~sevnav.planning.PlannerOptions` of the options (checked as above).

    ``args.space`` and ``args.turning_radius`` are used where the command has them.

    Raises:
        InputError: A bad planner, budget, seed, space or turning radius.
    """
    from sevnav.planning import PlannerOptions

    check_planner_options(args)
    return PlannerOptions(
        args.planner,
        args.time_limit,
        args.seed,
        space=getattr(args, "space", "r2"),
        turning_radius=getattr(args, "turning_radius", None),
        smooth=smooth,
    )
