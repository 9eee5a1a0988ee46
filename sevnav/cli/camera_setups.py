"""The camera and ground projector of each frame size, built once per size.

A run's camera is ``--camera FILE`` (a sevnav camera YAML or a ROS camera_info YAML; read once)
scaled to each frame's size, or ``CameraModel.from_fov`` at the frame's own size with the
documented defaults; ``--height`` / ``--pitch`` override the mounting. Frames of one size share
the scaled camera, its JSON record and one ``GroundProjector`` (its set-up is the costly part).

With ``estimate=True`` the pitch comes from the frames (:mod:`sevnav.costmap.horizon`): each
frame's levels go to :meth:`CameraSetups.observe` before its setup is asked for; a
:class:`~sevnav.costmap.horizon.HorizonTracker` (the seam ``sevnav bag``, the live node and the
replay environment share) holds the median of the first 5 confident estimates. Until a frame
gives evidence, the default pitch is used and the record's ``source`` says so.

Convention:
    Sizes are ``(height, width)`` [px]; the grid is ``(resolution [m/cell], x_range [m],
    y_range [m])`` in the base frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import CameraModel, CostModel, GroundProjector
from sevnav.costmap.camera import check_mounting
from sevnav.costmap.horizon import HorizonTracker
from sevnav.errors import InputError

__all__ = ["CameraSetups", "SizeSetup"]


@dataclass(frozen=True, eq=False)
class SizeSetup:
    """What frames of one size share.

    Attributes:
        camera: The camera at this size.
        camera_info: Its JSON record (source, mounting, image size, K, distortion, pose).
        projector: The ground projector of this camera on the run's grid.
    """

    camera: CameraModel
    camera_info: dict[str, Any]
    projector: GroundProjector


class CameraSetups:
    """``setups(size)`` → the :class:`SizeSetup` of that frame size, built on first use.

    Args:
        camera_file: Camera YAML, or None for the default camera.
        height: Mounting height [m] overriding the file's or the default's, or None.
        pitch_deg: Downward pitch [deg] overriding the file's or the default's, or None.
        default: ``CameraModel.from_fov`` keywords of the default camera.
        grid: ``(resolution, x_range, y_range)`` of the projector.
        cost_model: The projector's cost model.
        rectified: Frames are rectified: a ROS camera_info's ``projection_matrix`` is used,
            without distortion.
        estimate: Estimate the pitch from the frames (``pitch_deg`` must be None): without a
            file, or with a ROS camera_info file (its intrinsics; ``height`` or the default's).
        sequence: The frames are a sequence (a video, several images): the median of the first
            5 confident frames is held; else one frame's estimate alone
            (:meth:`~sevnav.costmap.horizon.HorizonTracker.single_frame`).

    Raises:
        FileNotFoundError, ValueError: The camera file is missing or invalid (read here, once),
            or ``height`` / ``pitch_deg`` are outside ``MOUNTING_BOUNDS`` (named as
            ``--height`` / ``--pitch``).
    """

    def __init__(
        self,
        camera_file: Path | None,
        *,
        height: float | None,
        pitch_deg: float | None,
        default: Mapping[str, float],
        grid: tuple[float, tuple[float, float], tuple[float, float]],
        cost_model: CostModel,
        rectified: bool = False,
        estimate: bool = False,
        sequence: bool = True,
    ) -> None:
        if rectified and camera_file is None:
            raise InputError("--rectified needs --camera with a ROS camera_info file")
        if estimate and pitch_deg is not None:
            raise InputError("the pitch is either given or estimated (--pitch auto), not both")
        self.rectified = rectified
        self.mounting: dict[str, float] = {}
        if height is not None:  # bounded here, so a bad option is refused before any frame
            self.mounting["height"] = check_mounting("height", height, "--height")
        if pitch_deg is not None:
            self.mounting["pitch_deg"] = check_mounting("pitch_deg", pitch_deg, "--pitch")
        self.file = camera_file
        self.default = dict(default)
        default_pitch = float(self.default.get("pitch_deg", 5.0))
        make = HorizonTracker if sequence else HorizonTracker.single_frame
        self.tracker = make(default_pitch) if estimate else None
        if camera_file is None:
            self.base = None
        elif estimate:
            level = {"height": float(self.default.get("height", 1.2)), **self.mounting}
            try:
                self.base = CameraModel.load(
                    camera_file, rectified=rectified, **level, pitch_deg=0.0
                )
            except InputError as exc:
                if "sevnav camera file" in str(exc):
                    raise InputError(
                        f"--pitch auto needs no --camera or a ROS camera_info file; {camera_file}"
                        " is a sevnav camera file, which holds its mounting"
                    ) from exc
                raise
        else:
            self.base = CameraModel.load(camera_file, rectified=rectified, **self.mounting)
        self.grid = grid
        self.cost_model = cost_model
        self._by_size: dict[tuple[Any, ...], SizeSetup] = {}

    def __call__(self, size: tuple[int, int]) -> SizeSetup:
        """The setup of frames of ``size = (h, w)`` [px] (with the pitch estimated so far)."""
        key: tuple[Any, ...] = (int(size[0]), int(size[1]))
        if self.tracker is not None:
            current = self.tracker.current
            key += (None,) if current is None else (current.pitch_deg, current.confidence)
            key += (self.tracker.held,)
        if key not in self._by_size:
            self._by_size[key] = self._build((key[0], key[1]))
        return self._by_size[key]

    def prepare(self, size: tuple[int, int]) -> None:
        """Build the setup of ``size`` ahead of its frame, unless the pitch is estimated."""
        if self.tracker is None:
            self(size)

    def observe(self, levels: NDArray[np.uint8], probs: NDArray[np.float32] | None = None) -> None:
        """Estimate the pitch from one frame's ``(H, W)`` levels and ``(3, H, W)`` probabilities.

        Without ``estimate``, or once the estimate is held: nothing.
        """
        if self.tracker is None or self.tracker.held:
            return
        size = (int(levels.shape[0]), int(levels.shape[1]))
        self.tracker.observe(levels, self._level_camera(size), probs)

    def _level_camera(self, size: tuple[int, int]) -> CameraModel:
        if self.base is not None:
            return self.base.scaled_to(size)
        params = {**self.default, **self.mounting, "pitch_deg": 0.0}
        return CameraModel.from_fov(size, **params)

    def _build(self, size: tuple[int, int]) -> SizeSetup:
        source: dict[str, Any]
        if self.tracker is not None:
            camera, source = self._estimated(size)
        elif self.base is None:
            params = {**self.default, **self.mounting}
            camera = CameraModel.from_fov(size, **params)
            source = {"source": "default from_fov", **params}
        else:
            camera = self.base.scaled_to(size)
            source = {"source": str(self.file), "rectified": self.rectified, **self.mounting}
        info = {**source, **camera.to_json()}
        resolution, x_range, y_range = self.grid
        projector = GroundProjector(
            camera, resolution, x_range, y_range, cost_model=self.cost_model
        )
        return SizeSetup(camera, info, projector)

    def _estimated(self, size: tuple[int, int]) -> tuple[CameraModel, dict[str, Any]]:
        assert self.tracker is not None
        fixed: dict[str, Any]
        if self.base is None:
            given = "default from_fov"
            fixed = {k: v for k, v in {**self.default, **self.mounting}.items() if k != "pitch_deg"}
        else:
            given = str(self.file)
            fixed = {"rectified": self.rectified, "height": self.base.height}
        record = self.tracker.record()
        source = {**record, "source": f"{given}, {record['source']}", **fixed}
        return self.tracker.camera(self._level_camera(size)), source
