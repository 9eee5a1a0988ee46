"""``--cost-model``, ``--length-weight`` and ``--unknown-cost``: the cost model of a command.

The cost model is the default ``CostModel()``, or ``--cost-model FILE`` (JSON as recorded in a
plan's JSON and in ``sevnav bag``'s settings), with ``--length-weight`` / ``--unknown-cost``
applied on top. ``sevnav bag`` takes them; ``plan-from-image`` has the same options.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from sevnav.errors import InputError

__all__ = ["add_cost_model_arguments", "cost_model_from_args"]


def add_cost_model_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--cost-model FILE``, ``--length-weight W`` and ``--unknown-cost C`` to ``parser``."""
    parser.add_argument(
        "--cost-model", type=Path, metavar="FILE", help="cost model JSON (as in a plan's JSON)"
    )
    parser.add_argument("--length-weight", type=float, help="cost per metre of J (default 0.1)")
    parser.add_argument(
        "--unknown-cost", help="cost of unknown cells (default 1), or 'forbid'", metavar="C"
    )


def cost_model_from_args(args: argparse.Namespace) -> Any:
    """The ``CostModel`` of the options: ``--cost-model FILE`` with the loose options applied.

    Raises:
        InputError: A file that is not UTF-8 JSON of a cost model (too deeply nested
            included), or a bad ``--length-weight`` / ``--unknown-cost``.
        OSError: The file cannot be read.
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
        except RecursionError:
            raise InputError(f"--cost-model {args.cost_model}: JSON nested too deeply") from None
        except ValueError as exc:
            raise InputError(f"--cost-model {args.cost_model}: {exc}") from None
    changes: dict[str, Any] = {}
    if args.unknown_cost is not None:
        changes["unknown_cost"] = _unknown_cost(args.unknown_cost)
    if args.length_weight is not None:
        changes["length_weight"] = args.length_weight
    try:
        return dataclasses.replace(model, **changes) if changes else model
    except ValueError as exc:
        raise InputError(f"cost model options: {exc}") from None


def _unknown_cost(text: str) -> float | None:
    if text == "forbid":
        return None
    try:
        return float(text)
    except ValueError:
        raise InputError(f"--unknown-cost must be a number or 'forbid', got {text!r}") from None
