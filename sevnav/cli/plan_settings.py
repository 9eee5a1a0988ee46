"""The options of ``plan-from-image`` as the library's values, and as its JSON records them.

:func:`settings_from_args` checks every option before the model loads and turns them into one
:class:`PlanSettings`: a :class:`sevnav.planning.PlannerOptions`, a
:class:`sevnav.costmap.Sampling`, a :class:`sevnav.costmap.CostModel` and the robot radius,
which :func:`sevnav.pipeline.plan_from_frame` takes as they are. :func:`parameters` is the
``parameters`` record of each frame's JSON.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sevnav.cli.cost_model_option import cost_model_from_args
from sevnav.cli.planner_options import planner_options_from_args
from sevnav.cli.sampling import sampling_from_args

if TYPE_CHECKING:
    from sevnav.costmap import CostModel, Sampling
    from sevnav.planning import PlannerOptions

__all__ = ["PlanSettings", "parameters", "settings_from_args"]


@dataclass(frozen=True)
class PlanSettings:
    """The options as the library's values, checked before the model loads.

    Attributes:
        options: Planner, budget, seed, space and smoothing (smoothing on unless
            ``--no-smooth`` or in a curved space).
        sampling: ``--samples`` / ``--caution``.
        cost_model: ``--cost-model`` with ``--length-weight`` / ``--unknown-cost`` on top.
        robot_radius: ``--robot-radius`` [m] (0 without it).
    """

    options: PlannerOptions
    sampling: Sampling
    cost_model: CostModel
    robot_radius: float


def settings_from_args(
    args: argparse.Namespace, *, grid: tuple[tuple[float, float], tuple[float, float]]
) -> PlanSettings:
    """Check the options before the model loads and turn them into the library's values.

    Args:
        args: ``plan-from-image``'s parsed options.
        grid: ``(x_range, y_range)`` [m] of the planning grid, for ``--goal``.

    Raises:
        InputError: A bad planner, space, goal, sampling, radius or cost-model option.
        NotADirectoryError: ``--out`` is a file.
        IsADirectoryError: ``--video-out`` is a folder.
    """
    from sevnav.errors import InputError
    from sevnav.planning.path import CURVED_SPACES

    # smoothing is on by default where plan() supports it (not in the curved spaces)
    smooth = not args.no_smooth and args.space not in CURVED_SPACES
    options = planner_options_from_args(args, smooth=smooth)
    if args.goal is not None:
        (x0, x1), (y0, y1) = grid
        x, y = args.goal
        if not (x0 <= x < x1 and y0 <= y < y1):
            raise InputError(
                f"goal ({x:g}, {y:g}) m lies outside the map x in [{x0:g}, {x1:g}), "
                f"y in [{y0:g}, {y1:g}) m"
            )
    sampling = sampling_from_args(args)
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {args.out}")
    if args.video_out is not None and args.video_out.is_dir():
        raise IsADirectoryError(f"--video-out must name a video file, got {args.video_out}/")
    radius = 0.0 if args.robot_radius is None else args.robot_radius
    from sevnav.planning.compose import check_robot_radius

    check_robot_radius(radius)
    return PlanSettings(options, sampling, cost_model_from_args(args), radius)


def parameters(
    args: argparse.Namespace, settings: PlanSettings, segmenter: Any, *, grid: dict[str, Any]
) -> dict[str, Any]:
    """The run's parameters as each plan JSON records them (the camera is added per frame).

    Args:
        args: ``plan-from-image``'s parsed options.
        settings: Their values (:func:`settings_from_args`).
        segmenter: The loaded model (its input size is recorded).
        grid: ``resolution`` [m] and ``x_range`` / ``y_range`` [m] of the planning grid.
    """
    options = settings.options
    return {
        "planner": options.planner,
        "space": options.space,
        "time_limit_s": options.time_limit,
        "seed": options.seed,
        "turning_radius_m": options.turning_radius,
        "robot_radius_m": args.robot_radius,
        "smooth": options.smooth,
        **settings.sampling.to_json(),
        "every": args.every,
        "goal_rule": "given" if args.goal is not None else "sevnav.planning.default_goal",
        "weights": "bundled" if args.weights is None else str(args.weights),
        "backend": getattr(segmenter, "backend", None),
        "model_input_size": list(segmenter.input_size),
        "grid": {k: list(v) if isinstance(v, tuple) else v for k, v in grid.items()},
    }
