"""Model files: a plain-typed dict written with ``torch.save``, read with ``weights_only=True``.

File layout (``version`` 1)::

    {"format": "sevnav-segnet", "version": 1,
     "state_dict": {name: tensor},                       # CPU tensors, float32 (or
                                                         # float16 parameters)
     "config": {"num_classes": int, "width": float, "in_channels": int,
                "drop_rate": float, "input_size": [h, w]},
     "meta": {...}}                                      # str/int/float/bool/None, lists, dicts

Only plain types and tensors are stored, so ``torch.load(weights_only=True)`` reads the file
without unpickling arbitrary objects. Writes are atomic (a temporary file in the same folder,
then ``os.replace``), so a crash never leaves a half-written model behind.

Reading validates the config before any model is built: its values must lie in the ranges of
:data:`CONFIG_LIMITS`, and the network it describes (built on PyTorch's ``meta`` device, which
allocates nothing) must have exactly the file's tensor shapes. So a small file whose config
claims a huge network is refused at once instead of allocating gigabytes.
"""

from __future__ import annotations

import math
import os
import pickle
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from sevnav.errors import InputError
from sevnav.perception.model import SegNet

__all__ = ["CONFIG_LIMITS", "FORMAT", "VERSION", "load_model", "save_model"]

FORMAT = "sevnav-segnet"
VERSION = 1
_CONFIG_KEYS = ("num_classes", "width", "in_channels", "input_size")
_PLAIN = (str, int, float, bool, type(None))

CONFIG_LIMITS = {
    "num_classes": (1, 1024),
    "width": (1e-3, 8.0),
    "in_channels": (1, 4),
    "drop_rate": (0.0, 0.999),
    "input_size": (32, 4096),
}
"""Inclusive ranges a model file's config must lie in (``input_size``: each side [px])."""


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
                raise InputError(f"{where} keys must be str, got {key!r}")
            _check_plain(item, f"{where}[{key!r}]")
        return
    raise InputError(
        f"{where} must hold only str/int/float/bool/None, lists and dicts "
        f"(weights_only loading), got {type(value).__name__}"
    )


def _check_size(input_size: Any) -> tuple[int, int]:
    low, high = CONFIG_LIMITS["input_size"]
    if (
        not isinstance(input_size, (tuple, list))
        or len(input_size) != 2
        or not all(isinstance(s, int) and low <= s <= high for s in input_size)
    ):
        raise InputError(
            f"input_size must be (h, w) ints in [{low}, {high}] [px], got {input_size!r}"
        )
    return int(input_size[0]), int(input_size[1])


def _model_args(config: dict[str, Any], path: Path) -> dict[str, Any]:
    """The SegNet arguments of a config, each checked against :data:`CONFIG_LIMITS`."""
    args: dict[str, Any] = {}
    for key, kind in (("num_classes", int), ("width", float), ("in_channels", int)):
        value = config[key]
        low, high = CONFIG_LIMITS[key]
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        ok = ok and (kind is float or float(value).is_integer()) and low <= value <= high
        if not ok:
            raise InputError(
                f"{path} is not a usable sevnav model file: config {key} must be in "
                f"[{low:g}, {high:g}], got {value!r}"
            )
        args[key] = kind(value)
    drop = config.get("drop_rate", 0.5)
    low, high = CONFIG_LIMITS["drop_rate"]
    if not (isinstance(drop, int | float) and low <= drop <= high):
        raise InputError(f"{path}: config drop_rate must be in [{low}, {high}], got {drop!r}")
    args["drop_rate"] = float(drop)
    try:
        _check_size(config["input_size"])
    except InputError as exc:
        raise InputError(f"{path} is not a usable sevnav model file: config {exc}") from None
    return args


def _check_shapes(args: dict[str, Any], state: dict[str, Any], path: Path) -> None:
    """Refuse a config whose network does not have the file's tensor shapes (nothing allocated)."""
    with torch.device("meta"):
        expected = {k: tuple(v.shape) for k, v in SegNet(**args).state_dict().items()}
    found = {k: tuple(v.shape) for k, v in state.items() if isinstance(v, torch.Tensor)}
    if expected != found or len(found) != len(state):
        wrong = sorted(k for k in expected.keys() | state.keys() if expected.get(k) != found.get(k))
        raise InputError(
            f"{path} is not a sevnav model file: its weights do not fit its config "
            f"({len(wrong)} tensors differ, e.g. {wrong[0]!r}: config {expected.get(wrong[0])}, "
            f"file {found.get(wrong[0])})"
        )


def _check_finite(state: Mapping[str, Any], path: Path) -> None:
    """Refuse weights with NaN or infinite values (a damaged file gives NaN probabilities)."""
    bad = sorted(
        name
        for name, tensor in state.items()
        if isinstance(tensor, torch.Tensor)
        and tensor.is_floating_point()
        and not bool(torch.isfinite(tensor).all())
    )
    if bad:
        more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
        raise InputError(
            f"{path} is a damaged model file: tensor {bad[0]!r}{more} holds NaN or infinite values"
        )


def _check_temperature(meta: Any, path: Path) -> None:
    """A recorded temperature (``sevnav calibrate``) must be a finite number > 0."""
    if not isinstance(meta, Mapping) or "temperature" not in meta:
        return
    value = meta["temperature"]
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not (math.isfinite(value) and value > 0)
    ):
        raise InputError(f"{path}: meta temperature must be a finite number > 0, got {value!r}")


def save_model(
    path: str | os.PathLike[str],
    model: SegNet,
    *,
    input_size: tuple[int, int] = (240, 480),
    meta: dict[str, Any] | None = None,
    half_weights: bool = False,
) -> Path:
    """Write a model file atomically.

    Args:
        path: Destination file; missing parent folders are created.
        model: The network; its tensors are stored on the CPU.
        input_size: ``(h, w)`` [px] the model expects (the Segmenter resizes to it).
        meta: Extra plain-typed information (training stage, datasets, epoch, metrics...).
        half_weights: Store the parameters (conv kernels and biases, BatchNorm's affine
            weights) as float16, halving the file; the BatchNorm running statistics stay
            float32 (a variance of raw-pixel activations can pass float16's 65504).
            :func:`load_model` reads either into a float32 model; float16 keeps more mantissa
            than the bf16 the CPU inference runs in.

    Returns:
        The path written.

    Raises:
        ValueError: ``input_size`` is not two ints ≥ 32, ``meta`` holds non-plain values, or
            a parameter does not fit float16 (``half_weights``).
    """
    if not isinstance(model, SegNet):
        raise InputError(f"model must be a SegNet, got {type(model).__name__}")
    h, w = _check_size(input_size)
    meta = dict(meta or {})
    _check_plain(meta, "meta")
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    if half_weights:
        for name, _ in model.named_parameters():
            half = state[name].to(torch.float16)
            if not torch.isfinite(half).all():
                raise InputError(f"parameter {name} does not fit float16 (|value| > 65504)")
            state[name] = half
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "state_dict": state,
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
        raise InputError(
            f"{path} is not a sevnav model file (torch.load failed: {type(exc).__name__})"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise InputError(
            f"{path} is not a sevnav model file (expected format {FORMAT!r}, got {found!r})"
        )
    if payload.get("version") != VERSION:
        raise InputError(
            f"{path} is a sevnav model file of version {payload.get('version')!r}; "
            f"this sevnav reads version {VERSION}"
        )
    config = payload.get("config")
    missing = [k for k in _CONFIG_KEYS if not isinstance(config, dict) or k not in config]
    if missing or not isinstance(payload.get("state_dict"), dict):
        raise InputError(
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
        ValueError: The file is not a sevnav model file, its config lies outside
            :data:`CONFIG_LIMITS`, its weights do not fit its config (checked before any
            model is built), hold NaN or infinite values, or its recorded temperature is not
            a finite number > 0 (:class:`~sevnav.errors.InputError`, naming the file).
    """
    path = Path(path)
    payload = _read(path, map_location)
    args = _model_args(payload["config"], path)
    _check_shapes(args, payload["state_dict"], path)
    _check_finite(payload["state_dict"], path)
    _check_temperature(payload.get("meta"), path)
    try:
        model = SegNet(**args)
        model.load_state_dict(payload["state_dict"], strict=True)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise InputError(
            f"{path} is not a sevnav model file: its weights do not fit its config ({exc})"
        ) from exc
    model.to(map_location).eval()
    info = {k: v for k, v in payload.items() if k != "state_dict"}
    return model, info
