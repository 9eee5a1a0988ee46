"""Draw a plan: the frame under a driveability overlay beside the bird's-eye costmap (OpenCV).

Left panel: the camera frame with the predicted levels blended in (red impossible, amber
possible, green preferable) and the path drawn back into the image through the camera
(ground plane z = 0). Right panel: the costmap seen from above with x (forward) pointing up and
y (left) pointing left, the path, the start and the goal, with metric axes (x beside it, y under
it) and the graded cost's colour bar (:mod:`sevnav.cli.panel_scales`). Under the frame: which
frame of a sequence it is (index, and a video frame's time). A strip at the bottom holds the
legend and the caption lines (the plan, the camera as used).

Convention:
    Images are ``(H, W, 3)`` uint8 **RGB**; pixels ``(u, v) = (column, row)``. World points are
    (x, y) [m] in the costmap's frame (the robot base frame: x forward, y left).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.cli import panel_scales
from sevnav.cli.panel_scales import camera_line, frame_line
from sevnav.costmap import CameraModel, Costmap
from sevnav.errors import InputError

__all__ = [
    "LEVEL_COLOURS",
    "bev_image",
    "camera_line",
    "draw_plan",
    "frame_line",
    "frame_overlay",
    "world_to_bev",
]

LEVEL_COLOURS = {1: (220, 40, 40), 2: (240, 170, 30), 3: (40, 180, 60)}
"""RGB colour of each driveability level (1 impossible, 2 possible, 3 preferable)."""

_UNKNOWN = (128, 128, 128)
_LETHAL = (20, 20, 20)
_PATH = (30, 110, 255)
_START = (255, 255, 255)
_GOAL = (255, 0, 255)
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _cost_colours(cost: NDArray[np.float32]) -> NDArray[np.uint8]:
    """RGB of severity cost: green (0) → amber (0.5) → red (1), piecewise linear."""
    c = np.clip(np.nan_to_num(cost, nan=0.0), 0.0, 1.0)[..., None]
    green, amber, red = (np.array(LEVEL_COLOURS[k], dtype=np.float32) for k in (3, 2, 1))
    low = green + (amber - green) * (c / 0.5)
    high = amber + (red - amber) * ((c - 0.5) / 0.5)
    return np.where(c <= 0.5, low, high).round().astype(np.uint8)


def bev_image(costmap: Costmap, height: int) -> NDArray[np.uint8]:
    """The costmap from above, x up and y left, scaled (nearest) to ``height`` [px] rows.

    Returns:
        ``(height, round(height · ny / nx), 3)`` uint8 RGB; unknown grey, lethal near-black.
    """
    rgb = _cost_colours(costmap.cost)
    rgb[~costmap.known] = _UNKNOWN
    rgb[costmap.lethal] = _LETHAL
    top = rgb[::-1, ::-1].transpose(1, 0, 2)  # row = nx − 1 − ix, column = ny − 1 − iy
    ny, nx = costmap.shape
    width = max(1, round(height * ny / nx))
    scaled = cv2.resize(np.ascontiguousarray(top), (width, height), interpolation=cv2.INTER_NEAREST)
    return np.asarray(scaled, dtype=np.uint8)


def world_to_bev(costmap: Costmap, xy: ArrayLike, height: int) -> NDArray[np.float64]:
    """Pixel (u, v) [px] of world points in :func:`bev_image` of the given height.

    Example:
        >>> cm = Costmap(np.zeros((2, 4)), np.zeros((2, 4), bool), 1.0, origin=(0.0, -1.0))
        >>> world_to_bev(cm, [[0.0, 1.0], [4.0, -1.0]], height=8).tolist()
        [[-0.5, 7.5], [3.5, -0.5]]
    """
    pts = np.atleast_2d(np.asarray(xy, dtype=np.float64))
    ny, nx = costmap.shape
    scale = height / nx
    gx = (pts[:, 0] - costmap.origin[0]) / costmap.resolution
    gy = (pts[:, 1] - costmap.origin[1]) / costmap.resolution
    return np.column_stack(((ny - gy) * scale - 0.5, (nx - gx) * scale - 0.5))


def _densify(xy: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return np.vstack(out)


def _polyline(img: NDArray[np.uint8], uv: NDArray[np.float64], colour, thickness: int) -> None:
    """Draw consecutive finite points as polylines (NaN splits them); OpenCV clips the rest."""
    finite = np.asarray(np.isfinite(uv).all(axis=1), dtype=np.bool_)
    runs = np.split(np.arange(len(uv)), np.flatnonzero(np.diff(finite.astype(int))) + 1)
    for run in runs:
        if finite[run[0]] and len(run) > 1:
            pts = np.round(uv[run] * 4).astype(np.int32)  # 2 fractional bits
            cv2.polylines(img, [pts], False, colour, thickness, cv2.LINE_AA, shift=2)


def _overlay(image: NDArray[np.uint8], levels: NDArray[np.uint8], alpha: float) -> NDArray:
    """``round((1 − α)·image + α·colour(level))`` where the level is known (> 0), else the image.

    OpenCV's LUT and addWeighted (uint8 in and out), several times faster than float numpy
    on full-HD frames.
    """
    lut = np.zeros((256, 1, 3), np.uint8)
    for level, rgb in LEVEL_COLOURS.items():
        lut[level, 0] = rgb
    lv = np.ascontiguousarray(levels, dtype=np.uint8)
    tint = cv2.LUT(cv2.merge((lv, lv, lv)), lut)
    out = cv2.addWeighted(np.ascontiguousarray(image), 1.0 - alpha, tint, alpha, 0.0)
    void = lv == 0
    if void.any():
        out[void] = image[void]
    return out


def _legend(width: int, captions: Sequence[str], zoom: float = 1.0) -> NDArray[np.uint8]:
    """White strip: colour keys (wrapped to the width), then one caption per line.

    ``zoom`` (:func:`~sevnav.cli.panel_scales.text_scale`) scales text and keys.
    """
    items = [
        ("preferable", LEVEL_COLOURS[3]),
        ("possible", LEVEL_COLOURS[2]),
        ("impossible", LEVEL_COLOURS[1]),
        ("lethal", _LETHAL),
        ("unknown", _UNKNOWN),
        ("path", _PATH),
        ("start", _START),
        ("goal", _GOAL),
    ]

    def px(n: float) -> int:
        return max(1, round(n * zoom))

    scale, line, ink, thick = 0.35 * zoom, px(16), (0, 0, 0), px(1)
    placed, u, row = [], px(4), 0
    for name, colour in items:
        (tw, _), _ = cv2.getTextSize(name, _FONT, scale, thick)
        if u + px(14) + tw > width and u > px(4):
            u, row = px(4), row + 1
        placed.append((u, row, name, colour))
        u += px(22) + tw
    lines = [text for text in captions if text] or [""]
    strip = np.full(((row + 1 + len(lines)) * line + px(4), width, 3), 255, np.uint8)
    for u, row, name, colour in placed:
        v, box = px(4) + row * line, px(10)
        cv2.rectangle(strip, (u, v), (u + box, v + box), colour, -1)
        cv2.rectangle(strip, (u, v), (u + box, v + box), ink, thick)
        cv2.putText(strip, name, (u + px(13), v + box), _FONT, scale, ink, thick, cv2.LINE_AA)
    for k, text in enumerate(lines):
        v = px(4) + (row + 1 + k) * line + px(10)
        cv2.putText(strip, text, (px(4), v), _FONT, 0.38 * zoom, ink, thick, cv2.LINE_AA)
    return strip


def _path_points(costmap: Costmap, waypoints: ArrayLike | None) -> NDArray[np.float64] | None:
    """The path densified to half a cell, or None when there is no path of two points."""
    path = None if waypoints is None else np.asarray(waypoints, dtype=np.float64)
    if path is None or len(path) < 2:
        return None
    return _densify(path, 0.5 * costmap.resolution)


def frame_overlay(
    image: NDArray[np.uint8],
    levels: NDArray[np.uint8],
    camera: CameraModel,
    costmap: Costmap,
    *,
    waypoints: ArrayLike | None = None,
    alpha: float = 0.4,
) -> NDArray[np.uint8]:
    """The frame under the level overlay with the path drawn in: :func:`draw_plan`'s left panel.

    What ``sevnav bag`` publishes on ``/sevnav/overlay`` (and a live node would): the same
    pixels as the left panel of :func:`draw_plan`, without the bird's-eye panel and legend.

    Args:
        image: ``(H, W, 3)`` uint8 RGB frame at the camera's image size.
        levels: ``(H, W)`` uint8 predicted levels (1..3; 0 = no overlay).
        camera: The camera that took the frame (for drawing the path into it).
        costmap: The costmap the plan was made on (its resolution sets the path's sampling).
        waypoints: ``(N, 2)`` path (x, y) [m] in the base frame, or None.
        alpha: Opacity of the level overlay, in [0, 1].

    Returns:
        ``(H, W, 3)`` uint8 RGB, C-contiguous.

    Raises:
        ValueError: Image and levels do not match the camera's image size.
    """
    h, w = camera.image_size
    if image.shape != (h, w, 3) or levels.shape != (h, w):
        raise InputError(
            f"image {image.shape} and levels {levels.shape} must be ({h}, {w}, 3) and "
            f"({h}, {w}), the camera's image size"
        )
    frame = _overlay(image, levels, alpha)
    xy = _path_points(costmap, waypoints)
    if xy is not None:
        uv, _ = camera.project(np.column_stack((xy, np.zeros(len(xy)))))
        _polyline(frame, uv, _PATH, max(1, round(h / 160)) + 1)
    return frame


def _scales(
    costmap: Costmap, height: int, width: int, zoom: float = 1.0
) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """Ticks of the bird's-eye image's axes: ``(x [m], row v)`` and ``(y [m], column u)``."""
    ny, nx = costmap.shape
    res, (x0, y0) = costmap.resolution, costmap.origin
    px_per_m = height / (nx * res)
    xs = panel_scales.metric_ticks(x0, x0 + nx * res, px_per_m, min_gap_px=34.0 * zoom)
    ys = panel_scales.metric_ticks(y0, y0 + ny * res, px_per_m, min_gap_px=30.0 * zoom)
    v = world_to_bev(costmap, [[x, y0] for x in xs], height)[:, 1] if xs else np.zeros(0)
    u = world_to_bev(costmap, [[x0, y] for y in ys], height)[:, 0] if ys else np.zeros(0)
    clip_v = [min(max(float(r), 0.0), height - 1.0) for r in v]
    clip_u = [min(max(float(c), 0.0), width - 1.0) for c in u]
    return list(zip(xs, clip_v, strict=True)), list(zip(ys, clip_u, strict=True))


def draw_plan(
    image: NDArray[np.uint8],
    levels: NDArray[np.uint8],
    camera: CameraModel,
    costmap: Costmap,
    *,
    start: tuple[float, float],
    goal: tuple[float, float] | None,
    waypoints: ArrayLike | None = None,
    caption: str | Sequence[str] = "",
    frame_text: str = "",
    alpha: float = 0.4,
) -> NDArray[np.uint8]:
    """Compose the plan picture.

    Layout, left to right: the frame (``W`` columns), the x axis (``AXIS_WIDTH``), the map
    (``W_bev = round(H · ny / nx)``), the colour bar (``BAR_WIDTH``); under them a row of
    ``SCALE_ROW`` (``frame_text`` under the frame, the y axis under the map), then the legend
    and caption lines. Strips and text grow with ``panel_scales.text_scale(H)`` above 540 rows.

    Args:
        image: ``(H, W, 3)`` uint8 RGB frame at the camera's image size.
        levels: ``(H, W)`` uint8 predicted levels (1..3; 0 = no overlay).
        camera: The camera that took the frame (for drawing the path into it).
        costmap: The costmap the plan was made on.
        start: Start (x, y) [m].
        goal: Goal (x, y) [m], or None when there is none.
        waypoints: ``(N, 2)`` path (x, y) [m], or None when no path was found.
        caption: Text under the panels: one line, or several (the plan, :func:`camera_line`).
        frame_text: Which frame of a sequence this is (:func:`frame_line`), or empty.
        alpha: Opacity of the level overlay, in [0, 1].

    Returns:
        ``(H + SCALE_ROW + legend height, W + AXIS_WIDTH + W_bev + BAR_WIDTH, 3)`` uint8 RGB
        (strips scaled by ``text_scale(H)``).

    Raises:
        ValueError: Image and levels do not match the camera's image size.
    """
    frame = frame_overlay(image, levels, camera, costmap, waypoints=waypoints, alpha=alpha)
    h, w = camera.image_size
    bev = bev_image(costmap, h)
    thick = max(1, round(h / 160))
    xy = _path_points(costmap, waypoints)
    if xy is not None:
        _polyline(bev, world_to_bev(costmap, xy, h), _PATH, thick)
    marks = [(start, _START)] + ([] if goal is None else [(goal, _GOAL)])
    for point, colour in marks:
        u, v = world_to_bev(costmap, [point], h)[0]
        cv2.circle(bev, (round(u), round(v)), 2 * thick + 2, colour, -1, cv2.LINE_AA)
        cv2.circle(bev, (round(u), round(v)), 2 * thick + 2, (0, 0, 0), 1, cv2.LINE_AA)
    zoom = panel_scales.text_scale(h)
    x_ticks, y_ticks = _scales(costmap, h, bev.shape[1], zoom)
    x_axis = panel_scales.x_axis(h, x_ticks, zoom)
    bar = panel_scales.colour_bar(h, _cost_colours, zoom)
    panels = np.hstack((frame, x_axis, bev, bar))
    y_axis = panel_scales.y_axis(bev.shape[1], y_ticks, zoom)
    under = np.full((y_axis.shape[0], panels.shape[1], 3), 255, np.uint8)
    under[:, w + x_axis.shape[1] : w + x_axis.shape[1] + bev.shape[1]] = y_axis
    if frame_text:
        org, thick = (round(4 * zoom), round(14 * zoom)), max(1, round(zoom))
        cv2.putText(under, frame_text, org, _FONT, 0.4 * zoom, (0, 0, 0), thick, cv2.LINE_AA)
    lines = [caption] if isinstance(caption, str) else list(caption)
    return np.vstack((panels, under, _legend(panels.shape[1], lines, zoom)))
