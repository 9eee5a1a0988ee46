"""Which backend loads which model file."""

from __future__ import annotations

import pytest

from sevnav.perception.model_files import (
    BACKENDS,
    bundled_model_file,
    is_torch_file,
    resolve_backend,
)


def test_backends_default_first():
    assert BACKENDS[0] == "onnxruntime" and set(BACKENDS) == {"onnxruntime", "torch"}


def test_a_file_is_a_torch_one_by_suffix_else_by_its_bytes(tmp_path):
    zipped, pickled, other = tmp_path / "model", tmp_path / "legacy", tmp_path / "graph"
    zipped.write_bytes(b"PK\x03\x04rest")
    pickled.write_bytes(b"\x80\x02rest")
    other.write_bytes(b"\x08\x07onnx")
    assert is_torch_file(tmp_path / "absent.pt") and is_torch_file(tmp_path / "x.PTH")
    assert not is_torch_file(tmp_path / "x.onnx")
    assert is_torch_file(zipped) and is_torch_file(pickled) and not is_torch_file(other)
    assert not is_torch_file(tmp_path / "absent")


def test_resolve_backend(tmp_path):
    pt, onnx = tmp_path / "m.pt", tmp_path / "m.onnx"
    pt.write_bytes(b"PK")
    onnx.write_bytes(b"\x08")
    assert resolve_backend(None, None, "cpu") == "onnxruntime"
    assert resolve_backend(None, None, "cuda:0") == "torch"
    assert resolve_backend(pt, None, "cpu") == "torch"
    assert resolve_backend(onnx, None, "cpu") == "onnxruntime"
    assert resolve_backend(None, "torch", "cpu") == "torch"
    with pytest.raises(ValueError, match="m.pt is a torch model file"):
        resolve_backend(pt, "onnxruntime", "cpu")
    with pytest.raises(ValueError, match="m.onnx is not a torch model file"):
        resolve_backend(onnx, "torch", "cpu")
    with pytest.raises(ValueError, match="runs on the CPU"):
        resolve_backend(onnx, None, "cuda")


def test_bundled_model_file_names_both_files():
    for backend, name in (("onnxruntime", "default.onnx"), ("torch", "default.pt")):
        try:
            assert bundled_model_file(backend).name == name
        except FileNotFoundError as exc:  # a checkout without the weights
            assert name in str(exc)
    with pytest.raises(ValueError, match="backend must be one of"):
        bundled_model_file("tflite")
