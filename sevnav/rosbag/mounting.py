"""Where the camera sits on the robot: the mounting rule of ``sevnav bag`` (and the live node).

Rule, in order (:func:`choose_mounting`):
    1. a ``/tf_static`` chain from the base frame to the camera's optical frame: the
       mounting is its composition, and the output's ``/tf_static`` repeats its edges unchanged
       (options that would give a mounting are then ignored, with a warning);
    2. a camera that holds its own mounting (a sevnav camera file): its ``base_from_camera``;
    3. a camera height (and pitch, default 0) [m, deg]: :func:`sevnav.costmap.mounting_transform`;

    else there is no mounting, which is an input error. In cases 2 and 3 the output's
    ``/tf_static`` holds one edge ``base -> camera frame``. An image without a ``frame_id``,
    or whose ``frame_id`` is the base frame itself, gets no ``/tf_static`` edge.

The **base frame** is the motion's child frame when the robot's motion is known, else the root
of the camera frame's static tree, else ``base_link`` (:func:`base_frame_for`).

Convention: transforms are 4x4 ``parent_from_child``; ``base_from_optical`` maps points of the
camera's optical frame (z forward, x right, y down) into the base frame (x forward, y left).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import CameraModel, mounting_transform
from sevnav.errors import InputError
from sevnav.rosbag.transforms import TransformTree

__all__ = ["Mounting", "base_frame_for", "choose_mounting"]

_log = logging.getLogger(__name__)

Edge = tuple[str, str, NDArray[np.float64]]
"""``(parent, child, parent_from_child)`` of one TF edge."""


@dataclass(frozen=True, eq=False)
class Mounting:
    """The camera's mounting as used, and the TF edges that publish it.

    Attributes:
        base_from_optical: ``(4, 4)`` float64 rigid transform, optical frame -> base frame.
        source: Where it came from, for logs and the settings (``"/tf_static a -> b"``, the
            camera file's label, or ``"--height H --pitch P"``).
        edges: The ``/tf_static`` edges from the base frame to the camera frame (empty when
            the images name no frame of their own).
    """

    base_from_optical: NDArray[np.float64]
    source: str
    edges: tuple[Edge, ...]


def base_frame_for(tree: TransformTree, camera_frame: str, motion_base: str | None) -> str:
    """The base frame: the motion's child, else the camera's static root, else ``base_link``."""
    if motion_base is not None:
        return motion_base
    return tree.root(camera_frame) if camera_frame in tree.frames else "base_link"


def choose_mounting(
    tree: TransformTree,
    base_frame: str,
    camera_frame: str,
    *,
    camera: CameraModel | None = None,
    camera_source: str = "--camera",
    height: float | None = None,
    pitch: float | None = None,
) -> Mounting:
    """The mounting by the module's rule.

    Args:
        tree: The static transforms (``/tf_static``).
        base_frame: The robot's base frame (:func:`base_frame_for`).
        camera_frame: The images' ``frame_id`` (their optical frame).
        camera: A camera that holds its own mounting (a sevnav camera file), or None.
        camera_source: How to name ``camera`` in :attr:`Mounting.source` (the option and file).
        height: Camera height above the ground [m], or None.
        pitch: Camera pitch [deg], positive looks down; None = 0 (with ``height``).

    Returns:
        The :class:`Mounting`.

    Raises:
        ValueError: No ``/tf_static`` chain, no camera with a mounting and no height.
    """
    chain = tree.chain(base_frame, camera_frame) if camera_frame in tree.frames else None
    if chain is not None:
        if height is not None or pitch is not None or camera is not None:
            _log.warning("the mounting comes from /tf_static; --camera/--height/--pitch ignored")
        matrix = tree.lookup(base_frame, camera_frame)
        assert matrix is not None  # linked: the chain exists
        source = f"/tf_static {base_frame} -> {camera_frame}"
        return _published(matrix, source, chain, base_frame, camera_frame)
    if camera is not None:
        matrix = np.asarray(camera.base_from_camera, dtype=np.float64)
        edge = [(base_frame, camera_frame, matrix)]
        return _published(matrix, camera_source, edge, base_frame, camera_frame)
    if height is not None:
        angle = 0.0 if pitch is None else pitch
        matrix = mounting_transform(height, angle)
        edge = [(base_frame, camera_frame, matrix)]
        source = f"--height {height} --pitch {angle}"
        return _published(matrix, source, edge, base_frame, camera_frame)
    raise InputError(
        f"no camera mounting: the bag has no /tf_static chain from {base_frame} to the camera "
        f"frame {camera_frame!r}; give --height H --pitch P or --camera CAM.yaml (a sevnav camera)"
    )


def _published(
    matrix: NDArray[np.float64], source: str, edges: list[Edge], base_frame: str, camera_frame: str
) -> Mounting:
    """The mounting with its edges, or none where the camera frame is unnamed or the base."""
    if not camera_frame or camera_frame == base_frame:
        _log.warning(
            "the images' frame_id is %s: no /tf_static written",
            repr(camera_frame) if camera_frame else "empty",
        )
        edges = []
    return Mounting(matrix, source, tuple(edges))
