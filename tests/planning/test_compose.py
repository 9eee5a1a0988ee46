"""The one planning composer: inflate → check start/goal → default goal → plan."""

import numpy as np
import pytest

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.inflation import inflate
from sevnav.planning import NoPathFound, PlannerOptions, default_goal, plan, plan_attempt
from sevnav.planning.compose import START_BLOCKED, check_robot_radius

GRID = PlannerOptions("grid")


def _post(size=(40, 80)):
    """0.1 m cells, x 0–8 m, y −2–2 m; a post at x = 6 m reaching from y = 0.5 m to the edge."""
    cost = np.full(size, 0.2, np.float32)
    cost[:, 40:] = 0.0  # the far half is preferable
    lethal = np.zeros(size, bool)
    lethal[25:, 60] = True
    return Costmap(cost, lethal, 0.1, origin=(0.0, -2.0))


def test_attempt_without_radius_plans_on_the_costmap_itself():
    cm = _post()
    attempt = plan_attempt(cm, (0.5, 0.0), options=GRID)
    assert attempt.costmap is cm and attempt.failure is None and attempt.error is None
    assert attempt.goal == default_goal(cm, (0.5, 0.0))
    assert attempt.status == attempt.path.status == "Exact solution"
    assert set(attempt.timings) == {"inflation_s", "goal_s", "planning_s"}
    assert attempt.timings["inflation_s"] >= 0 and attempt.timings["goal_s"] > 0


def test_attempt_inflates_and_picks_the_goal_on_the_inflated_costmap():
    cm = _post()
    attempt = plan_attempt(cm, (0.5, 0.0), options=GRID, robot_radius=0.8)
    expected = inflate(cm, inscribed_radius=0.8)
    np.testing.assert_array_equal(attempt.costmap.lethal, expected.lethal)
    np.testing.assert_array_equal(attempt.costmap.cost, expected.cost)
    assert attempt.goal == default_goal(expected, (0.5, 0.0))
    assert not expected.lethal_at([attempt.goal])[0]
    # plan() is the same composition, raising instead of reporting
    path = plan(cm, (0.5, 0.0), options=GRID, robot_radius=0.8)
    np.testing.assert_array_equal(path.waypoints, attempt.path.waypoints)
    assert path.cost == attempt.path.cost


def test_a_blocked_start_is_a_failure_for_the_attempt_and_bad_input_for_plan():
    cm = _post()
    near = (5.5, 1.0)  # free, 0.45 m from the post
    attempt = plan_attempt(cm, near, (7.5, -1.5), options=GRID, robot_radius=0.8)
    assert attempt.path is None and attempt.status == START_BLOCKED and attempt.error is None
    assert (
        attempt.failure
        == "the start (5.5, 1) m lies within the robot radius (0.8 m) of an obstacle"
    )
    assert attempt.goal == (7.5, -1.5)
    with pytest.raises(ValueError, match="start \\(5.5, 1\\) m lies within the robot radius"):
        plan(cm, near, (7.5, -1.5), options=GRID, robot_radius=0.8)
    on_post = (6.05, 1.55)
    failed = plan_attempt(cm, on_post, (7.5, -1.5), options=GRID)
    assert failed.failure == "the start (6.05, 1.55) m lies in an obstacle"
    with pytest.raises(ValueError, match="lies in a lethal cell \\(an obstacle\\)"):
        plan(cm, on_post, (7.5, -1.5), options=GRID)


def test_no_goal_and_no_path_keep_the_planners_exception():
    cost = np.zeros((3, 6), np.float32)
    lethal = np.zeros((3, 6), bool)
    lethal[:, 2] = True  # a wall: nothing beyond it is reachable, the near side is unknown
    cost[:, :2] = np.nan
    cm = Costmap(cost, lethal, 1.0)
    attempt = plan_attempt(cm, (0.5, 0.5), options=GRID)
    assert attempt.status == "No goal" and attempt.goal is None
    assert isinstance(attempt.error, NoPathFound) and str(attempt.error) == attempt.failure
    with pytest.raises(NoPathFound, match="no default goal"):
        plan(cm, (0.5, 0.5), options=GRID)
    walled = plan_attempt(cm, (0.5, 0.5), (4.5, 0.5), options=GRID)
    assert walled.status == "Unreachable" and walled.goal == (4.5, 0.5)
    assert walled.error.planner == "grid"


def test_given_goal_errors_name_the_reason():
    cm = _post()
    with pytest.raises(ValueError, match="goal \\(6.05, 1.55\\) m lies in a lethal cell"):
        plan_attempt(cm, (0.5, 0.0), (6.05, 1.55), options=GRID)
    with pytest.raises(ValueError, match="within the robot radius \\(0.8 m\\) of an obstacle"):
        plan_attempt(cm, (0.5, 0.0), (5.5, 1.0), options=GRID, robot_radius=0.8)
    with pytest.raises(ValueError, match="goal \\(9, 0\\) m lies outside the map"):
        plan_attempt(cm, (0.5, 0.0), (9.0, 0.0), options=GRID)
    unknown = Costmap(np.full((2, 2), np.nan, np.float32), np.zeros((2, 2), bool), 1.0)
    with pytest.raises(ValueError, match="start \\(0.5, 0.5\\) m lies in unknown space"):
        plan_attempt(unknown, (0.5, 0.5), (1.5, 1.5), cost_model=CostModel(unknown_cost=None))


def test_radius_and_types_are_checked():
    assert check_robot_radius(0) == 0.0 and type(check_robot_radius(1)) is float
    for bad in (-0.1, float("nan"), float("inf"), True, "1"):
        with pytest.raises(ValueError, match="robot_radius"):
            check_robot_radius(bad)
    with pytest.raises(TypeError, match="sevnav Costmap"):
        plan_attempt(np.zeros((2, 2)), options=GRID)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="options must be PlannerOptions"):
        plan_attempt(_post(), options={"planner": "grid"})  # type: ignore[arg-type]
