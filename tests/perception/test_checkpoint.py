from __future__ import annotations

import numpy as np
import pytest
import torch

from sevnav.perception.checkpoint import FORMAT, VERSION, load_model, save_model
from sevnav.perception.model import build_segnet


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny tensors: one torch thread is as fast, and stays fast on a busy machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _trained_looking_model():
    torch.manual_seed(0)
    model = build_segnet(width=0.125, in_channels=3)
    with torch.no_grad():  # move the BN running statistics off their defaults
        model.train()
        model(torch.rand(2, 3, 64, 64) * 255)
    return model.eval()


def test_round_trip_gives_identical_outputs(tmp_path):
    model = _trained_looking_model()
    meta = {"stage": "sord", "epoch": 3, "datasets": ["camvid", "ycor"], "val": {"loss": 0.5}}
    path = save_model(tmp_path / "sub" / "m.pt", model, input_size=(96, 160), meta=meta)
    loaded, info = load_model(path)
    assert path == tmp_path / "sub" / "m.pt"
    assert not loaded.training
    x = torch.rand(1, 3, 64, 64) * 255
    with torch.no_grad():
        assert torch.equal(model(x), loaded(x))
    assert info == {
        "format": FORMAT,
        "version": VERSION,
        "config": {
            "num_classes": 3,
            "width": 0.125,
            "in_channels": 3,
            "drop_rate": 0.5,
            "input_size": [96, 160],
        },
        "meta": meta,
    }
    assert (loaded.width, loaded.in_channels, loaded.num_classes) == (0.125, 3, 3)


def test_save_is_atomic_and_overwrites(tmp_path):
    path = tmp_path / "m.pt"
    path.write_bytes(b"old")
    save_model(path, build_segnet(width=0.125))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pt"]
    load_model(path)


def test_missing_file_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="model file not found"):
        load_model(tmp_path / "absent.pt")


def test_garbage_file_is_not_a_model_file(tmp_path):
    path = tmp_path / "bad.pt"
    path.write_bytes(b"definitely not a torch file")
    with pytest.raises(ValueError, match="is not a sevnav model file"):
        load_model(path)


def test_other_torch_dict_is_not_a_model_file(tmp_path):
    path = tmp_path / "other.pt"
    torch.save({"state_dict": build_segnet(width=0.125).state_dict()}, path)
    with pytest.raises(ValueError, match="is not a sevnav model file"):
        load_model(path)


def test_pickled_object_is_rejected_by_weights_only(tmp_path):
    path = tmp_path / "obj.pt"
    torch.save({"format": FORMAT, "payload": np.arange(3, dtype=object)}, path)
    with pytest.raises(ValueError, match="is not a sevnav model file"):
        load_model(path)


def test_wrong_version_raises(tmp_path):
    path = save_model(tmp_path / "m.pt", build_segnet(width=0.125))
    payload = torch.load(path, weights_only=True)
    payload["version"] = 99
    torch.save(payload, path)
    with pytest.raises(ValueError, match="version 99"):
        load_model(path)


def test_weights_that_do_not_fit_the_config_raise(tmp_path):
    path = save_model(tmp_path / "m.pt", build_segnet(width=0.125))
    payload = torch.load(path, weights_only=True)
    payload["config"]["width"] = 0.25
    torch.save(payload, path)
    with pytest.raises(ValueError, match="weights do not fit its config"):
        load_model(path)


@pytest.mark.parametrize("meta", [{"a": np.zeros(2)}, {"a": object()}, {1: "int key"}])
def test_non_plain_meta_is_refused(tmp_path, meta):
    with pytest.raises(ValueError, match="meta"):
        save_model(tmp_path / "m.pt", build_segnet(width=0.125), meta=meta)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("size", [(240,), (16, 480), (240.0, 480)])
def test_bad_input_size_is_refused(tmp_path, size):
    with pytest.raises(ValueError, match="input_size"):
        save_model(tmp_path / "m.pt", build_segnet(width=0.125), input_size=size)
