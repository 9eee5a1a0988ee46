"""PlannerOptions: the planner settings as one frozen, validated value."""

import numpy as np
import pytest
from ascii_maps import ascii_costmap

from sevnav.planning import DEFAULT_OPTIONS, PlannerOptions, plan


def _cm():
    return ascii_costmap("S....\n.##..\n.?..G\n", resolution=0.5, origin=(0.0, -0.5))


def test_planner_options_are_a_frozen_value_with_the_commands_defaults():
    options = PlannerOptions()
    assert (options.planner, options.time_limit, options.seed) == ("bitstar", 0.25, 0)
    assert (options.space, options.turning_radius, options.smooth) == ("r2", None, False)
    with pytest.raises(AttributeError):
        options.planner = "grid"  # type: ignore[misc]
    assert PlannerOptions("grid", seed=np.int64(3)) == PlannerOptions("grid", seed=3)
    assert hash(PlannerOptions("grid")) == hash(PlannerOptions(planner="grid"))
    assert PlannerOptions("rrtstar", space="dubins", turning_radius=2.0).to_json() == {
        "planner": "rrtstar",
        "time_limit_s": 0.25,
        "seed": 0,
        "space": "dubins",
        "turning_radius_m": 2.0,
        "smooth": False,
        "goal_tolerance_m": None,
    }
    with pytest.raises(ValueError, match="options must be PlannerOptions"):
        plan(_cm(), (0.25, -0.25), (2.25, 0.75), options="grid")  # type: ignore[arg-type]
    assert DEFAULT_OPTIONS == PlannerOptions()


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"planner": "astar"}, "unknown planner 'astar'"),
        ({"planner": "grid", "space": "se2"}, "grid planner plans in space 'r2' only"),
        ({"time_limit": True}, "time_limit must be a positive number"),
        ({"time_limit": 61.0}, "at most 60"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"space": "dubins"}, "needs a turning_radius"),
        ({"turning_radius": 1.0}, "turning_radius applies to"),
        ({"goal_tolerance": -1.0}, "goal_tolerance must be > 0"),
        ({"smooth": 1}, "smooth must be True or False"),
    ],
)
def test_bad_values_are_refused_on_construction(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        PlannerOptions(**kwargs)
