"""The camera's pitch from one frame's levels: the horizon above the visible ground.

When no mounting is given, :func:`estimate_pitch` finds the horizon row from the upper
boundary of the ground (levels 2 and 3) in a frame's level map, predicted or ground truth, and
turns it into the pitch with the camera's intrinsics (``fy``, ``cy``; the mounting of the camera
passed in is ignored). :class:`PitchHold` makes one estimate for a sequence from its first
confident frames and then holds it.

Method (per frame):
    1. Ground mask = levels 2 or 3 or, given the probabilities, ``P(possible) + P(preferable)
       >= 0.4`` (a prediction's far ground is often uncertain rather than absent), opened
       vertically (specks shorter than ~1.5 % of the image height removed, so a few
       misclassified sky pixels do not count as ground).
    2. Per column, the top row of the ground; over the columns that have ground, a low
       quantile (1 %) of those rows: the top of the visible ground, robust to a few outlier
       columns.
    3. The confidence (in [0, 1]): how much of the width has ground (full at half the
       columns) times how much of it reaches within 1° of that top row (0.3 + 0.7 × that
       share, full at a quarter of the columns). A narrow spike (a road vanishing between
       trees, a hill's crest) or ground touching the top of the frame is little evidence.
    4. The horizon row is that row minus a margin, as rows through ``fy`` (``fy·tan(margin)``
       rows: exact at the principal point; for a ground top θ above it the angle added is
       about ``margin·cos²θ``, within 5 % up to 12°): ``margin_deg``
       (default 1.5°) plus ``confidence_margin_deg · max(0, 0.8 − confidence)`` (default
       15°, so 1.5° from confidence 0.8 on, 6° at 0.5, 10.5° at 0.2). The horizon always lies
       above the ground one sees, and a model's prediction usually stops short of the far
       ground (haze, low contrast), so the estimate is biased to lie above it (a horizon too
       low sends ground pixels to infinity; too high only shortens the range). Weak evidence
       (hills, ground seen through a gap) gets the larger margin. With exact labels and a
       flat boundary, 0.25° is enough.
    5. ``pitch = atan((cy − v_horizon) / fy)``, exact for a pinhole camera without roll, where
       the horizon is one image row.

The margins were chosen on the first half of each real split the benchmark reads (the second
half held out; ``benchmarks/bench_horizon.py``, docs/benchmarks.md): the base margin is bound by
the synthetic targets (a rendered flat boundary has confidence 1, so its error grows with the
base margin only); of the confidence margins that keep >= 98 % of the tuning frames safe, this
one adds the least margin on the median real frame (2–3° over the base; the price of the
safety: on a city street whose ground ends near, the pitch comes out larger than the camera's).

Assumptions: flat ground, camera roll ≈ 0, pinhole intrinsics (distortion ignored), and the
visible ground reaches close to the horizon somewhere in the frame (an open road, a field). Where
the ground ends nearer (a wall, a car ahead, a city street), the top of the ground at distance
``D`` lies ``atan(h / D)`` below the horizon, so the top of the ground alone gives a pitch
smaller than the camera's by up to that angle (a lower bound); the margins of step 4 then add
1.5° or more, which is why on such streets the estimate usually comes out larger than the
camera's pitch. On a hill (ground rising towards the horizon) the ground's top lies above the level
horizon and the pitch comes out too large; the confidence margin keeps most such frames safe,
but not a hillside labelled as ground far above the road (see docs/benchmarks.md).

A sequence (video, bag, live node, replay split) estimates through :class:`HorizonTracker`:
per frame :func:`estimate_pitch` with the base margin only, into a :class:`PitchHold` (median
of the first 5 frames of confidence >= 0.5, then held), so the camera never jumps from frame to
frame once held. One frame alone (:meth:`HorizonTracker.single_frame`) uses its estimate from
confidence 0.2 on, with the confidence margin.

Convention:
    Pitch [deg], positive looks down (:mod:`sevnav.costmap.camera`); pixel rows ``v`` [px]
    from the top; levels 0 void, 1 impossible, 2 possible, 3 preferable.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.costmap.camera import CameraModel
from sevnav.errors import InputError

__all__ = [
    "HorizonTracker",
    "PitchEstimate",
    "PitchHold",
    "camera_with_pitch",
    "estimate_pitch",
]

COLUMN_QUANTILE = 0.01
"""Share of the ground columns allowed to reach above the top-of-ground row (outliers)."""

MARGIN_DEG = 1.5
"""Angle [deg] the horizon is placed above the top of the predicted ground (by default)."""

CONFIDENCE_MARGIN_DEG = 15.0
"""Angle [deg] added to the margin per unit of confidence below :data:`ENOUGH_CONFIDENCE`."""

ENOUGH_CONFIDENCE = 0.8
"""Confidence from which only the base margin is added."""

SEQUENCE_CONFIDENCE_MARGIN_DEG = 0.0
"""The confidence margin of a sequence's frames (:class:`HorizonTracker`): its median of 5
confident frames is the robustness; the replay benchmark lost success with the single-frame
margin (docs/benchmarks.md)."""

SINGLE_FRAME_MIN_CONFIDENCE = 0.2
"""Confidence from which one frame's estimate is used alone (:meth:`HorizonTracker.single_frame`;
ground reaching the top of the frame, at most 0.1, is not)."""

GROUND_PROBABILITY = 0.4
"""``P(possible) + P(preferable)`` from which a pixel counts as ground (given the probabilities)."""

NEAR_BAND_DEG = 1.0
"""Columns whose ground reaches within this angle [deg] of the top count as horizon evidence."""


@dataclass(frozen=True)
class PitchEstimate:
    """A pitch estimated from a frame.

    Attributes:
        pitch_deg: Downward pitch [deg] (positive looks down).
        confidence: In [0, 1]: 1 when the ground's upper boundary is long, flat and spans most
            of the width; low when it is a narrow spike or touches the top of the frame.
        horizon_row: The estimated horizon row ``v`` [px] at the estimate's image size.
        evidence: What it used, in words (for logs and the plan's JSON).
    """

    pitch_deg: float
    confidence: float
    horizon_row: float
    evidence: str


def _ground_top_rows(ground_mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``(W,)`` top ground row per column [px]; NaN where a column has no ground."""
    h = ground_mask.shape[0]
    k = max(3, round(0.015 * h))
    kernel = np.ones((k, 1), np.uint8)
    ground = np.asarray(cv2.morphologyEx(ground_mask.astype(np.uint8), cv2.MORPH_OPEN, kernel))
    has = ground.any(axis=0)
    top = np.argmax(ground > 0, axis=0).astype(np.float64)
    top[~has] = np.nan
    return top


def estimate_pitch(
    levels: NDArray[np.uint8],
    camera: CameraModel,
    *,
    probs: NDArray[np.float32] | None = None,
    ground_probability: float = GROUND_PROBABILITY,
    margin_deg: float = MARGIN_DEG,
    confidence_margin_deg: float = CONFIDENCE_MARGIN_DEG,
) -> PitchEstimate | None:
    """The camera's downward pitch [deg] from the ground's upper boundary in ``levels``.

    See the module docstring for the method and its assumptions.

    Args:
        levels: ``(H, W)`` uint8 level map (0 void, 1 impossible, 2 possible, 3 preferable),
            predicted or ground truth.
        camera: A camera whose intrinsics (``fy``, ``cy``) describe the frame; only they are
            used (its mounting is ignored); scaled to the frame's size when needed.
        probs: ``(3, H, W)`` probabilities [impossible, possible, preferable] of a prediction,
            or None: then the ground is where ``P(possible) + P(preferable) >=
            ground_probability``, and ``levels`` only gives the size.
        ground_probability: See ``probs``, in (0, 1].
        margin_deg: Angle [deg] >= 0 the horizon is placed above the top of the ground.
        confidence_margin_deg: Angle [deg] >= 0 added per unit of confidence below
            :data:`ENOUGH_CONFIDENCE`.

    Returns:
        The estimate, or None when the frame holds no usable ground evidence (less than 0.5 %
        of the pixels are ground, or no column has ground after the speck removal).

    Raises:
        ValueError: ``levels`` is not a 2-D array, ``probs`` not ``(3, H, W)``, or
            a margin is negative.

    Example:
        >>> cam = CameraModel.from_fov((120, 240), hfov_deg=60.0)
        >>> levels = np.ones((120, 240), np.uint8); levels[70:] = 3   # ground from row 70 down
        >>> e = estimate_pitch(levels, cam)
        >>> round(e.pitch_deg, 1), e.confidence
        (-1.3, 1.0)
    """
    levels = np.asarray(levels)
    if levels.ndim != 2:
        raise InputError(f"levels must be an (H, W) level map, got shape {levels.shape}")
    for name, value in (
        ("margin_deg", margin_deg),
        ("confidence_margin_deg", confidence_margin_deg),
    ):
        if not (math.isfinite(value) and value >= 0.0):
            raise InputError(f"{name} must be >= 0 deg, got {value!r}")
    if tuple(levels.shape) != camera.image_size:
        camera = camera.scaled_to((int(levels.shape[0]), int(levels.shape[1])))
    if probs is None:
        ground = np.isin(levels, (2, 3))
    else:
        probs = np.asarray(probs)
        if probs.shape != (3, *levels.shape):
            raise InputError(
                f"probs must be (3, {levels.shape[0]}, {levels.shape[1]}), got {probs.shape}"
            )
        if not 0.0 < ground_probability <= 1.0:
            raise InputError(f"ground_probability must be in (0, 1], got {ground_probability!r}")
        ground = (probs[1] + probs[2]) >= ground_probability
    if float(ground.mean()) < 0.005:
        return None
    top = _ground_top_rows(ground)
    columns = top[np.isfinite(top)]
    if columns.size == 0:
        return None
    coverage = columns.size / top.size
    v_top = float(np.quantile(columns, COLUMN_QUANTILE, method="lower"))
    fy, cy = camera.fy, camera.cy
    band = fy * math.tan(math.radians(NEAR_BAND_DEG))
    near_share = float((columns <= v_top + band).sum()) / top.size
    confidence = min(1.0, coverage / 0.5) * (0.3 + 0.7 * min(1.0, near_share / 0.25))
    evidence = (
        f"upper boundary of the ground: row {v_top:.0f} of {levels.shape[0]} "
        f"({coverage:.0%} of the columns have ground, {near_share:.0%} reach within "
        f"{NEAR_BAND_DEG:g} deg of the top)"
    )
    if v_top <= 0:
        # The ground reaches the top of the frame: the horizon is above the image, and the
        # estimate only bounds the pitch from below.
        confidence = min(confidence, 0.1)
        evidence = "ground reaches the top of the frame (horizon not in view); " + evidence
    confidence = round(confidence, 3)
    margin = margin_deg + confidence_margin_deg * max(0.0, ENOUGH_CONFIDENCE - confidence)
    # The top of the ground at row v_top (upper pixel edge at v_top − 0.5) minus the margin.
    horizon = v_top - 0.5 - fy * math.tan(math.radians(margin))
    pitch = math.degrees(math.atan2(cy - horizon, fy))
    return PitchEstimate(pitch, confidence, horizon, evidence)


def camera_with_pitch(camera: CameraModel, pitch_deg: float) -> CameraModel:
    """``camera`` tilted down by ``pitch_deg`` [deg] about the base frame's y axis.

    ``camera`` must be mounted with pitch 0 (yaw and roll 0 too, as ``from_fov`` and a
    camera_info with ``pitch_deg=0`` build it; a rectified camera_info's R is kept): the result's
    rotation is ``R_y(pitch) · R``, its position and intrinsics unchanged.

    Example:
        >>> level = CameraModel.from_fov((120, 240), pitch_deg=0.0)
        >>> tilted = camera_with_pitch(level, 5.0)
        >>> bool(np.allclose(tilted.base_from_camera,
        ...      CameraModel.from_fov((120, 240), pitch_deg=5.0).base_from_camera))
        True
    """
    a = math.radians(pitch_deg)
    c, s = math.cos(a), math.sin(a)
    T = np.array(camera.base_from_camera, dtype=np.float64)
    T[:3, :3] = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ T[:3, :3]
    return replace(camera, base_from_camera=T)


@dataclass
class PitchHold:
    """One pitch for a sequence: the median of its first ``k`` confident estimates, then held.

    Before ``k`` confident estimates have come, :attr:`current` is the median of those seen so
    far (None before the first); from the ``k``-th on it no longer changes, so the costmaps of a
    sequence do not jump from frame to frame.

    Args:
        k: Confident estimates to collect before holding.
        min_confidence: Estimates below this confidence are not used.

    Example:
        >>> hold = PitchHold(k=2)
        >>> for p in (3.0, 5.0, 9.0):
        ...     _ = hold.update(PitchEstimate(p, 0.9, 0.0, "test"))
        >>> hold.current.pitch_deg, hold.held
        (4.0, True)
    """

    k: int = 5
    min_confidence: float = 0.5
    _used: list[PitchEstimate] = field(default_factory=list, repr=False)
    _current: PitchEstimate | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.k < 1:
            raise InputError(f"k must be >= 1 estimates, got {self.k}")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise InputError(f"min_confidence must be in [0, 1], got {self.min_confidence}")

    @property
    def held(self) -> bool:
        """Whether the estimate is final (``k`` confident estimates collected)."""
        return len(self._used) >= self.k

    @property
    def current(self) -> PitchEstimate | None:
        """The sequence's estimate so far (None until a confident frame has come)."""
        return self._current

    def update(self, estimate: PitchEstimate | None) -> PitchEstimate | None:
        """Take one frame's estimate (None = no evidence); returns :attr:`current`."""
        if self.held or estimate is None or estimate.confidence < self.min_confidence:
            return self._current
        self._used.append(estimate)
        pitch = statistics.median(e.pitch_deg for e in self._used)
        confidence = statistics.median(e.confidence for e in self._used)
        horizon = statistics.median(e.horizon_row for e in self._used)
        state = "held" if self.held else "so far"
        self._current = PitchEstimate(
            pitch,
            confidence,
            horizon,
            f"median of {len(self._used)} frames' estimates ({state}); last: {estimate.evidence}",
        )
        return self._current


class HorizonTracker:
    """The pitch of one camera over a sequence: per-frame estimates held by a :class:`PitchHold`.

    The one seam every sequence path uses (``plan-from-image`` on a video or folder,
    ``sevnav bag``, the live node, the replay environment): :meth:`observe` each frame's
    prediction until :attr:`held`, then :meth:`camera` gives the camera as used and
    :meth:`record` what was assumed, for the outputs. Until a confident frame has come the
    ``default_pitch_deg`` is used, and the record says so.

    Args:
        default_pitch_deg: Pitch [deg] used while no frame gave evidence.
        k: Confident estimates collected before holding (:class:`PitchHold`).
        min_confidence: Estimates below it are not used.
        confidence_margin_deg: Each frame's confidence margin (:func:`estimate_pitch`); a
            sequence's by default, :meth:`single_frame` for one frame.

    Example:
        >>> level = CameraModel.from_fov((120, 240), pitch_deg=0.0)
        >>> tracker = HorizonTracker(k=1)
        >>> levels = np.ones((120, 240), np.uint8); levels[70:] = 3
        >>> tracker.observe(levels, level).pitch_deg == tracker.pitch_deg, tracker.held
        (True, True)
        >>> tracker.record()["source"]
        'pitch estimated from the frame'
    """

    def __init__(
        self,
        default_pitch_deg: float = 5.0,
        *,
        k: int = 5,
        min_confidence: float = 0.5,
        confidence_margin_deg: float = SEQUENCE_CONFIDENCE_MARGIN_DEG,
    ) -> None:
        self.default_pitch_deg = float(default_pitch_deg)
        self.confidence_margin_deg = confidence_margin_deg
        self.hold = PitchHold(k=k, min_confidence=min_confidence)
        self.frames = 0

    @classmethod
    def single_frame(cls, default_pitch_deg: float = 5.0) -> HorizonTracker:
        """The tracker of one frame: its estimate alone, with the confidence margin.

        Used from confidence :data:`SINGLE_FRAME_MIN_CONFIDENCE` on, with
        :data:`CONFIDENCE_MARGIN_DEG` (what ``benchmarks/bench_horizon.py`` measures per frame).
        """
        return cls(
            default_pitch_deg,
            k=1,
            min_confidence=SINGLE_FRAME_MIN_CONFIDENCE,
            confidence_margin_deg=CONFIDENCE_MARGIN_DEG,
        )

    @property
    def held(self) -> bool:
        """Whether the estimate is final."""
        return self.hold.held

    @property
    def current(self) -> PitchEstimate | None:
        """The estimate so far, or None (no confident frame yet)."""
        return self.hold.current

    @property
    def pitch_deg(self) -> float:
        """The pitch [deg] as used now: the estimate, else the default."""
        current = self.hold.current
        return self.default_pitch_deg if current is None else current.pitch_deg

    def observe(
        self,
        levels: NDArray[np.uint8],
        level_camera: CameraModel,
        probs: NDArray[np.float32] | None = None,
    ) -> PitchEstimate | None:
        """Take one frame's ``(H, W)`` levels (and ``(3, H, W)`` probabilities); no-op once held.

        ``level_camera`` gives the intrinsics (its mounting is ignored). Returns
        :attr:`current`.
        """
        if not self.hold.held:
            self.frames += 1
            margin = self.confidence_margin_deg
            estimate = estimate_pitch(
                levels, level_camera, probs=probs, confidence_margin_deg=margin
            )
            self.hold.update(estimate)
        return self.hold.current

    def camera(self, level_camera: CameraModel) -> CameraModel:
        """``level_camera`` (mounted with pitch 0) tilted by :attr:`pitch_deg`."""
        return camera_with_pitch(level_camera, self.pitch_deg)

    def record(self) -> dict[str, object]:
        """What was assumed, JSON-ready (for plan JSON, ``/sevnav/info``, benchmark rows).

        ``source`` (contains "estimated", or "default" without evidence), ``pitch_deg``,
        ``pitch_frames`` (frames observed until the estimate was held) and, once estimated,
        ``pitch_confidence``, ``pitch_held`` and ``pitch_evidence``.
        """
        current = self.hold.current
        if current is None:
            return {
                "source": "default pitch (no horizon evidence)",
                "pitch_deg": self.default_pitch_deg,
                "pitch_frames": self.frames,
            }
        return {
            "source": "pitch estimated from the frame",
            "pitch_deg": round(current.pitch_deg, 3),
            "pitch_confidence": current.confidence,
            "pitch_held": self.hold.held,
            "pitch_frames": self.frames,
            "pitch_evidence": current.evidence,
        }
