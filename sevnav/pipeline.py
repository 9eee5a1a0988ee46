"""One frame in, one plan out: perception → ground projection → the planning composer.

:func:`plan_from_frame` is the frame → plan function of ``plan-from-image`` (every frame of its
images, folders and videos) and of ``sevnav bag --plan``; :func:`costmap_from_frame` (its
first two steps) is what ``sevnav bag`` without ``--plan`` and the replay environment's model
predictor (:class:`sevnav.sim_env.predictors.ModelPredictor`, which plans with the agent's
planner, not this one) call:

1. **perception**: ``segmenter.predict`` gives per-pixel probabilities, with the
   :class:`~sevnav.costmap.Sampling` of the call (one pass, or the MC-dropout samples and
   their cautious probabilities, :func:`sevnav.costmap.cautious_probs`);
2. **projection**: ``GroundProjector.costmap`` turns them into a base-frame costmap with the
   cost model's level costs and lethal rule (:func:`costmap_from_probabilities`, also the
   step that cached probabilities go through);
3. **planning**: :func:`sevnav.planning.plan_attempt`, the one composer of inflation by the
   robot radius, start/goal checks, the default goal (chosen on the inflated costmap) and the
   planner of the :class:`~sevnav.planning.PlannerOptions`, which :func:`sevnav.planning.plan`
   uses too.

So the prediction → costmap conversion (sampling and caution rule, camera scaling, cost model,
lethal rule) and the costmap → plan composition each exist once, and a frame gives the same
costmap and plan whichever of these paths it takes.

What the job itself cannot do is a *failure*, reported in :attr:`FramePlan.failure` (no
reachable goal, no path within the budget, the robot's own cell inside an inflated obstacle);
bad input (options, a given goal outside the map or in an obstacle) raises ``ValueError``.

Convention:
    Base frame (REP 103) x forward, y left [m]; the robot stands at ``start`` (default the
    origin); images ``(H, W, 3)`` uint8 RGB; probabilities ``(3, H, W)`` float32 ordered
    [impossible, possible, preferable] at the image's size; timings [s].
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import (
    DEFAULT_SAMPLING,
    CameraModel,
    Costmap,
    CostModel,
    GroundProjector,
    Sampling,
)
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning import DEFAULT_OPTIONS, PlannedPath, PlannerOptions, plan_attempt
from sevnav.planning.compose import check_robot_radius

__all__ = [
    "FrameCostmap",
    "FramePlan",
    "SegmenterLike",
    "costmap_from_frame",
    "costmap_from_probabilities",
    "plan_from_frame",
]

START = (0.0, 0.0)
"""Where the robot stands in its base frame [m]."""


class SegmenterLike(Protocol):
    """What the pipeline needs of a segmenter (``sevnav.perception.Segmenter`` has it)."""

    def predict(self, image: NDArray[np.uint8], samples: int = 0) -> Any:
        """Driveability with ``probs`` ``(3, H, W)`` and ``levels`` ``(H, W)`` at the image size."""
        ...


@dataclass(frozen=True, eq=False)
class FrameCostmap:
    """One frame's prediction and the costmap projected from it (:func:`costmap_from_frame`).

    Attributes:
        prediction: The segmenter's result (``sevnav.perception.Driveability``: ``probs``,
            ``levels``, ``expected``, ``std`` with MC dropout) at the image's size.
        probs: ``(3, H, W)`` float32 probabilities that were projected: ``prediction.probs``,
            or their cautious version (:meth:`sevnav.costmap.Sampling.probabilities`).
        costmap: The projected costmap (base frame), before any inflation.
        cost_model: The cost model of the projection (level costs, lethal rule).
        projector: The ground projector used; pass it to the next frame of the same camera.
        timings: ``perception_s`` and ``projection_s`` [s].
    """

    prediction: Any
    probs: NDArray[np.float32]
    costmap: Costmap
    cost_model: CostModel
    projector: GroundProjector
    timings: dict[str, float]


@dataclass(frozen=True, eq=False)
class FramePlan:
    """Everything one frame produced, in the order the pipeline made it.

    Attributes:
        prediction: The segmenter's result (``sevnav.perception.Driveability``: ``probs``,
            ``levels``, ``expected``) at the image's size.
        costmap: The projected costmap (base frame), before inflation.
        planning_costmap: What the goal rule and the planner used: ``costmap`` inflated by the
            robot radius (``costmap`` itself when the radius is 0).
        goal: The goal (x, y) [m], or None when no goal could be chosen.
        path: The plan, or None (see ``failure``).
        failure: Why there is no path (one sentence), or None when ``path`` is set.
        timings: Stage → wall time [s]: ``perception_s``, ``projection_s`` (projection and
            inflation), ``goal_s`` (0 for a given goal), ``planning_s``.
        cost_model: The cost model of projection, goal and planning.
        status: ``path.status`` when solved; else the failure's kind (``"No goal"``, the
            planner's status such as ``"Timeout"``, or ``"Start in obstacle"``).
        projector: The ground projector used; pass it to the next frame of the same camera to
            skip its set-up.
        probs: ``(3, H, W)`` float32 probabilities ``costmap`` was projected from (the
            cautious ones with MC samples and a caution; :attr:`FrameCostmap.probs`).
    """

    prediction: Any
    costmap: Costmap
    planning_costmap: Costmap
    goal: tuple[float, float] | None
    path: PlannedPath | None
    failure: str | None
    timings: dict[str, float]
    cost_model: CostModel
    status: str
    projector: GroundProjector
    probs: NDArray[np.float32]

    @property
    def solved(self) -> bool:
        """Whether a path was found."""
        return self.path is not None


def _image_size(image: NDArray[np.uint8]) -> tuple[int, int]:
    arr = np.asarray(image)
    if arr.ndim not in (2, 3):
        raise InputError(f"image must be (H, W, 3) RGB or (H, W) gray, got shape {arr.shape}")
    return int(arr.shape[0]), int(arr.shape[1])


def _projector(
    image_size: tuple[int, int],
    camera: CameraModel,
    projector: GroundProjector | None,
    cost_model: CostModel,
) -> GroundProjector:
    if projector is not None:
        if not isinstance(projector, GroundProjector):
            raise InputError(f"projector must be a GroundProjector, got {type(projector).__name__}")
        if projector.image_size != image_size:
            raise InputError(
                f"the image has size {image_size} (h, w) but the projector's camera expects "
                f"{projector.image_size}"
            )
        return projector
    if not isinstance(camera, CameraModel):
        raise InputError(f"camera must be a CameraModel, got {type(camera).__name__}")
    if camera.image_size != image_size:
        camera = camera.scaled_to(image_size)
    return GroundProjector(camera, cost_model=cost_model)


def _sampling(sampling: Any) -> Sampling:
    if not isinstance(sampling, Sampling):
        raise InputError(f"sampling must be a Sampling, got {type(sampling).__name__}")
    return sampling


def costmap_from_probabilities(
    probs: NDArray[np.floating[Any]],
    projector: GroundProjector,
    *,
    cost_model: CostModel | None = None,
    frame_id: str = "base_link",
) -> Costmap:
    """Project per-pixel probabilities onto the ground grid: the costmap a planner sees.

    Args:
        probs: ``(3, H, W)`` probabilities [impossible, possible, preferable] at the
            projector's image size (each pixel summing to 1).
        projector: The ground projector of the camera that took the frame.
        cost_model: Level costs and lethal rule; None = the projector's.
        frame_id: Frame of the costmap.

    Returns:
        The base-frame :class:`~sevnav.costmap.Costmap`: severity cost of the projected
        probabilities, lethal cells by the cost model's rule, NaN where unknown.

    Raises:
        ValueError: ``projector`` is not a ``GroundProjector``, or ``probs`` are not
            probabilities of its image size.
    """
    if not isinstance(projector, GroundProjector):
        raise InputError(f"projector must be a GroundProjector, got {type(projector).__name__}")
    return projector.costmap(probs, frame_id, cost_model=cost_model)


def costmap_from_frame(
    image: NDArray[np.uint8],
    camera: CameraModel,
    segmenter: SegmenterLike,
    *,
    sampling: Sampling = DEFAULT_SAMPLING,
    cost_model: CostModel | None = None,
    projector: GroundProjector | None = None,
    frame_id: str = "base_link",
    prediction: Any = None,
) -> FrameCostmap:
    """Perception and ground projection of one camera frame: its costmap, without a plan.

    The first two steps of :func:`plan_from_frame`, which calls this.

    Args:
        image: ``(H, W, 3)`` uint8 RGB (or ``(H, W)`` gray) frame.
        camera: The camera that took it; scaled to the image's size when that differs
            (ignored when ``projector`` is given).
        segmenter: Anything with ``predict(image, samples=...)`` (a ``Segmenter``).
        sampling: Forward passes and caution (:class:`~sevnav.costmap.Sampling`; default one
            deterministic pass). With ``samples > 1`` torch's global generator draws the
            dropout masks, and the cautious probabilities are projected unless the caution is
            None (the mean of the samples). ``samples > 1`` needs a segmenter loaded with
            ``backend="torch"`` (MC dropout is not in the ONNX graph).
        cost_model: Level costs and lethal rule; None = the projector's model
            (``CostModel()`` when this builds the projector).
        projector: A ready ``GroundProjector`` for frames of this size; None = build one on
            the default grid (0.1 m cells, x ∈ [0, 20) m, y ∈ [-10, 10) m).
        frame_id: Frame of the costmap.
        prediction: The segmenter's result for this image when it was already computed
            (with ``sampling.samples`` passes); perception is then skipped (``perception_s``
            0) and ``segmenter`` not used.

    Returns:
        The :class:`FrameCostmap`.

    Raises:
        ValueError: ``sampling`` not a ``Sampling``, an image that is not ``(H, W[, 3])``, or
            of another size than ``projector``'s.
    """
    sampling = _sampling(sampling)
    size = _image_size(image)
    t0 = time.perf_counter()
    if prediction is None:
        n = sampling.samples
        prediction = segmenter.predict(image) if n == 1 else segmenter.predict(image, n)
    t1 = time.perf_counter()
    if cost_model is None and projector is not None:
        model = projector.cost_model
    else:
        model = resolve_cost_model(cost_model)
    proj = _projector(size, camera, projector, model)
    probs = sampling.probabilities(prediction)
    costmap = costmap_from_probabilities(probs, proj, cost_model=model, frame_id=frame_id)
    timings = {"perception_s": t1 - t0, "projection_s": time.perf_counter() - t1}
    return FrameCostmap(prediction, probs, costmap, model, proj, timings)


def plan_from_frame(
    image: NDArray[np.uint8],
    camera: CameraModel,
    segmenter: SegmenterLike,
    *,
    goal: tuple[float, float] | None = None,
    options: PlannerOptions = DEFAULT_OPTIONS,
    robot_radius: float = 0.0,
    cost_model: CostModel | None = None,
    sampling: Sampling = DEFAULT_SAMPLING,
    projector: GroundProjector | None = None,
    start: tuple[float, float] = START,
    frame_id: str = "base_link",
    prediction: Any = None,
) -> FramePlan:
    """Plan from one camera frame.

    Args:
        image: ``(H, W, 3)`` uint8 RGB (or ``(H, W)`` gray) frame.
        camera: The camera that took it; scaled to the image's size when that differs
            (ignored when ``projector`` is given).
        segmenter: Anything with ``predict(image, samples=...)`` (a ``Segmenter``).
        goal: Goal (x, y) [m] in the base frame; None = the default goal rule on the planning
            costmap.
        options: Planner, budget [s], seed, space, turning radius, smoothing
            (:class:`~sevnav.planning.PlannerOptions`; default BIT*, 0.25 s, no smoothing).
        robot_radius: Robot radius [m], ≥ 0; > 0 plans on the costmap inflated by it.
        cost_model: Level costs, lethal rule and J's weights; None = the projector's model
            (``CostModel()`` when the pipeline builds the projector).
        sampling: Forward passes and caution (:class:`~sevnav.costmap.Sampling`; default one
            pass; ``Sampling(N)`` plans on the cautious costmap of N MC-dropout samples with
            ``k = 1``, ``Sampling(N, caution=None)`` on their mean).
        projector: A ready ``GroundProjector`` for frames of this size (reuse it across the
            frames of one camera); None = build one on the default grid (0.1 m cells,
            x ∈ [0, 20) m, y ∈ [-10, 10) m).
        start: Where the robot stands (x, y) [m].
        frame_id: Frame of the costmaps and the path.
        prediction: The segmenter's result for this image when it was already computed (for
            example ahead, on another thread); perception is then skipped (``perception_s``
            0) and ``segmenter`` is not used (``sampling`` says how it was made).

    Returns:
        The :class:`FramePlan`; ``path`` None with a ``failure`` when the job had no result.

    Raises:
        ValueError: Bad options (``options``, ``sampling`` or radius), an image of another
            size than ``projector``'s, a start outside the map (or in unknown space that the
            cost model forbids), or a given goal outside the map, in an obstacle or within
            the robot radius of one.
    """
    if not isinstance(options, PlannerOptions):
        raise InputError(f"options must be PlannerOptions, got {type(options).__name__}")
    check_robot_radius(robot_radius)  # before perception, which takes the time
    frame = costmap_from_frame(
        image,
        camera,
        segmenter,
        sampling=sampling,
        cost_model=cost_model,
        projector=projector,
        frame_id=frame_id,
        prediction=prediction,
    )
    attempt = plan_attempt(
        frame.costmap,
        start,
        goal,
        options=options,
        cost_model=frame.cost_model,
        robot_radius=robot_radius,
    )
    steps = attempt.timings
    timings = {
        "perception_s": frame.timings["perception_s"],
        "projection_s": frame.timings["projection_s"] + steps["inflation_s"],
        "goal_s": steps["goal_s"],
        "planning_s": steps["planning_s"],
    }
    return FramePlan(
        frame.prediction,
        frame.costmap,
        attempt.costmap,
        attempt.goal,
        attempt.path,
        attempt.failure,
        timings,
        frame.cost_model,
        attempt.status,
        frame.projector,
        frame.probs,
    )
