"""Driveability inference: image in, per-pixel probabilities over the 3 levels out.

:class:`Segmenter` does everything inference needs in one place: colour conversion, resizing
to the model's input size (bilinear, aspect not kept, as the paper) and back, the softmax with
the calibration temperature, and optional MC dropout. The network runs on one of two backends:

* ``"onnxruntime"`` (the default for the bundled model and ``.onnx`` files): an ONNX Runtime
  session (:mod:`sevnav.perception.onnx_backend`); imports no torch, so a one-pass program
  starts in a fraction of a second.
* ``"torch"`` (sevnav ``.pt`` model files, training, calibration, MC dropout): the SegNet in
  eval mode under ``torch.inference_mode()`` (:mod:`sevnav.perception.torch_backend`); its
  train/eval flags are restored after every call, so inference never leaves a side effect.

This module imports neither torch nor onnxruntime itself: the backend's module is imported
when a model is loaded or wrapped.

Convention:
    Probabilities are ordered [impossible, possible, preferable] (levels 1, 2, 3); sizes are
    ``(h, w)``; images are ``(H, W, 3)`` uint8 RGB or ``(H, W)`` uint8 gray.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.levels import expected_driveability
from sevnav.perception.model_files import BACKENDS, bundled_model_file, resolve_backend

if TYPE_CHECKING:
    import torch

    from sevnav.perception.model import SegNet
    from sevnav.perception.onnx_backend import OnnxModel
    from sevnav.perception.torch_backend import TorchBackend

__all__ = ["BACKENDS", "Driveability", "Segmenter", "bundled_model_file"]


class _Engine(Protocol):
    """What a backend does for the segmenter (``TorchBackend``, ``OnnxModel``)."""

    name: str
    in_channels: int
    bf16: bool

    def logits(self, batch: NDArray[np.uint8]) -> NDArray[np.float32]: ...

    def sampled_probs(
        self, batch: NDArray[np.uint8], samples: int, temperature: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]: ...

    def describe(self) -> str: ...


@dataclass(frozen=True, eq=False)
class Driveability:
    """Per-pixel driveability of one image, at the image's own size ``(H, W)``.

    Attributes:
        probs: ``(3, H, W)`` float32 probabilities [impossible, possible, preferable]; they sum
            to 1 per pixel (the MC mean when sampled).
        levels: ``(H, W)`` uint8 argmax level in {1, 2, 3}.
        expected: ``(H, W)`` float32 expected driveability ``Σ r·p`` in [1, 3].
        variance: ``(3, H, W)`` float32 MC-dropout variance of the probabilities (≥ 0), or
            None without sampling.
    """

    probs: NDArray[np.float32]
    levels: NDArray[np.uint8]
    expected: NDArray[np.float32]
    variance: NDArray[np.float32] | None = None

    @property
    def std(self) -> NDArray[np.float32] | None:
        """``(3, H, W)`` float32 MC-dropout standard deviation of the probabilities, or None.

        What ``sevnav.costmap.cautious_probs`` takes with :attr:`probs` for a cautious costmap.
        """
        return None if self.variance is None else np.sqrt(self.variance)


def _checked_temperature(temperature: float) -> float:
    """``temperature`` as a float, or an InputError when it is not a finite number > 0."""
    if not (math.isfinite(temperature) and temperature > 0):
        raise InputError(f"temperature must be a positive number, got {temperature!r}")
    return float(temperature)


def _check_image(image: object, index: int) -> NDArray[np.uint8]:
    if not isinstance(image, np.ndarray):
        raise InputError(f"image {index} must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise InputError(f"image {index} must be uint8, got dtype {image.dtype}")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise InputError(
            f"image {index} must be (H, W, 3) RGB or (H, W) gray, got shape {image.shape}"
        )
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"image {index} is empty, got shape {image.shape}")
    return image


def _softmax(logits: NDArray[np.float32], temperature: float) -> NDArray[np.float32]:
    """Softmax over axis 1 of ``(N, 3, h, w)`` logits divided by ``temperature``; float32."""
    z = np.array(logits, dtype=np.float32) / np.float32(temperature)
    z -= z.max(axis=1, keepdims=True)
    np.exp(z, out=z)
    z /= z.sum(axis=1, keepdims=True)
    return z


class Segmenter:
    """A segmentation model wrapped for inference on images of any size.

    Attributes:
        backend: ``"onnxruntime"`` or ``"torch"``.
        model: The network the backend runs: a :class:`~sevnav.perception.model.SegNet` (torch;
            on the CPU its weights are in ``channels_last`` memory format, values unchanged,
            measured faster: the model passed in when it already is, else a private converted
            copy, so the caller's model is never changed) or an
            :class:`~sevnav.perception.onnx_backend.OnnxModel` (onnxruntime).
        input_size: ``(h, w)`` [px] the model runs at.
        in_channels: 1 (images converted to gray) or 3 (RGB).
        device: Where the model runs (torch's device; ``"cpu"`` for onnxruntime).
        bf16: Whether the forward pass runs under bf16 autocast (torch only).
        batch_size: Images per forward pass in :meth:`predict_batch`.
        temperature: Logits are divided by it before the softmax.
    """

    def __init__(
        self,
        model: SegNet | OnnxModel,
        input_size: tuple[int, int] | None = None,
        *,
        bf16: bool | None = None,
        batch_size: int = 8,
        temperature: float | None = None,
        _copy_model: bool = True,
    ) -> None:
        """Wrap a model; see :meth:`from_model`."""
        from sevnav.perception.onnx_backend import OnnxModel  # torch-free, onnxruntime lazily

        engine: _Engine
        self._torch: TorchBackend | None = None
        if isinstance(model, OnnxModel):
            if input_size is not None and tuple(input_size) != model.input_size:
                raise InputError(
                    f"an ONNX model runs at its own input size {model.input_size}, "
                    f"got input_size={tuple(input_size)}"
                )
            input_size = model.input_size
            temperature = model.temperature if temperature is None else temperature
            engine = model
            self.model: Any = model
            self.device: Any = "cpu"
        else:
            from sevnav.perception.torch_backend import TorchBackend  # imports torch

            engine = self._torch = TorchBackend(model, bf16=bf16, copy_model=_copy_model)
            self.model = self._torch.model
            self.device = self._torch.device
            input_size = (240, 480) if input_size is None else input_size
            temperature = 1.0 if temperature is None else temperature
        if len(input_size) != 2 or min(input_size) < 32:
            raise InputError(f"input_size must be (h, w) >= 32 px, got {tuple(input_size)}")
        if not isinstance(batch_size, int) or batch_size < 1:
            raise InputError(f"batch_size must be a positive int, got {batch_size!r}")
        self.temperature = _checked_temperature(temperature)
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.in_channels = engine.in_channels
        self.batch_size = batch_size
        self.bf16 = engine.bf16
        self.backend = engine.name
        self._engine = engine

    @classmethod
    def from_model(
        cls,
        model: SegNet | OnnxModel,
        input_size: tuple[int, int] | None = None,
        *,
        bf16: bool | None = None,
        batch_size: int = 8,
        temperature: float | None = None,
    ) -> Segmenter:
        """Wrap an in-memory model (e.g. during training or in tests).

        Args:
            model: A 3-class SegNet with 1 or 3 input channels, on any device (torch), or an
                :class:`~sevnav.perception.onnx_backend.OnnxModel` (onnxruntime).
            input_size: ``(h, w)`` [px] images are resized to. None: (240, 480) for a SegNet;
                an ONNX model's own (the only one it takes).
            bf16: bf16 autocast (torch). None: on for CPUs with native bf16 (AVX512-BF16 /
                AMX), where it was measured 1.5–4.6× faster, with levels agreeing on 99.4 % of
                the pixels of real frames for a trained model (docs/benchmarks.md); off
                elsewhere. False: exact fp32.
            batch_size: Images per forward pass in :meth:`predict_batch`.
            temperature: Logits are divided by it before the softmax (temperature scaling,
                :mod:`sevnav.perception.calibration`); it never changes the argmax at the
                model's input size (resizing back to the image may move a few boundary pixels).
                None: 1 for a SegNet, the ONNX file's calibrated one.

        Returns:
            The segmenter. A SegNet is shared when it needs no conversion (not on the CPU, or
            already ``channels_last``); otherwise a ``channels_last`` copy (same values, faster
            convolutions) is wrapped, so the model passed in is never changed.

        Raises:
            ValueError: Not a 3-class SegNet, bad ``input_size`` or ``batch_size``.
        """
        return cls(model, input_size, bf16=bf16, batch_size=batch_size, temperature=temperature)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str] | None = None,
        *,
        backend: str | None = None,
        device: str | torch.device = "cpu",
        bf16: bool | None = None,
    ) -> Segmenter:
        """Load a model file (never downloads anything).

        Loading changes no process-wide state (threads, allocator, OpenMP): a program that
        runs the model makes the one runtime call
        :func:`sevnav.perception.runtime.configure_runtime` itself, as the CLI does.

        Args:
            path: A sevnav ONNX file (``sevnav export``) or torch model file (``save_model``);
                None = the bundled default model (``sevnav/perception/weights/default.onnx``
                for onnxruntime, ``default.pt`` for torch: the same network).
            backend: ``"onnxruntime"`` or ``"torch"``. None: onnxruntime, except for a torch
                model file or a device other than the CPU (torch). MC dropout
                (``predict(..., samples > 0)``) needs torch.
            device: Device to run on (torch; onnxruntime runs on the CPU).
            bf16: bf16 autocast (torch); see :meth:`from_model`.

        Returns:
            The segmenter, at the model file's input size, with the file's calibrated
            temperature (written by ``sevnav calibrate``; 1 if none).

        Raises:
            FileNotFoundError: No file at ``path``, or no bundled model installed.
            ValueError: The file is not a sevnav model file of the backend's kind, or not a
                3-class model; an unknown backend.
        """
        given = None if path is None else Path(path)
        if given is not None and not given.is_file():
            raise FileNotFoundError(f"model file not found: {given}")
        chosen = resolve_backend(given, backend, device)
        weights = bundled_model_file(chosen) if given is None else given
        if chosen == "onnxruntime":
            from sevnav.perception.onnx_backend import OnnxModel

            return cls(OnnxModel.load(weights))
        from sevnav.perception.checkpoint import load_model

        model, info = load_model(weights, map_location=device)
        h, w = info["config"]["input_size"]
        temperature = float((info.get("meta") or {}).get("temperature", 1.0))
        # our own copy: converted in place
        return cls(model, (h, w), bf16=bf16, temperature=temperature, _copy_model=False)

    def __repr__(self) -> str:
        return (
            f"Segmenter(backend={self.backend}, {self._engine.describe()}, "
            f"in_channels={self.in_channels}, input_size={self.input_size}, "
            f"temperature={self.temperature:g})"
        )

    def predict(self, image: NDArray[np.uint8], samples: int = 0) -> Driveability:
        """Driveability of one image.

        Args:
            image: ``(H, W, 3)`` uint8 RGB or ``(H, W)`` uint8 gray, any size.
            samples: 0 = one deterministic pass; K > 0 = MC dropout with K samples (torch
                backend only: dropout layers sampling, BatchNorm in eval; torch's global RNG),
                giving mean probabilities and their variance. The layers before the first
                dropout run once; only the rest runs K times, on the K copies batched (K = 8
                costs about 3.6–3.9 one passes on 2 CPU cores,
                ``benchmarks/bench_mc_dropout.py``).

        Returns:
            The result at the image's size.

        Raises:
            ValueError: Wrong type, dtype, rank, channel count, an empty image,
                ``samples < 0``, or ``samples > 0`` on the onnxruntime backend.
        """
        return self.predict_batch([image], samples=samples)[0]

    def predict_batch(
        self, images: Sequence[NDArray[np.uint8]], samples: int = 0
    ) -> list[Driveability]:
        """Driveability of several images (sizes may differ), batched through the model.

        Args:
            images: Images as in :meth:`predict`.
            samples: As in :meth:`predict`.

        Returns:
            One result per image, in order, each at its image's size.

        Raises:
            ValueError: As in :meth:`predict`; the message names the image's index.
        """
        if not isinstance(samples, int) or samples < 0:
            raise InputError(f"samples must be an int >= 0, got {samples!r}")
        if samples > 0 and self.backend != "torch":
            raise InputError(
                "MC dropout (samples > 0) runs on the torch backend: "
                "Segmenter.load(..., backend='torch')"
            )
        checked = [_check_image(im, i) for i, im in enumerate(images)]
        results: list[Driveability] = []
        for start in range(0, len(checked), self.batch_size):
            chunk = checked[start : start + self.batch_size]
            batch = np.stack([self._prepare(im) for im in chunk])
            if samples == 0:
                mean, var = _softmax(self._engine.logits(batch), self.temperature), None
            else:
                mean, var = self._engine.sampled_probs(batch, samples, self.temperature)
            for i, im in enumerate(chunk):
                variance = None if var is None else var[i]
                results.append(self._to_image_size(mean[i], variance, im.shape[:2]))
        return results

    def logits(self, image: NDArray[np.uint8]) -> NDArray[np.float32]:
        """Raw logits of one image at the model's input size (no temperature, no resizing back).

        Args:
            image: As in :meth:`predict`.

        Returns:
            ``(3, h, w)`` float32 with ``(h, w) = input_size``.
        """
        batch = self._prepare(_check_image(image, 0))[None]
        return self._engine.logits(batch)[0]

    def from_logits(
        self,
        logits: NDArray[np.float32],
        image_size: tuple[int, int],
        temperature: float | None = None,
    ) -> Driveability:
        """The result :meth:`predict` gives for an image whose raw logits are ``logits``.

        ``predict(image)`` equals ``from_logits(logits(image), image.shape[:2])`` (one pass);
        with another ``temperature`` it is what the model would give calibrated at that
        temperature, without running the network again.

        Args:
            logits: ``(3, h, w)`` raw logits at the model's input size (:meth:`logits`).
            image_size: ``(H, W)`` [px] of the result.
            temperature: Divides the logits before the softmax; None = :attr:`temperature`.

        Returns:
            The result at ``image_size``.

        Raises:
            ValueError: ``logits`` not of shape ``(3, *input_size)``, a bad size or
                temperature.
        """
        z = np.asarray(logits, dtype=np.float32)
        if z.shape != (3, *self.input_size):
            raise InputError(f"logits must have shape (3, {self.input_size[0]}, "
                             f"{self.input_size[1]}), got {z.shape}")  # fmt: skip
        size = tuple(int(v) for v in image_size)
        if len(size) != 2 or min(size) < 1:
            raise InputError(f"image_size must be (H, W) >= 1 px, got {image_size!r}")
        t = self.temperature if temperature is None else _checked_temperature(temperature)
        probs = _softmax(z[None], t)[0]
        return self._to_image_size(probs, None, (size[0], size[1]))

    def _prepare(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """To the model's channels and input size: ``(C, h, w)`` uint8."""
        if self.in_channels == 1 and image.ndim == 3:
            image = np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.uint8)
        elif self.in_channels == 3 and image.ndim == 2:
            image = np.asarray(cv2.cvtColor(image, cv2.COLOR_GRAY2RGB), dtype=np.uint8)
        h, w = self.input_size
        if image.shape[:2] != (h, w):
            resized = cv2.resize(image, (w, h), interpolation=cv2.INTER_LINEAR)
            image = np.asarray(resized, dtype=np.uint8)
        return image[None] if image.ndim == 2 else np.ascontiguousarray(image.transpose(2, 0, 1))

    def _to_tensor(self, batch: NDArray[np.uint8]) -> torch.Tensor:
        """``(N, C, h, w)`` uint8 → float32 tensor on the model's device (torch backend)."""
        if self._torch is None:
            raise InputError("this needs the torch backend: Segmenter.load(..., backend='torch')")
        return self._torch.to_tensor(batch)

    def _to_image_size(
        self,
        probs: NDArray[np.float32],
        variance: NDArray[np.float32] | None,
        size: tuple[int, int],
    ) -> Driveability:
        probs = _resize_channels(probs, size)
        np.maximum(probs, 0.0, out=probs)
        p1, p2, p3 = probs
        total = p1 + p2 + p3
        for p in probs:
            p /= total
        if variance is not None:
            variance = _resize_channels(variance, size)
            np.maximum(variance, 0.0, out=variance)
        # argmax + 1 with argmax's tie rule (the first maximum wins), without a strided reduction
        levels = np.where(p2 > p1, np.uint8(2), np.uint8(1))
        levels[p3 > np.maximum(p1, p2)] = 3
        expected = expected_driveability(probs)
        np.clip(expected, 1.0, 3.0, out=expected)
        return Driveability(probs=probs, levels=levels, expected=expected, variance=variance)


def _resize_channels(a: NDArray[np.float32], size: tuple[int, int]) -> NDArray[np.float32]:
    """Bilinear resize of ``(C, h, w)`` to ``(C, H, W)``."""
    if a.shape[1:] == size:
        return np.array(a, dtype=np.float32)
    hwc = np.ascontiguousarray(a.transpose(1, 2, 0), dtype=np.float32)
    out = cv2.resize(hwc, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
    if out.ndim == 2:  # cv2 drops a single channel
        out = out[:, :, None]
    return np.ascontiguousarray(out.transpose(2, 0, 1), dtype=np.float32)
