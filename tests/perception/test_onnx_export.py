"""ONNX export: the pooling symbolics, the metadata, float16 initialisers, the shipped file."""

from __future__ import annotations

import importlib.resources
import json

import numpy as np
import pytest
import torch

from sevnav.perception.checkpoint import load_model, save_model
from sevnav.perception.model import build_segnet
from sevnav.perception.onnx_backend import OnnxModel
from sevnav.perception.onnx_export import OPSET, export_model_file, export_onnx

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

WEIGHTS = importlib.resources.files("sevnav.perception") / "weights"


def _model(in_channels: int = 3, seed: int = 0):
    torch.manual_seed(seed)
    model = build_segnet(width=0.125, in_channels=in_channels)
    with torch.no_grad():  # BN statistics from data rather than the defaults
        model.train()
        model(torch.rand(4, in_channels, 36, 52) * 255)
    return model.eval()


def _noise(shape, seed: int = 1) -> np.ndarray:
    """Pixel noise: no two pooling candidates tie, so both runtimes pick the same maxima."""
    return (np.random.default_rng(seed).random(shape, dtype=np.float32) * 255).astype(np.float32)


def _torch_logits(model, x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return model.eval()(torch.from_numpy(x)).numpy()


@pytest.mark.parametrize("in_channels", [1, 3])
def test_exported_logits_equal_torchs_at_odd_sizes_and_any_batch(tmp_path, in_channels):
    # 36x52: the poolings floor 36x52 -> 18x26 -> 9x13 -> 4x6 -> 2x3 -> 1x1, and the unpools
    # restore the odd sizes (13, 9), so per-plane -> flat index offsets use each level's own size
    model = _model(in_channels)
    path = export_onnx(model, tmp_path / "m.onnx", input_size=(36, 52))
    onnx_model = OnnxModel.load(path)
    for batch in (1, 3):
        x = _noise((batch, in_channels, 36, 52), seed=batch)
        got = onnx_model.run(x)
        ref = _torch_logits(model, x)
        assert got.shape == (batch, 3, 36, 52)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6 * max(1.0, np.abs(ref).max()))
    # each input of a batch is computed on its own (the flat offsets separate the planes)
    x = _noise((3, in_channels, 36, 52), seed=7)
    np.testing.assert_allclose(onnx_model.run(x)[2:], onnx_model.run(x[2:]), atol=1e-6)


def test_the_symbolics_are_registered_only_during_an_export(tmp_path):
    from torch.onnx._internal.torchscript_exporter import registration

    def current(name):
        return registration.registry.get_function_group(name).get(OPSET)

    pool_before = current("aten::max_pool2d_with_indices")
    export_onnx(_model(), tmp_path / "m.onnx", input_size=(32, 32))
    assert current("aten::max_pool2d_with_indices") is pool_before
    assert current("aten::max_unpool2d") is None  # torch has none of its own


def test_metadata_carries_what_inference_needs(tmp_path):
    path = export_onnx(
        _model(in_channels=1), tmp_path / "sub" / "m.onnx", input_size=(40, 64),
        temperature=0.37, meta={"stage": 2, "datasets": ["camvid"]},
    )  # fmt: skip
    proto = onnx.load(str(path))
    assert proto.opset_import[0].version == OPSET >= 17
    props = {p.key: p.value for p in proto.metadata_props}
    assert json.loads(props["input_size"]) == [40, 64]
    assert props["in_channels"] == "1" and props["num_classes"] == "3"
    assert float(props["temperature"]) == 0.37
    assert props["sevnav_version"]
    assert json.loads(props["meta"]) == {"datasets": ["camvid"], "stage": 2}
    loaded = OnnxModel.load(path)
    assert (loaded.input_size, loaded.in_channels, loaded.temperature) == ((40, 64), 1, 0.37)
    assert not list(tmp_path.glob("sub/.*"))  # no temporary file left behind


def test_half_weights_are_stored_half_and_computed_exactly(tmp_path):
    model = _model()
    half_file = save_model(tmp_path / "h.pt", model, input_size=(32, 48), half_weights=True)
    full = export_onnx(model, tmp_path / "full.onnx", input_size=(32, 48))
    half = export_model_file(half_file, tmp_path / "half.onnx")
    types = {i.data_type for i in onnx.load(str(half)).graph.initializer if len(i.dims) == 4}
    assert types == {onnx.TensorProto.FLOAT16}
    full_types = {i.data_type for i in onnx.load(str(full)).graph.initializer if len(i.dims) == 4}
    assert full_types == {onnx.TensorProto.FLOAT}  # random fp32 weights are not exact in fp16
    assert half.stat().st_size < 0.6 * full.stat().st_size
    rounded, _ = load_model(half_file)
    x = _noise((2, 3, 32, 48))
    ref = _torch_logits(rounded, x)
    got = OnnxModel.load(half).run(x)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6 * max(1.0, np.abs(ref).max()))


def test_export_refuses_what_the_segmenter_cannot_run(tmp_path):
    with pytest.raises(ValueError, match="3-class"):
        export_onnx(build_segnet(num_classes=5, width=0.125), tmp_path / "m.onnx",
                    input_size=(32, 32))  # fmt: skip
    with pytest.raises(ValueError, match="input_size"):
        export_onnx(_model(), tmp_path / "m.onnx", input_size=(16, 32))
    with pytest.raises(ValueError, match="temperature"):
        export_onnx(_model(), tmp_path / "m.onnx", input_size=(32, 32), temperature=0.0)
    assert not (tmp_path / "m.onnx").exists()


@pytest.fixture(scope="module")
def fresh_bundled(tmp_path_factory):
    if not (WEIGHTS / "default.pt").is_file():
        pytest.skip("no bundled model installed")
    return export_model_file(None, tmp_path_factory.mktemp("bundled") / "default.onnx")


def test_bundled_model_exports_with_logits_equal_to_torch(fresh_bundled):
    model, info = load_model(WEIGHTS / "default.pt")
    x = _noise((2, 3, *info["config"]["input_size"]))
    ref = _torch_logits(model, x)
    got = OnnxModel.load(fresh_bundled).run(x)
    assert np.abs(got - ref).max() <= 1e-6 * max(1.0, np.abs(ref).max())


def test_shipped_onnx_is_a_fresh_export_of_the_shipped_pt(fresh_bundled):
    """default.onnx and default.pt can never drift apart."""
    shipped = WEIGHTS / "default.onnx"
    if not shipped.is_file():
        pytest.skip("no bundled ONNX model installed")
    assert shipped.stat().st_size <= 10 * 2**20  # committed model files stay <= 10 MB
    a, b = onnx.load(str(shipped)), onnx.load(str(fresh_bundled))
    props_a = {p.key: p.value for p in a.metadata_props if p.key != "sevnav_version"}
    props_b = {p.key: p.value for p in b.metadata_props if p.key != "sevnav_version"}
    assert props_a == props_b
    assert [n.op_type for n in a.graph.node] == [n.op_type for n in b.graph.node]
    weights_a = {i.name: onnx.numpy_helper.to_array(i) for i in a.graph.initializer}
    weights_b = {i.name: onnx.numpy_helper.to_array(i) for i in b.graph.initializer}
    assert weights_a.keys() == weights_b.keys()
    for name, value in weights_a.items():
        assert value.dtype == weights_b[name].dtype, name
        np.testing.assert_array_equal(value, weights_b[name], err_msg=name)
