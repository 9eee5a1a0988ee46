from __future__ import annotations

import math
import time

import numpy as np
import pytest

from sevnav.costmap import CameraModel, CostModel, GroundProjector
from sevnav.costmap.grid import GridSpec
from sevnav.costmap.rolling import RollingCostmap
from sevnav.levels import severity_cost

RES = 0.1
SPEC = GridSpec.from_ranges(RES, (0.0, 6.0), (-3.0, 3.0))  # base frame, ahead of the robot
PREFERABLE = (0.0, 0.0, 1.0)
IMPOSSIBLE = (1.0, 0.0, 0.0)


def _uniform(p=PREFERABLE, spec=SPEC):
    probs = np.empty((3, *spec.shape), np.float32)
    probs[:] = np.asarray(p, np.float32)[:, None, None]
    return probs


def _to_base(pose, xy_odom):
    x, y, yaw = pose
    dx, dy = xy_odom[0] - x, xy_odom[1] - y
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * dx + s * dy, -s * dx + c * dy)


def _with_landmark(pose, xy_odom, spec=SPEC):
    """Free ground seen from ``pose`` with one impossible base cell under ``xy_odom``."""
    probs = _uniform(spec=spec)
    xb, yb = _to_base(pose, xy_odom)
    ix = math.floor((xb - spec.origin[0]) / spec.resolution)
    iy = math.floor((yb - spec.origin[1]) / spec.resolution)
    # keep away from cell borders so nearest sampling is unambiguous
    for coord, origin in ((xb, spec.origin[0]), (yb, spec.origin[1])):
        frac = (coord - origin) / spec.resolution % 1.0
        assert 0.05 < frac < 0.95, "test pose puts the landmark on a cell border"
    probs[:, iy, ix] = np.asarray(IMPOSSIBLE, np.float32)
    return probs


def _cell(rc, xy):
    ixy = rc.window().world_to_map(xy)[0]
    return int(ixy[1]), int(ixy[0])


def test_static_landmark_fuses_into_same_odom_cell_from_two_poses():
    landmark = (3.05, 0.75)  # an odom cell centre
    pose_a, pose_b = (0.0, 0.0, 0.0), (0.63, -0.41, 0.4)
    rc = RollingCostmap((12.0, 12.0), RES, decay=1.0)
    rc.update(_with_landmark(pose_a, landmark), SPEC, pose_a)
    only_a = rc.window()
    assert only_a.lethal_at([landmark])[0]
    assert only_a.lethal.sum() == 1
    rc.update(_with_landmark(pose_b, landmark), SPEC, pose_b)
    fused = rc.window()
    iy, ix = _cell(rc, landmark)
    assert fused.lethal[iy, ix]
    assert rc.lethal_evidence()[iy, ix] == pytest.approx(1.0)
    assert rc.weight()[iy, ix] == pytest.approx(2.0)
    # every lethal cell is within one cell of the landmark (rotated nearest sampling)
    ly, lx = np.nonzero(fused.lethal)
    assert np.abs(ly - iy).max() <= 1 and np.abs(lx - ix).max() <= 1


def test_yaw_plus_90_maps_base_x_onto_odom_y():
    pose = (2.0, -1.0, math.pi / 2)
    probs = _uniform()
    # impossible base cell centred at base (3.05, 0.45): 3 m ahead, 0.45 m left
    probs[:, 34, 30] = np.asarray(IMPOSSIBLE, np.float32)
    rc = RollingCostmap((16.0, 16.0), RES)
    rc.update(probs, SPEC, pose)
    cm = rc.window()
    assert cm.frame_id == "odom"
    # odom = (2, -1) + R(90°)·(3.05, 0.45) = (2 - 0.45, -1 + 3.05)
    assert cm.lethal_at([(1.55, 2.05)])[0]
    assert cm.lethal.sum() == 1
    assert not cm.lethal_at([(5.05, -0.55)])[0]  # not where yaw = 0 would put it
    # the base grid covers base x in [0, 6): odom y in [-1, 5) along the robot's heading
    assert np.isfinite(cm.cost_at([(2.0, 4.9)]))[0]
    assert np.isnan(cm.cost_at([(2.0, -1.2)]))[0]  # behind the robot
    assert np.isnan(cm.cost_at([(5.5, 1.0)]))[0]  # beyond the base grid's right edge y = -3


def test_unseen_stays_nan_never_zero():
    probs = _uniform()
    probs[:, :, :20] = np.nan  # base x < 2 m unseen
    probs[1, 40, 40] = np.nan  # one partially NaN cell counts as unseen
    rc = RollingCostmap((14.0, 14.0), RES)
    rc.update(probs, SPEC, (0.0, 0.0, 0.0))
    cm = rc.window()
    assert np.isnan(cm.cost_at([(1.55, 0.05), (-2.0, 0.0), (4.05, 1.05)])).all()
    assert cm.cost_at([(2.05, 0.05)])[0] == pytest.approx(0.0)
    p = rc.probabilities()
    iy, ix = _cell(rc, (1.55, 0.05))
    assert np.isnan(p[:, iy, ix]).all() and rc.weight()[iy, ix] == 0.0
    assert np.isnan(rc.lethal_evidence()[iy, ix])
    assert not cm.lethal[~cm.known].any()


def test_window_cost_is_severity_of_fused_probabilities():
    p = (0.2, 0.3, 0.5)
    rc = RollingCostmap((10.0, 10.0), RES)
    rc.update(_uniform(p), SPEC, (0.0, 0.0, 0.0))
    cm = rc.window()
    expected = float(severity_cost(np.asarray(p, np.float32)))
    np.testing.assert_allclose(cm.cost[cm.known], expected, rtol=1e-6)
    assert not cm.lethal.any()


def test_decay_lowers_old_evidence_weight():
    pose = (0.0, 0.0, 0.0)
    old, new = _uniform(PREFERABLE), _uniform((0.0, 1.0, 0.0))
    results = {}
    for decay in (1.0, 0.5):
        rc = RollingCostmap((10.0, 10.0), RES, decay=decay, min_weight=0.0)
        rc.update(old, SPEC, pose)
        rc.update(new, SPEC, pose)
        iy, ix = _cell(rc, (2.05, 0.05))
        results[decay] = rc.probabilities()[:, iy, ix]
        assert rc.weight()[iy, ix] == pytest.approx(1.0 + decay)
    np.testing.assert_allclose(results[1.0], [0.0, 0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(results[0.5], [0.0, 1 / 1.5, 0.5 / 1.5], atol=1e-6)


def test_faded_evidence_below_min_weight_is_forgotten():
    pose = (0.0, 0.0, 0.0)
    unseen = np.full((3, *SPEC.shape), np.nan, np.float32)
    rc = RollingCostmap((10.0, 10.0), RES, decay=0.5, min_weight=0.3)
    rc.update(_uniform(), SPEC, pose)
    rc.update(unseen, SPEC, pose)
    assert rc.window().cost_at([(2.05, 0.05)])[0] == pytest.approx(0.0)  # weight 0.5
    rc.update(unseen, SPEC, pose)  # weight 0.25 < 0.3
    assert np.isnan(rc.window().cost_at([(2.05, 0.05)])[0])
    assert rc.weight().max() == 0.0


def test_window_recentres_by_whole_cells_and_keeps_evidence():
    rc = RollingCostmap((10.0, 8.0), RES)
    assert rc.spec.shape == (80, 100)
    rc.update(_with_landmark((0.0, 0.0, 0.0), (2.05, 0.35)), SPEC, (0.0, 0.0, 0.0))
    unseen = np.full((3, *SPEC.shape), np.nan, np.float32)
    rc.update(unseen, SPEC, (1.23, -0.71, 1.0))
    spec = rc.spec
    # origin on the lattice, window centred on the robot to within half a cell
    assert np.allclose(np.asarray(spec.origin) / RES, np.round(np.asarray(spec.origin) / RES))
    centre = np.asarray(spec.origin) + 0.5 * RES * np.asarray(spec.shape[::-1])
    assert np.abs(centre - (1.23, -0.71)).max() <= 0.5 * RES + 1e-9
    cm = rc.window()
    assert cm.lethal_at([(2.05, 0.35)])[0] and cm.lethal.sum() == 1
    assert cm.cost_at([(3.05, -0.05)])[0] == pytest.approx(0.0)


def test_moving_beyond_the_window_forgets():
    rc = RollingCostmap((10.0, 10.0), RES)
    rc.update(_uniform(), SPEC, (0.0, 0.0, 0.0))
    unseen = np.full((3, *SPEC.shape), np.nan, np.float32)
    rc.update(unseen, SPEC, (30.0, 0.0, 0.0))
    assert not rc.window().known.any()
    rc.update(unseen, SPEC, (0.0, 0.0, 0.0))  # back: old evidence is gone
    assert not rc.window().known.any()


def test_partial_shift_forgets_only_cells_that_left():
    rc = RollingCostmap((10.0, 10.0), RES)
    rc.update(_uniform(), SPEC, (0.0, 0.0, 0.0))  # seen: odom x in [0, 5), y in [-3, 3)
    unseen = np.full((3, *SPEC.shape), np.nan, np.float32)
    rc.update(unseen, SPEC, (0.0, 4.0, 0.0))  # window y now in [-1, 9)
    cm = rc.window()
    assert np.isfinite(cm.cost_at([(1.05, 2.95), (4.95, -0.95)])).all()
    rc.update(unseen, SPEC, (0.0, 0.0, 0.0))  # y in [-5, 5): the band y < -1 was dropped
    cm = rc.window()
    assert np.isnan(cm.cost_at([(1.05, -1.05), (1.05, -2.95)])).all()
    assert np.isfinite(cm.cost_at([(1.05, -0.95), (1.05, 2.95)])).all()


def test_weighted_lethal_share_uses_threshold():
    pose = (0.0, 0.0, 0.0)
    ones = np.ones(SPEC.shape, np.float32)
    rc = RollingCostmap((10.0, 10.0), RES, decay=1.0, cost_model=CostModel(lethal_share=0.25))
    strict = RollingCostmap((10.0, 10.0), RES, decay=1.0, cost_model=CostModel(lethal_share=0.4))
    for window in (rc, strict):
        window.update(_uniform(), SPEC, pose, weight=10 * ones, lethal=0.1 * ones)
        assert not window.window().lethal.any()
        window.update(_uniform(), SPEC, pose, weight=30 * ones, lethal=0.4 * ones)
    # fused share (10·0.1 + 30·0.4) / 40 = 0.325: lethal at a share of 0.25, not at 0.4
    iy, ix = _cell(rc, (2.05, 0.05))
    assert rc.lethal_evidence()[iy, ix] == pytest.approx(0.325, rel=1e-5)
    cm = rc.window()
    assert cm.lethal[iy, ix] and cm.cost[iy, ix] == 1.0
    assert not strict.window().lethal.any()


def test_default_lethal_evidence_from_impossible_probability():
    probs = _uniform((0.6, 0.4, 0.0))
    probs[:, :, 30:] = np.asarray((0.4, 0.6, 0.0), np.float32)[:, None, None]
    rc = RollingCostmap((14.0, 14.0), RES)
    rc.update(probs, SPEC, (0.0, 0.0, 0.0))
    cm = rc.window()
    assert cm.lethal_at([(2.95, 0.05)])[0] and not cm.lethal_at([(3.05, 0.05)])[0]
    # the cost model's lethal probability: 0.35 makes P(impossible) 0.4 lethal too, 0.7 neither
    for threshold, far in ((0.35, True), (0.7, False)):
        rc = RollingCostmap((14.0, 14.0), RES, cost_model=CostModel(lethal_probability=threshold))
        rc.update(probs, SPEC, (0.0, 0.0, 0.0))
        cm = rc.window()
        assert cm.lethal_at([(2.95, 0.05)])[0] == (threshold < 0.6)
        assert cm.lethal_at([(3.05, 0.05)])[0] == far


def test_window_cost_uses_the_cost_models_level_costs():
    p = (0.2, 0.5, 0.3)
    model = CostModel(level_costs=(1.0, 0.8, 0.1))
    rc = RollingCostmap((14.0, 14.0), RES, cost_model=model)
    rc.update(_uniform(p), SPEC, (0.0, 0.0, 0.0))
    cm = rc.window()
    iy, ix = _cell(rc, (2.05, 0.05))
    assert cm.cost[iy, ix] == pytest.approx(0.2 * 1.0 + 0.5 * 0.8 + 0.3 * 0.1, abs=1e-6)


def _frame():
    """A camera and asymmetric per-pixel probabilities: an obstacle band right, a grey zone."""
    cam = CameraModel.from_fov((60, 80), hfov_deg=70.0, height=1.0, pitch_deg=12.0)
    h, w = cam.image_size
    rng = np.random.default_rng(3)
    p_imp = np.clip(rng.normal(0.2, 0.15, (h, w)), 0.0, 1.0).astype(np.float32)
    p_imp[35:, 50:58] = 0.9  # a post to the right, near
    p_imp[20:30, 10:30] = 0.45  # a patch between the lethal probabilities tried below
    probs = np.stack([p_imp, 0.6 * (1 - p_imp), 0.4 * (1 - p_imp)]).astype(np.float32)
    return cam, probs


@pytest.mark.parametrize(
    "model",
    [
        CostModel(),
        CostModel(lethal_probability=0.4, lethal_share=0.1),
        CostModel(lethal_probability=0.8, lethal_share=0.6, level_costs=(1.0, 0.7, 0.2)),
    ],
)
def test_one_frame_fused_alone_is_the_frames_costmap(model):
    cam, probs = _frame()
    proj = GroundProjector(cam, 0.1, (0.0, 8.0), (-4.0, 4.0), cost_model=model)
    single = proj.costmap(probs)
    rc = RollingCostmap((20.0, 20.0), 0.1, cost_model=model)
    rc.update_from_image(probs, proj, (0.0, 0.0, 0.0))
    fused = rc.window()
    centres = single.map_to_world(np.argwhere(np.ones(single.shape, bool))[:, ::-1])
    ixy = fused.world_to_map(centres)
    lethal = fused.lethal[ixy[:, 1], ixy[:, 0]].reshape(single.shape)
    assert single.lethal.sum() > 20
    np.testing.assert_array_equal(lethal, single.lethal)
    cost = fused.cost[ixy[:, 1], ixy[:, 0]].reshape(single.shape)
    free = ~single.lethal
    np.testing.assert_allclose(cost[free], single.cost[free], atol=1e-5, equal_nan=True)


def test_another_lethal_rule_changes_the_fused_grid_as_it_changes_the_frames():
    cam, probs = _frame()
    pose = (1.3, -0.4, 0.3)
    lethal = {}
    for name, model in {"default": CostModel(), "loose": CostModel(lethal_probability=0.4)}.items():
        proj = GroundProjector(cam, 0.1, (0.0, 8.0), (-4.0, 4.0), cost_model=model)
        rc = RollingCostmap((20.0, 20.0), 0.1, cost_model=model)
        rc.update_from_image(probs, proj, pose)
        lethal[name] = (int(proj.costmap(probs).lethal.sum()), int(rc.window().lethal.sum()))
    # the looser rule adds the 0.45 patch in both; rotated, the fused grid resamples cells
    assert lethal["loose"][0] > lethal["default"][0] + 20
    assert lethal["loose"][1] > lethal["default"][1] + 20
    for single, fused in lethal.values():
        assert fused == pytest.approx(single, rel=0.25)


def test_update_from_image_rejects_a_frame_of_another_size():
    cam, probs = _frame()
    proj = GroundProjector(cam, 0.1, (0.0, 8.0), (-4.0, 4.0))
    with pytest.raises(ValueError, match="image size"):
        RollingCostmap((20.0, 20.0), 0.1).update_from_image(probs[:, :-1], proj, (0, 0, 0))


def test_linear_interpolation_is_nan_aware():
    p = (0.1, 0.7, 0.2)
    probs = _uniform(p)
    probs[:, :, :25] = np.nan
    rc = RollingCostmap((14.0, 14.0), RES, interpolation="linear")
    rc.update(probs, SPEC, (0.37, 0.22, 0.7))
    fused = rc.probabilities()
    known = np.isfinite(fused[0])
    assert known.sum() > 1000
    np.testing.assert_allclose(
        fused[:, known], np.asarray(p)[:, None] * np.ones(known.sum()), atol=1e-5
    )
    w = rc.weight()
    assert ((w > 0) & (w < 1)).any()  # fractional weight on the seen border


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"decay": 0.0}, "decay"),
        ({"decay": 1.5}, "decay"),
        ({"cost_model": {"lethal_share": 0.5}}, "cost_model"),
        ({"min_weight": -1.0}, "min_weight"),
        ({"interpolation": "cubic"}, "interpolation"),
        ({"resolution": 0.0}, "resolution"),
        ({"size_m": (0.01, 5.0)}, "size_m"),
    ],
)
def test_constructor_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RollingCostmap(**kwargs)


def test_update_rejects_bad_inputs():
    rc = RollingCostmap((10.0, 10.0), RES)
    pose = (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="probs"):
        rc.update(_uniform()[:, :-1], SPEC, pose)
    with pytest.raises(ValueError, match="pose"):
        rc.update(_uniform(), SPEC, (0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="pose"):
        rc.update(_uniform(), SPEC, (0.0, 0.0))
    with pytest.raises(ValueError, match="weight"):
        rc.update(_uniform(), SPEC, pose, weight=-np.ones(SPEC.shape))
    with pytest.raises(ValueError, match="lethal"):
        rc.update(_uniform(), SPEC, pose, lethal=2 * np.ones(SPEC.shape))
    assert not rc.window().known.any()  # failed updates change nothing


def test_reset_forgets_everything():
    rc = RollingCostmap((10.0, 10.0), RES)
    rc.update(_uniform(), SPEC, (0.0, 0.0, 0.0))
    rc.reset()
    assert not rc.window().known.any()


@pytest.mark.slow
def test_update_speed_200x200():
    spec = GridSpec.from_ranges(RES, (0.0, 20.0), (-10.0, 10.0))
    rng = np.random.default_rng(0)
    probs = rng.dirichlet([1, 1, 1], size=spec.shape).transpose(2, 0, 1).astype(np.float32)
    probs = np.ascontiguousarray(probs)
    weight = rng.integers(0, 50, spec.shape).astype(np.float32)
    rc = RollingCostmap((20.0, 20.0), RES)
    times = []
    for k in range(200):
        t0 = time.perf_counter()
        rc.update(probs, spec, (0.05 * k, 0.02 * k, 0.01 * k), weight=weight)
        times.append(time.perf_counter() - t0)
    assert np.median(times) < 2e-3
