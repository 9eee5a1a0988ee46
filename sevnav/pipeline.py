"""One frame in, one plan out: perception → ground projection → inflation → goal → planning.

:func:`plan_from_frame` is the one frame → plan function that the ``plan-from-image`` command,
the replay environment and the sequence and bag commands share:

1. **perception**: ``segmenter.predict`` gives per-pixel probabilities (MC-dropout mean with
   ``samples > 1``; with a ``caution`` k, the cautious probabilities of
   :func:`sevnav.costmap.cautious_probs` instead);
2. **projection**: ``GroundProjector.costmap`` turns them into a base-frame costmap with the
   cost model's level costs and lethal rule; with ``robot_radius > 0`` the lethal cells are
   then inflated (``sevnav.costmap.inflate``: lethal within the radius, a graded ring out to
   ``max(0.55 m, robot_radius)``) into the **planning costmap**;
3. **goal**: the given goal, or :func:`sevnav.planning.default_goal` chosen **on the planning
   costmap**, so the goal is never inside the inflated obstacles;
4. **planning**: :func:`sevnav.planning.plan` on the planning costmap from the robot.

Steps 1 and 2 (before inflation) are :func:`costmap_from_frame`, for callers that want the
costmap without a plan: the replay environment's model predictor (which plans with the agent's
planner, not this one) and ``sevnav bag`` without ``--plan``. Its projection step,
:func:`costmap_from_probabilities`, is also what cached probabilities go through. So the
prediction → costmap conversion (caution rule, camera scaling, cost model, lethal rule) exists
once, and a frame gives the same costmap whichever of these paths it takes.

What the job itself cannot do is a *failure*, reported in :attr:`FramePlan.failure` (no
reachable goal, no path within the budget, the robot's own cell inside an inflated obstacle);
bad input (options, a given goal outside the map or in an obstacle) raises ``ValueError``.

Convention:
    Base frame (REP 103) x forward, y left [m]; the robot stands at ``start`` (default the
    origin); images ``(H, W, 3)`` uint8 RGB; probabilities ``(3, H, W)`` float32 ordered
    [impossible, possible, preferable] at the image's size; timings [s].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import (
    CameraModel,
    Costmap,
    CostModel,
    GroundProjector,
    cautious_probs,
    inflate,
)
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.errors import InputError
from sevnav.planning import PLANNERS, NoPathFound, PlannedPath, default_goal, plan

__all__ = [
    "FrameCostmap",
    "FramePlan",
    "SegmenterLike",
    "costmap_from_frame",
    "costmap_from_probabilities",
    "frame_probabilities",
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
            or their cautious version (:func:`frame_probabilities`).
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

    @property
    def solved(self) -> bool:
        """Whether a path was found."""
        return self.path is not None


def _check_options(planner: str, robot_radius: float) -> None:
    """Fail before perception on options the planner would only refuse after it."""
    if planner not in PLANNERS:
        raise InputError(f"unknown planner {planner!r}; valid names: {', '.join(PLANNERS)}")
    if not (isinstance(robot_radius, int | float) and math.isfinite(robot_radius)):
        raise InputError(f"robot_radius must be a finite radius >= 0 m, got {robot_radius!r}")
    if robot_radius < 0:
        raise InputError(f"robot_radius must be >= 0 m, got {robot_radius!r}")


def _check_sampling(samples: int, caution: float | None) -> None:
    """Fail before perception on a bad sample count or caution."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"samples must be an int >= 1, got {samples!r}")
    if caution is not None and not (
        isinstance(caution, int | float)
        and not isinstance(caution, bool)
        and math.isfinite(caution)
        and caution >= 0
    ):
        raise InputError(f"caution must be a finite number >= 0 or None, got {caution!r}")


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


def frame_probabilities(
    prediction: Any, *, samples: int = 1, caution: float | None = None
) -> NDArray[np.float32]:
    """The probabilities a frame's costmap is projected from.

    Args:
        prediction: The segmenter's result: ``probs`` ``(3, H, W)`` (the MC mean with
            ``samples > 1``) and, with ``samples > 1``, ``std`` ``(3, H, W)``.
        samples: The forward passes that made ``prediction`` (1: one deterministic pass).
        caution: ``k`` of the cautious rule (:func:`sevnav.costmap.cautious_probs`), applied
            with ``samples > 1``; None: the mean probabilities. One pass has no spread, so the
            rule does not apply to it.

    Returns:
        ``(3, H, W)`` float32 probabilities [impossible, possible, preferable].

    Raises:
        ValueError: A caution with ``samples > 1`` but a prediction without ``std``.
    """
    if caution is None or samples == 1:
        return np.asarray(prediction.probs, dtype=np.float32)
    std = getattr(prediction, "std", None)
    if std is None:
        raise InputError(
            f"caution {caution!r} needs the MC-dropout spread (prediction.std); the prediction "
            "has none"
        )
    return cautious_probs(prediction.probs, std, caution)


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
    samples: int = 1,
    caution: float | None = None,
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
        samples: Forward passes: 1 = one deterministic pass, N ≥ 2 = N Monte-Carlo dropout
            passes (torch's global generator draws the dropout masks).
        caution: With ``samples > 1``, ``k`` of the cautious rule
            (:func:`frame_probabilities`); None = the mean of the samples.
        cost_model: Level costs and lethal rule; None = the projector's model
            (``CostModel()`` when this builds the projector).
        projector: A ready ``GroundProjector`` for frames of this size; None = build one on
            the default grid (0.1 m cells, x ∈ [0, 20) m, y ∈ [-10, 10) m).
        frame_id: Frame of the costmap.
        prediction: The segmenter's result for this image when it was already computed;
            perception is then skipped (``perception_s`` 0) and ``segmenter`` not used.

    Returns:
        The :class:`FrameCostmap`.

    Raises:
        ValueError: Bad ``samples`` or ``caution``, an image that is not ``(H, W[, 3])``, or of
            another size than ``projector``'s.
    """
    _check_sampling(samples, caution)
    size = _image_size(image)
    t0 = time.perf_counter()
    if prediction is None:
        prediction = segmenter.predict(image) if samples == 1 else segmenter.predict(image, samples)
    t1 = time.perf_counter()
    if cost_model is None and projector is not None:
        model = projector.cost_model
    else:
        model = resolve_cost_model(cost_model)
    proj = _projector(size, camera, projector, model)
    probs = frame_probabilities(prediction, samples=samples, caution=caution)
    costmap = costmap_from_probabilities(probs, proj, cost_model=model, frame_id=frame_id)
    timings = {"perception_s": t1 - t0, "projection_s": time.perf_counter() - t1}
    return FrameCostmap(prediction, probs, costmap, model, proj, timings)


def _given_goal(
    goal: Any, costmap: Costmap, planning: Costmap, radius: float
) -> tuple[float, float]:
    """Validate a given goal against the map, its obstacles and their inflation."""
    arr = np.asarray(goal, dtype=np.float64).reshape(-1)
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise InputError(f"goal must be a finite (x, y) [m], got {goal!r}")
    x, y = float(arr[0]), float(arr[1])
    if not costmap.contains(arr)[0]:
        x0, x1, y0, y1 = costmap.extent
        raise InputError(
            f"goal ({x:g}, {y:g}) m lies outside the map x in [{x0:g}, {x1:g}), "
            f"y in [{y0:g}, {y1:g}) m"
        )
    if costmap.lethal_at(arr)[0]:
        raise InputError(f"goal ({x:g}, {y:g}) m lies in a lethal cell (an obstacle)")
    if planning.lethal_at(arr)[0]:
        raise InputError(
            f"goal ({x:g}, {y:g}) m lies within the robot radius ({radius:g} m) of an obstacle"
        )
    return x, y


def _check_start(start: Any, planning: Costmap, model: CostModel) -> None:
    """The start must lie on the map, and in known space when unknown is forbidden."""
    arr = np.asarray(start, dtype=np.float64).reshape(-1)
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise InputError(f"start must be a finite (x, y) [m], got {start!r}")
    if not planning.contains(arr)[0]:
        raise InputError(f"start ({arr[0]:g}, {arr[1]:g}) m lies outside the map")
    if model.unknown_cost is None and np.isnan(planning.cost_at(arr)[0]):
        raise InputError(
            f"start ({arr[0]:g}, {arr[1]:g}) m lies in unknown space, which unknown_cost=None "
            "forbids; give an unknown_cost to allow it"
        )


def plan_from_frame(
    image: NDArray[np.uint8],
    camera: CameraModel,
    segmenter: SegmenterLike,
    *,
    goal: tuple[float, float] | None = None,
    planner: str = "bitstar",
    time_limit: float = 0.25,
    seed: int = 0,
    robot_radius: float = 0.0,
    cost_model: CostModel | None = None,
    smooth: bool = False,
    samples: int = 1,
    caution: float | None = None,
    projector: GroundProjector | None = None,
    space: str = "r2",
    turning_radius: float | None = None,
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
        planner: A key of ``sevnav.planning.PLANNERS``.
        time_limit: Planner budget [s] (OMPL planners).
        seed: OMPL's random seed.
        robot_radius: Robot radius [m], ≥ 0; > 0 plans on the costmap inflated by it.
        cost_model: Level costs, lethal rule and J's weights; None = the projector's model
            (``CostModel()`` when the pipeline builds the projector).
        smooth: Shortcut the path without raising J (``plan(smooth=True)``).
        samples: Forward passes: 1 = one deterministic pass, N ≥ 2 = N Monte-Carlo dropout
            passes (their mean, or their cautious probabilities with ``caution``).
        caution: With ``samples > 1``, ``k`` of the cautious rule
            (:func:`sevnav.costmap.cautious_probs`: lethal where ``p̄1 + k·σ1`` reaches the
            lethal probability); None = plan on the mean of the samples.
        projector: A ready ``GroundProjector`` for frames of this size (reuse it across the
            frames of one camera); None = build one on the default grid (0.1 m cells,
            x ∈ [0, 20) m, y ∈ [-10, 10) m).
        space: ``"r2"``, ``"se2"``, ``"dubins"`` or ``"reeds_shepp"``.
        turning_radius: [m], for dubins and reeds_shepp.
        start: Where the robot stands (x, y) [m].
        frame_id: Frame of the costmaps and the path.
        prediction: The segmenter's result for this image when it was already computed (for
            example ahead, on another thread); perception is then skipped (``perception_s``
            0) and ``segmenter`` is not used (``samples`` says how it was made, for
            ``caution``).

    Returns:
        The :class:`FramePlan`; ``path`` None with a ``failure`` when the job had no result.

    Raises:
        ValueError: Bad options (planner, space, time limit, radius, samples, caution), an
            image of another size than ``projector``'s, a start outside the map (or in unknown
            space that the cost model forbids), or a given goal outside the map, in an
            obstacle or within the robot radius of one.
    """
    _check_options(planner, robot_radius)
    frame = costmap_from_frame(
        image,
        camera,
        segmenter,
        samples=samples,
        caution=caution,
        cost_model=cost_model,
        projector=projector,
        frame_id=frame_id,
        prediction=prediction,
    )
    costmap, model, timings = frame.costmap, frame.cost_model, dict(frame.timings)
    t = time.perf_counter()

    def lap(name: str) -> None:
        """Add the time since the last lap to ``timings[name]``."""
        nonlocal t
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - t
        t = now

    planning = inflate(costmap, inscribed_radius=robot_radius) if robot_radius > 0 else costmap
    lap("projection_s")  # the inflation counts as projection

    def result(
        target: tuple[float, float] | None,
        path: PlannedPath | None,
        failure: str | None,
        status: str,
    ) -> FramePlan:
        timings.setdefault("goal_s", 0.0)
        lap("planning_s")
        return FramePlan(
            frame.prediction,
            costmap,
            planning,
            target,
            path,
            failure,
            timings,
            model,
            status,
            frame.projector,
        )

    target = None if goal is None else _given_goal(goal, costmap, planning, robot_radius)
    _check_start(start, planning, model)
    if planning.lethal_at(start)[0]:
        where = "an obstacle" if costmap.lethal_at(start)[0] else "the robot radius of an obstacle"
        failure = f"the start ({start[0]:g}, {start[1]:g}) m lies in {where}"
        return result(target, None, failure, "Start in obstacle")
    if target is None:
        try:
            target = default_goal(planning, start, cost_model=model)
        except NoPathFound as exc:
            lap("goal_s")
            return result(None, None, str(exc), exc.status)
        lap("goal_s")
    try:
        path = plan(
            planning,
            start,
            target,
            planner=planner,
            space=space,
            time_limit=time_limit,
            seed=seed,
            turning_radius=turning_radius,
            smooth=smooth,
            cost_model=model,
        )
    except NoPathFound as exc:
        return result(target, None, str(exc), exc.status)
    return result(target, path, None, path.status)
