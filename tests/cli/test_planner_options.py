"""--planner / --time-limit / --seed and the cost-model options as the library's values."""

import argparse
import json

import pytest

from sevnav.cli.planner_options import (
    add_cost_model_arguments,
    cost_model_from_args,
    planner_options_from_args,
)
from sevnav.costmap import CostModel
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


def _cost(tmp_path, *argv):
    parser = argparse.ArgumentParser()
    add_cost_model_arguments(parser)
    return cost_model_from_args(parser.parse_args([str(a) for a in argv]))


def test_cost_model_file_with_loose_options_on_top(tmp_path):
    assert _cost(tmp_path) == CostModel()
    saved = tmp_path / "model.json"
    saved.write_text(json.dumps(CostModel(lethal_share=0.5, length_weight=0.2).to_json()))
    model = _cost(tmp_path, "--cost-model", saved, "--unknown-cost", "forbid")
    assert model == CostModel(length_weight=0.2, unknown_cost=None, lethal_share=0.5)
    assert _cost(tmp_path, "--length-weight", "0.4", "--unknown-cost", "0.7") == CostModel(0.4, 0.7)
    with pytest.raises(ValueError, match="--unknown-cost must be a number or 'forbid'"):
        _cost(tmp_path, "--unknown-cost", "cheap")
    (tmp_path / "latin1.json").write_bytes(b'{"length_weight": 0.1, "x": "\xe9"}')
    with pytest.raises(ValueError, match="is not UTF-8 JSON text"):
        _cost(tmp_path, "--cost-model", tmp_path / "latin1.json")
