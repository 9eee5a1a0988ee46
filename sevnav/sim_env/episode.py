"""Typed records of the replay environment: its episode options, one replayed frame, one episode.

:class:`EpisodeOptions` is the value that says how episodes are set and scored (start, goal
range, tolerances, action capacity, failure penalty), validated on construction. The records
are frozen: the environment builds a :class:`ReplayFrame` once per frame (the last few are
kept) and an :class:`Episode` per ``reset``; nothing mutates them afterwards. Their arrays are
shared, not copied: treat them as read-only.

Convention:
    Points (x, y) [m] in the base frame (x forward, y left); grids ``[iy, ix]``
    (``sevnav.costmap.grid``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import Costmap
from sevnav.errors import InputError
from sevnav.sim_env.scoring import START_TOLERANCE

__all__ = ["Episode", "EpisodeOptions", "ReplayFrame"]


@dataclass(frozen=True)
class EpisodeOptions:
    """How the replay environment sets and scores its episodes.

    Attributes:
        start: Start (x, y) [m], the robot (default the origin; its own cell is usually
            unobserved, which the default cost model's ``unknown_cost`` allows).
        goal_range: ``(min, max)`` straight-line distance [m] of the goal from the start,
            ``0 <= min < max``.
        goal_tolerance: Largest distance [m] of the path's end from the goal that reaches it.
        start_tolerance: Largest distance [m] of the path's first waypoint from the start; a
            path that begins farther away fails (``scoring.START_TOLERANCE``, 0.1 m).
        max_waypoints: Capacity of the action's waypoint array, ≥ 2.
        failure_penalty: A failed path's reward is ``−failure_penalty · J*``, > 0.

    Raises:
        ValueError: A field out of its range (an :class:`~sevnav.errors.InputError`).
    """

    start: tuple[float, float] = (0.0, 0.0)
    goal_range: tuple[float, float] = (4.0, 15.0)
    goal_tolerance: float = 0.3
    start_tolerance: float = START_TOLERANCE
    max_waypoints: int = 1024
    failure_penalty: float = 10.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        start = np.asarray(self.start, dtype=np.float64).reshape(-1)
        if start.shape != (2,) or not np.isfinite(start).all():
            raise InputError(f"start must be a finite (x, y) [m], got {self.start!r}")
        set_(self, "start", (float(start[0]), float(start[1])))
        lo, hi = self.goal_range
        if not (0.0 <= lo < hi):
            raise InputError(
                f"goal_range must be (min, max) [m] with 0 <= min < max, got {self.goal_range}"
            )
        set_(self, "goal_range", (float(lo), float(hi)))
        for name in ("goal_tolerance", "start_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a finite distance >= 0 m, got {value!r}")
            set_(self, name, float(value))
        if int(self.max_waypoints) < 2:
            raise InputError(f"max_waypoints must be >= 2, got {self.max_waypoints!r}")
        set_(self, "max_waypoints", int(self.max_waypoints))
        penalty = self.failure_penalty
        if not (math.isfinite(penalty) and penalty > 0):
            raise InputError(f"failure_penalty must be > 0, got {penalty!r}")
        set_(self, "failure_penalty", float(penalty))


@dataclass(frozen=True, eq=False)
class ReplayFrame:
    """A frame as the environment replays it.

    Attributes:
        index: Position of the frame in the environment's frames.
        name: The frame's name (unique within its split).
        gt_levels: ``(ny, nx)`` uint8 ground-truth levels on the grid (``project_labels``;
            0 unknown, 1 impossible, 2 possible, 3 preferable).
        ground_truth: The costmap the scorer uses (from ``gt_levels``).
        predicted: The costmap the planner sees (from the environment's predictor).
        goals: ``(K, 2)`` float64 cell centres (x, y) [m] where a goal may be sampled; K = 0
            when the frame offers none.
    """

    index: int
    name: str
    gt_levels: NDArray[np.uint8]
    ground_truth: Costmap
    predicted: Costmap
    goals: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Episode:
    """One episode: a frame, its goal and the ground-truth optimum.

    Attributes:
        frame: The replayed frame.
        start: Start (x, y) [m], the robot.
        goal: Goal (x, y) [m].
        optimal_cost: J of the grid planner's optimum on the ground truth [m].
        optimal_length: Length of that optimum [m].
    """

    frame: ReplayFrame
    start: tuple[float, float]
    goal: tuple[float, float]
    optimal_cost: float
    optimal_length: float
