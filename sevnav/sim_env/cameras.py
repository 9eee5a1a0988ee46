"""Per-dataset camera assumptions for replaying labelled frames.

None of the datasets ships a calibration that the readers load, so every value below is an
**assumption** (a typical mounting for the recording vehicle), not a measurement. Ground truth
and prediction are projected with the same camera, so planner scores stay comparable even where
an assumption is off; what changes is the metric scale of the grid.

The horizontal field of view is kept when a frame is resized: the focal length scales with the
image width, the principal point sits at the image centre, pixels are square.

| dataset | platform | height [m] | pitch [deg] | hfov [deg] |
|---|---|---|---|---|
| camvid | car, dashboard camera behind the windscreen | 1.3 | 2 | 50 |
| idd-lite, idd | car, front camera (Indian roads) | 1.4 | 3 | 60 |
| ycor | off-road utility vehicle, roof-mounted camera | 1.8 | 8 | 70 |
| rugd | small unmanned ground vehicle | 0.8 | 5 | 65 |
| rellis | off-road UGV | 1.0 | 5 | 70 |
| freiburg | robot on forest trails | 1.0 | 5 | 60 |
| cityscapes (also KITTI, ACDC) | car, windscreen camera | 1.2 | 2 | 50 |
| bdd, mapillary, wilddash, tas500 | car dashcams of many kinds | 1.3 | 3 | 60 |
| synthetic, folder | the ``CameraModel.from_fov`` defaults | 1.2 | 5 | 60 |

With ``ReplayEnv(pitch="estimated")`` the pitch is not assumed but estimated over the split's
first frames (:func:`estimate_split_pitch`, the :class:`~sevnav.costmap.horizon.HorizonTracker`
every sequence path uses) on the assumption's level camera (height and field of view kept); a
split without horizon evidence keeps the assumed pitch, and the record says so.

Convention:
    Pitch is positive looking down (see :mod:`sevnav.costmap.camera`); sizes are
    ``(height, width)`` [px].
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap.camera import CameraModel
from sevnav.costmap.horizon import HorizonTracker

__all__ = ["CameraAssumption", "DATASET_CAMERAS", "default_camera", "estimate_split_pitch"]

ESTIMATE_FRAMES = 50
"""Frames at most that :func:`estimate_split_pitch` looks at before holding."""


@dataclass(frozen=True)
class CameraAssumption:
    """An assumed camera mounting for a dataset.

    Attributes:
        height: Optical centre above the ground [m].
        pitch_deg: Downward tilt [deg].
        hfov_deg: Horizontal field of view [deg].
        platform: What recorded the data (for the documentation).
    """

    height: float
    pitch_deg: float
    hfov_deg: float
    platform: str

    def camera(self, image_size: tuple[int, int]) -> CameraModel:
        """The camera for frames of ``image_size = (height, width)`` [px]."""
        return CameraModel.from_fov(
            image_size, hfov_deg=self.hfov_deg, height=self.height, pitch_deg=self.pitch_deg
        )

    def level_camera(self, image_size: tuple[int, int]) -> CameraModel:
        """The camera for frames of ``image_size`` (h, w) [px] mounted level (pitch 0)."""
        return CameraModel.from_fov(
            image_size, hfov_deg=self.hfov_deg, height=self.height, pitch_deg=0.0
        )


_CAR = CameraAssumption(1.3, 3.0, 60.0, "car dashcam")
_CITY = CameraAssumption(1.2, 2.0, 50.0, "car, windscreen camera")
_INDIA = CameraAssumption(1.4, 3.0, 60.0, "car, front camera")

DATASET_CAMERAS: dict[str, CameraAssumption] = {
    "camvid": CameraAssumption(1.3, 2.0, 50.0, "car, dashboard camera"),
    "idd-lite": _INDIA,
    "idd": _INDIA,
    "ycor": CameraAssumption(1.8, 8.0, 70.0, "off-road utility vehicle, roof camera"),
    "rugd": CameraAssumption(0.8, 5.0, 65.0, "small unmanned ground vehicle"),
    "rellis": CameraAssumption(1.0, 5.0, 70.0, "off-road UGV"),
    "freiburg": CameraAssumption(1.0, 5.0, 60.0, "robot on forest trails"),
    "cityscapes": _CITY,
    "kitti": _CITY,
    "acdc": _CITY,
    "bdd": _CAR,
    "mapillary": _CAR,
    "wilddash": _CAR,
    "tas500": _CAR,
    "synthetic": CameraAssumption(1.2, 5.0, 60.0, "CameraModel.from_fov defaults"),
    "folder": CameraAssumption(1.2, 5.0, 60.0, "CameraModel.from_fov defaults"),
}
"""Assumed camera per dataset name (see the module docstring for the table)."""


def default_camera(dataset: str, image_size: tuple[int, int]) -> CameraModel:
    """The documented default camera of ``dataset`` for frames of ``image_size`` (h, w) [px].

    Raises:
        KeyError: Unknown dataset name (the message lists the known ones).

    Example:
        >>> cam = default_camera("camvid", (360, 480))
        >>> round(cam.height, 2), cam.image_size
        (1.3, (360, 480))
    """
    try:
        assumption = DATASET_CAMERAS[dataset]
    except KeyError:
        raise KeyError(
            f"no camera assumption for dataset {dataset!r}; known: {', '.join(DATASET_CAMERAS)}"
            " (or pass a camera)"
        ) from None
    return assumption.camera(image_size)


Evidence = Callable[[Any], tuple[NDArray[np.uint8], NDArray[np.float32] | None]]
"""``frame -> ((H, W) levels, (3, H, W) probabilities or None)`` for the pitch estimate."""


def estimate_split_pitch(
    frames: Sequence[Any],
    evidence: Evidence,
    assumption: CameraAssumption,
    max_frames: int = ESTIMATE_FRAMES,
) -> HorizonTracker:
    """The pitch of a split's camera from its first frames, held (one sequence, one camera).

    Args:
        frames: The split's frames in order.
        evidence: A frame's levels and probabilities (the predictor's, or the labels).
        assumption: Its height and field of view give the level camera; its pitch is the
            fallback without horizon evidence.
        max_frames: Frames looked at, at most, before giving up on holding.

    Returns:
        The tracker (``camera(level)``, ``record()``).
    """
    tracker = HorizonTracker(assumption.pitch_deg)
    for frame in frames[:max_frames]:
        if tracker.held:
            break
        levels, probs = evidence(frame)
        size = (int(levels.shape[0]), int(levels.shape[1]))
        tracker.observe(levels, assumption.level_camera(size), probs)
    return tracker
