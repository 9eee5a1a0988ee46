from __future__ import annotations

import json
import random

import numpy as np
import pytest
import torch

from sevnav.perception.training.state import (
    capture_rng,
    load_state,
    optimizer_file,
    restore_rng,
    save_state,
    write_json_atomic,
    write_metrics_log,
)


def test_optimizer_file_sits_next_to_the_model():
    assert optimizer_file("runs/a/best.pt").as_posix() == "runs/a/best_optimizer.pt"


def test_state_round_trip_and_kind_check(tmp_path):
    path = tmp_path / "sub" / "resume.pt"
    state = {"epoch": 3, "t": torch.arange(4), "history": [{"loss": 0.5}], "best": float("inf")}
    save_state(path, state, kind="resume")
    loaded = load_state(path, kind="resume")
    assert loaded["epoch"] == 3 and torch.equal(loaded["t"], torch.arange(4))
    assert loaded["history"] == [{"loss": 0.5}] and loaded["best"] == float("inf")
    assert [p.name for p in path.parent.iterdir()] == ["resume.pt"], "no temporary file left"
    with pytest.raises(ValueError, match="kind 'resume'"):
        load_state(path, kind="optimizer")


def test_load_state_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_state(tmp_path / "none.pt", kind="resume")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a sevnav training state"):
        load_state(garbage, kind="resume")
    foreign = tmp_path / "foreign.pt"
    torch.save({"a": 1}, foreign)
    with pytest.raises(ValueError, match="not a sevnav training state"):
        load_state(foreign, kind="resume")


def test_rng_round_trip_through_a_file(tmp_path):
    random.seed(1)
    np.random.seed(2)
    torch.manual_seed(3)
    save_state(tmp_path / "s.pt", {"rng": capture_rng()}, kind="resume")
    expected = (random.random(), np.random.rand(), torch.rand(3))
    random.seed(9)
    np.random.seed(9)
    torch.manual_seed(9)
    restore_rng(load_state(tmp_path / "s.pt", kind="resume")["rng"])
    got = (random.random(), np.random.rand(), torch.rand(3))
    assert got[0] == expected[0] and got[1] == expected[1]
    assert torch.equal(got[2], expected[2])


def test_metrics_log_is_json_lines_with_nan_as_null(tmp_path):
    path = tmp_path / "metrics.jsonl"
    write_metrics_log(path, [{"epoch": 1, "P": float("nan")}, {"epoch": 2, "P": 0.5}])
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert rows == [{"epoch": 1, "P": None}, {"epoch": 2, "P": 0.5}]
    write_metrics_log(path, rows[:1])
    assert len(path.read_text().splitlines()) == 1
    write_json_atomic(tmp_path / "c.json", {"x": [1, float("inf")]})
    assert json.loads((tmp_path / "c.json").read_text()) == {"x": [1, None]}
