import math
import re

import numpy as np
import pytest
from ascii_maps import ascii_costmap, cells_of

from sevnav.costmap import Costmap, CostModel
from sevnav.costmap.inflation import inflate
from sevnav.errors import InputError
from sevnav.planning import (
    MAX_SEED,
    PLANNERS,
    SPACES,
    NoPathFound,
    PlannedPath,
    PlannerOptions,
    path_cost,
    plan,
)
from sevnav.planning.smoothing import smoothness

MAP = """
S....
.##..
.?..G
"""


def _cm():
    return ascii_costmap(MAP, resolution=0.5, origin=(0.0, -0.5))


def test_registry_has_grid_and_the_ompl_planners():
    assert "grid" in PLANNERS and PLANNERS["grid"].make_ompl is None
    for name in ("rrtstar", "informed_rrtstar", "sorrtstar", "bitstar", "fmtstar", "rrtconnect"):
        assert PLANNERS[name].make_ompl is not None
    assert not any(name.startswith("prm") for name in PLANNERS)  # they deadlock
    assert SPACES == ("r2", "se2", "dubins", "reeds_shepp")


def test_grid_plan_through_plan():
    cm = _cm()
    path = plan(cm, (0.25, -0.25), (2.25, 0.75), options=PlannerOptions(planner="grid"))
    assert isinstance(path, PlannedPath)
    assert path.planner == "grid" and path.space == "r2" and path.frame_id == "base_link"
    assert path.cost == path_cost(cm, path.waypoints)
    steps = np.linalg.norm(np.diff(path.waypoints, axis=0), axis=1)
    assert path.length == pytest.approx(steps.sum())
    assert cells_of(cm, path.waypoints[[0, -1]]) == [(0, 0), (4, 2)]
    assert path.headings is None and path.status == "Exact solution"
    assert path.waypoints.flags.writeable is False


def test_smoothing_never_raises_cost():
    cm = _cm()
    rough = plan(cm, (0.25, -0.25), (2.25, 0.75), options=PlannerOptions(planner="grid"))
    smooth = plan(
        cm, (0.25, -0.25), (2.25, 0.75), options=PlannerOptions(planner="grid", smooth=True)
    )
    assert smooth.cost <= rough.cost
    assert smoothness(smooth.waypoints).max_turn < smoothness(rough.waypoints).max_turn
    np.testing.assert_array_equal(smooth.waypoints[[0, -1]], rough.waypoints[[0, -1]])


def test_start_may_be_unknown_by_default_but_not_when_forbidden():
    cm = _cm()
    unknown = (0.75, 0.75)  # the '?' cell
    path = plan(cm, unknown, (2.25, 0.75), options=PlannerOptions(planner="grid"))
    assert path.unknown_share > 0
    with pytest.raises(ValueError, match="unknown space"):
        plan(
            cm,
            unknown,
            (2.25, 0.75),
            options=PlannerOptions(planner="grid"),
            cost_model=CostModel(unknown_cost=None),
        )


def test_default_goal_is_used_when_none():
    cm = _cm()
    path = plan(cm, (0.25, -0.25), options=PlannerOptions(planner="grid"))
    assert cm.world_to_map(path.waypoints[-1:]).tolist() == [[4, 0]]


def test_robot_radius_plans_on_the_inflated_costmap():
    cost = np.zeros((20, 40), np.float32)
    lethal = np.zeros((20, 40), bool)
    lethal[:, 20] = True
    lethal[8:12, 20] = False  # a gap 0.4 m wide at x = 2.0 m
    cm = Costmap(cost, lethal, 0.1, origin=(0.0, -1.0))
    thin = plan(cm, (0.5, 0.0), (3.5, 0.0), options=PlannerOptions(planner="grid"))
    assert math.isfinite(thin.cost)
    with pytest.raises(NoPathFound, match="cannot be reached"):
        plan(cm, (0.5, 0.0), (3.5, 0.0), options=PlannerOptions(planner="grid"), robot_radius=0.3)


def test_robot_radius_wider_than_the_default_ring_plans_and_picks_a_reachable_goal():
    cost = np.zeros((40, 80), np.float32)
    lethal = np.zeros((40, 80), bool)
    lethal[25:, 60] = True  # a post at x = 6 m, y from 0.5 m to the left edge
    cm = Costmap(cost, lethal, 0.1, origin=(0.0, -2.0))
    path = plan(
        cm, (0.5, 0.0), options=PlannerOptions(planner="grid"), robot_radius=0.8
    )  # raised ValueError
    inflated = inflate(cm, inscribed_radius=0.8)
    assert not inflated.lethal_at(path.waypoints[-1:])[0]  # the goal is chosen on it
    assert path.min_clearance > 0 and math.isfinite(path.cost)
    far = np.hypot(*(path.waypoints[-1] - [0.5, 0.0]))
    assert far > 5.0


BAD = [
    ({"planner": "astar"}, "unknown planner 'astar'; valid names: grid, rrtstar"),
    ({"space": "r3"}, "unknown space 'r3'"),
    ({"space": "se2"}, "grid planner plans in space 'r2' only"),
    ({"time_limit": 0.0}, "time_limit must be a positive"),
    ({"time_limit": -1.0}, "time_limit must be a positive"),
    ({"time_limit": math.nan}, "time_limit must be a positive"),
    ({"time_limit": math.inf}, "time_limit must be a positive number of seconds, at most 60"),
    ({"time_limit": 1e300}, "at most 60"),
    ({"seed": -1}, "seed must be an integer in [0, 18446744073709551615], got -1"),
    ({"seed": 2**64}, "seed must be an integer"),
    ({"seed": 1.5}, "seed must be an integer"),
    ({"seed": True}, "seed must be an integer"),
    ({"planner": "rrtstar", "space": "dubins"}, "needs a turning_radius"),
    ({"planner": "rrtstar", "space": "dubins", "turning_radius": -1.0}, "turning_radius must be"),
    ({"turning_radius": 1.0}, "turning_radius applies to"),
    ({"goal_tolerance": 0.0}, "goal_tolerance"),
    ({"robot_radius": -0.5}, "robot_radius must be >= 0 m"),
    ({"robot_radius": math.nan}, "robot_radius must be a finite radius"),
    ({"unknown_cost": -1.0}, "unknown_cost"),
    ({"length_weight": math.inf}, "length_weight"),
    ({"start_yaw": 1.0}, "start_yaw applies to the SE2 spaces only"),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD)
def test_bad_options(kwargs, message):
    groups = {"options": PlannerOptions, "cost_model": CostModel}
    fields = {
        "options": {"planner", "time_limit", "seed", "space", "turning_radius", "goal_tolerance"},
        "cost_model": {"length_weight", "unknown_cost"},
    }
    with pytest.raises(ValueError, match=re.escape(message)):  # at construction or in plan()
        call = {k: v for k, v in kwargs.items() if not any(k in f for f in fields.values())}
        for group, names in fields.items():
            given = {k: v for k, v in kwargs.items() if k in names}
            if group == "options":
                given = {"planner": "grid", **given}
            if given:
                call[group] = groups[group](**given)
        plan(_cm(), (0.25, -0.25), (2.25, 0.75), **call)


@pytest.mark.parametrize("seed", [-1, 2**64])
def test_an_out_of_range_seed_is_an_input_error_before_ompl_runs(seed):
    pytest.importorskip("ompl")
    with pytest.raises(InputError, match="seed must be an integer"):
        plan(
            _cm(),
            (0.25, -0.25),
            (2.25, 0.75),
            options=PlannerOptions(planner="rrtstar", seed=seed, time_limit=0.05),
        )


def test_the_largest_seed_and_a_numpy_seed_plan():
    pytest.importorskip("ompl")
    for seed in (MAX_SEED, np.int64(7)):
        path = plan(
            _cm(),
            (0.25, -0.25),
            (2.25, 0.75),
            options=PlannerOptions(planner="rrtconnect", seed=seed),
        )
        assert math.isfinite(path.cost)


@pytest.mark.parametrize(
    ("start", "goal", "message"),
    [
        ((-0.1, 0.0), (2.25, 0.75), "start (-0.1, 0) m lies outside the map"),
        ((0.25, -0.25), (2.5, 0.0), "goal (2.5, 0) m lies outside the map"),
        ((0.25, -0.25), (0.75, 0.25), "goal (0.75, 0.25) m lies in a lethal cell"),
        ((1.25, 0.25), (2.25, 0.75), "start (1.25, 0.25) m lies in a lethal cell"),
        ((0.25, math.nan), (2.25, 0.75), "start must be a finite (x, y)"),
        ((0.25, -0.25), (1.0, 2.0, 3.0), "goal must be a finite (x, y)"),
    ],
)
def test_bad_points(start, goal, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        plan(_cm(), start, goal, options=PlannerOptions(planner="grid"))


def test_not_a_costmap():
    with pytest.raises(TypeError, match="Costmap"):
        plan(np.zeros((3, 3)), (0.0, 0.0), (1.0, 1.0), options=PlannerOptions(planner="grid"))
