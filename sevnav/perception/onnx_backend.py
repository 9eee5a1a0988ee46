"""The ONNX Runtime inference backend: a sevnav ONNX model file run without torch.

A file written by :func:`sevnav.perception.onnx_export.export_onnx` (``sevnav export``) holds
the SegNet's graph (input ``image``: ``(N, C, h, w)`` float32 raw 0..255 pixel values, the batch
dynamic, ``(h, w)`` fixed; output ``logits``: ``(N, 3, h, w)`` float32) and, in its
``metadata_props``, what inference needs beside the graph: :data:`METADATA_KEYS`.

Weights that are exact in float16 (all parameters of the bundled model, which was saved with
``half_weights``) are stored as float16 initialisers, each followed by a ``Cast`` to float32;
ONNX Runtime folds those casts when it creates the session, so the model computes in float32
and the file is half the size.

This module imports ``onnxruntime`` only inside :meth:`OnnxModel.load` (0.2 s), and never
torch. Sessions run on the CPU provider; creating one changes no process-wide state.
"""

from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

__all__ = ["FORMAT", "FORMAT_VERSION", "METADATA_KEYS", "OnnxModel"]

_log = logging.getLogger(__name__)

FORMAT = "sevnav-segnet-onnx"
FORMAT_VERSION = 1
INPUT_NAME = "image"
OUTPUT_NAME = "logits"
METADATA_KEYS = (
    "sevnav_format",  # FORMAT
    "sevnav_format_version",  # FORMAT_VERSION
    "sevnav_version",  # the sevnav that wrote the file
    "input_size",  # JSON [h, w] [px]
    "in_channels",  # 1 (gray) or 3 (RGB)
    "num_classes",  # 3
    "temperature",  # calibration temperature (1 if the model file had none)
    "meta",  # JSON: the torch model file's own meta (training stage, datasets, ...)
)
"""Keys of a sevnav ONNX file's ``metadata_props`` (all values are strings)."""

_ORT_ERRORS = ("Fail", "InvalidArgument", "InvalidGraph", "InvalidProtobuf", "NoSuchFile")


def _runtime_errors() -> tuple[type[BaseException], ...]:
    """The exception types of onnxruntime for a file it cannot load (they derive from Exception)."""
    from onnxruntime.capi import onnxruntime_pybind11_state as state

    found = tuple(getattr(state, name) for name in _ORT_ERRORS if hasattr(state, name))
    return (*found, RuntimeError)


def _parse(path: Path, props: dict[str, str]) -> dict[str, Any]:
    """The checked metadata of a sevnav ONNX file."""
    if props.get("sevnav_format") != FORMAT:
        raise InputError(
            f"{path} is not a sevnav ONNX model (metadata sevnav_format: expected {FORMAT!r}, "
            f"got {props.get('sevnav_format')!r}); write one with `sevnav export`"
        )
    if props.get("sevnav_format_version") != str(FORMAT_VERSION):
        raise InputError(
            f"{path} is a sevnav ONNX model of format version "
            f"{props.get('sevnav_format_version')!r}; this sevnav reads version {FORMAT_VERSION}"
        )
    try:
        size = json.loads(props["input_size"])
        in_channels = int(props["in_channels"])
        num_classes = int(props["num_classes"])
        temperature = float(props["temperature"])
        meta = json.loads(props.get("meta", "{}"))
    except (KeyError, ValueError, TypeError) as exc:
        raise InputError(
            f"{path}: unreadable sevnav metadata ({type(exc).__name__}: {exc})"
        ) from None
    ok_size = isinstance(size, list) and len(size) == 2 and all(isinstance(s, int) for s in size)
    if not ok_size or min(size) < 32:
        raise InputError(f"{path}: metadata input_size must be [h, w] >= 32 px, got {size!r}")
    if in_channels not in (1, 3) or num_classes != 3:
        raise InputError(
            f"{path}: a Segmenter needs 3 classes and 1 or 3 input channels, got "
            f"num_classes={num_classes}, in_channels={in_channels}"
        )
    if not (math.isfinite(temperature) and temperature > 0):
        raise InputError(f"{path}: metadata temperature must be > 0, got {temperature!r}")
    return {
        "input_size": (size[0], size[1]),
        "in_channels": in_channels,
        "num_classes": num_classes,
        "temperature": temperature,
        "meta": meta if isinstance(meta, dict) else {},
        "sevnav_version": props.get("sevnav_version"),
    }


class OnnxModel:
    """A sevnav ONNX model in an ONNX Runtime session (CPU).

    Attributes:
        name: ``"onnxruntime"`` (the backend's name).
        path: The file it was loaded from.
        input_size: ``(h, w)`` [px] the graph takes.
        in_channels: 1 (gray) or 3 (RGB).
        num_classes: Output channels (3).
        temperature: The calibration temperature stored in the file.
        meta: The torch model file's meta, as exported.
        threads: Intra-op threads of the session (0 = ONNX Runtime's default, one per core).
    """

    name = "onnxruntime"
    device = "cpu"
    bf16 = False

    def __init__(self, session: Any, path: Path, info: dict[str, Any], threads: int) -> None:
        """Wrap a session; use :meth:`load`."""
        self._session = session
        self.path = path
        self.input_size: tuple[int, int] = info["input_size"]
        self.in_channels: int = info["in_channels"]
        self.num_classes: int = info["num_classes"]
        self.temperature: float = info["temperature"]
        self.meta: dict[str, Any] = info["meta"]
        self.threads = threads

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, threads: int | None = None) -> OnnxModel:
        """Create a session for a sevnav ONNX file.

        Args:
            path: A file written by ``sevnav export``.
            threads: Intra-op threads. None: the count :func:`~sevnav.perception.runtime.
                configure_runtime` set up, if it was called, else ONNX Runtime's default (one
                per physical core). Idle worker threads sleep instead of spinning.

        Returns:
            The model.

        Raises:
            FileNotFoundError: No file at ``path``.
            ValueError: Not an ONNX file ONNX Runtime can load, or not a sevnav one (its
                metadata), or a graph whose input or output does not match the metadata.
        """
        import onnxruntime as ort

        from sevnav.perception.runtime import configured_threads

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"model file not found: {path}")
        options = ort.SessionOptions()
        n = configured_threads() if threads is None else threads
        if n is not None:
            if not isinstance(n, int) or n < 0:
                raise InputError(f"threads must be an int >= 0 or None, got {n!r}")
            options.intra_op_num_threads = n
        options.inter_op_num_threads = 1
        # Waiting threads sleep rather than spin: on a shared machine a spinning worker holds a
        # core another process wants (as GOMP_SPINCOUNT for torch, sevnav.perception.runtime);
        # measured the same idle speed, less CPU time and a shorter tail under load.
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        options.log_severity_level = 3  # errors only; warnings are logged on ONNX Runtime's side
        try:
            session = ort.InferenceSession(
                str(path), sess_options=options, providers=["CPUExecutionProvider"]
            )
        except _runtime_errors() as exc:
            raise InputError(
                f"{path} is not an ONNX model ONNX Runtime can load ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0][:200]})"
            ) from None
        info = _parse(path, dict(session.get_modelmeta().custom_metadata_map))
        inputs, outputs = session.get_inputs(), session.get_outputs()
        h, w = info["input_size"]
        shape = list(inputs[0].shape) if len(inputs) == 1 else None
        expected = [info["in_channels"], h, w]
        if shape is None or shape[1:] != expected or outputs[0].name != OUTPUT_NAME:
            raise InputError(
                f"{path}: its graph does not fit its metadata (input {shape}, expected "
                f"[N, {info['in_channels']}, {h}, {w}]; output {outputs[0].name!r})"
            )
        model = cls(session, path, info, n or 0)
        _log.debug("onnxruntime session for %s: %s", path, model)
        return model

    def __repr__(self) -> str:
        return (
            f"OnnxModel(path={str(self.path)!r}, input_size={self.input_size}, "
            f"in_channels={self.in_channels}, temperature={self.temperature:g})"
        )

    def describe(self) -> str:
        """A short description for ``repr``."""
        return f"onnx={self.path.name}"

    def run(self, x: NDArray[np.float32]) -> NDArray[np.float32]:
        """Logits of a float batch.

        Args:
            x: ``(N, C, h, w)`` float32 raw 0..255 pixel values at :attr:`input_size`.

        Returns:
            ``(N, 3, h, w)`` float32 logits.
        """
        out = self._session.run([OUTPUT_NAME], {INPUT_NAME: x})[0]
        return np.asarray(out, dtype=np.float32)

    def logits(self, batch: NDArray[np.uint8]) -> NDArray[np.float32]:
        """Logits of a prepared uint8 batch ``(N, C, h, w)`` → ``(N, 3, h, w)`` float32."""
        return self.run(np.ascontiguousarray(batch, dtype=np.float32))

    def sampled_probs(
        self, batch: NDArray[np.uint8], samples: int, temperature: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """MC dropout is not in the exported graph (dropout is exported in eval mode).

        Raises:
            ValueError: Always: MC dropout runs on torch.
        """
        raise InputError(
            "MC dropout (samples > 0) runs on the torch backend: "
            "Segmenter.load(..., backend='torch')"
        )
