"""``--samples`` and ``--caution``: MC-dropout sampling and the cautious costmap, for every command.

With ``--samples N > 1`` the model runs N Monte-Carlo dropout passes and the costmap is built
from their cautious probabilities (:func:`sevnav.costmap.cautious_probs`: the severity's mean
plus ``k`` standard deviations, lethal when an upper bound of P(impossible) passes the
threshold), ``k`` given by ``--caution`` (default :data:`sevnav.costmap.DEFAULT_CAUTION`, 1).
``N`` is at most :data:`sevnav.costmap.MAX_SAMPLES` (64). The options become one
:class:`sevnav.costmap.Sampling`, the value the library's entry points take with the same
default. ``plan-from-image``, ``sevnav bag`` and ``sevnav benchmark`` share these arguments.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from sevnav.errors import InputError

if TYPE_CHECKING:
    from sevnav.costmap import Sampling

__all__ = ["add_sampling_arguments", "caution_from_args", "sampling_from_args"]


def add_sampling_arguments(parser: argparse.ArgumentParser, *, model_mode_note: str = "") -> None:
    """Add ``--samples`` (int, default 1) and ``--caution`` (float, default unset) to ``parser``."""
    parser.add_argument(
        "--samples",
        type=int,
        default=1,
        help=f"MC-dropout samples of the model{model_mode_note} (default 1 = one pass, at most "
        "64); N > 1 plans on the cautious costmap of the samples (sevnav.costmap.cautious_probs)",
    )
    parser.add_argument(
        "--caution",
        type=float,
        default=None,
        help="standard deviations k of the cautious costmap, with --samples N > 1 (default 1)",
    )


def sampling_from_args(args: argparse.Namespace) -> Sampling:
    """The :class:`~sevnav.costmap.Sampling` of ``args.samples`` / ``args.caution``.

    Raises:
        InputError: ``--samples`` outside [1, 64], ``--caution`` without samples, or a ``k``
            that is negative or not finite (messages name the option).
    """
    from sevnav.costmap import DEFAULT_CAUTION, MAX_SAMPLES, Sampling

    if args.samples < 1:
        raise InputError(f"--samples must be >= 1 (1 = one pass), got {args.samples}")
    if args.samples > MAX_SAMPLES:
        raise InputError(f"--samples must be at most {MAX_SAMPLES}, got {args.samples}")
    if args.caution is not None and args.samples == 1:
        raise InputError("--caution applies with --samples N > 1 only")
    caution = DEFAULT_CAUTION if args.caution is None else args.caution
    try:
        return Sampling(args.samples, caution)
    except InputError:
        raise InputError(f"--caution must be a finite number >= 0, got {args.caution}") from None


def caution_from_args(args: argparse.Namespace) -> float | None:
    """Validate ``args.samples`` / ``args.caution``; the ``k`` to use, ``None`` for one pass.

    Raises:
        InputError: As :func:`sampling_from_args`.
    """
    return sampling_from_args(args).applied_caution
