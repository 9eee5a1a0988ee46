"""Model files: a plain-typed dict written with ``torch.save``, read with ``weights_only=True``.

File layout (``version`` 1)::

    {"format": "sevnav-segnet", "version": 1,
     "state_dict": {name: tensor},                       # CPU tensors
     "config": {"num_classes": int, "width": float, "in_channels": int,
                "drop_rate": float, "input_size": [h, w]},
     "meta": {...}}                                      # str/int/float/bool/None, lists, dicts

Only plain types and tensors are stored, so ``torch.load(weights_only=True)`` reads the file
without unpickling arbitrary objects. Writes are atomic (a temporary file in the same folder,
then ``os.replace``), so a crash never leaves a half-written model behind.
"""

from __future__ import annotations

import os
import pickle
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from sevnav.perception.model import SegNet

__all__ = ["FORMAT", "VERSION", "load_model", "save_model"]

FORMAT = "sevnav-segnet"
VERSION = 1
_CONFIG_KEYS = ("num_classes", "width", "in_channels", "input_size")
_PLAIN = (str, int, float, bool, type(None))


def _check_plain(value: Any, where: str) -> None:
    if isinstance(value, _PLAIN):
        return
    if isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_plain(item, f"{where}[{i}]")
        return
    if isinstance(value, Mapping):
        for key, item in value.items():
            if not isinstance(key, str):
                raise ValueError(f"{where} keys must be str, got {key!r}")
            _check_plain(item, f"{where}[{key!r}]")
        return
    raise ValueError(
        f"{where} must hold only str/int/float/bool/None, lists and dicts "
        f"(weights_only loading), got {type(value).__name__}"
    )


def _check_size(input_size: Any) -> tuple[int, int]:
    if (
        not isinstance(input_size, (tuple, list))
        or len(input_size) != 2
        or not all(isinstance(s, int) and s >= 32 for s in input_size)
    ):
        raise ValueError(f"input_size must be (h, w) ints >= 32 [px], got {input_size!r}")
    return int(input_size[0]), int(input_size[1])


def save_model(
    path: str | os.PathLike[str],
    model: SegNet,
    *,
    input_size: tuple[int, int] = (240, 480),
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write a model file atomically.

    Args:
        path: Destination file; missing parent folders are created.
        model: The network; its tensors are stored on the CPU.
        input_size: ``(h, w)`` [px] the model expects (the Segmenter resizes to it).
        meta: Extra plain-typed information (training stage, datasets, epoch, metrics...).

    Returns:
        The path written.

    Raises:
        ValueError: ``input_size`` is not two ints ≥ 32, or ``meta`` holds non-plain values.
    """
    if not isinstance(model, SegNet):
        raise ValueError(f"model must be a SegNet, got {type(model).__name__}")
    h, w = _check_size(input_size)
    meta = dict(meta or {})
    _check_plain(meta, "meta")
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "config": {
            "num_classes": model.num_classes,
            "width": model.width,
            "in_channels": model.in_channels,
            "drop_rate": model.drop_rate,
            "input_size": [h, w],
        },
        "meta": meta,
    }
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return dest


def _read(path: Path, map_location: str | torch.device) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as exc:
        raise ValueError(
            f"{path} is not a sevnav model file (torch.load failed: {type(exc).__name__})"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(
            f"{path} is not a sevnav model file (expected format {FORMAT!r}, got {found!r})"
        )
    if payload.get("version") != VERSION:
        raise ValueError(
            f"{path} is a sevnav model file of version {payload.get('version')!r}; "
            f"this sevnav reads version {VERSION}"
        )
    config = payload.get("config")
    missing = [k for k in _CONFIG_KEYS if not isinstance(config, dict) or k not in config]
    if missing or not isinstance(payload.get("state_dict"), dict):
        raise ValueError(
            f"{path} is not a sevnav model file (config keys missing: {missing}, "
            f"state_dict present: {isinstance(payload.get('state_dict'), dict)})"
        )
    return payload


def load_model(
    path: str | os.PathLike[str], map_location: str | torch.device = "cpu"
) -> tuple[SegNet, dict[str, Any]]:
    """Read a model file written by :func:`save_model`.

    Args:
        path: The model file.
        map_location: Device the tensors (and so the model) are loaded onto.

    Returns:
        ``(model, info)``: the model in eval mode, and the file's dict without ``state_dict``
        (``format``, ``version``, ``config`` with ``input_size`` as ``[h, w]``, ``meta``).

    Raises:
        FileNotFoundError: No file at ``path``.
        ValueError: The file is not a sevnav model file, or its weights do not fit its config.
    """
    path = Path(path)
    payload = _read(path, map_location)
    config = payload["config"]
    try:
        model = SegNet(
            num_classes=int(config["num_classes"]),
            width=float(config["width"]),
            in_channels=int(config["in_channels"]),
            drop_rate=float(config.get("drop_rate", 0.5)),
        )
        _check_size(config["input_size"])
        model.load_state_dict(payload["state_dict"], strict=True)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise ValueError(
            f"{path} is not a sevnav model file: its weights do not fit its config ({exc})"
        ) from exc
    model.to(map_location).eval()
    info = {k: v for k, v in payload.items() if k != "state_dict"}
    return model, info
