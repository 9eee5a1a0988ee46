import math

import numpy as np
import pytest

from sevnav.costmap.camera import CameraModel
from sevnav.costmap.grid import GridSpec
from sevnav.sim_env.scene import (
    GroundScene,
    Obstacle,
    demo_scene,
    random_scene,
    render_scene,
)


def _flat_scene(level=3, x_range=(0.0, 30.0), y_range=(-15.0, 15.0), res=0.1, **kwargs):
    spec = GridSpec.from_ranges(res, x_range, y_range)
    return GroundScene(np.full(spec.shape, level, np.uint8), res, spec.origin, **kwargs)


@pytest.fixture
def level_cam() -> CameraModel:
    # hfov 90° on 480 px → f = 240 px, principal point (239.5, 119.5), no pitch: hand-computable.
    return CameraModel.from_fov((240, 480), hfov_deg=90.0, height=1.2, pitch_deg=0.0)


@pytest.fixture
def cam() -> CameraModel:
    return CameraModel.from_fov((240, 480), hfov_deg=60.0, height=1.2, pitch_deg=5.0)


def test_known_ground_point_lands_on_hand_computed_pixel(level_cam):
    # A 0.2 m square of road (3) in grass (2) around the ground point (x, y) = (4.0, 1.0) m.
    # By hand: optical x = −y = −1, optical y = h = 1.2, depth = x = 4:
    #   u = cx + f·(−1 / 4) = 239.5 − 60 = 179.5,  v = cy + f·(1.2 / 4) = 119.5 + 72 = 191.5.
    scene = _flat_scene(level=2)
    levels = scene.levels.copy()
    ix, iy = int(round((4.0 - 0.0) / 0.1)), int(round((1.0 + 15.0) / 0.1))
    levels[iy - 1 : iy + 1, ix - 1 : ix + 1] = 3  # cells covering x, y ∈ [3.9, 4.1] m, [0.9, 1.1] m
    scene = GroundScene(levels, scene.resolution, scene.origin)
    out = render_scene(scene, level_cam)
    for u, v in ((179, 191), (180, 191), (179, 192), (180, 192)):  # the four pixels around it
        assert out.levels[v, u] == 3
    vs, us = np.nonzero(out.levels == 3)
    assert abs(us.mean() - 179.5) < 1.5 and abs(vs.mean() - 191.5) < 1.5
    # The mirrored point (4, −1) m is grass: left/right are not swapped.
    assert out.levels[191, 480 - 1 - 179] == 2


def test_render_levels_match_camera_ground_intersection(cam):
    # Every pixel not hidden by an obstacle carries the level of the map cell its ray meets.
    scene = random_scene(5)
    out = render_scene(scene, cam)
    vv, uu = np.mgrid[0:240, 0:480]
    uv = np.column_stack((uu.ravel(), vv.ravel()))
    ground = cam.pixels_to_ground(uv)
    origin = cam.base_from_camera[:3, 3]
    t_ground = np.linalg.norm(np.column_stack((ground, np.zeros(len(uv)))) - origin, axis=1)
    hidden = np.zeros(len(uv), bool)
    for obstacle in scene.obstacles:
        t, _ = obstacle.ray_entry(origin, cam.pixel_rays(uv))
        hidden |= t < np.where(np.isnan(t_ground), np.inf, t_ground)
    expected = scene.level_at(ground)
    seen = (expected > 0) & ~hidden
    assert seen.sum() > 40_000 and hidden.sum() > 0
    assert np.array_equal(out.levels.ravel()[seen], expected[seen])
    assert (out.levels.ravel()[hidden] == 1).all()


def test_obstacle_left_of_centre_occludes_ground_behind_it(cam):
    tall = Obstacle(6.0, 1.5, height=2.0, half_size=(0.4, 0.5), colour=(200, 30, 30))
    scene = _flat_scene(level=3, obstacles=(tall,))
    out = render_scene(scene, cam, seed=1)
    (u_behind, v_behind), (u_mirror, v_mirror) = (
        cam.project([[10.0, 2.5, 0.0], [10.0, -2.5, 0.0]])[0].round().astype(int)
    )
    assert out.levels[v_behind, u_behind] == 1  # hidden by the obstacle
    assert out.levels[v_mirror, u_mirror] == 3  # the mirrored point is open road
    r, g, b = out.image[v_behind, u_behind].astype(int)
    assert r > g + 60 and r > b + 60  # the obstacle's red, not grey asphalt
    vv, uu = np.mgrid[0:240, 0:480]
    ground = cam.pixels_to_ground(np.column_stack((uu.ravel(), vv.ravel())))
    on_map = (scene.level_at(ground) > 0).reshape(240, 480)  # rays that would meet the map
    obstacle_px = (out.levels == 1) & on_map
    left, right = obstacle_px[:, :240].sum(), obstacle_px[:, 240:].sum()
    assert left > 100 and right == 0


def test_cylinder_top_is_seen_from_above():
    # Looking straight down at a low cylinder: the centre pixel sees its top, 0.5 m above ground.
    down = CameraModel.from_fov((61, 61), hfov_deg=60.0, height=2.0, pitch_deg=90.0, x=5.0)
    post = Obstacle(5.0, 0.0, height=0.5, radius=0.3)
    t, normal = post.ray_entry(down.base_from_camera[:3, 3], down.pixel_rays([[30.0, 30.0]]))
    assert t[0] == pytest.approx(1.5)
    assert normal[0].tolist() == [0.0, 0.0, 1.0]
    out = render_scene(_flat_scene(level=2, obstacles=(post,)), down)
    assert out.levels[30, 30] == 1 and out.levels[0, 0] == 2


def test_levels_above_the_horizon_are_sky(cam):
    scene = _flat_scene(level=3, y_range=(-40.0, 40.0))  # wider than the view 30 m ahead
    out = render_scene(scene, cam)
    horizon = cam.horizon_row()
    assert 0 < horizon < 240
    sky_rows = slice(0, int(math.floor(horizon)) - 1)
    assert (out.levels[sky_rows] == 1).all()
    sky = out.image[sky_rows].reshape(-1, 3).astype(int)
    assert (sky[:, 2] > sky[:, 0] + 20).mean() > 0.95  # blue sky
    v_map_end = cam.project([[30.0, 0.0, 0.0]])[0][0, 1]  # the map ends 30 m ahead
    assert (out.levels[int(math.ceil(v_map_end)) + 1 :] == 3).all()  # flat road below it
    void = render_scene(scene, cam, sky_level=0)
    assert (void.levels[sky_rows] == 0).all()
    assert np.array_equal(void.image, out.image)


def test_ground_beyond_the_map_is_sky_level(cam):
    out = render_scene(_flat_scene(level=2, x_range=(0.0, 8.0)), cam, sky_level=0)
    _, v_far = cam.project([[12.0, 0.0, 0.0]])[0][0]
    _, v_near = cam.project([[6.0, 0.0, 0.0]])[0][0]
    assert out.levels[int(round(v_far)), 240] == 0
    assert out.levels[int(round(v_near)), 240] == 2


def test_render_is_deterministic_with_a_seed(cam):
    scene = random_scene(11)
    a, b = render_scene(scene, cam, seed=3), render_scene(scene, cam, seed=3)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.levels, b.levels)
    c = render_scene(scene, cam, seed=4)
    assert not np.array_equal(a.image, c.image)
    assert np.array_equal(a.levels, c.levels)  # the seed changes texture, never labels


def test_random_scene_is_deterministic_and_varied():
    a, b, c = random_scene(7), random_scene(7), random_scene(8)
    assert np.array_equal(a.levels, b.levels) and a.obstacles == b.obstacles
    assert not np.array_equal(a.levels, c.levels)
    for scene in (a, c):
        assert scene.levels.shape == (300, 300)
        assert set(np.unique(scene.levels)) <= {1, 2, 3} and (scene.levels == 3).any()
        assert 2 <= len(scene.obstacles) <= 6
        assert all(0.3 <= o.height <= 2.0 for o in scene.obstacles)
        assert scene.level_at(np.array([[0.05, 0.05]]))[0] != 1  # the robot stands on free ground


def test_random_scene_honours_ranges_and_resolution():
    scene = random_scene(0, resolution=0.25, x_range=(0.0, 10.0), y_range=(-4.0, 6.0))
    assert scene.levels.shape == (40, 40)
    assert scene.origin == (0.0, -4.0) and scene.resolution == 0.25


def test_demo_scene_renders_road_ahead_and_obstacles(cam):
    out = render_scene(demo_scene(), cam)
    assert out.image.shape == (240, 480, 3) and out.image.dtype == np.uint8
    assert out.levels.dtype == np.uint8
    assert out.levels[235, 240] == 3  # road just ahead of the robot
    assert set(np.unique(out.levels)) == {1, 2, 3}


def test_render_rejects_bad_sky_level(cam):
    with pytest.raises(ValueError, match="sky_level"):
        render_scene(_flat_scene(), cam, sky_level=2)
