"""--cost-model / --length-weight / --unknown-cost as one CostModel."""

import argparse
import json

import pytest

from sevnav.cli.cost_model_option import add_cost_model_arguments, cost_model_from_args
from sevnav.costmap import CostModel


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_cost_model_arguments(parser)
    return parser.parse_args(list(argv))


def test_default_file_and_loose_options_on_top(tmp_path):
    assert cost_model_from_args(_args()) == CostModel()
    model = CostModel(lethal_probability=0.35, lethal_share=0.2, level_costs=(1.0, 0.6, 0.1))
    path = tmp_path / "m.json"
    path.write_text(json.dumps(model.to_json()), encoding="utf-8")
    assert cost_model_from_args(_args("--cost-model", str(path))) == model
    loose = cost_model_from_args(
        _args("--cost-model", str(path), "--length-weight", "0.3", "--unknown-cost", "forbid")
    )
    assert loose == CostModel(
        length_weight=0.3,
        unknown_cost=None,
        lethal_probability=0.35,
        lethal_share=0.2,
        level_costs=(1.0, 0.6, 0.1),
    )
    assert cost_model_from_args(_args("--unknown-cost", "0.25")).unknown_cost == 0.25


@pytest.mark.parametrize(
    ("content", "argv", "match"),
    [
        (b"\xff\xfe{}", [], "not UTF-8 JSON text"),
        (b"{not json", [], "not valid JSON"),
        (b"[" * 100_000, [], "m.json: "),
        (b'{"lethal_probability": 0}', [], r"lethal_probability must be in \(0, 1\]"),
        (b"{}", ["--unknown-cost", "x"], "--unknown-cost must be a number or 'forbid'"),
        (b"{}", ["--length-weight", "nan"], "length_weight must be finite"),
    ],
)
def test_bad_input_names_the_option(tmp_path, content, argv, match):
    path = tmp_path / "m.json"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=match):
        cost_model_from_args(_args("--cost-model", str(path), *argv))


def test_a_missing_file_is_a_file_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        cost_model_from_args(_args("--cost-model", str(tmp_path / "none.json")))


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
