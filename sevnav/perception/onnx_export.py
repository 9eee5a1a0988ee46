"""Export a SegNet to an ONNX file that :mod:`sevnav.perception.onnx_backend` runs.

``torch.onnx.export`` is used with its TorchScript exporter (``dynamo=False``: no
``onnxscript`` needed), opset :data:`OPSET`. It has no symbolic for ``aten::max_unpool2d``;
:func:`_max_unpool2d_symbolic` supplies one, registered only for the duration of an export.
ONNX ``MaxUnpool`` takes indices flat over the whole ``N·C·H·W`` output, where PyTorch's are
flat over each ``H·W`` plane, so the symbolic adds each plane's offset ``(n·C + c)·H·W``
(computed from the input's shape: the batch stays dynamic).

BatchNorm is not folded into the convolutions (constant folding is off): the convolution
weights stay the model file's own values, so those that are exact in float16 (every parameter of
a model saved with ``half_weights``, as the bundled one) are stored as float16 initialisers with
a ``Cast`` to float32 after each, losslessly halving the file; ONNX Runtime folds the casts and
fuses the BatchNorms when it creates a session. Metadata: :data:`~sevnav.perception.
onnx_backend.METADATA_KEYS`.

Needs torch and the ``onnx`` package (the ``export`` extra); running the file needs neither.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import io
import json
import os
import tempfile
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sevnav.errors import InputError
from sevnav.perception.model import SegNet
from sevnav.perception.onnx_backend import FORMAT, FORMAT_VERSION, INPUT_NAME, OUTPUT_NAME

__all__ = ["OPSET", "export_model_file", "export_onnx"]

OPSET = 17
"""ONNX opset the exporter writes."""

_HALF_MIN_ELEMENTS = 16
"""Smaller float32 initialisers stay float32 (a Cast node costs more than it saves)."""


def _const(g: Any, value: Any) -> Any:
    return g.op("Constant", value_t=torch.tensor(value, dtype=torch.int64))


def _plane_offsets(g: Any, x: Any, plane: int) -> tuple[Any, Any]:
    """``(offsets, nc)``: ``(n·C + c)·plane`` as an ``(N, C, 1, 1)`` int64 tensor, and [N, C]."""
    nc = g.op("Slice", g.op("Shape", x), _const(g, [0]), _const(g, [2]))
    planes = g.op("Squeeze", g.op("ReduceProd", nc, keepdims_i=1))  # N·C
    offsets = g.op("Mul", g.op("Range", _const(g, 0), planes, _const(g, 1)), _const(g, plane))
    offsets = g.op("Reshape", offsets, g.op("Concat", nc, _const(g, [1, 1]), axis_i=0))
    return offsets, nc


def _max_unpool2d_symbolic(g: Any, x: Any, indices: Any, output_size: Any) -> Any:
    """ONNX for ``aten::max_unpool2d(x, indices, output_size)``: per-plane → flat indices."""
    from torch.onnx import symbolic_helper

    h, w = (int(v) for v in symbolic_helper._get_const(output_size, "is", "output_size"))
    offsets, nc = _plane_offsets(g, x, h * w)
    flat = g.op("Add", indices, offsets)  # (N, C, h', w') + (N, C, 1, 1)
    shape = g.op("Concat", nc, _const(g, [h, w]), axis_i=0)
    return g.op("MaxUnpool", x, flat, shape, kernel_shape_i=[2, 2], strides_i=[2, 2])


def _max_pool2d_with_indices_symbolic(
    g: Any, x: Any, kernel: Any, stride: Any, padding: Any, dilation: Any, ceil_mode: Any
) -> tuple[Any, Any]:
    """ONNX for the model's 2×2/2 ``max_pool2d(..., return_indices=True)``: flat → per plane.

    torch's own symbolic finds each plane's offset with a second, 1×1 ``MaxPool`` over the
    whole input (measured a quarter of the forward time in ONNX Runtime); the offsets are
    ``(n·C + c)·H·W``, computed here from the shape.
    """
    from torch.onnx import symbolic_helper

    args = [symbolic_helper._get_const(v, "is", "pool") for v in (kernel, stride, padding)]
    dil = symbolic_helper._get_const(dilation, "is", "dilation")
    ceil = symbolic_helper._get_const(ceil_mode, "i", "ceil_mode")
    if [list(a) for a in args] != [[2, 2], [2, 2], [0, 0]] or list(dil) != [1, 1] or ceil:
        raise InputError(f"export supports 2x2 max pooling with stride 2 only, got {args}")
    sizes = symbolic_helper._get_tensor_sizes(x)
    if sizes is None or len(sizes) != 4 or sizes[2] is None or sizes[3] is None:
        raise InputError("export needs the pooled tensors' heights and widths known")
    pooled, flat = g.op("MaxPool", x, outputs=2, kernel_shape_i=[2, 2], strides_i=[2, 2])
    offsets, _ = _plane_offsets(g, x, int(sizes[2]) * int(sizes[3]))
    return pooled, g.op("Sub", flat, offsets)


@contextlib.contextmanager
def _symbolics() -> Iterator[None]:
    """The pooling symbolics, registered for one export and removed after."""
    ops: dict[str, Callable[..., Any]] = {
        "aten::max_unpool2d": _max_unpool2d_symbolic,
        "aten::max_pool2d_with_indices": _max_pool2d_with_indices_symbolic,
    }
    for name, fn in ops.items():
        torch.onnx.register_custom_op_symbolic(name, fn, OPSET)
    try:
        yield
    finally:
        for name in ops:
            torch.onnx.unregister_custom_op_symbolic(name, OPSET)


def _half_initialisers(model: Any) -> int:
    """Store float32 initialisers that are exact in float16 as float16 + ``Cast``; how many."""
    import onnx
    from onnx import numpy_helper

    graph = model.graph
    casts = []
    for init in graph.initializer:
        if init.data_type != onnx.TensorProto.FLOAT:
            continue
        value = numpy_helper.to_array(init)
        half = value.astype(np.float16)
        if value.size < _HALF_MIN_ELEMENTS or not np.array_equal(half.astype(np.float32), value):
            continue
        name = init.name
        init.CopyFrom(numpy_helper.from_array(half, f"{name}__fp16"))
        casts.append(
            onnx.helper.make_node("Cast", [f"{name}__fp16"], [name], to=onnx.TensorProto.FLOAT)
        )
    nodes = list(graph.node)
    del graph.node[:]
    graph.node.extend(casts + nodes)
    return len(casts)


def _metadata(
    model: SegNet, input_size: tuple[int, int], temperature: float, meta: dict[str, Any]
) -> dict[str, str]:
    try:
        version = importlib.metadata.version("sevnav")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree
        version = "unknown"
    return {
        "sevnav_format": FORMAT,
        "sevnav_format_version": str(FORMAT_VERSION),
        "sevnav_version": version,
        "input_size": json.dumps(list(input_size)),
        "in_channels": str(model.in_channels),
        "num_classes": str(model.num_classes),
        "temperature": repr(float(temperature)),
        "meta": json.dumps(meta, sort_keys=True),
    }


def export_onnx(
    model: SegNet,
    path: str | os.PathLike[str],
    *,
    input_size: tuple[int, int],
    temperature: float = 1.0,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write ``model`` as a sevnav ONNX file, atomically.

    Args:
        model: A 3-class SegNet (any mode; it is exported in eval mode and left as it was).
        path: Destination; missing parent folders are created.
        input_size: ``(h, w)`` [px] the graph takes (the Segmenter resizes to it).
        temperature: Calibration temperature stored in the metadata.
        meta: Plain-typed (JSON) information stored in the metadata.

    Returns:
        The path written.

    Raises:
        ValueError: Not a 3-class SegNet, bad ``input_size`` or temperature.
        ModuleNotFoundError: The ``onnx`` package is not installed.
    """
    import onnx

    if not isinstance(model, SegNet) or model.num_classes != 3:
        raise InputError(f"export needs a 3-class SegNet, got {type(model).__name__}")
    h, w = (int(v) for v in input_size)
    if min(h, w) < 32:
        raise InputError(f"input_size must be (h, w) >= 32 px, got {tuple(input_size)}")
    if not (np.isfinite(temperature) and temperature > 0):
        raise InputError(f"temperature must be a positive number, got {temperature!r}")
    device = next(model.parameters()).device
    x = torch.zeros(1, model.in_channels, h, w, device=device)
    buffer = io.BytesIO()
    was_training = model.training
    model.eval()
    try:
        with _symbolics(), warnings.catch_warnings(), torch.no_grad():
            # the TorchScript exporter's deprecation notice, and tracer notes on the shape
            # checks of SegNet.forward (constants for a fixed input size, as intended)
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            torch.onnx.export(
                model, (x,), buffer,  # type: ignore[arg-type, unused-ignore] # stubs: paths only
                dynamo=False, opset_version=OPSET,
                do_constant_folding=False, input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
            )  # fmt: skip
    finally:
        model.train(was_training)
    proto = onnx.load_from_string(buffer.getvalue())
    _half_initialisers(proto)
    proto.producer_name = "sevnav"
    for key, value in _metadata(model, (h, w), temperature, dict(meta or {})).items():
        proto.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(proto)
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(proto.SerializeToString())
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return dest


def export_model_file(weights: str | os.PathLike[str] | None, path: str | os.PathLike[str]) -> Path:
    """Export a sevnav torch model file (``save_model``) with its input size and temperature.

    Args:
        weights: The model file; None = the bundled ``default.pt``.
        path: Destination ONNX file.

    Returns:
        The path written.

    Raises:
        FileNotFoundError: No model file (or no bundled model installed).
        ValueError: Not a sevnav model file.
    """
    from sevnav.perception.checkpoint import load_model
    from sevnav.perception.model_files import bundled_model_file

    source = bundled_model_file("torch") if weights is None else Path(weights)
    model, info = load_model(source)
    meta = dict(info.get("meta") or {})
    temperature = float(meta.get("temperature", 1.0))
    h, w = info["config"]["input_size"]
    return export_onnx(model, path, input_size=(h, w), temperature=temperature, meta=meta)
