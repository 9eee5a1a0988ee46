"""Synthetic ground scenes rendered into egocentric frames with exact per-pixel levels.

A :class:`GroundScene` is a top-down driveability level map on a metric grid plus vertical
obstacles standing on the ground; :func:`render_scene` casts one ray per pixel centre through a
:class:`~sevnav.costmap.camera.CameraModel` and returns the RGB image and its level map.

Convention:
    * Robot base frame (REP 103): x forward, y left, z up [m]; the ground is the plane z = 0.
    * Grid (Nav2): ``levels[iy, ix]``, row = y, column = x; ``origin`` is the world (x, y) [m]
      of the outer corner of cell (0, 0); world → cell uses floor.
    * Levels: 1 impossible, 2 possible, 3 preferable (0 = void, only as ``sky_level``).
    * Pixels ``(u, v) = (column, row)``; images ``(h, w, 3)`` uint8 RGB.

Level of a pixel, decided along its ray:
    * the ray enters an obstacle (side wall or top) before it reaches the ground → 1
      (impossible), with the obstacle's colour;
    * the ray reaches the ground inside the map → the map's level, with a texture colour per
      level (grey asphalt with white lane paint, noisy green grass, dark rubble for impossible
      ground), blended towards haze with distance;
    * otherwise (sky above the horizon, or ground beyond the map) → ``sky_level``, default 1:
      the paper's class tables map sky to impossible. Pass ``sky_level=0`` to mark it void.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.costmap.camera import CameraModel
from sevnav.costmap.grid import GridSpec
from sevnav.errors import InputError
from sevnav.sim_env.ground import GroundScene, Obstacle

__all__ = [
    "GroundScene",
    "Obstacle",
    "RenderedScene",
    "demo_scene",
    "random_scene",
    "render_scene",
]

# Base colours (RGB) and texture amplitudes of the ground levels 1, 2, 3.
_LEVEL_COLOURS = np.array(
    [[0, 0, 0], [92, 74, 62], [74, 132, 56], [104, 104, 108]], dtype=np.float32
)
_LEVEL_NOISE = np.array([0.0, 22.0, 26.0, 8.0], dtype=np.float32)  # coarse noise std [RGB]
_PAINT_COLOUR = np.array([226, 226, 214], dtype=np.float32)
_FAR_GROUND_COLOUR = np.array([128, 128, 112], dtype=np.float32)
_HAZE_COLOUR = np.array([196, 206, 218], dtype=np.float32)
_HAZE_DISTANCE = 45.0  # [m] distance at which haze reaches 1 − 1/e
_SKY_HORIZON = np.array([192, 212, 236], dtype=np.float32)
_SKY_ZENITH = np.array([84, 134, 206], dtype=np.float32)
_LIGHT = np.array([0.3, 0.4, 0.87]) / np.linalg.norm([0.3, 0.4, 0.87])  # towards the sun


@dataclass(frozen=True, eq=False)
class RenderedScene:
    """An egocentric frame rendered from a :class:`GroundScene`.

    Attributes:
        image: ``(h, w, 3)`` uint8 RGB.
        levels: ``(h, w)`` uint8 ground-truth levels per pixel (1..3, or 0 where void).
    """

    image: NDArray[np.uint8]
    levels: NDArray[np.uint8]


def render_scene(
    scene: GroundScene, camera: CameraModel, *, seed: int = 0, sky_level: int = 1
) -> RenderedScene:
    """Ray-cast ``scene`` through ``camera``: one ray per pixel centre.

    Args:
        scene: The ground scene (base frame).
        camera: Intrinsics, image size ``(h, w)`` and mounting of the camera.
        seed: Seed of the texture noise; same seed, same image (levels never depend on it).
        sky_level: Level of pixels whose ray meets no obstacle and no ground inside the map:
            1 (impossible, the paper's choice for sky) or 0 (void).

    Returns:
        The rendered image and its per-pixel level map.

    Raises:
        ValueError: ``sky_level`` is not 0 or 1.
    """
    if sky_level not in (0, 1):
        raise InputError(f"sky_level must be 1 (impossible) or 0 (void), got {sky_level!r}")
    h, w = camera.image_size
    rng = np.random.default_rng(seed)
    vv, uu = np.mgrid[0:h, 0:w]
    rays = camera.pixel_rays(np.column_stack((uu.ravel(), vv.ravel())))
    origin = camera.base_from_camera[:3, 3]
    n = len(rays)

    t_ground = np.full(n, np.inf)
    down = rays[:, 2] < -1e-12
    t_ground[down] = -origin[2] / rays[down, 2]
    t_obstacle = np.full(n, np.inf)
    obstacle_rgb = np.zeros((n, 3), dtype=np.float32)
    for obstacle in scene.obstacles:
        t, normal = obstacle.ray_entry(origin, rays)
        nearer = t < t_obstacle
        t_obstacle[nearer] = t[nearer]
        shade = 0.55 + 0.45 * np.clip(normal[nearer] @ _LIGHT, 0.0, 1.0)
        obstacle_rgb[nearer] = np.asarray(obstacle.colour, np.float32) * shade[:, None]

    hits_obstacle = t_obstacle < t_ground
    hits_ground = np.isfinite(t_ground) & ~hits_obstacle
    ground_xy = np.full((n, 2), np.nan)
    ground_xy[hits_ground] = origin[:2] + t_ground[hits_ground, None] * rays[hits_ground, :2]
    cells, in_map = scene.cell_index(ground_xy)

    levels = np.full(n, sky_level, dtype=np.uint8)
    levels[hits_obstacle] = 1
    levels[in_map] = scene.levels[cells[in_map, 1], cells[in_map, 0]]

    rgb = _sky_colours(rays)
    rgb[hits_ground & ~in_map] = _FAR_GROUND_COLOUR
    rgb[in_map] = _ground_colours(scene, ground_xy[in_map], cells[in_map], rng)
    rgb[hits_obstacle] = obstacle_rgb[hits_obstacle]
    distance = np.where(hits_obstacle, t_obstacle, np.where(hits_ground, t_ground, np.inf))
    haze = 1.0 - np.exp(-distance / _HAZE_DISTANCE)
    solid = np.isfinite(distance)
    rgb[solid] += (_HAZE_COLOUR - rgb[solid]) * haze[solid, None].astype(np.float32)
    rgb += rng.normal(0.0, 2.5, size=rgb.shape).astype(np.float32)  # sensor noise

    image = np.clip(np.rint(rgb), 0, 255).astype(np.uint8).reshape(h, w, 3)
    return RenderedScene(image=image, levels=levels.reshape(h, w))


def _sky_colours(rays: NDArray[np.float64]) -> NDArray[np.float32]:
    """``(N, 3)`` float32 sky gradient by ray elevation (lighter at the horizon)."""
    elevation = np.clip(rays[:, 2] / 0.5, 0.0, 1.0)[:, None].astype(np.float32)
    return _SKY_HORIZON + (_SKY_ZENITH - _SKY_HORIZON) * elevation


def _ground_colours(
    scene: GroundScene,
    xy: NDArray[np.float64],
    cells: NDArray[np.int64],
    rng: np.random.Generator,
) -> NDArray[np.float32]:
    """``(N, 3)`` float32 texture colours of ground points ``xy`` [m] in cells ``(ix, iy)``.

    The level (hence the base colour) is the cell's; noise and lane paint are interpolated
    bilinearly between cell centres so that near-range cells do not render as blocks.
    """
    ny, nx = scene.levels.shape
    coarse = rng.normal(0.0, 1.0, size=(max(ny // 6, 2), max(nx // 6, 2))).astype(np.float32)
    noise = np.asarray(cv2.resize(coarse, (nx, ny), interpolation=cv2.INTER_LINEAR), np.float32)
    noise = 0.7 * noise + 0.3 * rng.normal(0.0, 1.0, size=(ny, nx)).astype(np.float32)
    frac = (xy - scene.origin) / scene.resolution - 0.5  # continuous (ix, iy) of cell centres
    level = scene.levels[cells[:, 1], cells[:, 0]]
    value = _bilinear(noise, frac)
    rgb = _LEVEL_COLOURS[level] + (_LEVEL_NOISE[level] * value)[:, None]
    grass = level == 2
    rgb[grass, 1] += 10.0 * value[grass]  # greener patches, not only brighter ones
    if scene.marking is not None:
        paint = (_bilinear(scene.marking, frac) >= 0.5) & (level == 3)
        rgb[paint] = _PAINT_COLOUR + 6.0 * value[paint, None]
    return rgb


def _bilinear(grid: NDArray[np.float32], frac: NDArray[np.float64]) -> NDArray[np.float32]:
    """Sample ``grid[iy, ix]`` at continuous ``(ix, iy)`` rows of ``frac`` (edges clamped)."""
    ny, nx = grid.shape
    fx = np.clip(frac[:, 0], 0.0, nx - 1.0)
    fy = np.clip(frac[:, 1], 0.0, ny - 1.0)
    x0 = np.minimum(fx.astype(np.int64), max(nx - 2, 0))
    y0 = np.minimum(fy.astype(np.int64), max(ny - 2, 0))
    x1, y1 = np.minimum(x0 + 1, nx - 1), np.minimum(y0 + 1, ny - 1)
    ax, ay = (fx - x0).astype(np.float32), (fy - y0).astype(np.float32)
    top = grid[y0, x0] * (1 - ax) + grid[y0, x1] * ax
    bottom = grid[y1, x0] * (1 - ax) + grid[y1, x1] * ax
    return top * (1 - ay) + bottom * ay


# -- layouts ---------------------------------------------------------------------------------

_OBSTACLE_COLOURS = ((150, 62, 44), (60, 60, 66), (170, 150, 120), (40, 70, 40), (200, 170, 40))


@dataclass(frozen=True)
class _Road:
    """A road of constant half width along ``y = y0 + tan(heading)·x + curvature·x²/2`` [m]."""

    y0: float  # [m] lateral offset at x = 0
    heading: float  # [rad] direction at x = 0 (positive turns left)
    curvature: float  # [1/m] (positive bends left)
    half_width: float  # [m]

    def lateral(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        """Signed distance [m] left of the centreline (first order in the slope)."""
        slope = math.tan(self.heading) + self.curvature * x
        centre = self.y0 + math.tan(self.heading) * x + 0.5 * self.curvature * x * x
        return (y - centre) / np.sqrt(1.0 + slope * slope)


def _build_scene(
    spec: GridSpec,
    road: _Road,
    *,
    walls: tuple[float | None, float | None],
    patches: list[tuple[float, float, float, float, int]],
    obstacles: tuple[Obstacle, ...],
) -> GroundScene:
    """Rasterise a road with grass verges, impossible ground beyond walls, and patches.

    Args:
        spec: Grid geometry.
        road: The road (level 3) with a dashed white centre line.
        walls: Lateral distances [m] beyond which the ground is impossible, (left, right) of the
            centreline; None for no wall on that side.
        patches: Ellipses ``(x, y, semi-axis x, semi-axis y, level)`` [m] painted in order.
        obstacles: Vertical obstacles.
    """
    x, y = spec.cell_centres()
    lateral = road.lateral(x, y)
    levels = np.full(spec.shape, 2, dtype=np.uint8)
    levels[np.abs(lateral) <= road.half_width] = 3
    left, right = walls
    if left is not None:
        levels[lateral >= left] = 1
    if right is not None:
        levels[lateral <= -right] = 1
    for px, py, ax, ay, level in patches:
        levels[((x - px) / ax) ** 2 + ((y - py) / ay) ** 2 <= 1.0] = level
    # Paint coverage as a clipped signed distance [cells], so that its bilinear interpolation
    # has straight edges: a 0.12 m centre line, dashed 2 m paint / 2 m gap.
    res = spec.resolution
    across = np.clip(0.5 + (0.06 - np.abs(lateral)) / res, 0.0, 1.0)
    along = np.clip(0.5 + (1.0 - np.abs(np.mod(x, 4.0) - 1.0)) / res, 0.0, 1.0)
    marking = np.where(levels == 3, np.minimum(across, along), 0.0).astype(np.float32)
    return GroundScene(levels, spec.resolution, spec.origin, obstacles, marking)


def random_scene(
    seed: int,
    resolution: float = 0.1,
    x_range: tuple[float, float] = (0.0, 30.0),
    y_range: tuple[float, float] = (-15.0, 15.0),
) -> GroundScene:
    """A varied random layout: a curving road, grass verges, impossible ground and obstacles.

    The road passes near the robot at (0, 0); the first 3 m around the robot stay free of
    patches and obstacles. Obstacles are 0.3–2 m high cylinders or boxes.

    Args:
        seed: Seed of the layout; the same seed gives the same scene.
        resolution: Cell edge [m/cell].
        x_range: Forward extent ``(low, high)`` [m] of the map.
        y_range: Lateral extent ``(low, high)`` [m] of the map.

    Returns:
        The scene.
    """
    rng = np.random.default_rng(seed)
    spec = GridSpec.from_ranges(resolution, x_range, y_range)
    road = _Road(
        y0=rng.uniform(-1.5, 1.5),
        heading=rng.uniform(-0.25, 0.25),
        curvature=rng.uniform(-0.025, 0.025),
        half_width=rng.uniform(1.6, 3.5),
    )
    walls = cast(
        "tuple[float | None, float | None]",
        tuple(
            road.half_width + rng.uniform(2.0, 7.0) if rng.random() < 0.6 else None
            for _ in range(2)
        ),
    )
    (x_lo, x_hi), (y_lo, y_hi) = x_range, y_range
    patches: list[tuple[float, float, float, float, int]] = []
    for _ in range(rng.integers(2, 6)):
        px, py = rng.uniform(max(x_lo, 0.0) + 5.0, x_hi), rng.uniform(y_lo, y_hi)
        patches.append((px, py, rng.uniform(0.5, 2.5), rng.uniform(0.5, 2.5), 1))
    for _ in range(rng.integers(0, 3)):  # gravel or puddles on the road
        px = rng.uniform(max(x_lo, 0.0) + 4.0, x_hi)
        py = road.y0 + math.tan(road.heading) * px + 0.5 * road.curvature * px * px
        patches.append((px, py + rng.uniform(-1, 1), rng.uniform(0.5, 2), rng.uniform(0.4, 1.2), 2))
    obstacles = []
    for _ in range(rng.integers(2, 7)):
        ox, oy = rng.uniform(max(x_lo, 0.0) + 4.0, x_hi - 1.0), rng.uniform(y_lo, y_hi)
        colour = _OBSTACLE_COLOURS[rng.integers(len(_OBSTACLE_COLOURS))]
        height = rng.uniform(0.3, 2.0)
        if rng.random() < 0.5:
            obstacles.append(Obstacle(ox, oy, height, radius=rng.uniform(0.2, 0.8), colour=colour))
        else:
            half = (rng.uniform(0.3, 1.5), rng.uniform(0.3, 1.5))
            obstacles.append(Obstacle(ox, oy, height, half_size=half, colour=colour))
    return _build_scene(spec, road, walls=walls, patches=patches, obstacles=tuple(obstacles))


def demo_scene() -> GroundScene:
    """The fixed scene of the shipped example frame (0.1 m cells, x 0–30 m, y −15–15 m).

    A road bending gently left with a dashed centre line, grass verges, a wall of impossible
    ground on the right, a pond on the left, gravel on the road, a low box on the right lane,
    a tall post on the left verge and a crate further on.
    """
    spec = GridSpec.from_ranges(0.1, (0.0, 30.0), (-15.0, 15.0))
    road = _Road(y0=0.4, heading=0.04, curvature=0.012, half_width=2.6)
    patches = [(15.0, 8.5, 2.5, 1.6, 1), (21.0, 3.6, 1.4, 0.7, 2)]
    obstacles = (
        Obstacle(9.0, -0.9, 0.6, half_size=(0.4, 0.7), colour=(150, 62, 44)),
        Obstacle(12.5, 4.6, 1.8, radius=0.3, colour=(60, 60, 66)),
        Obstacle(17.0, 1.0, 1.0, half_size=(0.6, 0.6), colour=(170, 150, 120)),
    )
    return _build_scene(spec, road, walls=(None, 8.0), patches=patches, obstacles=obstacles)
