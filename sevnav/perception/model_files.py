"""The model files a :class:`~sevnav.perception.segmenter.Segmenter` loads, and their backend.

The bundled default model ships as ``weights/default.onnx`` (ONNX Runtime, the default backend)
and ``weights/default.pt`` (torch), the same weights. A file given by path runs on the backend
its kind needs unless one is asked for: ``.pt`` / ``.pth`` (or a ``torch.save`` file) on torch,
anything else on ONNX Runtime; the bundled model on a non-CPU device runs on torch. Imports
neither torch nor onnxruntime.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
import logging
from pathlib import Path
from typing import Any

from sevnav.errors import InputError

__all__ = ["BACKENDS", "bundled_model_file", "is_torch_file", "resolve_backend"]

_log = logging.getLogger(__name__)

BACKENDS: tuple[str, ...] = ("onnxruntime", "torch")
"""Inference backends; the first is the default."""

_BUNDLED_DIR = "weights"
_BUNDLED_NAMES = {"onnxruntime": "default.onnx", "torch": "default.pt"}


def bundled_model_file(backend: str = "onnxruntime") -> Path:
    """The bundled default model's file for a backend (``default.onnx`` or ``default.pt``).

    Raises:
        ValueError: Unknown backend.
        FileNotFoundError: That file is not installed.
    """
    name = _BUNDLED_NAMES.get(backend)
    if name is None:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    resource = importlib.resources.files("sevnav.perception") / _BUNDLED_DIR / name
    if not resource.is_file():
        raise FileNotFoundError(
            f"no bundled model is installed (sevnav/perception/{_BUNDLED_DIR}/{name} "
            "is missing); pass a weights file: Segmenter.load(path) or --weights FILE"
        )
    return Path(str(resource))


def is_torch_file(path: Path) -> bool:
    """Whether ``path`` is a torch model file: by suffix (``.pt``, ``.pth`` / ``.onnx``).

    Other names are judged by their first bytes (a ``torch.save`` zip or a legacy pickle).
    """
    suffix = path.suffix.lower()
    if suffix in (".pt", ".pth", ".onnx"):
        return suffix != ".onnx"
    try:
        with path.open("rb") as f:
            head = f.read(4)
    except OSError:
        return False
    return head.startswith(b"PK") or head[:1] == b"\x80"


def resolve_backend(path: Path | None, backend: str | None, device: Any) -> str:
    """The backend to load ``path`` (None: the bundled model) with; see the module docstring.

    Raises:
        ValueError: An unknown backend, or one that cannot run the file or the device.
    """
    if backend is not None and backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    on_cpu = str(device) == "cpu"
    asked = backend is not None
    if backend is None:
        torch_file = path is not None and is_torch_file(path)
        bundled_on_gpu = path is None and not on_cpu  # the bundled model has a torch file
        backend = "torch" if torch_file or bundled_on_gpu else "onnxruntime"
    if backend == "onnxruntime" and importlib.util.find_spec("onnxruntime") is None:
        if path is None and not asked:  # the bundled model ships for torch as well
            _log.warning("onnxruntime is not installed; the bundled model runs on torch")
            return "torch"
        raise InputError(
            f"{path or 'the onnxruntime backend'} needs the onnxruntime package (a sevnav "
            "dependency): pip install onnxruntime"
        )
    if backend == "onnxruntime":
        if not on_cpu:
            raise InputError(f"the onnxruntime backend runs on the CPU, got device {device!r}")
        if path is not None and is_torch_file(path):
            raise InputError(
                f"{path} is a torch model file; onnxruntime runs ONNX files: write one with "
                f"`sevnav export --weights {path} --out MODEL.onnx`, or use the torch backend"
            )
    elif path is not None and path.exists() and not is_torch_file(path):
        raise InputError(
            f"{path} is not a torch model file (an ONNX file?); the torch backend reads the "
            "files save_model writes: use the onnxruntime backend for ONNX files"
        )
    return backend
