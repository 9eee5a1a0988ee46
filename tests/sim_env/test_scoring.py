import math

import numpy as np
import pytest

from sevnav.costmap import Costmap, GridSpec
from sevnav.planning import PlannerOptions, plan
from sevnav.planning.cost import path_cost
from sevnav.sim_env.scoring import PathScore, ground_truth_costmap, regret, score_path

# Hand-made ground truth, 1 m cells, x ∈ [0, 6), y ∈ [0, 3); rows are y (printed bottom row first).
#   y=2:  3 3 3 3 3 3
#   y=1:  3 2 2 1 2 3
#   y=0:  0 3 3 3 3 3      (0 = unknown: the robot's own cell)
LEVELS = np.array(
    [
        [0, 3, 3, 3, 3, 3],
        [3, 2, 2, 1, 2, 3],
        [3, 3, 3, 3, 3, 3],
    ],
    np.uint8,
)
SPEC = GridSpec((3, 6), 1.0, (0.0, 0.0))


@pytest.fixture
def gt() -> Costmap:
    return ground_truth_costmap(LEVELS, SPEC)


def test_ground_truth_costmap_levels_to_cost_and_lethal(gt):
    assert gt.cost[1].tolist() == [0.0, 0.5, 0.5, 1.0, 0.5, 0.0]
    assert np.isnan(gt.cost[0, 0]) and gt.known.sum() == 17
    assert np.argwhere(gt.lethal).tolist() == [[1, 3]]  # row y = 1, column x = 3
    with pytest.raises(ValueError, match="does not match"):
        ground_truth_costmap(LEVELS.T, SPEC)


def test_path_along_row_y1_crosses_each_level(gt):
    # From (0, 1.5) to (6, 1.5): 1 m preferable, 2 m possible, 1 m impossible, 1 m possible, 1 m
    # preferable.
    path = [[0.0, 1.5], [6.0, 1.5]]
    score = score_path(gt, path, (6.0, 1.5), optimal_cost=2.0, start=(0.0, 1.5))
    assert score.reached_goal and not score.success
    assert math.isinf(score.gt_cost) and math.isinf(score.regret)
    assert score.length == pytest.approx(6.0)
    assert score.impossible_length == pytest.approx(1.0)
    assert score.share_impossible == pytest.approx(1 / 6)
    assert score.share_possible == pytest.approx(3 / 6)
    assert score.share_preferable == pytest.approx(2 / 6)
    assert score.share_gt_unknown == 0.0
    assert math.isnan(score.unknown_share)  # no prediction given


def test_feasible_path_cost_regret_and_shares_by_hand(gt):
    # (0.5, 0.5) → (0.5, 2.5) → (5.5, 2.5): 0.5 m unknown, 0.5 + 1 m level 3 up, 5 m level 3 along.
    path = [[0.5, 0.5], [0.5, 2.5], [5.5, 2.5]]
    by_hand = 0.5 * (0.1 + 1.0) + 6.5 * (0.1 + 0.0)  # unknown costs unknown_cost = 1
    score = score_path(gt, path, (5.5, 2.4), optimal_cost=1.0, start=(0.5, 0.5), goal_tolerance=0.2)
    assert score.success and score.reached_goal
    assert score.gt_cost == pytest.approx(by_hand)
    assert score.regret == pytest.approx(by_hand / 1.0)
    assert score.impossible_length == 0.0
    assert score.share_gt_unknown == pytest.approx(0.5 / 7)
    assert score.share_preferable == pytest.approx(6.5 / 7)
    assert score.goal_error == pytest.approx(0.1)


def test_goal_outside_tolerance_is_no_success(gt):
    score = score_path(gt, [[0.5, 2.5], [3.5, 2.5]], (5.5, 2.5), optimal_cost=1.0, start=(0.5, 2.5))
    assert not score.reached_goal and not score.success
    assert score.goal_error == pytest.approx(2.0)
    assert math.isfinite(score.gt_cost)  # feasible, but it stops short


def test_leaving_the_grid_is_infeasible(gt):
    score = score_path(
        gt,
        [[0.5, 2.5], [0.5, 3.5], [5.5, 3.5], [5.5, 2.5]],
        (5.5, 2.5),
        optimal_cost=1.0,
        start=(0.5, 2.5),
    )
    assert score.reached_goal and not score.success and math.isinf(score.gt_cost)
    assert score.impossible_length == 0.0
    assert score.share_gt_unknown > 0.5  # off the grid counts as unknown


def test_unknown_share_counts_cells_the_prediction_did_not_see(gt):
    cost = np.zeros((3, 6), np.float32)
    cost[:, :2] = np.nan  # the prediction saw nothing for x < 2 m
    predicted = Costmap(cost, np.zeros((3, 6), bool), 1.0)
    score = score_path(
        gt,
        [[0.5, 2.5], [5.5, 2.5]],
        (5.5, 2.5),
        optimal_cost=1.0,
        start=(0.5, 2.5),
        predicted=predicted,
    )
    assert score.unknown_share == pytest.approx(1.5 / 5.0)
    assert score.share_gt_unknown == 0.0


def test_grid_optimum_on_ground_truth_has_regret_one(gt):
    start, goal = (0.5, 0.5), (5.5, 1.5)
    optimum = plan(gt, start, goal, options=PlannerOptions("grid"))
    j_star = path_cost(gt, optimum.waypoints)
    score = score_path(gt, optimum.waypoints, goal, optimal_cost=j_star, start=start)
    assert score.success and score.regret == 1.0
    assert score.impossible_length == 0.0


def test_a_path_must_start_at_the_start(gt):
    goal = (5.5, 2.5)
    score = score_path(gt, [goal, goal], goal, optimal_cost=1.0, start=(0.5, 0.5))
    assert score.reached_goal and not score.started_at_start and not score.success
    assert score.start_error == pytest.approx(math.hypot(5.0, 2.0))
    ok = score_path(gt, [[0.5, 0.5], [0.5, 2.5], goal], goal, optimal_cost=1.0, start=(0.5, 0.5))
    assert ok.started_at_start and ok.success and ok.start_error == 0.0


def test_start_tolerance_is_inclusive_and_the_gap_is_scored(gt):
    goal = (5.5, 2.5)
    path = [[0.5, 2.5], goal]  # 0.5 m from the start (0.5, 2.0)
    score = score_path(gt, path, goal, optimal_cost=1.0, start=(0.5, 2.0), start_tolerance=0.5)
    assert score.started_at_start and score.success and score.start_error == 0.5
    assert score.length == pytest.approx(5.5)
    assert score.gt_cost == pytest.approx(5.5 * 0.1)  # all preferable
    late = score_path(gt, path, goal, optimal_cost=1.0, start=(0.5, 2.0), start_tolerance=0.49)
    assert not late.started_at_start and not late.success


def test_the_default_start_is_the_robot(gt):
    goal = (5.5, 2.5)
    assert not score_path(gt, [goal, goal], goal, optimal_cost=1.0).success
    score = score_path(gt, [[0.0, 0.0], [0.5, 2.5], goal], goal, optimal_cost=1.0)
    assert score.started_at_start and score.success


def test_regret_edge_cases():
    assert regret(3.0, 2.0) == 1.5
    assert math.isinf(regret(math.inf, 2.0))
    assert regret(0.0, 0.0) == 1.0 and math.isinf(regret(1.0, 0.0))


def test_no_path_score():
    s = PathScore.no_path(4.0, 7.5)
    assert not s.success and not s.reached_goal and math.isinf(s.regret)
    assert s.optimal_cost == 4.0 and s.goal_error == 7.5 and s.length == 0.0
    assert set(s.to_dict()) == set(PathScore.__dataclass_fields__)


def test_score_rejects_bad_goal(gt):
    with pytest.raises(ValueError, match="goal"):
        score_path(gt, [[0.5, 0.5], [1.5, 0.5]], (np.nan, 0.0), optimal_cost=1.0)
    with pytest.raises(ValueError, match="start must be"):
        score_path(gt, [[0.5, 0.5], [1.5, 0.5]], (1.5, 0.5), optimal_cost=1.0, start=(1.0,))
    with pytest.raises(ValueError, match="start_tolerance"):
        score_path(gt, [[0.0, 0.0]], (1.5, 0.5), optimal_cost=1.0, start_tolerance=-1.0)
    with pytest.raises(ValueError, match="waypoints"):
        score_path(gt, np.zeros((0, 2)), (1.5, 0.5), optimal_cost=1.0)


def test_cost_model_gives_level_costs_weights_and_bins():
    from sevnav.costmap import CostModel

    model = CostModel(length_weight=0.5, level_costs=(1.0, 0.9, 0.2))
    gt = ground_truth_costmap(LEVELS, SPEC, cost_model=model)
    np.testing.assert_allclose(gt.cost[1], [0.2, 0.9, 0.9, 1.0, 0.9, 0.2], rtol=1e-6)
    pts = [[0.5, 2.5], [5.5, 2.5]]  # 5 m along the preferable row y = 2
    score = score_path(gt, pts, (5.5, 2.5), optimal_cost=1.0, cost_model=model)
    assert score.gt_cost == pytest.approx(5 * (0.5 + 0.2))
    assert score.share_preferable == 1.0  # 0.2 is in the preferable bin of these costs
    heavier = CostModel(length_weight=1.5, level_costs=model.level_costs)
    more = score_path(gt, pts, (5.5, 2.5), optimal_cost=1.0, cost_model=heavier)
    assert more.gt_cost == pytest.approx(5 * (1.5 + 0.2))
