"""``--planner``, ``--time-limit`` and ``--seed``: checked once for every command that plans.

``plan-from-image`` and ``sevnav bag --plan`` check them before the model loads, so a typo
costs no start-up; :func:`sevnav.planning.plan` would refuse the same values later.
"""

from __future__ import annotations

import argparse

from sevnav.errors import InputError

__all__ = ["check_planner_options"]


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
