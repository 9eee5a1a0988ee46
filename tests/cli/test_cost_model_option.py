"""--cost-model / --length-weight / --unknown-cost as one CostModel."""

import argparse
import json

import pytest

from sevnav.cli.cost_model_option import add_cost_model_arguments, cost_model_from_args
from sevnav.costmap import CostModel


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
    (tmp_path / "deep.json").write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(ValueError, match="nested too deeply|must be a JSON object"):
        _cost(tmp_path, "--cost-model", tmp_path / "deep.json")
