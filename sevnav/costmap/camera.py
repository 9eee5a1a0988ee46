"""Pinhole or fisheye camera with its mounting on the robot.

Convention:
    * Pixels ``(u, v) = (column, row)``, integer values at pixel centres, origin at the centre of
      the top-left pixel; sizes are ``(height, width)``.
    * Robot base frame (REP 103): x forward, y left, z up [m]. Camera optical frame: z forward,
      x right, y down.
    * ``base_from_camera`` (4×4) maps camera-frame points to base-frame points;
      ``a_from_c = a_from_b @ b_from_c``.
    * Mounting angles [deg] rotate the camera about the base axes: yaw about z (positive turns
      left), pitch about y (**positive looks down**), roll about x; applied roll, then pitch,
      then yaw.
    * Distortion models are named as ROS ``camera_info`` names them (:data:`DISTORTION_MODELS`):
      ``plumb_bob`` and ``rational_polynomial`` are OpenCV's standard model with coefficients
      ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, ...]]])`` (``cv2.projectPoints``,
      ``cv2.undistortPoints``); ``equidistant`` is OpenCV's fisheye model with ``(k1, k2, k3,
      k4)`` (``cv2.fisheye.*``), where the image radius grows with the angle θ from the optical
      axis as ``θ·(1 + k1·θ² + k2·θ⁴ + k3·θ⁶ + k4·θ⁸)`` instead of ``tan θ``.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict, cast

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap.camera_info import (
    FISHEYE_MODEL,
    SUPPORTED_MODELS,
    checked_distortion,
    read_camera_info,
)
from sevnav.errors import InputError
from sevnav.files import write_atomic

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "ASPECT_TOLERANCE_PX",
    "DISTORTION_MODELS",
    "MOUNTING_BOUNDS",
    "CameraModel",
    "check_mounting",
    "mounting_transform",
]

DISTORTION_MODELS = SUPPORTED_MODELS
"""Distortion models :class:`CameraModel` supports, by their ROS ``camera_info`` names."""

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)


class _Mounting(TypedDict, total=False):
    """Mounting keywords of :func:`mounting_transform` beside height and pitch."""

    roll_deg: float
    yaw_deg: float
    x: float
    y: float


ASPECT_TOLERANCE_PX = 1.0
"""How far [px] a frame's size may be from the uniformly scaled calibration size in
:meth:`CameraModel.scaled_to`: what rounding one resized side to whole pixels explains."""

# Rotation taking optical-frame axes to base-frame axes for a level, forward-looking camera:
# optical z (forward) = base x, optical x (right) = base −y, optical y (down) = base −z.
_BASE_FROM_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _rot_x(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


MOUNTING_BOUNDS: dict[str, tuple[float, float]] = {
    "height": (0.0, 100.0),
    "pitch_deg": (-90.0, 90.0),
    "roll_deg": (-360.0, 360.0),
    "yaw_deg": (-360.0, 360.0),
    "x": (-100.0, 100.0),
    "y": (-100.0, 100.0),
}
"""Closed ranges of a camera mounting's values (height open at 0: above the ground) [m, deg].

A robot's camera looks at most straight down or up (|pitch| <= 90 deg) and sits within 100 m of
the robot's base; a value beyond is a typo or a unit mix-up, refused before any geometry."""


def check_mounting(name: str, value: float, what: str | None = None) -> float:
    """``value`` as a float once it is within :data:`MOUNTING_BOUNDS` for ``name``.

    Args:
        name: ``"height"``, ``"pitch_deg"``, ``"roll_deg"``, ``"yaw_deg"``, ``"x"`` or ``"y"``.
        value: The value [m or deg].
        what: How the input is called in the message (``"--pitch"``); default the name.

    Raises:
        InputError: Not a finite number in range (the message names ``what`` and the range).
    """
    low, high = MOUNTING_BOUNDS[name]
    label = what or f"camera mounting {name}"
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{label} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise InputError(f"{label} must be finite, got {value!r}")
    if name == "height" and number <= low:
        raise InputError(f"{label}: camera height must be > 0 m above the ground, got {value!r}")
    if not low <= number <= high:
        unit = "m" if name in ("height", "x", "y") else "deg"
        raise InputError(f"{label} must be in [{low:g}, {high:g}] {unit}, got {value!r}")
    return number


def mounting_transform(
    height: float,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    yaw_deg: float = 0.0,
    x: float = 0.0,
    y: float = 0.0,
) -> NDArray[np.float64]:
    """``base_from_camera`` (4×4) for a camera at ``(x, y, height)`` [m] with the given angles.

    Args:
        height: Height of the optical centre above the ground plane z = 0 [m], > 0.
        pitch_deg: Downward tilt [deg] (positive looks down).
        roll_deg: Rotation about the forward axis [deg].
        yaw_deg: Rotation about the up axis [deg] (positive looks left).
        x: Forward offset of the optical centre from the base origin [m].
        y: Leftward offset [m].

    Raises:
        InputError: A value outside :data:`MOUNTING_BOUNDS` or not finite.

    Example:
        >>> T = mounting_transform(1.0, pitch_deg=90.0)   # looking straight down
        >>> np.round(T[:3, 2], 6).tolist()                 # optical axis in the base frame
        [0.0, 0.0, -1.0]
    """
    values = {
        "height": height,
        "pitch_deg": pitch_deg,
        "roll_deg": roll_deg,
        "yaw_deg": yaw_deg,
        "x": x,
        "y": y,
    }
    for name, value in values.items():
        check_mounting(name, value)
    rot = (
        _rot_z(math.radians(yaw_deg))
        @ _rot_y(math.radians(pitch_deg))
        @ _rot_x(math.radians(roll_deg))
        @ _BASE_FROM_OPTICAL_LEVEL
    )
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = (x, y, height)
    return out


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics, image size, distortion and mounting of one camera.

    Attributes:
        image_size: ``(height, width)`` [px] of the images the intrinsics refer to.
        fx: Focal length along u [px].
        fy: Focal length along v [px].
        cx: Principal point u [px].
        cy: Principal point v [px].
        base_from_camera: 4×4 float64 rigid transform, optical frame → base frame.
        distortion: Distortion coefficients of ``distortion_model`` (empty = none; the four
            coefficients of ``equidistant`` are kept even when all zero, since a zero fisheye
            is still not a pinhole).
        distortion_model: One of :data:`DISTORTION_MODELS`.

    Raises:
        ValueError: Invalid intrinsics, mounting, distortion model or coefficients.
    """

    image_size: tuple[int, int]
    fx: float
    fy: float
    cx: float
    cy: float
    base_from_camera: NDArray[np.float64] = field(repr=False)
    distortion: tuple[float, ...] = ()
    distortion_model: str = "plumb_bob"

    def __post_init__(self) -> None:
        h, w = (int(v) for v in self.image_size)
        if h <= 0 or w <= 0 or (h, w) != tuple(self.image_size):
            raise InputError(f"image_size must be positive integers (h, w), got {self.image_size}")
        for name in ("fx", "fy", "cx", "cy"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise InputError(f"camera {name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if self.fx <= 0 or self.fy <= 0:
            raise InputError(f"focal lengths must be > 0 px, got fx={self.fx}, fy={self.fy}")
        if not (-0.5 <= self.cx <= w - 0.5 and -0.5 <= self.cy <= h - 0.5):
            raise InputError(
                f"principal point (cx, cy) = ({self.cx}, {self.cy}) lies outside the "
                f"{w}x{h} (w x h) image"
            )
        T = np.array(self.base_from_camera, dtype=np.float64)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise InputError(f"base_from_camera must be a finite 4x4 matrix, got shape {T.shape}")
        R = T[:3, :3]
        if not (
            np.allclose(R @ R.T, np.eye(3), atol=1e-6)
            and np.isclose(np.linalg.det(R), 1.0)
            and np.allclose(T[3], (0, 0, 0, 1))
        ):
            raise InputError("base_from_camera must be a rigid transform (rotation + translation)")
        if T[2, 3] <= 0:
            raise InputError(f"camera must be above the ground (z > 0 m), got z = {T[2, 3]}")
        dist = checked_distortion(self.distortion_model, self.distortion)
        T.setflags(write=False)
        object.__setattr__(self, "image_size", (h, w))
        object.__setattr__(self, "base_from_camera", T)
        object.__setattr__(self, "distortion", dist)

    # -- constructors -------------------------------------------------------------------------

    @classmethod
    def from_intrinsics(
        cls,
        image_size: tuple[int, int],
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        *,
        height: float,
        pitch_deg: float = 0.0,
        roll_deg: float = 0.0,
        yaw_deg: float = 0.0,
        x: float = 0.0,
        y: float = 0.0,
        distortion: tuple[float, ...] = (),
        distortion_model: str = "plumb_bob",
    ) -> CameraModel:
        """Camera from intrinsics [px] and its mounting (see :func:`mounting_transform`)."""
        T = mounting_transform(height, pitch_deg, roll_deg, yaw_deg, x, y)
        return cls(
            cast("tuple[int, int]", tuple(image_size)),
            fx,
            fy,
            cx,
            cy,
            T,
            tuple(distortion),
            distortion_model,
        )

    @classmethod
    def from_fov(
        cls,
        image_size: tuple[int, int],
        hfov_deg: float = 60.0,
        height: float = 1.2,
        pitch_deg: float = 5.0,
        **mounting: Unpack[_Mounting],
    ) -> CameraModel:
        """Undistorted camera with square pixels from a horizontal field of view.

        The principal point is the image centre ``((w − 1) / 2, (h − 1) / 2)``.

        Args:
            image_size: ``(height, width)`` [px].
            hfov_deg: Horizontal field of view [deg], in (0, 180).
            height: Mounting height [m].
            pitch_deg: Downward tilt [deg].
            **mounting: ``roll_deg``, ``yaw_deg``, ``x``, ``y`` (see :func:`mounting_transform`).

        Example:
            >>> cam = CameraModel.from_fov((240, 480), hfov_deg=90.0)
            >>> round(cam.fx, 6), cam.cx, cam.cy
            (240.0, 239.5, 119.5)
        """
        if not (math.isfinite(hfov_deg) and 0.0 < hfov_deg < 180.0):
            raise InputError(f"hfov_deg must be in (0, 180) degrees, got {hfov_deg!r}")
        h, w = image_size
        f = (w / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls.from_intrinsics(
            image_size,
            f,
            f,
            (w - 1) / 2.0,
            (h - 1) / 2.0,
            height=height,
            pitch_deg=pitch_deg,
            **mounting,
        )

    @classmethod
    def from_camera_info(
        cls,
        path: str | os.PathLike[str],
        *,
        height: float,
        pitch_deg: float = 0.0,
        rectified: bool = False,
        **mounting: float,
    ) -> CameraModel:
        """Camera from a ROS ``camera_info`` YAML file plus its mounting.

        Args:
            path: The file: ``image_width``, ``image_height``, ``camera_matrix`` (``data``: 9
                values, row-major K), ``distortion_model`` and ``distortion_coefficients``
                (``data``); with ``rectified``, ``projection_matrix`` (12 values, P) and
                optionally ``rectification_matrix`` (R). See :mod:`sevnav.costmap.camera_info`.
            height: Mounting height [m] of the physical camera.
            pitch_deg: Downward tilt [deg] of the physical camera.
            rectified: The frames are rectified (``image_rect``): use P's intrinsics, no
                distortion, and the rectified frame's rotation R.
            **mounting: ``roll_deg``, ``yaw_deg``, ``x``, ``y`` (see :func:`mounting_transform`).

        Raises:
            FileNotFoundError: No such file.
            ValueError: Invalid YAML, missing fields, an unsupported ``distortion_model`` (the
                message names it), or invalid values.
        """
        data = _read_yaml(path)
        with _naming_the_file(path):
            return cls._from_camera_info_dict(
                data, path, rectified=rectified, height=height, pitch_deg=pitch_deg, **mounting
            )

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], *, rectified: bool = False, **mounting: float
    ) -> CameraModel:
        """Read a sevnav camera YAML, or a ROS camera_info YAML plus ``height=``/``pitch_deg=``.

        Args:
            path: The YAML file.
            rectified: For a camera_info file: the frames are rectified, so use its
                ``projection_matrix`` and no distortion (see :meth:`from_camera_info`). An
                error for sevnav files, which describe the frames they are used with.
            **mounting: Mounting for a camera_info file (``height`` required), see
                :func:`mounting_transform`. Ignored keys are an error for sevnav files.

        Raises:
            FileNotFoundError: No such file.
            ValueError: The file is not valid YAML, lacks fields, names an unsupported
                distortion model, or has invalid values.
        """
        data = _read_yaml(path)
        with _naming_the_file(path):
            if "camera_matrix" in data or "projection_matrix" in data:
                if "height" not in mounting:
                    raise InputError(
                        f"{path} is a ROS camera_info file: it needs the mounting too "
                        "(height [m] and pitch [deg], e.g. --height 1.2 --pitch 5)"
                    )
                return cls._from_camera_info_dict(data, path, rectified=rectified, **mounting)
            if mounting:
                raise InputError(f"{path} is a sevnav camera file; it already holds its mounting")
            if rectified:
                raise InputError(
                    f"{path} is a sevnav camera file: rectified=True applies to ROS camera_info "
                    "files only"
                )
            return cls._from_sevnav_dict(data, path)

    @classmethod
    def _from_sevnav_dict(
        cls, data: Mapping[str, Any], path: str | os.PathLike[str]
    ) -> CameraModel:
        try:
            h, w = (int(v) for v in data["image_size"])
            intr = data["intrinsics"]
            fx, fy, cx, cy = (float(intr[k]) for k in ("fx", "fy", "cx", "cy"))
            dist = tuple(float(d) for d in data.get("distortion") or ())
            model = str(data.get("distortion_model") or "plumb_bob")
            if "base_from_camera" in data:
                T = np.asarray(data["base_from_camera"], dtype=np.float64)
                return cls((h, w), fx, fy, cx, cy, T, dist, model)
            mount = {k: float(v) for k, v in data["mounting"].items()}
            return cls.from_intrinsics(
                (h, w), fx, fy, cx, cy, distortion=dist, distortion_model=model, **mount
            )
        except (KeyError, TypeError, AttributeError, OverflowError) as exc:
            raise InputError(
                f"{path} is not a sevnav camera file: expected image_size, intrinsics "
                f"(fx, fy, cx, cy) and base_from_camera or mounting ({exc!r} missing or invalid)"
            ) from exc

    @classmethod
    def _from_camera_info_dict(
        cls,
        data: Mapping[str, Any],
        path: str | os.PathLike[str],
        *,
        rectified: bool = False,
        **mounting: float,
    ) -> CameraModel:
        info = read_camera_info(data, path, rectified=rectified)
        K = info.K
        T = mounting_transform(**mounting)
        base_from_optical = np.eye(4)
        base_from_optical[:3, :3] = T[:3, :3] @ info.camera_from_optical
        base_from_optical[:3, 3] = T[:3, 3]
        return cls(
            info.image_size,
            K[0, 0],
            K[1, 1],
            K[0, 2],
            K[1, 2],
            base_from_optical,
            info.distortion,
            info.distortion_model,
        )

    def to_json(self) -> dict[str, Any]:
        """This camera as JSON-ready values (the sevnav camera file's fields, plus ``K``).

        Returns:
            ``{"image_size": [h, w], "intrinsics": {fx, fy, cx, cy}, "K": 3×3 nested list,
            "distortion_model": str, "distortion": [...], "base_from_camera": 4×4 nested
            list}``.

        Example:
            >>> cam = CameraModel.from_intrinsics((240, 480), 250.0, 245.0, 239.5, 119.5, height=1)
            >>> d = cam.to_json()
            >>> d["distortion_model"], d["K"][0], d["image_size"]
            ('plumb_bob', [250.0, 0.0, 239.5], [240, 480])
        """
        return {
            "image_size": list(self.image_size),
            "intrinsics": {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy},
            "K": self.K.tolist(),
            "distortion_model": self.distortion_model,
            "distortion": list(self.distortion),
            "base_from_camera": self.base_from_camera.tolist(),
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write this camera as a sevnav camera YAML file (atomically) and return its path."""
        path = Path(path)
        doc = {k: v for k, v in self.to_json().items() if k != "K"}
        return write_atomic(
            path,
            "# sevnav camera: image_size (h, w) [px], intrinsics [px], distortion model (ROS\n"
            "# name) and its OpenCV coefficients,\n"
            "# base_from_camera: optical frame (z fwd, x right, y down) -> base (x fwd, y left,"
            " z up) [m]\n" + yaml.safe_dump(doc, sort_keys=False),
        )

    # -- derived quantities -------------------------------------------------------------------

    @property
    def K(self) -> NDArray[np.float64]:  # noqa: N802 - the standard name of the matrix
        """3×3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def camera_from_base(self) -> NDArray[np.float64]:
        """4×4 inverse of ``base_from_camera``."""
        T = self.base_from_camera
        out = np.eye(4)
        out[:3, :3] = T[:3, :3].T
        out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return out

    @property
    def height(self) -> float:
        """Height of the optical centre above the ground [m]."""
        return float(self.base_from_camera[2, 3])

    def scaled_to(self, image_size: tuple[int, int]) -> CameraModel:
        """The same camera for images resized to ``image_size = (height, width)`` [px].

        Pixel centres map as ``u' = (u + 0.5)·s − 0.5``, so the principal point moves with them.
        Only a uniform resize keeps the calibration meaningful (a non-uniform one means the
        frame was cropped or comes from another camera mode): the frame's size must be within
        :data:`ASPECT_TOLERANCE_PX` (1 px) of the calibrated size scaled by one factor, on both
        axes; each axis then gets its own exact factor (``width'/width``, ``height'/height``).
        Distortion coefficients act on normalised coordinates and are unchanged.

        Raises:
            ValueError: A non-positive size, or an aspect ratio that does not match (the message
                names both sizes).

        Example:
            >>> cam = CameraModel.from_fov((720, 1280))
            >>> cam.scaled_to((360, 640)).image_size
            (360, 640)
        """
        h, w = self.image_size
        nh, nw = (int(v) for v in image_size)
        if nh <= 0 or nw <= 0:
            raise InputError(f"image_size must be positive (h, w), got {image_size}")
        sx, sy = nw / w, nh / h
        if min(abs(nw - w * sy), abs(nh - h * sx)) > ASPECT_TOLERANCE_PX:
            raise InputError(
                f"the camera is calibrated for {w}x{h} (w x h) images but the frame is {nw}x{nh}: "
                f"the aspect ratios differ ({w / h:.4f} vs {nw / nh:.4f}), so the frame is not a "
                "resized calibration image; crop it to the calibrated aspect ratio or calibrate "
                "the camera at this size"
            )
        return CameraModel(
            (nh, nw),
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            self.base_from_camera,
            self.distortion,
            self.distortion_model,
        )

    # -- projection ---------------------------------------------------------------------------

    def project(self, xyz_base: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Project base-frame points into the image.

        Args:
            xyz_base: ``(N, 3)`` points in the base frame [m].

        Returns:
            ``(uv, in_front)``: ``(N, 2)`` float64 pixel coordinates (u, v) [px], and ``(N,)``
            bool, True where the point is in front of the camera (optical z > 0). ``uv`` of
            points behind the camera is NaN.
        """
        pts = np.asarray(xyz_base, dtype=np.float64).reshape(-1, 3)
        T = self.camera_from_base
        cam = pts @ T[:3, :3].T + T[:3, 3]
        in_front = cam[:, 2] > 1e-9
        uv = np.full((len(pts), 2), np.nan)
        if in_front.any():
            c = cam[in_front]
            if self.distortion_model == FISHEYE_MODEL or self.distortion:
                model = cv2.fisheye if self.distortion_model == FISHEYE_MODEL else cv2
                img, _ = model.projectPoints(
                    c.reshape(-1, 1, 3),
                    np.zeros(3),
                    np.zeros(3),
                    self.K,
                    np.asarray(self.distortion),
                )
                uv[in_front] = img.reshape(-1, 2)
            else:
                uv[in_front, 0] = self.fx * c[:, 0] / c[:, 2] + self.cx
                uv[in_front, 1] = self.fy * c[:, 1] / c[:, 2] + self.cy
        return uv, in_front

    def pixel_rays(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Unit viewing rays of pixels, in the base frame.

        Args:
            uv: ``(N, 2)`` pixel coordinates (u, v) [px].

        Returns:
            ``(N, 3)`` float64 unit directions in the base frame.
        """
        pix = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if self.distortion_model == FISHEYE_MODEL:
            norm = cv2.fisheye.undistortPoints(
                pix.reshape(-1, 1, 2),
                self.K,
                np.asarray(self.distortion),
                criteria=_UNDISTORT_CRITERIA,
            ).reshape(-1, 2)
        elif self.distortion:
            norm = cv2.undistortPoints(
                pix.reshape(-1, 1, 2), self.K, np.asarray(self.distortion)
            ).reshape(-1, 2)
        else:
            norm = np.column_stack(
                ((pix[:, 0] - self.cx) / self.fx, (pix[:, 1] - self.cy) / self.fy)
            )
        rays_cam = np.column_stack((norm, np.ones(len(norm))))
        rays = rays_cam @ self.base_from_camera[:3, :3].T
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def pixels_to_ground(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Intersect pixel rays with the ground plane z = 0.

        Args:
            uv: ``(N, 2)`` pixel coordinates (u, v) [px].

        Returns:
            ``(N, 2)`` float64 ground points (x, y) [m] in the base frame; NaN where the ray
            does not hit the ground in front of the camera (at or above the horizon).
        """
        rays = self.pixel_rays(uv)
        origin = self.base_from_camera[:3, 3]
        out = np.full((len(rays), 2), np.nan)
        down = rays[:, 2] < -1e-12
        t = -origin[2] / rays[down, 2]
        out[down] = origin[:2] + t[:, None] * rays[down, :2]
        return out

    def horizon_row(self) -> float:
        """Image row [px] of the horizon at the principal column (``cy − fy·tan(pitch)``, no roll).

        A pinhole approximation: distortion is ignored. Returns ``-inf`` when the camera looks
        down steeply enough that no horizon is in view in that direction, ``+inf`` when it
        looks up so far that the ground is not in view.
        """
        axis = self.base_from_camera[:3, 2]  # optical z in the base frame
        down = self.base_from_camera[:3, 1]  # optical y in the base frame
        # Ray for row v at the principal column: axis + ((v − cy) / fy)·down; horizon: z = 0.
        if abs(down[2]) < 1e-12:
            return -math.inf if axis[2] < 0 else math.inf
        return self.cy + self.fy * (-axis[2] / down[2])


@contextlib.contextmanager
def _naming_the_file(path: str | os.PathLike[str]) -> Iterator[None]:
    """Bad values read from a camera file: the message names the file (once)."""
    try:
        yield
    except (ValueError, OverflowError) as exc:
        text = " ".join(str(exc).split())
        if str(path) in text:
            raise
        raise InputError(f"camera file {path}: {text}") from exc


def _read_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"camera file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(
            f"camera file {path} is not valid YAML ({exc.__class__.__name__})"
        ) from exc
    except RecursionError:
        raise InputError(f"camera file {path} is nested too deeply to be a camera") from None
    if not isinstance(data, dict):
        raise InputError(f"camera file {path} must hold a YAML mapping, got {type(data).__name__}")
    return data
