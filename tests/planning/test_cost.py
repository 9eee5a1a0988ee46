import math

import numpy as np
import pytest

from sevnav.costmap import Costmap, CostModel
from sevnav.planning.cost import path_cost, path_metrics, segment_costs


def _row(costs, lethal=None, resolution=1.0, origin=(0.0, 0.0)):
    cost = np.array([costs], dtype=np.float32)
    mask = np.zeros_like(cost, dtype=bool) if lethal is None else np.array([lethal])
    return Costmap(cost, mask, resolution, origin)


def test_hand_computed_row_asymmetric_ends():
    # cells x ∈ [0,1), [1,2), [2,3) cost 0, 0.5, 1.0 (not lethal); lw 0.1
    cm = _row([0.0, 0.5, 1.0])
    # 0.8 m in cell 0, 1 m in cell 1, 0.9 m in cell 2
    expected = 0.8 * 0.1 + 1.0 * 0.6 + 0.9 * 1.1
    assert path_cost(cm, [[0.2, 0.5], [2.9, 0.5]]) == pytest.approx(expected, abs=1e-12)
    assert path_cost(cm, [[2.9, 0.5], [0.2, 0.5]]) == pytest.approx(expected, abs=1e-12)
    assert path_cost(
        cm, [[0.2, 0.5], [2.9, 0.5]], cost_model=CostModel(length_weight=0.0)
    ) == pytest.approx(1.0 * 0.5 + 0.9 * 1.0, abs=1e-12)


def test_convention_cost_is_indexed_row_y_column_x():
    # cost[iy, ix]: cell (ix=1, iy=0) costs 1, the transposed cell (ix=0, iy=1) costs 0.5
    cost = np.array([[0.0, 1.0], [0.5, 0.0]], dtype=np.float32)
    cm = Costmap(cost, np.zeros((2, 2), bool), 1.0)
    # (0.5, 0.25) → (1.5, 1.25): crosses x = 1 at t = 0.5, y = 1 at t = 0.75
    expected = math.sqrt(2.0) * (0.5 * 0.1 + 0.25 * 1.1 + 0.25 * 0.1)
    assert path_cost(cm, [[0.5, 0.25], [1.5, 1.25]]) == pytest.approx(expected, abs=1e-12)


def test_resolution_and_origin_scale_to_metres():
    cm = _row([0.0, 0.5], resolution=0.5, origin=(-1.0, 2.0))  # x ∈ [-1, -0.5), [-0.5, 0)
    # from x = -0.9 to x = -0.1 at y = 2.25: 0.4 m in cell 0, 0.4 m in cell 1
    assert path_cost(cm, [[-0.9, 2.25], [-0.1, 2.25]]) == pytest.approx(
        0.4 * 0.1 + 0.4 * 0.6, abs=1e-12
    )


def test_polyline_sums_segments_and_segment_costs_add_up():
    cm = _row([0.0, 0.5, 1.0])
    pts = [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [1.25, 0.5]]
    per = segment_costs(cm, pts)
    assert per.shape == (3,)
    assert per[0] == pytest.approx(0.5 * 0.1 + 0.5 * 0.6)
    assert per[2] == pytest.approx(0.5 * 1.1 + 0.75 * 0.6)
    assert path_cost(cm, pts) == pytest.approx(per.sum(), abs=1e-12)


def test_lethal_crossing_is_infinite_but_a_corner_touch_is_not():
    cost = np.zeros((2, 2), np.float32)
    lethal = np.array([[False, True], [False, False]])  # cell (ix=1, iy=0)
    cm = Costmap(cost, lethal, 1.0)
    assert path_cost(cm, [[0.5, 0.5], [1.5, 0.6]]) == math.inf
    # (0.5, 0.5) → (1.5, 1.5) passes exactly through the corner (1, 1)
    assert path_cost(cm, [[0.5, 0.5], [1.5, 1.5]]) == pytest.approx(math.sqrt(2) * 0.1)
    assert path_cost(cm, [[0.5, 0.5], [0.5, 1.5]]) == pytest.approx(0.1)


def test_unknown_cells_cost_unknown_cost_or_are_forbidden():
    cm = _row([0.0, np.nan, 0.0])
    pts = [[0.5, 0.5], [2.5, 0.5]]
    assert path_cost(cm, pts) == pytest.approx(0.5 * 0.1 + 1.1 + 0.5 * 0.1)
    assert path_cost(cm, pts, cost_model=CostModel(unknown_cost=0.25)) == pytest.approx(
        0.05 + 0.35 + 0.05
    )
    assert path_cost(cm, pts, cost_model=CostModel(unknown_cost=None)) == math.inf


def test_leaving_the_grid_is_infinite():
    cm = _row([0.0, 0.0])
    assert path_cost(cm, [[0.5, 0.5], [2.5, 0.5]]) == math.inf
    assert path_cost(cm, [[0.5, 0.5], [0.5, -0.5]]) == math.inf


def test_exact_against_fine_midpoint_sampling():
    rng = np.random.default_rng(3)
    cost = rng.random((7, 9)).astype(np.float32)
    cm = Costmap(cost, np.zeros((7, 9), bool), 0.3, origin=(-1.0, 0.5))
    x0, x1, y0, y1 = cm.extent
    pts = np.column_stack((rng.uniform(x0, x1, 6), rng.uniform(y0, y1, 6)))
    fine = []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = 20000
        t = (np.arange(n) + 0.5) / n
        mid = a + t[:, None] * (b - a)
        fine.append(np.sum(0.1 + cm.cost_at(mid)) * np.hypot(*(b - a)) / n)
    assert path_cost(cm, pts) == pytest.approx(sum(fine), rel=1e-3)


def test_single_waypoint_has_zero_cost():
    cm = _row([0.3])
    assert path_cost(cm, [[0.5, 0.5]]) == 0.0
    m = path_metrics(cm, [[0.5, 0.5]])
    assert m.cost == 0.0 and m.length == 0.0


@pytest.mark.parametrize(
    "waypoints",
    [np.zeros((0, 2)), np.zeros((3, 3)), [[0.0, np.nan], [1.0, 0.0]], [1.0, 2.0, 3.0]],
)
def test_bad_waypoints(waypoints):
    with pytest.raises(ValueError, match="waypoints"):
        path_cost(_row([0.0]), waypoints)


def test_bad_weights():
    with pytest.raises(ValueError, match="length_weight"):
        path_cost(_row([0.0]), [[0.5, 0.5]], cost_model=CostModel(length_weight=-1.0))
    with pytest.raises(ValueError, match="unknown_cost"):
        path_metrics(_row([0.0]), [[0.5, 0.5]], cost_model=CostModel(unknown_cost=math.nan))


def test_metrics_level_shares_unknown_and_max_cost():
    # preferable 0.1, possible 0.5, impossible-ish 0.9 (not lethal), unknown
    cm = _row([0.1, 0.5, 0.9, np.nan])
    m = path_metrics(cm, [[0.0, 0.5], [4.0, 0.5]])
    assert m.length == pytest.approx(4.0)
    assert m.level_shares == pytest.approx(
        {"impossible": 0.25, "possible": 0.25, "preferable": 0.25}
    )
    assert m.unknown_share == pytest.approx(0.25)
    assert m.max_cost == pytest.approx(0.9)
    assert m.lethal_length == 0.0
    assert m.cost == pytest.approx(path_cost(cm, [[0.0, 0.5], [4.0, 0.5]]))
    assert m.min_clearance == math.inf  # no lethal cell at all


def test_metrics_lethal_length_counts_as_impossible():
    cm = _row([0.0, 1.0, 0.0], lethal=[False, True, False])
    m = path_metrics(cm, [[0.5, 0.5], [2.5, 0.5]])
    assert m.cost == math.inf
    assert m.lethal_length == pytest.approx(1.0)
    assert m.level_shares["impossible"] == pytest.approx(0.5)
    assert m.level_shares["preferable"] == pytest.approx(0.5)
    assert m.min_clearance == 0.0


def test_metrics_min_clearance_to_lethal_square():
    cost = np.zeros((4, 5), np.float32)
    lethal = np.zeros((4, 5), bool)
    lethal[0, 2] = True  # the square x ∈ [2, 3], y ∈ [0, 1]
    cm = Costmap(cost, lethal, 1.0)
    # straight line at y = 2.5, from x = 0.5 to 4.5: nearest approach 1.5 above the square
    assert path_metrics(cm, [[0.5, 2.5], [4.5, 2.5]]).min_clearance == pytest.approx(1.5)
    # a vertical line at x = 4.25 passes 1.25 to the right of it
    assert path_metrics(cm, [[4.25, 0.2], [4.25, 3.5]]).min_clearance == pytest.approx(1.25)
    # one point, diagonal from the corner (3, 1)
    assert path_metrics(cm, [[3.3, 1.4]]).min_clearance == pytest.approx(0.5)
