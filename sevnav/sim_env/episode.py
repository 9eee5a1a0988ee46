"""Typed records of the replay environment: one replayed frame, one episode.

Both are frozen: the environment builds a :class:`ReplayFrame` once per frame (the last few are
kept) and an :class:`Episode` per ``reset``; nothing mutates them afterwards. Their arrays are
shared, not copied: treat them as read-only.

Convention:
    Points (x, y) [m] in the base frame (x forward, y left); grids ``[iy, ix]``
    (``sevnav.costmap.grid``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import Costmap

__all__ = ["Episode", "ReplayFrame"]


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
