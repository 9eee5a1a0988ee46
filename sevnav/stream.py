"""A stream of camera frames: perception ahead on a thread, a costmap and plan per frame, fusion.

What ``sevnav bag`` does per frame, and what a live node does per message, is
:meth:`FrameStream.process`: the frame's costmap (:func:`sevnav.pipeline.costmap_from_frame`)
or, with planning, its plan (:func:`sevnav.pipeline.plan_from_frame`), both from the same
probabilities (the cautious ones of the stream's :class:`~sevnav.costmap.Sampling` with MC
samples); then, with a pose,
those same probabilities fused into the odometry-frame window
(:meth:`sevnav.costmap.RollingCostmap.update_from_image`) by the same cost model, so the
fused grid's lethal cells follow the per-frame rule. The result is a :class:`FrameRecord`,
from which :mod:`sevnav.rosbag.messages` builds the messages.

:func:`predict_ahead` runs the model on the next frames on one background thread while the
caller plans the current one (torch releases the GIL).

Convention:
    Base frame (REP 103) x forward, y left [m]; poses ``(x, y, yaw)`` [m, m, rad] of the base
    frame in the odometry frame; images ``(H, W, 3)`` uint8 RGB.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import (
    DEFAULT_GRID,
    DEFAULT_SAMPLING,
    CameraModel,
    Costmap,
    CostModel,
    GridSpec,
    GroundProjector,
    RollingCostmap,
    Sampling,
)
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.pipeline import (
    START,
    SegmenterLike,
    costmap_from_frame,
    plan_from_frame,
)
from sevnav.planning import PlannedPath, PlannerOptions

__all__ = ["FrameRecord", "FrameStream", "FusedWindow", "predict_ahead"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FusedWindow:
    """The odometry-frame window the frames are fused in (:class:`~sevnav.costmap.RollingCostmap`).

    Attributes:
        size_m: ``(along x, along y)`` [m].
        resolution: Cell edge [m/cell].
        decay: Factor on old evidence per fused frame, in (0, 1].
    """

    size_m: tuple[float, float] = (40.0, 40.0)
    resolution: float = 0.1
    decay: float = 0.9


@dataclass(frozen=True, eq=False)
class FrameRecord:
    """What one frame produced, for the message builders (:mod:`sevnav.rosbag.messages`).

    Attributes:
        prediction: The segmenter's result (``probs``, ``levels`` ...) at the image's size.
        probs: ``(3, H, W)`` float32 probabilities the costmap was projected from and the
            fused grid fused (the cautious ones with ``samples > 1`` and a caution).
        costmap: The frame's costmap in the base frame (``frame_id`` the base frame).
        planned: Whether planning ran (the path message is empty when ``path`` is None).
        path: The plan, or None (no planning, or no path: see ``failure``).
        failure: Why planning found no path, else None.
        pose: The base frame's pose in the odometry frame, or None without motion.
        fused: The fused window (odometry frame) after this frame, or None without a pose.
    """

    prediction: Any
    probs: NDArray[np.float32]
    costmap: Costmap
    planned: bool
    path: PlannedPath | None
    failure: str | None
    pose: tuple[float, float, float] | None
    fused: Costmap | None

    @property
    def waypoints(self) -> NDArray[np.float64] | None:
        """``(N, 2)`` waypoints [m] in the base frame, or None without a path."""
        return None if self.path is None else self.path.waypoints

    @property
    def headings(self) -> NDArray[np.float64] | None:
        """``(N,)`` headings [rad] of SE2 planners, else None."""
        return None if self.path is None else self.path.headings


class FrameStream:
    """Costmap, plan and fused window of successive frames of one robot.

    Args:
        segmenter: Anything with ``predict(image, samples=...)`` (a ``Segmenter``).
        cost_model: Level costs, lethal rule and J's weights of every frame and of the fused
            window; None = ``CostModel()``.
        sampling: Forward passes per frame and the caution of MC dropout
            (:class:`~sevnav.costmap.Sampling`; default one pass).
        plan: Planner, budget, seed and smoothing of every frame
            (:class:`~sevnav.planning.PlannerOptions`), or None to stop at the costmap.
        grid: The single-frame base grid (default :data:`sevnav.costmap.DEFAULT_GRID`).
        fused: The odometry window, or None not to fuse.
        base_frame: The costmaps' and the path's frame.
        odom_frame: The fused window's frame.
        start: Where the robot stands in its base frame [m].
        robot_radius: Robot radius [m] >= 0: with planning, the plan is made on the costmap
            inflated by it (the record's costmap stays the frame's own).
    """

    def __init__(
        self,
        segmenter: SegmenterLike,
        *,
        cost_model: CostModel | None = None,
        sampling: Sampling = DEFAULT_SAMPLING,
        plan: PlannerOptions | None = None,
        grid: GridSpec = DEFAULT_GRID,
        fused: FusedWindow | None = None,
        base_frame: str = "base_link",
        odom_frame: str = "odom",
        start: tuple[float, float] = START,
        robot_radius: float = 0.0,
    ) -> None:
        self.segmenter = segmenter
        self.robot_radius = robot_radius
        self.cost_model = resolve_cost_model(cost_model)
        self.sampling, self.plan = sampling, plan
        self.grid, self.base_frame, self.start = grid, base_frame, start
        self.odom_frame = odom_frame
        self.rolling: RollingCostmap | None = None
        if fused is not None:
            self.rolling = RollingCostmap(
                fused.size_m,
                fused.resolution,
                decay=fused.decay,
                cost_model=self.cost_model,
                frame_id=odom_frame,
            )

    def projector(self, camera: CameraModel) -> GroundProjector:
        """A ground projector of ``camera`` on the stream's grid and cost model (build once)."""
        g = self.grid
        return GroundProjector(
            camera, g.resolution, g.x_range, g.y_range, cost_model=self.cost_model
        )

    def process(
        self,
        image: NDArray[np.uint8],
        camera: CameraModel,
        projector: GroundProjector,
        *,
        prediction: Any = None,
        pose: tuple[float, float, float] | None = None,
        goal: tuple[float, float] | None = None,
        on_costmap: Callable[[Costmap], object] | None = None,
    ) -> FrameRecord:
        """Costmap, plan (when planning) and fused window of one frame.

        Args:
            image: ``(H, W, 3)`` uint8 RGB frame.
            camera: The camera that took it.
            projector: Its ground projector (:meth:`projector`), reused across frames.
            prediction: The frame's prediction when already made (:func:`predict_ahead`).
            pose: The base frame's pose ``(x, y, yaw)`` in the odometry frame at the frame's
                stamp; None = not fused.
            goal: The goal ``(x, y)`` [m] in the base frame when planning; None = the
                default goal rule.
            on_costmap: Called with the frame's costmap as soon as it is made, before the
                planner runs (a live node publishes it then); the record holds the same one.

        Returns:
            The :class:`FrameRecord`.

        Raises:
            ValueError: Bad options (planner, samples, caution) or a frame of another size.
        """
        common: dict[str, Any] = {
            "projector": projector,
            "sampling": self.sampling,
            "cost_model": self.cost_model,
            "frame_id": self.base_frame,
            "prediction": prediction,
        }
        path, failure = None, None
        if self.plan is None or on_costmap is not None:
            frame = costmap_from_frame(image, camera, self.segmenter, **common)
            prediction, probs, costmap = frame.prediction, frame.probs, frame.costmap
            if on_costmap is not None:
                on_costmap(costmap)
            common["prediction"] = prediction  # planning below: perception is not repeated
        if self.plan is not None:
            result = plan_from_frame(
                image,
                camera,
                self.segmenter,
                options=self.plan,
                start=self.start,
                goal=goal,
                robot_radius=self.robot_radius,
                **common,
            )
            prediction, costmap = result.prediction, result.costmap  # the same costmap
            path, failure = result.path, result.failure
            probs = result.probs  # what the costmap was projected from
            if path is None:
                _log.info("no path: %s", failure)
        fused = None
        if self.rolling is not None and pose is not None:
            self.rolling.update_from_image(probs, projector, pose)
            fused = self.rolling.window()
        planned = self.plan is not None
        return FrameRecord(prediction, probs, costmap, planned, path, failure, pose, fused)


class _Picture(Protocol):
    """A frame of any source: what :func:`predict_ahead` needs of it."""

    @property
    def image(self) -> NDArray[np.uint8]:
        """``(H, W, 3)`` uint8 RGB (or ``(H, W)`` gray)."""
        ...


FrameT = TypeVar("FrameT", bound=_Picture)


def predict_ahead(
    frames: Iterator[FrameT],
    segmenter: Any,
    samples: int,
    on_read: Callable[[FrameT], object],
    ahead: int = 2,
) -> Iterator[tuple[FrameT, Any, float, float]]:
    """``(frame, prediction, read_s, perception_s)`` with perception running ahead on a thread.

    Args:
        frames: The frames, read lazily: anything with an ``image`` (``plan-from-image``'s
            ``InputFrame``, ``sevnav bag``'s ``BagFrame``).
        segmenter: Anything with ``predict(image, samples)`` (a ``Segmenter``).
        samples: 1 = one deterministic pass, N >= 2 = N Monte-Carlo dropout passes.
        on_read: Called with each frame on the caller's thread once its prediction is queued.
        ahead: Predictions queued before the oldest is handed out.

    Frames are decoded here and their predictions computed on one background thread, up to
    ``ahead`` frames before the caller uses them (torch releases the GIL while the caller plans
    the previous frame). ``on_read(frame)`` runs here after each frame is queued (the first
    frame's projector is built while the model's first, slowest pass runs). A frame that cannot
    be read raises only after the frames before it.
    """

    def predict(image: NDArray[np.uint8]) -> tuple[Any, float]:
        t0 = time.perf_counter()
        out = segmenter.predict(image) if samples == 1 else segmenter.predict(image, samples)
        return out, time.perf_counter() - t0

    def ready(
        entry: tuple[FrameT, float, Future[tuple[Any, float]]],
    ) -> tuple[FrameT, Any, float, float]:
        frame, read_s, future = entry
        prediction, perception_s = future.result()
        return frame, prediction, read_s, perception_s

    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="perception") as pool:
        pending: deque[tuple[FrameT, float, Future[tuple[Any, float]]]] = deque()
        t = time.perf_counter()
        while True:
            try:
                frame = next(frames)
            except StopIteration:
                break
            except Exception:  # a frame that cannot be read: the ones before it come first
                while pending:
                    yield ready(pending.popleft())
                raise
            pending.append((frame, time.perf_counter() - t, pool.submit(predict, frame.image)))
            on_read(frame)
            while len(pending) > ahead:
                yield ready(pending.popleft())
            t = time.perf_counter()
        while pending:
            yield ready(pending.popleft())
