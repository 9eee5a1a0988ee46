"""Files of a training run: resumable state, optimizer carry-over, the metrics log.

A run folder holds::

    best.pt              model file (checkpoint.save_model) of the lowest validation loss
    best_optimizer.pt    optimizer state and epoch of best.pt (stage finetune-lw carries it over)
    last.pt              model file of the last finished epoch
    resume.pt            everything to continue after a kill: model, optimizer, epoch, best
                         validation loss, RNG states of every rank, the metrics history
    metrics.jsonl        one JSON object per finished epoch
    config.json          the resolved training configuration

Every file is written atomically (a temporary file in the same folder, then ``os.replace``), so a
kill leaves the previous version in place; only the epoch in progress is lost. The ``.pt``
files hold only tensors and plain Python values, so ``torch.load(weights_only=True)`` reads them.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sevnav.errors import InputError
from sevnav.files import json_safe

__all__ = [
    "BEST_FILE",
    "CONFIG_FILE",
    "LAST_FILE",
    "METRICS_FILE",
    "RESUME_FILE",
    "capture_rng",
    "load_state",
    "optimizer_file",
    "restore_rng",
    "save_state",
    "write_json_atomic",
    "write_metrics_log",
]

BEST_FILE = "best.pt"
LAST_FILE = "last.pt"
RESUME_FILE = "resume.pt"
METRICS_FILE = "metrics.jsonl"
CONFIG_FILE = "config.json"
STATE_FORMAT = "sevnav-train-state"
STATE_VERSION = 1


def optimizer_file(model_path: str | os.PathLike[str]) -> Path:
    """The optimizer-state file that goes with a model file: ``best.pt`` → ``best_optimizer.pt``."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}_optimizer.pt")


def _write_atomic(path: Path, write: Callable[[Any], None], mode: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_state(path: str | os.PathLike[str], state: dict[str, Any], *, kind: str) -> Path:
    """Write a training-state dict atomically, tagged with its format and ``kind``.

    Args:
        path: Destination file.
        state: Tensors and plain Python values only.
        kind: What the file is (``"resume"`` or ``"optimizer"``); checked on load.

    Returns:
        The path written.
    """
    dest = Path(path)
    payload = {"format": STATE_FORMAT, "version": STATE_VERSION, "kind": kind, **state}
    _write_atomic(dest, lambda f: torch.save(payload, f), "wb")
    return dest


def load_state(path: str | os.PathLike[str], *, kind: str) -> dict[str, Any]:
    """Read a file written by :func:`save_state`.

    Args:
        path: The file.
        kind: The kind it must have.

    Returns:
        The state dict (tensors on the CPU).

    Raises:
        FileNotFoundError: No file at ``path``.
        ValueError: Not a training-state file of this kind and version.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"training state file not found: {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as exc:
        raise InputError(f"{path} is not a sevnav training state file ({exc})") from exc
    if not isinstance(payload, dict) or payload.get("format") != STATE_FORMAT:
        raise InputError(f"{path} is not a sevnav training state file")
    if payload.get("version") != STATE_VERSION or payload.get("kind") != kind:
        raise InputError(
            f"{path} is a training state file of kind {payload.get('kind')!r} version "
            f"{payload.get('version')!r}; expected kind {kind!r} version {STATE_VERSION}"
        )
    return payload


def capture_rng() -> dict[str, Any]:
    """The random states of Python, NumPy's global generator and torch (CPU and CUDA)."""
    state = np.random.get_state()
    assert isinstance(state, tuple)  # the legacy tuple form (the default)
    kind, keys, pos, has_gauss, gauss = state
    return {
        "python": random.getstate(),
        "numpy": [kind, keys.tolist(), int(pos), int(has_gauss), float(gauss)],
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def _as_tuple(value: Any) -> Any:
    return tuple(_as_tuple(v) for v in value) if isinstance(value, (list, tuple)) else value


def restore_rng(state: dict[str, Any]) -> None:
    """Restore states captured by :func:`capture_rng`."""
    random.setstate(_as_tuple(state["python"]))
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, np.asarray(keys, dtype=np.uint32), pos, has_gauss, gauss))
    torch.set_rng_state(state["torch"])
    if state["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON atomically (NaN and infinities become null)."""
    text = json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"
    _write_atomic(Path(path), lambda f: f.write(text), "w")


def write_metrics_log(path: str | os.PathLike[str], history: list[dict[str, Any]]) -> None:
    """Rewrite the metrics log atomically: one JSON object per line and epoch.

    The whole history travels in ``resume.pt``, so the log always matches the resumable state.
    """
    text = "".join(json.dumps(json_safe(row), allow_nan=False) + "\n" for row in history)
    _write_atomic(Path(path), lambda f: f.write(text), "w")
