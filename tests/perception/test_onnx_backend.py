"""The onnxruntime backend: loading, refusing what it cannot run, and agreeing with torch."""

from __future__ import annotations

import importlib.resources
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from sevnav.perception.onnx_backend import OnnxModel
from sevnav.perception.segmenter import Segmenter

pytest.importorskip("onnxruntime")

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("SEVNAV_DATA", REPO.parent / "shared" / "data"))
WEIGHTS = importlib.resources.files("sevnav.perception") / "weights"


def _require_bundled() -> None:
    if not ((WEIGHTS / "default.onnx").is_file() and (WEIGHTS / "default.pt").is_file()):
        pytest.skip("the bundled model is not installed")


@pytest.fixture(scope="module")
def both():
    """The bundled model on both backends, exact fp32 on torch."""
    _require_bundled()
    return Segmenter.load(), Segmenter.load(backend="torch", bf16=False)


def _demo() -> np.ndarray:
    image = cv2.imread(str(REPO / "examples" / "demo_frame.png"))
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _agreement(onnx_seg: Segmenter, torch_seg: Segmenter, image: np.ndarray):
    a, b = onnx_seg.predict(image), torch_seg.predict(image)
    dp = np.abs(a.probs - b.probs).max(axis=0)
    return dp, (a.levels == b.levels).mean()


def test_bundled_load_defaults_to_onnxruntime_with_the_pt_files_settings(both):
    onnx_seg, torch_seg = both
    assert (onnx_seg.backend, torch_seg.backend) == ("onnxruntime", "torch")
    assert onnx_seg.input_size == torch_seg.input_size == (120, 240)
    assert onnx_seg.in_channels == torch_seg.in_channels
    assert onnx_seg.temperature == pytest.approx(torch_seg.temperature, rel=1e-12)
    assert "onnxruntime" in repr(onnx_seg)


def test_backends_agree_on_the_demo_frame(both):
    # Both compute in float32; they differ only where their (different) convolution rounding
    # breaks a near-tie of a 2x2 max-pool differently, which moves one unpooled value: on this
    # frame 1 of the 172,800 first-pool indices (its two candidates 3.9e-7 apart, relative),
    # one patch of about 30 of the 28,800 model pixels. Elsewhere they agree to float rounding.
    dp, levels = _agreement(*both, _demo())
    assert np.median(dp) <= 1e-6
    assert (dp > 1e-4).mean() <= 0.005
    assert dp.max() <= 0.02
    assert levels >= 0.999


def test_logits_and_batches_agree_with_single_images(both):
    onnx_seg, torch_seg = both
    image = _demo()
    flipped = np.ascontiguousarray(image[:, ::-1])
    singles = [onnx_seg.predict(im).probs for im in (image, flipped, image[:200])]
    batch = onnx_seg.predict_batch([image, flipped, image[:200]])
    for d, single in zip(batch, singles, strict=True):
        np.testing.assert_allclose(d.probs, single, atol=1e-6)
    same = onnx_seg.from_logits(onnx_seg.logits(image), image.shape[:2])
    np.testing.assert_allclose(same.probs, singles[0], atol=1e-6)


def test_mc_dropout_needs_torch(both):
    onnx_seg, torch_seg = both
    with pytest.raises(ValueError, match="torch backend"):
        onnx_seg.predict(_demo(), samples=2)
    assert torch_seg.predict(_demo()[:64, :64], samples=2).variance is not None


_REAL = [("camvid", "camvid", "val"), ("idd-lite", "idd20k_lite", "train"),
         ("ycor", "yamaha_v0", "train")]  # fmt: skip


@pytest.mark.parametrize(("name", "folder", "split"), _REAL)
def test_backends_agree_on_real_frames(both, name, folder, split):
    from sevnav.perception import open_dataset

    root = DATA / folder
    if not root.is_dir():
        pytest.skip(f"real data not found at {root} (set SEVNAV_DATA)")
    frames = open_dataset(name, root, split)
    picks = np.linspace(0, len(frames) - 1, 6).astype(int)
    stats = [_agreement(*both, frames[int(i)].image) for i in picks]
    # measured on 60 frames of each (benchmarks/bench_backends.py): median max |dp| 3.6e-7;
    # 49-51 of 60 frames within 1e-4 everywhere, the others in patches (pool near-ties)
    assert np.median([dp.max() for dp, _ in stats]) <= 1e-4
    assert all((dp > 1e-4).mean() <= 0.03 for dp, _ in stats)
    assert np.mean([(dp > 1e-4).mean() for dp, _ in stats]) <= 0.005
    assert all(levels >= 0.999 for _, levels in stats)


def test_load_refuses_files_it_cannot_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="absent.onnx"):
        OnnxModel.load(tmp_path / "absent.onnx")
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"\x08\x07not a protobuf model")
    with pytest.raises(ValueError, match="garbage.onnx is not an ONNX model"):
        OnnxModel.load(garbage)
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    identity = helper.make_model(
        helper.make_graph(
            [helper.make_node("Identity", ["image"], ["logits"])], "g",
            [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, 32, 32])],
            [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, 32, 32])],
        ), opset_imports=[helper.make_opsetid("", 17)],
    )  # fmt: skip
    identity.ir_version = 8  # what torch's exporter writes at opset 17 (older runtimes read it)
    foreign = tmp_path / "foreign.onnx"
    onnx.save(identity, str(foreign))
    with pytest.raises(ValueError, match="foreign.onnx is not a sevnav ONNX model"):
        Segmenter.load(foreign)


def test_load_picks_the_backend_a_file_needs(tmp_path, both):
    from sevnav.perception.checkpoint import save_model
    from sevnav.perception.model import build_segnet

    pt = save_model(tmp_path / "m.pt", build_segnet(width=0.125).eval(), input_size=(32, 64))
    assert Segmenter.load(pt).backend == "torch"  # a torch file runs on torch by default
    with pytest.raises(ValueError, match="m.pt is a torch model file.*sevnav export"):
        Segmenter.load(pt, backend="onnxruntime")
    with pytest.raises(ValueError, match="default.onnx is not a torch model file"):
        Segmenter.load(WEIGHTS / "default.onnx", backend="torch")
    with pytest.raises(ValueError, match="backend must be one of"):
        Segmenter.load(backend="tensorrt")
    with pytest.raises(ValueError, match="runs on the CPU"):
        Segmenter.load(backend="onnxruntime", device="cuda")


def test_the_onnxruntime_path_imports_no_torch():
    _require_bundled()
    code = (
        "import sys, numpy as np; from sevnav.perception import Segmenter; "
        "d = Segmenter.load().predict(np.zeros((50, 70, 3), np.uint8)); "
        "print(d.probs.shape, 'torch' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.split() == ["(3,", "50,", "70)", "False"]


def test_without_onnxruntime_the_bundled_model_falls_back_to_torch(monkeypatch):
    _require_bundled()
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "onnxruntime" else real(name, *a),
    )
    assert Segmenter.load().backend == "torch"
    with pytest.raises(ValueError, match="needs the onnxruntime package"):
        Segmenter.load(backend="onnxruntime")
    with pytest.raises(ValueError, match="default.onnx needs the onnxruntime package"):
        Segmenter.load(WEIGHTS / "default.onnx")
