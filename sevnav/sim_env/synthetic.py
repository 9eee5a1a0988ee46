"""A dataset of synthetic frames rendered on demand from random ground scenes.

Frame ``i`` of ``SyntheticFrames(n, seed=s)`` is :func:`~sevnav.sim_env.scene.random_scene`
``(s + i)`` rendered through the camera with texture seed ``s + i``, so it is the same frame in
every process; only the parameters are stored, which keeps the sequence cheap to pickle for
worker processes. Sky (and ground beyond the scene map) is level 1, as in the paper's tables.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, overload

from sevnav.costmap.camera import CameraModel
from sevnav.errors import InputError
from sevnav.perception.datasets import Frame
from sevnav.sim_env.cameras import default_camera
from sevnav.sim_env.scene import random_scene, render_scene

__all__ = ["SyntheticFrames"]


class SyntheticFrames(Sequence[Frame]):
    """``n`` frames rendered from seeded random scenes.

    Args:
        n: Number of frames, ≥ 0.
        camera: The camera that renders them; default the ``"synthetic"`` camera assumption
            (``CameraModel.from_fov`` defaults) at ``image_size``.
        seed: Seed of frame 0; frame ``i`` uses ``seed + i``.
        image_size: ``(height, width)`` [px] when no camera is given.
        resolution: Cell edge of the scene maps [m/cell].
        x_range: Forward extent of the scene maps ``(low, high)`` [m].
        y_range: Lateral extent of the scene maps ``(low, high)`` [m].

    Example:
        >>> frames = SyntheticFrames(2, image_size=(60, 120))
        >>> len(frames), frames[1].name, frames[0].image.shape
        (2, 'scene_000001', (60, 120, 3))
    """

    def __init__(
        self,
        n: int,
        camera: CameraModel | None = None,
        *,
        seed: int = 0,
        image_size: tuple[int, int] = (240, 480),
        resolution: float = 0.1,
        x_range: tuple[float, float] = (0.0, 30.0),
        y_range: tuple[float, float] = (-15.0, 15.0),
    ) -> None:
        if int(n) != n or n < 0:
            raise InputError(f"n must be a count of frames >= 0, got {n!r}")
        self._n = int(n)
        self.camera = camera if camera is not None else default_camera("synthetic", image_size)
        self.seed = int(seed)
        self._layout: dict[str, Any] = {
            "resolution": resolution,
            "x_range": x_range,
            "y_range": y_range,
        }

    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, index: int) -> Frame: ...

    @overload
    def __getitem__(self, index: slice) -> list[Frame]: ...

    def __getitem__(self, index: int | slice) -> Frame | list[Frame]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self._n))]
        i = int(index)
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError(f"frame index {index} out of range for {self._n} frames")
        scene_seed = self.seed + i
        out = render_scene(random_scene(scene_seed, **self._layout), self.camera, seed=scene_seed)
        return Frame(image=out.image, levels=out.levels, name=f"scene_{scene_seed:06d}")
