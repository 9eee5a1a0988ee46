"""Gymnasium replay environment: plan on one labelled frame, scored against its ground truth.

An episode is one frame and one goal. ``reset`` picks the frame, places the start at the robot
(``(0, 0)`` by default; its own cell is usually unobserved, which the planners' default
``unknown_cost`` allows) and samples the goal among ground-truth non-impossible cells whose
distance from the start lies in ``goal_range`` and that the grid planner can reach from the
start without crossing an impossible cell. ``step`` takes a whole path, scores it once with
:func:`~sevnav.sim_env.scoring.score_path` and ends the episode.

Observation and action are dicts of gymnasium spaces (see :mod:`~sevnav.sim_env.encoding`):
the predicted ``cost``, ``lethal`` and ``known`` grids with ``start`` and ``goal``; a path as
``waypoints`` (a fixed capacity, ``max_waypoints``) and a ``count`` (``count < 2``: no path).
:meth:`ReplayEnv.encode_path` and :meth:`ReplayEnv.no_path_action` build actions.

Reward: ``−J_gt`` (the path's ground-truth cost, :func:`sevnav.planning.cost.path_cost`) on
success; a failed path (no path, goal not reached, an impossible cell entered, or the grid left)
gets ``−failure_penalty · J*`` with ``J*`` the ground-truth optimum of the episode. Every score
(success, regret, level shares, ...) is in ``info``.

Convention:
    Base frame (REP 103) x forward, y left [m]; grid ``[iy, ix]``, origin = outer corner of cell
    (0, 0) (``sevnav.costmap.grid``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import DEFAULT_CAUTION, CameraModel, Costmap, GridSpec, GroundProjector
from sevnav.planning import plan
from sevnav.planning.cost import path_cost
from sevnav.planning.grid_planner import cost_field
from sevnav.sim_env.cameras import DATASET_CAMERAS, default_camera
from sevnav.sim_env.encoding import (
    decode_path,
    encode_observation,
    encode_path,
    make_spaces,
    no_path_action,
)
from sevnav.sim_env.predictors import FrameLike, make_predictor
from sevnav.sim_env.scoring import PathScore, ground_truth_costmap, score_path

__all__ = ["ReplayEnv"]


class ReplayEnv(gymnasium.Env):
    """Replays labelled frames as one-step planning episodes.

    Args:
        frames: Any sequence of frames (``image`` ``(H, W, 3)`` uint8 RGB, ``levels`` ``(H, W)``
            uint8 0 void / 1..3, unique ``name``); or None to read ``dataset``.
        dataset: Dataset name: read with ``open_dataset(dataset, root, split)`` when ``frames``
            is None, and the name of the default camera (``cameras.DATASET_CAMERAS``).
        root: Dataset folder.
        split: Dataset split.
        camera: The camera of the frames (scaled to each frame's size); default the dataset's
            documented assumption (``"synthetic"`` when no dataset is named).
        perception: ``"oracle"``, ``"model"`` or ``"cached"`` (see ``predictors``).
        weights: Model weights for ``model`` (None: the bundled default).
        segmenter: A ready ``Segmenter`` for ``model``.
        predictions: Folder of ``sevnav predict`` outputs for ``cached``.
        samples: MC-dropout samples for ``model`` (1: one pass; more: the cautious costmap,
            see ``predictors``).
        caution: ``k`` of the cautious rule (standard deviations).
        resolution: Grid cell edge [m/cell].
        x_range: Grid extent forward ``(low, high)`` [m].
        y_range: Grid extent left ``(low, high)`` [m].
        start: Start (x, y) [m], the robot.
        goal_range: ``(min, max)`` straight-line distance [m] of the goal from the start.
        goal_tolerance: Largest distance [m] of the path's end from the goal that reaches it.
        max_waypoints: Capacity of the action's waypoint array.
        length_weight: Cost per metre of the path cost J, as for the planners.
        unknown_cost: Severity cost of unknown cells, as for the planners (finite).
        failure_penalty: A failed path's reward is ``−failure_penalty · J*``.
        render_mode: Not supported (must be None).

    Raises:
        ValueError: Invalid parameters, or an empty or unreadable dataset.
        FileNotFoundError: Missing dataset folder, weights or predictions folder.
        KeyError: No camera given and no camera assumption for ``dataset``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        frames: Sequence[FrameLike] | None = None,
        *,
        dataset: str | None = None,
        root: str | os.PathLike[str] | None = None,
        split: str | None = None,
        camera: CameraModel | None = None,
        perception: str = "oracle",
        weights: str | os.PathLike[str] | None = None,
        segmenter: Any = None,
        predictions: str | os.PathLike[str] | None = None,
        samples: int = 1,
        caution: float = DEFAULT_CAUTION,
        resolution: float = 0.1,
        x_range: tuple[float, float] = (0.0, 20.0),
        y_range: tuple[float, float] = (-10.0, 10.0),
        start: tuple[float, float] = (0.0, 0.0),
        goal_range: tuple[float, float] = (4.0, 15.0),
        goal_tolerance: float = 0.3,
        max_waypoints: int = 1024,
        length_weight: float = 0.1,
        unknown_cost: float = 1.0,
        failure_penalty: float = 10.0,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"ReplayEnv does not render; render_mode must be None, got {render_mode!r}"
            )
        if frames is None:
            if dataset is None or root is None or split is None:
                raise ValueError("give frames, or dataset, root and split to read them")
            from sevnav.perception import open_dataset

            frames = open_dataset(dataset, root, split)
        if camera is None and (dataset or "synthetic") not in DATASET_CAMERAS:
            raise KeyError(
                f"no camera assumption for dataset {dataset!r}; known: "
                f"{', '.join(DATASET_CAMERAS)}; pass camera="
            )
        if len(frames) == 0:
            where = f" ({dataset} {split} in {root})" if root is not None else ""
            raise ValueError(f"the dataset has no frames{where}")
        lo, hi = goal_range
        if not (0.0 <= lo < hi):
            raise ValueError(
                f"goal_range must be (min, max) [m] with 0 <= min < max, got {goal_range}"
            )
        if not (math.isfinite(unknown_cost) and unknown_cost >= 0):
            raise ValueError(f"unknown_cost must be a finite number >= 0, got {unknown_cost!r}")
        if int(max_waypoints) < 2:
            raise ValueError(f"max_waypoints must be >= 2, got {max_waypoints!r}")
        if not (math.isfinite(failure_penalty) and failure_penalty > 0):
            raise ValueError(f"failure_penalty must be > 0, got {failure_penalty!r}")
        self.frames = frames
        self.dataset = dataset
        self.camera = camera
        self.perception = perception
        self.grid_spec = GridSpec.from_ranges(resolution, x_range, y_range)
        self.x_range = (float(x_range[0]), float(x_range[1]))
        self.y_range = (float(y_range[0]), float(y_range[1]))
        self.start = (float(start[0]), float(start[1]))
        self.goal_range = (float(lo), float(hi))
        self.goal_tolerance = float(goal_tolerance)
        self.max_waypoints = int(max_waypoints)
        self.length_weight = float(length_weight)
        self.unknown_cost = float(unknown_cost)
        self.failure_penalty = float(failure_penalty)
        self.render_mode = render_mode
        self._predict = make_predictor(
            perception,
            weights=weights,
            segmenter=segmenter,
            predictions=predictions,
            samples=samples,
            caution=caution,
        )
        self._projectors: dict[tuple[int, int], GroundProjector] = {}
        self._cache: dict[int, dict[str, Any]] = {}  # a few frames: name, costmaps, goals
        self._episode: dict[str, Any] | None = None

        self.observation_space, self.action_space = make_spaces(
            self.grid_spec, self.max_waypoints, self.unknown_cost
        )

    # -- frames, costmaps, goals ----------------------------------------------------------------

    def projector(self, image_size: tuple[int, int]) -> GroundProjector:
        """The ground projector for frames of ``image_size = (h, w)`` [px] (built once)."""
        size = (int(image_size[0]), int(image_size[1]))
        if size not in self._projectors:
            if self.camera is None:
                cam = default_camera(self.dataset or "synthetic", size)
            else:
                cam = self.camera if self.camera.image_size == size else self.camera.scaled_to(size)
            self._projectors[size] = GroundProjector(
                cam, self.grid_spec.resolution, self.x_range, self.y_range
            )
        return self._projectors[size]

    def _frame_data(self, index: int) -> dict[str, Any]:
        """Name, costmaps and goal candidates of frame ``index``; the last few are cached."""
        if index not in self._cache:
            frame = self.frames[index]
            projector = self.projector(frame.levels.shape)
            gt = ground_truth_costmap(projector.project_labels(frame.levels), projector.spec)
            predicted = self._predict(frame, projector, gt)
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[index] = {"name": frame.name, "gt": gt, "predicted": predicted}
        return self._cache[index]

    def frame_name(self, index: int) -> str:
        """Name of frame ``index``."""
        return self._frame_data(index)["name"]

    def costmaps(self, index: int) -> tuple[Costmap, Costmap]:
        """``(ground_truth, predicted)`` costmaps of frame ``index``."""
        data = self._frame_data(index)
        return data["gt"], data["predicted"]

    def goal_candidates(self, index: int) -> NDArray[np.float64]:
        """Cell centres where the goal of frame ``index`` may be sampled.

        Ground-truth level 2 or 3, within ``goal_range`` of the start, and reachable by the grid
        planner on the ground truth (no impossible cell crossed, unknown cells allowed).

        Returns:
            ``(K, 2)`` float64 (x, y) [m]; K = 0 when the frame offers no goal.
        """
        data = self._frame_data(index)
        if "goals" not in data:
            data["goals"] = self._goal_candidates(data["gt"])
        return data["goals"]

    def _goal_candidates(self, gt: Costmap) -> NDArray[np.float64]:
        if not gt.contains(self.start)[0] or gt.lethal_at(self.start)[0]:
            return np.zeros((0, 2))
        field = cost_field(
            gt, self.start, length_weight=self.length_weight, unknown_cost=self.unknown_cost
        )
        x, y = self.grid_spec.cell_centres()
        dist = np.hypot(x - self.start[0], y - self.start[1])
        ok = (
            np.isfinite(field)
            & gt.known
            & ~gt.lethal
            & (dist >= self.goal_range[0])
            & (dist <= self.goal_range[1])
        )
        return np.column_stack((x[ok], y[ok]))

    # -- gymnasium API --------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray], dict[str, Any]]:
        """Start an episode: a frame, the start and a sampled goal.

        Args:
            seed: Seed of the episode (same seed → same frame and goal).
            options: ``{"frame": index}`` to choose the frame, ``{"goal": (x, y)}`` to choose
                the goal [m] instead of sampling it.

        Returns:
            ``(observation, info)``; info holds ``frame``, ``frame_index``, ``optimal_cost``
            and ``optimal_length``.

        Raises:
            ValueError: The chosen frame offers no goal, no frame of the dataset does, or a
                frame index is out of range.
            NoPathFound: A goal given in ``options`` cannot be reached on the ground truth.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        if "frame" in options:
            index = int(options["frame"])
            if not 0 <= index < len(self.frames):
                raise ValueError(f"frame index {index} out of range for {len(self.frames)} frames")
            order = [index]
        else:
            order = [int(i) for i in self.np_random.permutation(len(self.frames))]
        for index in order:
            if "goal" in options:
                goal = np.asarray(options["goal"], dtype=np.float64).reshape(2)
                break
            candidates = self.goal_candidates(index)
            if len(candidates):
                goal = candidates[int(self.np_random.integers(len(candidates)))]
                break
        else:
            which = f"frame {self.frame_name(order[0])!r}" if len(order) == 1 else "any frame"
            raise ValueError(
                f"no goal can be sampled in {which}: no ground-truth level 2/3 cell at "
                f"{self.goal_range[0]}..{self.goal_range[1]} m is reachable from {self.start}"
            )
        gt, predicted = self.costmaps(index)
        kw = {"length_weight": self.length_weight, "unknown_cost": self.unknown_cost}
        optimum = plan(gt, self.start, (float(goal[0]), float(goal[1])), planner="grid", **kw)
        optimal_cost = path_cost(gt, optimum.waypoints, **kw)
        self._episode = {
            "index": index,
            "goal": goal,
            "gt": gt,
            "predicted": predicted,
            "optimal_cost": optimal_cost,
            "done": False,
        }
        info = {
            "frame": self.frame_name(index),
            "frame_index": index,
            "optimal_cost": optimal_cost,
            "optimal_length": optimum.length,
        }
        return self._observation(), info

    def step(
        self, action: dict[str, ArrayLike]
    ) -> tuple[dict[str, NDArray], float, bool, bool, dict[str, Any]]:
        """Score the path of ``action`` once and end the episode.

        Returns:
            ``(observation, reward, terminated=True, truncated=False, info)``; info holds the
            :class:`~sevnav.sim_env.scoring.PathScore` fields plus ``solved`` (a path was given),
            ``frame`` and ``frame_index``.

        Raises:
            RuntimeError: ``step`` before ``reset`` or after the episode ended.
        """
        ep = self._episode
        if ep is None or ep["done"]:
            raise RuntimeError("call reset() before step(); an episode takes exactly one step")
        ep["done"] = True
        waypoints = decode_path(action)
        solved = len(waypoints) >= 2
        if solved:
            score = score_path(
                ep["gt"],
                waypoints,
                ep["goal"],
                optimal_cost=ep["optimal_cost"],
                predicted=ep["predicted"],
                goal_tolerance=self.goal_tolerance,
                length_weight=self.length_weight,
                unknown_cost=self.unknown_cost,
            ).to_dict()
        else:
            goal_distance = float(np.hypot(*(ep["goal"] - np.asarray(self.start))))
            score = PathScore.no_path(ep["optimal_cost"], goal_distance).to_dict()
        reward = (
            -score["gt_cost"] if score["success"] else -self.failure_penalty * ep["optimal_cost"]
        )
        info = {
            "solved": solved,
            **score,
            "frame": self.frame_name(ep["index"]),
            "frame_index": ep["index"],
        }
        return self._observation(), float(reward), True, False, info

    # -- helpers --------------------------------------------------------------------------------

    @property
    def predicted_costmap(self) -> Costmap:
        """The costmap the planner sees in the current episode."""
        return self._current()["predicted"]

    @property
    def ground_truth_costmap(self) -> Costmap:
        """The ground-truth costmap the current episode is scored on."""
        return self._current()["gt"]

    @property
    def goal(self) -> tuple[float, float]:
        """The current episode's goal (x, y) [m]."""
        g = self._current()["goal"]
        return (float(g[0]), float(g[1]))

    def encode_path(self, waypoints: ArrayLike) -> dict[str, NDArray]:
        """The action for a path (see :func:`~sevnav.sim_env.encoding.encode_path`)."""
        return encode_path(waypoints, self.max_waypoints)

    def no_path_action(self) -> dict[str, NDArray]:
        """The action that reports "no path found"."""
        return no_path_action(self.max_waypoints)

    def _current(self) -> dict[str, Any]:
        if self._episode is None:
            raise RuntimeError("no episode: call reset() first")
        return self._episode

    def _observation(self) -> dict[str, NDArray]:
        ep = self._current()
        return encode_observation(ep["predicted"], self.start, ep["goal"], self.unknown_cost)
