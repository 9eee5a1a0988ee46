"""``sevnav export``: a model file in, an ONNX file the default backend runs out."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sevnav.cli.main import main
from sevnav.perception.checkpoint import save_model
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter

pytest.importorskip("onnx")


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    torch.manual_seed(0)
    model = build_segnet(3, width=0.125, in_channels=1).eval()
    path = tmp_path_factory.mktemp("model") / "model.pt"
    return save_model(path, model, input_size=(32, 48), meta={"temperature": 0.5})


def test_export_writes_a_file_the_onnxruntime_backend_loads(weights, tmp_path, capsys):
    out = tmp_path / "nested" / "model.onnx"
    assert main(["export", "--weights", str(weights), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    onnx_seg = Segmenter.load(out)
    torch_seg = Segmenter.load(weights, bf16=False)
    assert onnx_seg.backend == "onnxruntime" and torch_seg.backend == "torch"
    assert (onnx_seg.input_size, onnx_seg.in_channels, onnx_seg.temperature) == ((32, 48), 1, 0.5)
    noise = np.random.default_rng(3).integers(0, 256, (40, 70, 3), dtype=np.uint8)
    np.testing.assert_allclose(onnx_seg.logits(noise), torch_seg.logits(noise), atol=1e-5)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--out", "model.pt"], "--out must name a .onnx file"),
        (["--weights", "absent.pt", "--out", "m.onnx"], "absent.pt"),
    ],
)
def test_bad_export_arguments_exit_2_with_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(["export", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not list(tmp_path.iterdir())


def test_export_of_a_non_model_file_exits_2(tmp_path, capsys):
    bogus = tmp_path / "bogus.pt"
    bogus.write_bytes(b"not a model")
    assert main(["export", "--weights", str(bogus), "--out", str(tmp_path / "m.onnx")]) == 2
    assert "bogus.pt is not a sevnav model file" in capsys.readouterr().err


def test_export_without_the_onnx_package_exits_2_naming_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(__import__("sys").modules, "onnx", None)  # import onnx now fails
    assert main(["export", "--out", str(tmp_path / "m.onnx")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'sevnav[export]'" in err
