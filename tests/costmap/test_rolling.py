from __future__ import annotations

import math
import time

import numpy as np
import pytest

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
    rc = RollingCostmap((10.0, 10.0), RES, decay=1.0, lethal_share=0.25)
    rc.update(_uniform(), SPEC, pose, weight=10 * ones, lethal=0.1 * ones)
    assert not rc.window().lethal.any()
    rc.update(_uniform(), SPEC, pose, weight=30 * ones, lethal=0.4 * ones)
    # fused share (10·0.1 + 30·0.4) / 40 = 0.325
    iy, ix = _cell(rc, (2.05, 0.05))
    assert rc.lethal_evidence()[iy, ix] == pytest.approx(0.325, rel=1e-5)
    cm = rc.window()
    assert cm.lethal[iy, ix] and cm.cost[iy, ix] == 1.0


def test_default_lethal_evidence_from_impossible_probability():
    probs = _uniform((0.6, 0.4, 0.0))
    probs[:, :, 30:] = np.asarray((0.4, 0.6, 0.0), np.float32)[:, None, None]
    rc = RollingCostmap((14.0, 14.0), RES)
    rc.update(probs, SPEC, (0.0, 0.0, 0.0))
    cm = rc.window()
    assert cm.lethal_at([(2.95, 0.05)])[0] and not cm.lethal_at([(3.05, 0.05)])[0]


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
        ({"lethal_share": 0.0}, "lethal_share"),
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
