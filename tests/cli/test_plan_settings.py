"""plan-from-image's options as one PlanSettings, checked before the model loads."""

from types import SimpleNamespace

import pytest

from sevnav.cli.plan_from_image import GRID, X_RANGE, Y_RANGE, _parser
from sevnav.cli.plan_settings import parameters, settings_from_args
from sevnav.costmap import CostModel, Sampling
from sevnav.planning import PlannerOptions


def _settings(*argv):
    args = _parser().parse_args(["frame.png", *argv])
    return args, settings_from_args(args, grid=(X_RANGE, Y_RANGE))


def test_defaults_are_the_librarys_with_smoothing_on():
    _, s = _settings()
    assert s.options == PlannerOptions(smooth=True)  # BIT*, 0.25 s, seed 0
    assert (s.sampling, s.cost_model, s.robot_radius) == (Sampling(), CostModel(), 0.0)


def test_curved_spaces_and_no_smooth_turn_smoothing_off_and_parameters_record_it():
    args, s = _settings("--planner", "rrtstar", "--space", "dubins", "--turning-radius", "2")
    assert s.options == PlannerOptions("rrtstar", space="dubins", turning_radius=2.0)
    _, plain = _settings("--no-smooth", "--samples", "4", "--robot-radius", "0.3")
    assert not plain.options.smooth and plain.sampling == Sampling(4)
    assert plain.robot_radius == 0.3
    record = parameters(args, s, SimpleNamespace(input_size=(32, 64)), grid=GRID)
    assert record["planner"] == "rrtstar" and record["smooth"] is False
    assert record["turning_radius_m"] == 2.0 and record["caution"] is None
    assert record["grid"] == {"resolution": 0.1, "x_range": [0.0, 20.0], "y_range": [-10.0, 10.0]}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--goal", "25", "0"), "goal (25, 0) m lies outside the map"),
        (("--samples", "65"), "--samples must be at most 64"),
        (("--robot-radius", "-1"), "robot_radius must be >= 0"),
        (("--space", "r3"), "unknown space 'r3'"),
        (("--time-limit", "61"), "--time-limit must be a positive number"),
    ],
)
def test_bad_options_fail_before_the_model_loads(argv, message):
    with pytest.raises(ValueError) as info:
        _settings(*argv)
    assert message in str(info.value)
