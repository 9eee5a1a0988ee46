import numpy as np
import pytest

from sevnav.costmap import CostModel
from sevnav.costmap.camera import CameraModel
from sevnav.costmap.projection import GroundProjector


@pytest.fixture(scope="module")
def cam() -> CameraModel:
    return CameraModel.from_fov((240, 480), hfov_deg=60.0, height=1.2, pitch_deg=5.0)


@pytest.fixture(scope="module")
def proj(cam) -> GroundProjector:
    return GroundProjector(cam)


def _probs(p_imp: np.ndarray) -> np.ndarray:
    p = np.zeros((3, *p_imp.shape), np.float32)
    p[0] = p_imp
    p[2] = 1.0 - p_imp
    return p


def test_default_grid(proj):
    assert proj.spec.shape == (200, 200)
    assert proj.spec.origin == (0.0, -10.0)


def test_convention_left_of_image_is_positive_y(cam, proj):
    img = np.zeros((240, 480), np.float32)
    img[:, :240] = 1.0  # left half of the image (small u)
    grid = proj.project(img)
    ys = proj.spec.cell_centres()[1]
    known = proj.known
    assert np.nanmean(grid[known & (ys > 1.0)]) == pytest.approx(1.0)
    assert np.nanmean(grid[known & (ys < -1.0)]) == pytest.approx(0.0)


def test_convention_bottom_of_image_is_near(cam, proj):
    img = np.zeros((240, 480), np.float32)
    img[200:, :] = 1.0  # bottom rows
    grid = proj.project(img)
    xs = proj.spec.cell_centres()[0]
    assert np.nanmax(grid[proj.known & (xs > 8.0)]) == 0.0
    assert np.nanmean(grid[proj.known & (xs < 3.5)]) == pytest.approx(1.0)


def test_unknown_behind_outside_and_near_robot(proj):
    grid = proj.project(np.ones((240, 480), np.float32))
    assert np.isnan(grid[100, 0])  # x = 0.05 m: below the camera's view
    assert np.isnan(grid[0, 20])  # x = 2 m, y = −10 m: outside the field of view
    assert np.all(grid[proj.known] == pytest.approx(1.0))
    assert np.isnan(grid[~proj.known]).all()


def test_aggregated_cells_are_mean_of_their_pixels(cam, proj):
    rng = np.random.default_rng(1)
    img = rng.random((240, 480)).astype(np.float32)
    grid = proj.project(img)
    vv, uu = np.mgrid[0:240, 0:480]
    ground = cam.pixels_to_ground(np.column_stack((uu.ravel(), vv.ravel())))
    cell = proj.spec.shape
    # pick an aggregated cell near the robot and recompute by brute force
    iy, ix = np.argwhere(proj.aggregated & (proj.pixel_counts > 20))[0]
    with np.errstate(invalid="ignore"):
        inside = (np.floor((ground[:, 0] - proj.spec.origin[0]) / 0.1) == ix) & (
            np.floor((ground[:, 1] - proj.spec.origin[1]) / 0.1) == iy
        )
    assert inside.sum() == proj.pixel_counts[iy, ix]
    assert grid[iy, ix] == pytest.approx(img.ravel()[inside].mean(), rel=1e-5)
    assert cell == (200, 200)


def test_far_cells_interpolate_bilinearly(cam, proj):
    vv, uu = np.mgrid[0:240, 0:480].astype(np.float32)
    ramp = 0.01 * uu + 0.003 * vv  # linear in u and v: bilinear sampling is exact
    grid = proj.project(ramp)
    sampled = proj.known & ~proj.aggregated
    assert sampled.sum() > 1000  # most far cells are finer than a pixel
    iy, ix = np.argwhere(sampled)[len(np.argwhere(sampled)) // 2]
    x, y = proj.spec.cell_centres()
    uv, _ = cam.project([[x[iy, ix], y[iy, ix], 0.0]])
    assert grid[iy, ix] == pytest.approx(0.01 * uv[0, 0] + 0.003 * uv[0, 1], rel=1e-4)


def test_thin_obstacle_near_robot_stays_lethal(cam, proj):
    # A 7-pixel-wide pole (≈ 6 cm at 3–5 m, about half a cell) in the lower image: its mean
    # P(impossible) per cell stays below 0.5, but the share rule keeps it lethal in every row.
    p_imp = np.zeros((240, 480), np.float32)
    p_imp[180:, 300:307] = 1.0
    cm = proj.costmap(_probs(p_imp))
    for v in range(200, 240):
        ground = cam.pixels_to_ground([[u, v] for u in range(300, 307)])
        cells = cm.world_to_map(ground)
        assert cm.lethal[cells[:, 1], cells[:, 0]].any(), f"pole vanished at row {v}"
    mean_p_imp = proj.project(p_imp)[cm.lethal]
    assert (mean_p_imp < 0.5).sum() > 5  # cells a mean-based rule would have missed
    assert cm.lethal.sum() < 200  # and nothing else is lethal


def test_lethal_share_is_configurable(cam):
    p_imp = np.zeros((240, 480), np.float32)
    p_imp[180:, 300:307] = 1.0
    strict = GroundProjector(cam, cost_model=CostModel(lethal_share=0.9)).costmap(_probs(p_imp))
    loose = GroundProjector(cam, cost_model=CostModel(lethal_share=0.25)).costmap(_probs(p_imp))
    assert strict.lethal.sum() < loose.lethal.sum()


def test_costmap_cost_is_severity_of_projected_probs(proj):
    p = np.zeros((3, 240, 480), np.float32)
    p[1] = 1.0  # everything "possible": E = 2 → cost 0.5
    cm = proj.costmap(p)
    assert np.nanmin(cm.cost) == pytest.approx(0.5, abs=1e-5)
    assert np.nanmax(cm.cost) == pytest.approx(0.5, abs=1e-5)
    assert not cm.lethal.any()
    assert np.array_equal(cm.known, proj.known)


def test_project_labels_nearest(proj):
    levels = np.full((240, 480), 3, np.uint8)
    levels[:, 240:] = 2  # right half possible
    levels[:150, :] = 0  # far rows void
    grid = proj.project_labels(levels)
    ys = proj.spec.cell_centres()[1]
    xs = proj.spec.cell_centres()[0]
    near = proj.known & (xs < 6.0)
    assert set(np.unique(grid[near & (ys > 0.5)])) == {3}
    assert set(np.unique(grid[near & (ys < -0.5)])) == {2}
    assert (grid[~proj.known] == 0).all()
    assert (grid[proj.known & (xs > 12.0)] == 0).all()  # void stays void


def test_channels_project_independently(proj):
    rng = np.random.default_rng(2)
    stack = rng.random((2, 240, 480)).astype(np.float32)
    both = proj.project(stack)
    assert np.array_equal(both[1], proj.project(stack[1]), equal_nan=True)


def test_max_range_limits_known_cells(cam):
    near = GroundProjector(cam, max_range=8.0)
    x, y = near.spec.cell_centres()
    assert not near.known[np.hypot(x, y) > 8.05].any()
    assert near.known[np.hypot(x, y) < 7.0].any()


def test_other_resolution_and_ranges(cam):
    proj = GroundProjector(cam, resolution=0.05, x_range=(0.0, 20.0), y_range=(-10.0, 10.0))
    assert proj.spec.shape == (400, 400)


def test_bad_inputs(cam, proj):
    with pytest.raises(ValueError, match="expects"):
        proj.project(np.zeros((120, 240), np.float32))
    with pytest.raises(ValueError, match=r"\(3, H, W\)"):
        proj.costmap(np.zeros((2, 240, 480), np.float32))
    with pytest.raises(ValueError, match="probabilities"):
        proj.costmap(np.full((3, 240, 480), 2.0, np.float32))
    with pytest.raises(ValueError, match="uint8"):
        proj.project_labels(np.zeros((240, 480), np.int32))
    with pytest.raises(ValueError, match="cost_model must be a CostModel"):
        GroundProjector(cam, cost_model={"lethal_share": 0.5})  # type: ignore[arg-type]


def test_camera_that_sees_no_ground_in_grid():
    up = CameraModel.from_fov((240, 480), hfov_deg=60.0, height=1.2, pitch_deg=-40.0)
    with pytest.raises(ValueError, match="sees no ground"):
        GroundProjector(up)
    backwards = CameraModel.from_fov((240, 480), height=1.2, pitch_deg=10.0, yaw_deg=180.0)
    with pytest.raises(ValueError, match="sees no ground"):
        GroundProjector(backwards)


# -- recovery of a rendered ground-truth scene ---------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_projected_labels_recover_rendered_scene(cam, proj, seed):
    from sevnav.sim_env.scene import GroundScene, random_scene, render_scene

    full = random_scene(seed)
    flat = GroundScene(full.levels, full.resolution, full.origin, (), full.marking)
    rendered = render_scene(flat, cam, seed=seed)
    grid = proj.project_labels(rendered.levels)
    x, y = proj.spec.cell_centres()
    truth = flat.level_at(np.column_stack((x.ravel(), y.ravel()))).reshape(x.shape)
    region = proj.known & (x >= 4.0)  # beyond the first metres (the camera sees from 3.1 m)
    agreement = (grid[region] == truth[region]).mean()
    assert region.sum() > 15000
    assert agreement >= 0.95, f"only {agreement:.1%} of visible cells recovered"


def test_rendered_obstacle_footprints_are_lethal(cam, proj):
    from sevnav.sim_env.scene import demo_scene, render_scene

    scene = demo_scene()
    rendered = render_scene(scene, cam)
    probs = np.stack([rendered.levels == level for level in (1, 2, 3)]).astype(np.float32)
    cm = proj.costmap(probs)
    checked = 0
    for obstacle in scene.obstacles:
        near = cm.world_to_map([[obstacle.x, obstacle.y]])[0]
        if not proj.known[near[1], near[0]]:
            continue
        assert cm.lethal[near[1], near[0]], f"obstacle at ({obstacle.x}, {obstacle.y}) missed"
        checked += 1
    assert checked >= 2
