"""What makes the plan panel readable: metric axes, the cost colour bar and the caption lines.

The bird's-eye view of :func:`sevnav.cli.viz.draw_plan` gets an x axis beside it (forward,
pointing up, in metres), a y axis under it (left, pointing left: +y is on the left edge, as in
REP 103 seen from above) and a colour bar of the graded severity cost in the colours the map
uses. :func:`camera_line` and :func:`frame_line` are the caption lines that say which camera was
used (pitch, height, field of view and whether each was given, estimated or assumed) and which
frame of a sequence the panel shows (index, and the time from the video's container).

Everything is drawn with OpenCV on white strips; text is Hershey (ASCII only).

Convention:
    Strips are ``(rows, columns, 3)`` uint8 RGB; tick positions are pixel rows ``v`` or columns
    ``u`` of the bird's-eye image (:func:`sevnav.cli.viz.world_to_bev`); metres, degrees.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import CameraModel

__all__ = [
    "AXIS_WIDTH",
    "BAR_WIDTH",
    "SCALE_ROW",
    "camera_line",
    "colour_bar",
    "frame_line",
    "metric_ticks",
    "text_scale",
    "x_axis",
    "y_axis",
]

AXIS_WIDTH = 40
"""Columns [px] of the x axis strip left of the bird's-eye view (at :func:`text_scale` 1)."""

BAR_WIDTH = 58
"""Columns [px] of the colour bar strip right of the bird's-eye view (at scale 1)."""

SCALE_ROW = 34
"""Rows [px] of the strip under the panels: the y axis, the frame line (at scale 1)."""

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SCALE = 0.35
_INK = (0, 0, 0)
_STEPS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)


def text_scale(height: int) -> float:
    """How much larger than at 540 rows the panel's text and strips are drawn (at least 1).

    Example:
        >>> text_scale(240), text_scale(540), text_scale(1080)
        (1.0, 1.0, 2.0)
    """
    return max(1.0, height / 540.0)


def _px(n: float, scale: float) -> int:
    return max(1, round(n * scale))


def _text(
    img: NDArray[np.uint8], text: str, org: tuple[int, int], scale: float, size: float = _SCALE
) -> None:
    cv2.putText(img, text, org, _FONT, size * scale, _INK, _px(1, scale), cv2.LINE_AA)


def _size(text: str, scale: float = 1.0, size: float = _SCALE) -> tuple[int, int]:
    (w, h), _ = cv2.getTextSize(text, _FONT, size * scale, _px(1, scale))
    return w, h


def _label(value: float) -> str:
    return f"{value:g}" if value != 0 else "0"


def metric_ticks(low: float, high: float, px_per_m: float, min_gap_px: float) -> list[float]:
    """Round tick values [m] in ``[low, high]``, at least ``min_gap_px`` apart on the image.

    The step is the smallest of 0.1, 0.2, 0.5, 1, 2, 5, ... m that keeps the gap.

    Example:
        >>> metric_ticks(0.0, 20.0, px_per_m=12.0, min_gap_px=20.0)
        [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
        >>> metric_ticks(-10.0, 10.0, px_per_m=3.0, min_gap_px=28.0)
        [-10.0, 0.0, 10.0]
    """
    step = next((s for s in _STEPS if s * px_per_m >= min_gap_px), _STEPS[-1])
    first = math.ceil(low / step - 1e-9)
    values = [round(k * step, 6) for k in range(first, math.floor(high / step + 1e-9) + 1)]
    return [v + 0.0 for v in values]  # no "-0"


def _vertical_title(text: str, height: int, scale: float) -> NDArray[np.uint8]:
    """``text`` rotated to read bottom to top, as a white ``(height, text height + 6)`` strip."""
    w, h = _size(text, scale)
    pad = _px(2, scale)
    canvas = np.full((h + 3 * pad, max(w + 2 * pad, 1), 3), 255, np.uint8)
    _text(canvas, text, (pad, h + pad), scale)
    turned = np.rot90(canvas)  # counter-clockwise: the text runs upwards
    strip = np.full((height, turned.shape[1], 3), 255, np.uint8)
    rows = min(height, turned.shape[0])
    top = (height - rows) // 2
    strip[top : top + rows] = turned[(turned.shape[0] - rows) // 2 :][:rows]
    return strip


def x_axis(height: int, ticks: Sequence[tuple[float, float]], scale: float = 1.0) -> NDArray:
    """The forward axis, drawn left of the map: ticks and labels [m], title and an up arrow.

    Args:
        height: Rows [px] of the bird's-eye image.
        ticks: ``(x [m], v [px])``: each tick's value and its row in the bird's-eye image.
        scale: Size of text and strip (:func:`text_scale`).

    Returns:
        ``(height, round(AXIS_WIDTH · scale), 3)`` uint8 RGB.
    """
    width = _px(AXIS_WIDTH, scale)
    title = _vertical_title("x forward [m]", height, scale)
    strip = np.full((height, width, 3), 255, np.uint8)
    cols = min(title.shape[1], width - _px(20, scale))  # the labels and ticks take the rest
    strip[:, :cols] = title[:, :cols]
    right, tick, line = width - 1, _px(4, scale), _px(1, scale)
    for value, v in ticks:
        row = round(v)
        cv2.line(strip, (right - tick, row), (right, row), _INK, line)
        text = _label(value)
        w, h = _size(text, scale)
        base = min(max(row + h // 2, h), height - 1)  # the labels of the end ticks stay inside
        _text(strip, text, (right - tick - _px(2, scale) - w, base), scale)
    tail, tip = (_px(4, scale), _px(26, scale)), (_px(4, scale), _px(4, scale))
    cv2.arrowedLine(strip, tail, tip, _INK, line, cv2.LINE_AA, tipLength=0.3)
    return strip


def y_axis(width: int, ticks: Sequence[tuple[float, float]], scale: float = 1.0) -> NDArray:
    """The left axis, drawn under the map: ticks and labels [m], title and a left arrow.

    +y is left (REP 103 seen from above, x up), so the values grow towards the left edge.

    Args:
        width: Columns [px] of the bird's-eye image.
        ticks: ``(y [m], u [px])``: each tick's value and its column in the bird's-eye image.
        scale: Size of text and strip (:func:`text_scale`).

    Returns:
        ``(round(SCALE_ROW · scale), width, 3)`` uint8 RGB.
    """
    rows, line = _px(SCALE_ROW, scale), _px(1, scale)
    strip = np.full((rows, width, 3), 255, np.uint8)
    for value, u in ticks:
        col = round(u)
        cv2.line(strip, (col, 0), (col, _px(4, scale)), _INK, line)
        text = _label(value)
        w, h = _size(text, scale)
        left = min(max(col - w // 2, 0), width - w)
        _text(strip, text, (left, _px(6, scale) + h), scale)
    title = "y left [m]"
    w, h = _size(title, scale)
    left = max((width - w) // 2, _px(14, scale))
    _text(strip, title, (left, rows - _px(4, scale)), scale)
    arrow_v = rows - _px(7, scale)
    cv2.arrowedLine(strip, (left - _px(4, scale), arrow_v), (left - _px(16, scale), arrow_v),
                    _INK, line, cv2.LINE_AA, 0, 0.4)  # fmt: skip
    return strip


def colour_bar(
    height: int,
    colours: Callable[[NDArray[np.float32]], NDArray[np.uint8]],
    scale: float = 1.0,
) -> NDArray[np.uint8]:
    """The graded cost's colour bar: cost 1 at the top, 0 at the bottom, ticks 0, 0.5, 1.

    Args:
        height: Rows [px] of the bird's-eye image.
        colours: The map's colour of a cost array (``(...)`` float → ``(..., 3)`` uint8 RGB).
        scale: Size of text and strip (:func:`text_scale`).

    Returns:
        ``(height, round(BAR_WIDTH · scale), 3)`` uint8 RGB; at scale 1 the bar fills columns
        4..15 of rows ``pad .. height − 1 − pad`` (``pad = min(8, height // 8)``), row ``r``
        coloured as the cost ``(height − 1 − pad − r) / (height − 1 − 2·pad)``.
    """
    width = _px(BAR_WIDTH, scale)
    strip = np.full((height, width, 3), 255, np.uint8)
    pad = min(_px(8, scale), height // 8)
    top, bottom = pad, height - 1 - pad
    if bottom <= top:
        return strip
    cost = ((bottom - np.arange(top, bottom + 1)) / (bottom - top)).astype(np.float32)
    left, right = _px(4, scale), _px(16, scale)
    strip[top : bottom + 1, left:right] = colours(cost)[:, None, :]
    for value in (0.0, 0.5, 1.0):
        row = round(bottom - value * (bottom - top))
        cv2.line(strip, (right, row), (right + _px(3, scale), row), _INK, _px(1, scale))
        text = _label(value)
        _, h = _size(text, scale)
        base = min(max(row + h // 2, h), height - 1)
        _text(strip, text, (right + _px(5, scale), base), scale)
    title = _vertical_title("severity cost", height, scale)
    cols = min(title.shape[1], width - _px(42, scale))
    strip[:, width - cols :] = np.minimum(strip[:, width - cols :], title[:, :cols])
    return strip


def frame_line(index: int | None, time_s: float | None = None) -> str:
    """The frame of a sequence: ``"frame 12, t = 0.480 s"``; empty for a single image.

    Args:
        index: The frame's number in its video (or position in its sequence); None: no
            sequence.
        time_s: Its time [s] from the container's timestamps (a bag's message stamp), or None.

    Example:
        >>> frame_line(12, 0.48), frame_line(3), frame_line(None)
        ('frame 12, t = 0.480 s', 'frame 3', '')
    """
    if index is None:
        return ""
    return f"frame {index}" + ("" if time_s is None else f", t = {time_s:.3f} s")


def _from_fov_default(name: str) -> float:
    """The documented default of ``CameraModel.from_fov``'s keyword ``name``."""
    return float(inspect.signature(CameraModel.from_fov).parameters[name].default)


def camera_line(camera_info: Mapping[str, Any], camera: CameraModel | None = None) -> str:
    """The caption line of the camera as used: pitch, and with ``camera`` height and field of view.

    The pitch is "estimated (confidence c)", "default (no horizon evidence)", "default" or
    "given"; the height and horizontal field of view are "assumed" when they are
    ``CameraModel.from_fov``'s documented defaults on a default camera, else "given".

    Args:
        camera_info: A plan JSON's ``parameters.camera`` record (``source``, ``pitch_deg``,
            ``pitch_confidence`` when estimated).
        camera: The camera itself (for its height and field of view), or None.

    Example:
        >>> camera_line({"source": "default from_fov, pitch estimated from the frame",
        ...              "pitch_deg": 1.234, "pitch_confidence": 0.8})
        'camera: pitch 1.2 deg estimated (confidence 0.80)'
    """
    source = str(camera_info.get("source", ""))
    pitch = camera_info.get("pitch_deg")
    if pitch is None and "base_from_camera" in camera_info:  # the optical axis' downward angle
        axis_z = float(np.asarray(camera_info["base_from_camera"])[2, 2])
        pitch = math.degrees(math.asin(max(-1.0, min(1.0, -axis_z))))
    text = "camera: pitch " + ("?" if pitch is None else f"{float(pitch):.1f} deg")
    if "estimated" in source:
        text += f" estimated (confidence {float(camera_info['pitch_confidence']):.2f})"
    elif "no horizon evidence" in source:
        text += " default (no horizon evidence)"
    else:
        text += " default" if source.startswith("default") else " given"
    if camera is None:
        return text
    height = float(camera.base_from_camera[2, 3])
    hfov = math.degrees(2.0 * math.atan(camera.image_size[1] / (2.0 * camera.fx)))
    default = source.startswith("default")

    def origin(value: float, name: str) -> str:
        assumed = default and math.isclose(value, _from_fov_default(name), abs_tol=1e-6)
        return "assumed" if assumed else "given"

    return (
        f"{text}, height {height:.2f} m {origin(height, 'height')}, "
        f"hfov {hfov:.1f} deg {origin(round(hfov, 6), 'hfov_deg')}"
    )
