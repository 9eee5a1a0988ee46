"""The camera and ground projector of each frame size, built once per size.

A run's camera is ``--camera FILE`` (a sevnav camera YAML or a ROS camera_info YAML; read once)
scaled to each frame's size, or ``CameraModel.from_fov`` at the frame's own size with the
documented defaults; ``--height`` / ``--pitch`` override the mounting. Frames of one size share
the scaled camera, its JSON record and one ``GroundProjector`` (its set-up is the costly part).

Convention:
    Sizes are ``(height, width)`` [px]; the grid is ``(resolution [m/cell], x_range [m],
    y_range [m])`` in the base frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sevnav.costmap import CameraModel, CostModel, GroundProjector
from sevnav.costmap.camera import check_mounting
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
    ) -> None:
        if rectified and camera_file is None:
            raise InputError("--rectified needs --camera with a ROS camera_info file")
        self.rectified = rectified
        self.mounting: dict[str, float] = {}
        if height is not None:  # bounded here, so a bad option is refused before any frame
            self.mounting["height"] = check_mounting("height", height, "--height")
        if pitch_deg is not None:
            self.mounting["pitch_deg"] = check_mounting("pitch_deg", pitch_deg, "--pitch")
        self.file = camera_file
        self.base = (
            None
            if camera_file is None
            else CameraModel.load(camera_file, rectified=rectified, **self.mounting)
        )
        self.default = dict(default)
        self.grid = grid
        self.cost_model = cost_model
        self._by_size: dict[tuple[int, int], SizeSetup] = {}

    def __call__(self, size: tuple[int, int]) -> SizeSetup:
        """The setup of frames of ``size = (h, w)`` [px]."""
        key = (int(size[0]), int(size[1]))
        if key not in self._by_size:
            self._by_size[key] = self._build(key)
        return self._by_size[key]

    def _build(self, size: tuple[int, int]) -> SizeSetup:
        if self.base is None:
            params = {**self.default, **self.mounting}
            camera = CameraModel.from_fov(size, **params)
            source: dict[str, Any] = {"source": "default from_fov", **params}
        else:
            camera = self.base.scaled_to(size)
            source = {"source": str(self.file), "rectified": self.rectified, **self.mounting}
        info = {**source, **camera.to_json()}
        resolution, x_range, y_range = self.grid
        projector = GroundProjector(
            camera, resolution, x_range, y_range, cost_model=self.cost_model
        )
        return SizeSetup(camera, info, projector)
