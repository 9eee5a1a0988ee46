from __future__ import annotations

import numpy as np
import pytest
import torch

from sevnav.errors import InputError
from sevnav.perception import checkpoint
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


def test_half_weights_halve_the_file_and_keep_the_function(tmp_path):
    model = _trained_looking_model()
    full = save_model(tmp_path / "full.pt", model, input_size=(96, 160))
    half = save_model(tmp_path / "half.pt", model, input_size=(96, 160), half_weights=True)
    assert half.stat().st_size < 0.6 * full.stat().st_size
    stored = torch.load(half, weights_only=True)["state_dict"]
    assert stored["classifier.weight"].dtype == torch.float16
    running = [k for k in stored if "running" in k]
    assert running and all(stored[k].dtype == torch.float32 for k in running)
    loaded, _ = load_model(half)
    assert all(p.dtype == torch.float32 for p in loaded.parameters())
    x = torch.rand(1, 3, 64, 64) * 255
    with torch.no_grad():
        expected, got = model(x), loaded(x)
    torch.testing.assert_close(got, expected, atol=2e-3 * float(expected.abs().max()), rtol=0)
    assert (got.argmax(1) == expected.argmax(1)).float().mean() > 0.99


def test_half_weights_refuse_a_parameter_beyond_float16(tmp_path):
    model = _trained_looking_model()
    with torch.no_grad():
        model.classifier.bias[0] = 1e6
    with pytest.raises(InputError, match="classifier.bias does not fit float16"):
        save_model(tmp_path / "m.pt", model, half_weights=True)
    assert not list(tmp_path.iterdir())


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


@pytest.mark.parametrize("size", [(240,), (16, 480), (240.0, 480), (240, 100_000)])
def test_bad_input_size_is_refused(tmp_path, size):
    with pytest.raises(ValueError, match="input_size"):
        save_model(tmp_path / "m.pt", build_segnet(width=0.125), input_size=size)


def _tiny_file(path, **config):
    """A model file of a few hundred bytes: one tensor, and a config as given."""
    base = {"num_classes": 3, "width": 1.0, "in_channels": 1, "drop_rate": 0.5}
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "state_dict": {"classifier.bias": torch.zeros(3)},
        "config": {**base, "input_size": [240, 480], **config},
        "meta": {},
    }
    torch.save(payload, path)
    return path


@pytest.fixture
def real_builds(monkeypatch):
    """Records every SegNet built outside the meta device (which allocates nothing)."""
    built = []
    real = checkpoint.SegNet

    def recording(*args, **kwargs):
        model = real(*args, **kwargs)
        if next(model.parameters()).device.type != "meta":
            built.append(kwargs)
        return model

    monkeypatch.setattr(checkpoint, "SegNet", recording)
    return built


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"width": 1e6}, "config width must be in [0.001, 8], got 1000000.0"),
        ({"width": float("nan")}, "config width"),
        ({"num_classes": 10**9}, "config num_classes"),
        ({"num_classes": 2.5}, "config num_classes"),
        ({"in_channels": True}, "config in_channels"),
        ({"drop_rate": 1.0}, "drop_rate"),
        ({"input_size": [100_000, 100_000]}, "input_size must be (h, w) ints in [32, 4096]"),
    ],
)
def test_a_tiny_file_with_a_huge_config_is_refused_before_building(
    tmp_path, real_builds, config, message
):
    path = _tiny_file(tmp_path / "bomb.pt", **config)
    assert path.stat().st_size < 2000
    with pytest.raises(InputError) as info:
        load_model(path)
    assert message in str(info.value) and str(path) in str(info.value)
    assert real_builds == []


def test_a_config_in_range_that_does_not_fit_the_tensors_is_refused_before_building(
    tmp_path, real_builds
):
    path = _tiny_file(tmp_path / "m.pt", width=8.0)  # 1.9e9 parameters if it were built
    with pytest.raises(InputError, match="weights do not fit its config"):
        load_model(path)
    assert real_builds == []


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_weights_with_nan_or_infinity_are_a_damaged_file_named(tmp_path, value):
    model = _trained_looking_model()
    with torch.no_grad():
        model.classifier.bias[1] = value
    path = save_model(tmp_path / "damaged.pt", model, input_size=(32, 64))
    with pytest.raises(InputError, match=r"damaged\.pt is a damaged model file: .*classifier"):
        load_model(path)


@pytest.mark.parametrize("temperature", [0.0, -1.0, float("nan"), float("inf"), "1", True])
def test_a_recorded_temperature_must_be_finite_and_positive(tmp_path, temperature):
    path = save_model(tmp_path / "t.pt", _trained_looking_model(), input_size=(32, 64))
    payload = torch.load(path, weights_only=True)
    payload["meta"]["temperature"] = temperature
    torch.save(payload, path)
    with pytest.raises(InputError, match=r"t\.pt: meta temperature must be a finite number > 0"):
        load_model(path)
    payload["meta"]["temperature"] = 0.7
    torch.save(payload, path)
    assert load_model(path)[1]["meta"]["temperature"] == 0.7
