"""--planner / --time-limit / --seed as the library's PlannerOptions."""

import argparse

import pytest

from sevnav.cli.planner_options import planner_options_from_args
from sevnav.planning import PlannerOptions


def _planner(**kw):
    base = {"planner": "bitstar", "time_limit": 0.25, "seed": 0}
    return argparse.Namespace(**{**base, **kw})


def test_planner_options_from_args_with_and_without_a_space():
    assert planner_options_from_args(_planner(), smooth=False) == PlannerOptions()
    curved = _planner(planner="rrtstar", space="dubins", turning_radius=2.0, seed=7)
    options = planner_options_from_args(curved, smooth=True)
    assert options == PlannerOptions("rrtstar", 0.25, 7, "dubins", 2.0, smooth=True)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"planner": "astar"}, "unknown planner 'astar'"),
        ({"time_limit": 0.0}, "--time-limit must be a positive number"),
        ({"seed": -1}, "--seed must be an integer"),
        ({"space": "r3"}, "unknown space 'r3'"),
        ({"space": "dubins"}, "needs a turning_radius"),
    ],
)
def test_bad_planner_options(kw, message):
    with pytest.raises(ValueError, match=message):
        planner_options_from_args(_planner(**kw), smooth=False)
