"""Reading ROS ``camera_info`` calibration files and checking distortion models.

A ROS ``camera_info`` YAML file (as ``camera_calibration_parsers`` writes it) holds
``image_width``, ``image_height``, ``camera_matrix`` (K, 3×3), ``distortion_model``,
``distortion_coefficients`` (D), ``rectification_matrix`` (R, 3×3) and ``projection_matrix``
(P, 3×4), each matrix as ``{rows, cols, data}`` with ``data`` row-major.

A ``sensor_msgs/CameraInfo`` message (ROS 1 ``K``/``D``/``R``/``P`` or ROS 2 ``k``/``d``/...)
holds the same fields; :func:`camera_info_from_message` reads it with the same rules, so a
calibration a file may hold (a fisheye, say) is read the same from a bag.

Two ways to read it (:func:`read_camera_info`):

* **raw frames** (the default): K and D describe the distorted image; D is interpreted by
  ``distortion_model`` (see :data:`~sevnav.costmap.camera.DISTORTION_MODELS`); an unknown
  model is refused, never read as another.
* **rectified frames** (``rectified=True``, frames from ``image_proc``'s ``image_rect``): P's
  left 3×3 block is the intrinsic matrix and there is no distortion; the rectified camera is
  rotated by R against the physical one (``x_rect = R · x_camera``). P's fourth column (the
  stereo baseline term ``Tx = −fx'·B`` of a right camera) is not used: the mounting given with
  the file places this camera's own optical centre.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

__all__ = ["CameraInfo", "camera_info_from_message", "checked_distortion", "read_camera_info"]

FISHEYE_MODEL = "equidistant"
STANDARD_MODELS = ("plumb_bob", "rational_polynomial")
SUPPORTED_MODELS = (*STANDARD_MODELS, FISHEYE_MODEL)
_STANDARD_COUNTS = (0, 4, 5, 8, 12, 14)


@dataclass(frozen=True)
class CameraInfo:
    """The parts of a camera_info file a :class:`~sevnav.costmap.camera.CameraModel` needs.

    Attributes:
        image_size: ``(height, width)`` [px].
        K: 3×3 intrinsic matrix [px].
        distortion: Coefficients of ``distortion_model`` (empty for rectified frames).
        distortion_model: One of :data:`SUPPORTED_MODELS`.
        camera_from_optical: 3×3 rotation of the frames' optical frame into the physical
            camera's optical frame (``Rᵀ`` for rectified frames, else the identity).
    """

    image_size: tuple[int, int]
    K: NDArray[np.float64]  # noqa: N815 - the standard name of the matrix
    distortion: tuple[float, ...]
    distortion_model: str
    camera_from_optical: NDArray[np.float64]


def checked_distortion(model: str, coefficients: Sequence[float]) -> tuple[float, ...]:
    """Validate distortion coefficients for a model; return them as floats.

    Args:
        model: ``plumb_bob`` or ``rational_polynomial`` (OpenCV's standard model: 0, 4, 5, 8,
            12 or 14 coefficients; all-zero means none and becomes ``()``) or ``equidistant``
            (OpenCV's fisheye model: exactly 4 coefficients, or none for 4 zeros, kept as
            given since a fisheye with zero coefficients is still not a pinhole camera).
        coefficients: The coefficients.

    Returns:
        The coefficients as a tuple of floats.

    Raises:
        ValueError: An unsupported model (the message names it) or a wrong count or a value
            that is not finite.

    Example:
        >>> checked_distortion("equidistant", [])
        (0.0, 0.0, 0.0, 0.0)
        >>> checked_distortion("plumb_bob", [0, 0, 0, 0, 0])
        ()
    """
    if model not in SUPPORTED_MODELS:
        raise InputError(
            f"unsupported distortion model {model!r}: sevnav reads plumb_bob and "
            "rational_polynomial (OpenCV's standard model) and equidistant (OpenCV's fisheye "
            "model); rectify the frames and pass the rectified calibration instead"
        )
    try:
        dist = tuple(float(d) for d in coefficients)
    except (TypeError, ValueError) as exc:
        raise InputError(f"distortion coefficients must be numbers, got {coefficients!r}") from exc
    if not all(math.isfinite(d) for d in dist):
        raise InputError(f"distortion coefficients must be finite, got {dist}")
    if model == FISHEYE_MODEL:
        if len(dist) not in (0, 4):
            raise InputError(
                f"the equidistant (fisheye) model takes 4 coefficients (k1, k2, k3, k4), "
                f"got {len(dist)}: {dist}"
            )
        return dist or (0.0, 0.0, 0.0, 0.0)
    if len(dist) not in _STANDARD_COUNTS:
        raise InputError(
            f"the {model} model takes 4, 5, 8, 12 or 14 OpenCV coefficients, got {len(dist)}"
        )
    return dist if any(dist) else ()


def _matrix(data: Mapping[str, Any], key: str, shape: tuple[int, int]) -> NDArray[np.float64]:
    block = data[key]
    values = block["data"] if isinstance(block, Mapping) else block
    out = np.asarray(values, dtype=np.float64).reshape(shape)
    if not np.isfinite(out).all():
        raise InputError(f"{key} must hold finite numbers")
    return out


def _model_name(data: Mapping[str, Any], dist: tuple[float, ...]) -> str:
    """ROS leaves ``distortion_model`` empty for undistorted cameras; plumb_bob otherwise."""
    model = data.get("distortion_model")
    if model is None or (model == "" and not any(dist)):
        return "plumb_bob"
    return str(model)


def read_camera_info(
    data: Mapping[str, Any], path: str | os.PathLike[str], *, rectified: bool = False
) -> CameraInfo:
    """Interpret a parsed camera_info YAML mapping.

    Args:
        data: The YAML mapping.
        path: The file, for messages.
        rectified: Read the calibration of rectified frames (P and R, no distortion) instead
            of raw frames (K and D).

    Returns:
        The calibration.

    Raises:
        ValueError: Missing or malformed fields, focal lengths that are not > 0, an
            unsupported distortion model (raw frames only), or an R that is not a rotation.
    """
    try:
        w, h = int(data["image_width"]), int(data["image_height"])
        if rectified:
            K = _matrix(data, "projection_matrix", (3, 4))[:, :3].copy()
            R = (
                _matrix(data, "rectification_matrix", (3, 3))
                if "rectification_matrix" in data
                else np.eye(3)
            )
            raw: tuple[float, ...] = ()
        else:
            K = _matrix(data, "camera_matrix", (3, 3))
            R = np.eye(3)
            dist_block = data.get("distortion_coefficients") or {}
            values = dist_block.get("data") if isinstance(dist_block, Mapping) else dist_block
            raw = tuple(float(d) for d in (values or ()))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        needed = (
            "projection_matrix.data with 12 values"
            if rectified
            else ("camera_matrix.data with 9 values")
        )
        raise InputError(
            f"{path} is not a ROS camera_info file: expected image_width, image_height and "
            f"{needed} ({exc!r})"
        ) from exc
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(
            f"{path}: focal lengths must be > 0 px, got fx={K[0, 0]:g}, fy={K[1, 1]:g}"
        )
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.isclose(np.linalg.det(R), 1.0)):
        raise InputError(f"rectification_matrix in {path} must be a rotation, got {R.tolist()}")
    dist: tuple[float, ...] = ()
    model = "plumb_bob"
    if not rectified:
        model = _model_name(data, raw)
        try:
            dist = checked_distortion(model, raw)
        except ValueError as exc:
            raise InputError(f"{path}: {exc}") from exc
    return CameraInfo((h, w), K, dist, model, R.T.copy())


def _message_field(msg: Any, name: str) -> Any:
    """A CameraInfo field by its ROS 2 name, or its ROS 1 upper-case name."""
    return getattr(msg, name) if hasattr(msg, name) else getattr(msg, name.upper())


def camera_info_from_message(msg: Any, source: str, *, rectified: bool = False) -> CameraInfo:
    """Interpret a ``sensor_msgs/CameraInfo`` message by the rules of :func:`read_camera_info`.

    Args:
        msg: The message (ROS 1 or ROS 2 field names), as ``rosbags`` or ``rclpy`` give it.
        source: What the message is, for messages (``"/cam/camera_info of in.bag"``).
        rectified: Read the calibration of rectified frames (P, no distortion).

    Returns:
        The calibration; ``camera_from_optical`` is the identity (``R`` is not read: a bag
        places the frames by their own ``frame_id`` in TF).

    Raises:
        ValueError: Missing or malformed fields, or an unsupported distortion model.
    """
    try:
        data = {
            "image_width": int(msg.width),
            "image_height": int(msg.height),
            "camera_matrix": list(_message_field(msg, "k")),
            "distortion_model": str(msg.distortion_model),
            "distortion_coefficients": list(_message_field(msg, "d")),
            "projection_matrix": list(_message_field(msg, "p")),
        }
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"{source} is not a sensor_msgs/CameraInfo ({exc})") from exc
    return read_camera_info(data, source, rectified=rectified)
