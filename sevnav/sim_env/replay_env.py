"""Gymnasium replay environment: plan on one labelled frame, scored against its ground truth.

An episode is one frame and one goal. ``reset`` picks the frame, places the start at the robot
(``(0, 0)`` by default; its own cell is usually unobserved, which the default cost model's
``unknown_cost`` allows) and samples the goal among ground-truth non-impossible cells whose
distance from the start lies in ``goal_range`` and that the grid planner can reach from the
start without crossing an impossible cell. ``step`` takes a whole path, scores it once with
:func:`~sevnav.sim_env.scoring.score_path` and ends the episode.

What the planner sees comes from a predictor (:mod:`~sevnav.sim_env.predictors`): the ground
truth (oracle), a model's probabilities, or probabilities cached by ``sevnav predict``;
``perception="oracle" | "model" | "cached"`` is the shorthand. The options travel as frozen
values: :class:`~sevnav.sim_env.episode.EpisodeOptions` (start, goal range, tolerances,
capacity, penalty), :class:`~sevnav.costmap.Sampling` (MC dropout of the model) and
:class:`~sevnav.costmap.CostModel`. Each replayed frame is a
:class:`~sevnav.sim_env.episode.ReplayFrame` and each episode an
:class:`~sevnav.sim_env.episode.Episode` (typed, frozen records).

Observation and action are dicts of gymnasium spaces (see :mod:`~sevnav.sim_env.encoding`):
the predicted ``cost``, ``lethal`` and ``known`` grids with ``start`` and ``goal``; a path as
``waypoints`` (a fixed capacity, ``max_waypoints``) and a ``count`` (``count < 2``: no path).
:meth:`ReplayEnv.encode_path` and :meth:`ReplayEnv.no_path_action` build actions.

Reward: ``−J_gt`` (the path's ground-truth cost, :func:`sevnav.planning.cost.path_cost`) on
success; a failed path (no path, a first waypoint farther than ``start_tolerance`` from the
start, goal not reached, an impossible cell entered, or the grid left) gets
``−failure_penalty · J*`` with ``J*`` the ground-truth optimum of the episode; ``step`` raises
only for a malformed action, never for a bad path. Every score (success, regret, ...) is in
``info``.

Convention:
    Base frame (REP 103) x forward, y left [m]; grid ``[iy, ix]``, origin = outer corner of cell
    (0, 0) (``sevnav.costmap.grid``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import (
    DEFAULT_SAMPLING,
    CameraModel,
    Costmap,
    CostModel,
    GridSpec,
    GroundProjector,
    Sampling,
)
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning import PlannerOptions, plan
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
from sevnav.sim_env.episode import Episode, EpisodeOptions, ReplayFrame
from sevnav.sim_env.predictors import FrameLike, Predictor, make_predictor
from sevnav.sim_env.scoring import PathScore, ground_truth_costmap, score_path

__all__ = ["ReplayEnv"]


class ReplayEnv(gymnasium.Env):
    """Replays labelled frames as one-step planning episodes.

    Made by ``gymnasium.make("sevnav.sim_env:sevnav/Replay-v0", frames=...)`` in any
    interpreter: gymnasium imports the module before the colon, which registers the id.
    ``gymnasium.make("sevnav/Replay-v0", ...)`` works only once ``sevnav.sim_env`` was imported
    (gymnasium 1.x loads no plugins; before that import its ``NamespaceNotFound`` is raised inside
    gymnasium, where sevnav cannot add to its message).

    Args:
        frames: Any sequence of frames (``image`` ``(H, W, 3)`` uint8 RGB, ``levels`` ``(H, W)``
            uint8 0 void / 1..3, unique ``name``); or None to read ``dataset``.
        predictor: What the planner sees (:class:`~sevnav.sim_env.predictors.Predictor`:
            ``OraclePredictor()``, ``ModelPredictor(segmenter)``, ``CachedPredictor(folder)``);
            None: built from the ``perception`` shorthand.
        perception: Shorthand for the predictor: ``"oracle"`` (the default), ``"model"`` (with
            ``weights``) or ``"cached"`` (with ``predictions``); not with ``predictor``.
        weights: Model weights for ``perception="model"`` (None: the bundled default).
        predictions: Folder of ``sevnav predict`` outputs for ``perception="cached"``.
        sampling: MC-dropout samples and caution for ``perception="model"``
            (:class:`~sevnav.costmap.Sampling`; default one pass; more samples: the cautious
            costmap of :class:`~sevnav.sim_env.predictors.ModelPredictor`).
        backend: Inference backend of ``perception="model"`` (``"onnxruntime"`` or
            ``"torch"``; None: ``Segmenter.load``'s choice, torch with more than one sample).
        dataset: Dataset name: read with ``open_dataset(dataset, root, split)`` when ``frames``
            is None, and the name of the default camera (``cameras.DATASET_CAMERAS``).
        root: Dataset folder.
        split: Dataset split.
        camera: The camera of the frames (scaled to each frame's size); default the dataset's
            documented assumption (``"synthetic"`` when no dataset is named).
        grid: The costmap grid; default ``GridSpec.from_ranges()`` (0.1 m cells, x 0–20 m,
            y −10–10 m).
        episode_options: Start, goal range, tolerances, action capacity and failure penalty
            (:class:`~sevnav.sim_env.episode.EpisodeOptions`; default ``EpisodeOptions()``).
        cost_model: Level costs, lethal rule and J's weights of projection, planning and
            scoring (default ``CostModel()``; its ``unknown_cost`` must be finite).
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
        predictor: Predictor | None = None,
        *,
        perception: str | None = None,
        weights: str | os.PathLike[str] | None = None,
        predictions: str | os.PathLike[str] | None = None,
        sampling: Sampling = DEFAULT_SAMPLING,
        backend: str | None = None,
        dataset: str | None = None,
        root: str | os.PathLike[str] | None = None,
        split: str | None = None,
        camera: CameraModel | None = None,
        grid: GridSpec | None = None,
        episode_options: EpisodeOptions | None = None,
        cost_model: CostModel | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise InputError(
                f"ReplayEnv does not render; render_mode must be None, got {render_mode!r}"
            )
        if frames is None:
            if dataset is None or root is None or split is None:
                raise InputError("give frames, or dataset, root and split to read them")
            from sevnav.perception import open_dataset

            frames = open_dataset(dataset, root, split)
        if camera is None and (dataset or "synthetic") not in DATASET_CAMERAS:
            raise KeyError(
                f"no camera assumption for dataset {dataset!r}; known: "
                f"{', '.join(DATASET_CAMERAS)}; pass camera="
            )
        if len(frames) == 0:
            where = f" ({dataset} {split} in {root})" if root is not None else ""
            raise InputError(f"the dataset has no frames{where}")
        if grid is not None and not isinstance(grid, GridSpec):
            raise InputError(f"grid must be a GridSpec, got {type(grid).__name__}")
        episodes = EpisodeOptions() if episode_options is None else episode_options
        if not isinstance(episodes, EpisodeOptions):
            raise InputError(
                f"episode_options must be EpisodeOptions, got {type(episodes).__name__}"
            )
        model = resolve_cost_model(cost_model)
        if model.unknown_cost is None:
            raise InputError("unknown_cost must be a finite number >= 0, got None")
        self.frames: Sequence[FrameLike] = frames
        self.dataset = dataset
        self.camera = camera
        self.predictor = _predictor(predictor, perception, weights, predictions, sampling, backend)
        self.grid_spec = grid if grid is not None else GridSpec.from_ranges()
        self.episode_options = episodes
        self.start = episodes.start
        self.goal_range = episodes.goal_range
        self.goal_tolerance = episodes.goal_tolerance
        self.start_tolerance = episodes.start_tolerance
        self.max_waypoints = episodes.max_waypoints
        self.failure_penalty = episodes.failure_penalty
        self.cost_model = model
        self.render_mode = render_mode
        self._projectors: dict[tuple[int, int], GroundProjector] = {}
        self._replayed: dict[int, ReplayFrame] = {}  # the last few frames
        self._episode: Episode | None = None
        self._stepped = False

        self.observation_space, self.action_space = make_spaces(
            self.grid_spec, self.max_waypoints, model
        )

    # -- frames, costmaps, goals ----------------------------------------------------------------

    @property
    def x_range(self) -> tuple[float, float]:
        """Forward extent ``(low, high)`` [m] of the grid."""
        spec = self.grid_spec
        return (spec.origin[0], spec.origin[0] + spec.shape[1] * spec.resolution)

    @property
    def y_range(self) -> tuple[float, float]:
        """Lateral extent ``(low, high)`` [m] of the grid."""
        spec = self.grid_spec
        return (spec.origin[1], spec.origin[1] + spec.shape[0] * spec.resolution)

    def projector(self, image_size: tuple[int, int]) -> GroundProjector:
        """The ground projector for frames of ``image_size = (h, w)`` [px] (built once)."""
        size = (int(image_size[0]), int(image_size[1]))
        if size not in self._projectors:
            if self.camera is None:
                cam = default_camera(self.dataset or "synthetic", size)
            else:
                cam = self.camera if self.camera.image_size == size else self.camera.scaled_to(size)
            projector = GroundProjector(
                cam,
                self.grid_spec.resolution,
                self.x_range,
                self.y_range,
                cost_model=self.cost_model,
            )
            if projector.spec != self.grid_spec:
                raise InputError(f"grid {self.grid_spec} is not one a projector can build")
            self._projectors[size] = projector
        return self._projectors[size]

    def replay_frame(self, index: int) -> ReplayFrame:
        """Frame ``index`` as replayed: costmaps, ground-truth levels, goal candidates.

        Built on first use; the last few are kept.
        """
        if index not in self._replayed:
            frame = self.frames[index]
            projector = self.projector(frame.levels.shape)
            levels = projector.project_labels(frame.levels)
            gt = ground_truth_costmap(levels, projector.spec, cost_model=self.cost_model)
            record = ReplayFrame(
                index=index,
                name=frame.name,
                gt_levels=levels,
                ground_truth=gt,
                predicted=self.predictor.costmap(frame, projector, gt),
                goals=self._goal_candidates(gt),
            )
            if len(self._replayed) >= 4:
                self._replayed.pop(next(iter(self._replayed)))
            self._replayed[index] = record
        return self._replayed[index]

    def frame_name(self, index: int) -> str:
        """Name of frame ``index``."""
        return self.replay_frame(index).name

    def ground_truth_levels(self, index: int) -> NDArray[np.uint8]:
        """``(ny, nx)`` uint8 ground-truth levels of frame ``index`` on the grid (0 unknown)."""
        return self.replay_frame(index).gt_levels

    def costmaps(self, index: int) -> tuple[Costmap, Costmap]:
        """``(ground_truth, predicted)`` costmaps of frame ``index``."""
        record = self.replay_frame(index)
        return record.ground_truth, record.predicted

    def goal_candidates(self, index: int) -> NDArray[np.float64]:
        """Cell centres where the goal of frame ``index`` may be sampled.

        Ground-truth level 2 or 3, within ``goal_range`` of the start, and reachable by the grid
        planner on the ground truth (no impossible cell crossed, unknown cells allowed).

        Returns:
            ``(K, 2)`` float64 (x, y) [m]; K = 0 when the frame offers no goal.
        """
        return self.replay_frame(index).goals

    def _goal_candidates(self, gt: Costmap) -> NDArray[np.float64]:
        if not gt.contains(self.start)[0] or gt.lethal_at(self.start)[0]:
            return np.zeros((0, 2))
        field = cost_field(gt, self.start, cost_model=self.cost_model)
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
                raise InputError(f"frame index {index} out of range for {len(self.frames)} frames")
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
            raise InputError(
                f"no goal can be sampled in {which}: no ground-truth level 2/3 cell at "
                f"{self.goal_range[0]}..{self.goal_range[1]} m is reachable from {self.start}"
            )
        record = self.replay_frame(index)
        goal_xy = (float(goal[0]), float(goal[1]))
        model = self.cost_model
        optimum = plan(
            record.ground_truth,
            self.start,
            goal_xy,
            options=PlannerOptions("grid"),
            cost_model=model,
        )
        self._episode = Episode(
            frame=record,
            start=self.start,
            goal=goal_xy,
            optimal_cost=path_cost(record.ground_truth, optimum.waypoints, cost_model=model),
            optimal_length=optimum.length,
        )
        self._stepped = False
        info = {
            "frame": record.name,
            "frame_index": index,
            "optimal_cost": self._episode.optimal_cost,
            "optimal_length": self._episode.optimal_length,
        }
        return self._observation(), info

    def step(
        self, action: Mapping[str, ArrayLike]
    ) -> tuple[dict[str, NDArray], float, bool, bool, dict[str, Any]]:
        """Score the path of ``action`` once and end the episode.

        Returns:
            ``(observation, reward, terminated=True, truncated=False, info)``; info holds the
            :class:`~sevnav.sim_env.scoring.PathScore` fields plus ``solved`` (a path was given),
            ``frame`` and ``frame_index``.

        Raises:
            RuntimeError: ``step`` before ``reset`` or after the episode ended.
            ValueError: A malformed action (not of the action space).
        """
        ep = self._episode
        if ep is None or self._stepped:
            raise RuntimeError("call reset() before step(); an episode takes exactly one step")
        self._stepped = True
        waypoints = decode_path(action)
        solved = len(waypoints) >= 2
        if solved:
            score = score_path(
                ep.frame.ground_truth,
                waypoints,
                ep.goal,
                optimal_cost=ep.optimal_cost,
                start=ep.start,
                predicted=ep.frame.predicted,
                goal_tolerance=self.goal_tolerance,
                start_tolerance=self.start_tolerance,
                cost_model=self.cost_model,
            ).to_dict()
        else:
            goal_distance = math.dist(ep.goal, ep.start)
            score = PathScore.no_path(ep.optimal_cost, goal_distance).to_dict()
        reward = -score["gt_cost"] if score["success"] else -self.failure_penalty * ep.optimal_cost
        info = {
            "solved": solved,
            **score,
            "frame": ep.frame.name,
            "frame_index": ep.frame.index,
        }
        return self._observation(), float(reward), True, False, info

    # -- helpers --------------------------------------------------------------------------------

    @property
    def episode(self) -> Episode:
        """The current episode's record.

        Raises:
            RuntimeError: No episode yet (call ``reset`` first).
        """
        if self._episode is None:
            raise RuntimeError("no episode: call reset() first")
        return self._episode

    @property
    def predicted_costmap(self) -> Costmap:
        """The costmap the planner sees in the current episode."""
        return self.episode.frame.predicted

    @property
    def ground_truth_costmap(self) -> Costmap:
        """The ground-truth costmap the current episode is scored on."""
        return self.episode.frame.ground_truth

    @property
    def goal(self) -> tuple[float, float]:
        """The current episode's goal (x, y) [m]."""
        return self.episode.goal

    def encode_path(self, waypoints: ArrayLike) -> dict[str, NDArray]:
        """The action for a path (see :func:`~sevnav.sim_env.encoding.encode_path`)."""
        return encode_path(waypoints, self.max_waypoints)

    def no_path_action(self) -> dict[str, NDArray]:
        """The action that reports "no path found"."""
        return no_path_action(self.max_waypoints)

    def _observation(self) -> dict[str, NDArray]:
        ep = self.episode
        return encode_observation(ep.frame.predicted, ep.start, ep.goal, self.cost_model)


def _predictor(
    predictor: Predictor | None,
    perception: str | None,
    weights: str | os.PathLike[str] | None,
    predictions: str | os.PathLike[str] | None,
    sampling: Sampling = DEFAULT_SAMPLING,
    backend: str | None = None,
) -> Predictor:
    """The predictor object, or the one the ``perception`` shorthand names."""
    if predictor is None:
        return make_predictor(
            perception or "oracle",
            weights=weights,
            predictions=predictions,
            sampling=sampling,
            backend=backend,
        )
    given = (perception, weights, predictions, backend)
    if any(v is not None for v in given) or sampling != DEFAULT_SAMPLING:
        raise InputError(
            "give a predictor object or the perception shorthand (with weights / predictions), "
            "not both"
        )
    if not isinstance(predictor, Predictor):
        raise InputError(
            "predictor must have a costmap(frame, projector, ground_truth) method, got "
            f"{type(predictor).__name__}"
        )
    return predictor
