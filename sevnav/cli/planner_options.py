"""Planner and cost-model options, checked once for every command that plans.

``--planner``, ``--time-limit`` and ``--seed`` (:func:`check_planner_options`) are checked before
the model loads, so a typo costs no start-up, and become one
:class:`sevnav.planning.PlannerOptions` (:func:`planner_options_from_args`), whose defaults
(BIT*, 0.25 s, seed 0) are the commands' defaults. ``--cost-model FILE`` with
``--length-weight`` / ``--unknown-cost`` on top becomes one :class:`sevnav.costmap.CostModel`
(:func:`cost_model_from_args`).
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import TYPE_CHECKING, Any

from sevnav.errors import InputError

if TYPE_CHECKING:
    from sevnav.costmap import CostModel
    from sevnav.planning import PlannerOptions

__all__ = [
    "add_cost_model_arguments",
    "check_planner_options",
    "cost_model_from_args",
    "planner_options_from_args",
]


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


def add_cost_model_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--cost-model FILE``, ``--length-weight`` and ``--unknown-cost`` to ``parser``."""
    from pathlib import Path

    parser.add_argument("--cost-model", type=Path, help="cost model JSON (as in a plan's JSON)")
    parser.add_argument("--length-weight", type=float, help="cost per metre of J (default 0.1)")
    parser.add_argument(
        "--unknown-cost", help="cost of unknown cells (default 1), or 'forbid'", metavar="C"
    )


def cost_model_from_args(args: argparse.Namespace) -> CostModel:
    """The cost model of the options: ``--cost-model FILE`` with the loose options applied.

    Raises:
        InputError: A file that is not UTF-8 cost-model JSON, or a bad weight (the message
            names the option).
    """
    from sevnav.costmap import CostModel

    model = CostModel()
    if args.cost_model is not None:
        try:
            text = args.cost_model.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise InputError(f"--cost-model {args.cost_model} is not UTF-8 JSON text") from None
        try:
            model = CostModel.from_json(text)
        except ValueError as exc:
            raise InputError(f"--cost-model {args.cost_model}: {exc}") from None
    changes: dict[str, Any] = {}
    if args.unknown_cost is not None:
        changes["unknown_cost"] = _unknown_cost(args.unknown_cost)
    if args.length_weight is not None:
        changes["length_weight"] = args.length_weight
    return dataclasses.replace(model, **changes) if changes else model


def _unknown_cost(text: str) -> float | None:
    if text == "forbid":
        return None
    try:
        return float(text)
    except ValueError:
        raise InputError(f"--unknown-cost must be a number or 'forbid', got {text!r}") from None
