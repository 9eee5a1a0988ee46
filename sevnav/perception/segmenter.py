"""Driveability inference: image in, per-pixel probabilities over the 3 levels out.

:class:`Segmenter` does everything inference needs in one place: colour
conversion, resizing to the model's input size (bilinear, aspect not kept, as the paper) and
back, eval mode, ``torch.inference_mode()``, softmax, and optional MC dropout. The model's
train/eval flags are restored after every call, so inference never leaves a side effect.

Convention:
    Probabilities are ordered [impossible, possible, preferable] (levels 1, 2, 3); sizes are
    ``(h, w)``; images are ``(H, W, 3)`` uint8 RGB or ``(H, W)`` uint8 gray.
"""

from __future__ import annotations

import contextlib
import copy
import importlib.resources
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from sevnav.errors import InputError
from sevnav.levels import expected_driveability
from sevnav.perception.checkpoint import load_model
from sevnav.perception.model import SegNet
from sevnav.perception.runtime import cpu_has_native_bf16, inference_threads

__all__ = ["Driveability", "Segmenter"]

_BUNDLED_DIR = "weights"
_BUNDLED_NAME = "default.pt"
_DROPOUT = (nn.Dropout, nn.Dropout1d, nn.Dropout2d, nn.Dropout3d, nn.AlphaDropout)
_MC_BATCH = 16
"""Most images (inputs × MC copies) per forward of the layers after the first dropout."""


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


def _bundled_weights() -> Path:
    resource = importlib.resources.files(__package__) / _BUNDLED_DIR / _BUNDLED_NAME
    if not resource.is_file():
        raise FileNotFoundError(
            f"no bundled model is installed (sevnav/perception/{_BUNDLED_DIR}/{_BUNDLED_NAME} "
            "is missing); pass a weights file: Segmenter.load(path) or --weights FILE"
        )
    return Path(str(resource))


@contextlib.contextmanager
def _inference_modes(model: nn.Module, mc_dropout: bool) -> Iterator[None]:
    """Eval mode (dropout in train mode for MC sampling); every module's flag restored after."""
    saved = [(m, m.training) for m in model.modules()]
    try:
        model.eval()
        if mc_dropout:
            for m in model.modules():
                if isinstance(m, _DROPOUT):
                    m.train()
        yield
    finally:
        for m, training in saved:
            m.training = training


def _is_channels_last(model: nn.Module) -> bool:
    """Whether every 4-D parameter of ``model`` is ``channels_last``-contiguous."""
    return all(
        p.is_contiguous(memory_format=torch.channels_last)
        for p in model.parameters()
        if p.dim() == 4
    )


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


class Segmenter:
    """A SegNet wrapped for inference on images of any size.

    Attributes:
        model: The network (3 classes). On the CPU its weights are in ``channels_last`` memory
            format (values unchanged), measured faster (docs/benchmarks.md): the model passed
            in when it already is, else a private copy converted (the caller's model is never
            changed).
        input_size: ``(h, w)`` [px] the model runs at.
        in_channels: 1 (images converted to gray) or 3 (RGB).
        bf16: Whether the forward pass runs under bf16 autocast.
        batch_size: Images per forward pass in :meth:`predict_batch`.
    """

    def __init__(
        self,
        model: SegNet,
        input_size: tuple[int, int] = (240, 480),
        *,
        bf16: bool | None = None,
        batch_size: int = 8,
        temperature: float = 1.0,
    ) -> None:
        """Wrap a model; see :meth:`from_model`."""
        if not isinstance(model, SegNet) or model.num_classes != 3:
            got = model.num_classes if isinstance(model, SegNet) else type(model).__name__
            raise InputError(f"Segmenter needs a 3-class SegNet, got {got}")
        if model.in_channels not in (1, 3):
            raise InputError(f"Segmenter supports 1 or 3 input channels, got {model.in_channels}")
        if len(input_size) != 2 or min(input_size) < 32:
            raise InputError(f"input_size must be (h, w) >= 32 px, got {tuple(input_size)}")
        if not isinstance(batch_size, int) or batch_size < 1:
            raise InputError(f"batch_size must be a positive int, got {batch_size!r}")
        self.temperature = _checked_temperature(temperature)
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.in_channels = model.in_channels
        self.batch_size = batch_size
        self.device = next(model.parameters()).device
        cpu = self.device.type == "cpu"
        self.bf16 = (cpu and cpu_has_native_bf16()) if bf16 is None else bool(bf16)
        self._memory_format = torch.channels_last if cpu else torch.contiguous_format
        if cpu and not _is_channels_last(model):
            # torch's stubs lack the memory_format overload of Module.to
            model = copy.deepcopy(model).to(memory_format=torch.channels_last)  # type: ignore[call-overload, unused-ignore]
        self.model = model

    @classmethod
    def from_model(
        cls,
        model: SegNet,
        input_size: tuple[int, int] = (240, 480),
        *,
        bf16: bool | None = None,
        batch_size: int = 8,
        temperature: float = 1.0,
    ) -> Segmenter:
        """Wrap an in-memory model (e.g. during training or in tests).

        Args:
            model: A 3-class SegNet with 1 or 3 input channels, on any device.
            input_size: ``(h, w)`` [px] images are resized to.
            bf16: bf16 autocast. None: on for CPUs with native bf16 (AVX512-BF16 / AMX),
                where it was measured 1.5–4.6× faster, with levels agreeing on 99.4 % of the
                pixels of real frames for a trained model (docs/benchmarks.md); off
                elsewhere. False: exact fp32.
            batch_size: Images per forward pass in :meth:`predict_batch`.
            temperature: Logits are divided by it before the softmax (temperature scaling,
                :mod:`sevnav.perception.calibration`); it never changes the argmax at the
                model's input size (resizing back to the image may move a few boundary pixels).

        Returns:
            The segmenter. It shares ``model`` when that needs no conversion (not on the CPU, or
            already ``channels_last``); otherwise it wraps a ``channels_last`` copy (same
            values, faster convolutions), so the model passed in is never changed.

        Raises:
            ValueError: Not a 3-class SegNet, bad ``input_size`` or ``batch_size``.
        """
        return cls(model, input_size, bf16=bf16, batch_size=batch_size, temperature=temperature)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str] | None = None,
        *,
        device: str | torch.device = "cpu",
        bf16: bool | None = None,
    ) -> Segmenter:
        """Load a model file (never downloads anything).

        Loading changes no process-wide state (threads, allocator, OpenMP): a program that
        runs the model makes the one runtime call
        :func:`sevnav.perception.runtime.configure_runtime` itself, as the CLI does.

        Args:
            path: A file written by ``save_model``; None = the bundled default
                ``sevnav/perception/weights/default.pt``.
            device: Device to run on.
            bf16: bf16 autocast; see :meth:`from_model`.

        Returns:
            The segmenter, at the model file's input size, with the file's calibrated
            temperature (``meta["temperature"]``, written by ``sevnav calibrate``; 1 if none).

        Raises:
            FileNotFoundError: No file at ``path``, or no bundled model installed.
            ValueError: The file is not a sevnav model file, or not a 3-class model.
        """
        weights = _bundled_weights() if path is None else Path(path)
        model, info = load_model(weights, map_location=device)
        if next(model.parameters()).device.type == "cpu":
            # our own copy: converted in place (torch's stubs lack the memory_format overload)
            model.to(memory_format=torch.channels_last)  # type: ignore[call-overload, unused-ignore]
        h, w = info["config"]["input_size"]
        temperature = float((info.get("meta") or {}).get("temperature", 1.0))
        return cls(model, (h, w), bf16=bf16, temperature=temperature)

    def __repr__(self) -> str:
        return (
            f"Segmenter(width={self.model.width}, in_channels={self.in_channels}, "
            f"input_size={self.input_size}, device={self.device}, bf16={self.bf16}, "
            f"temperature={self.temperature:g})"
        )

    def predict(self, image: NDArray[np.uint8], samples: int = 0) -> Driveability:
        """Driveability of one image.

        Args:
            image: ``(H, W, 3)`` uint8 RGB or ``(H, W)`` uint8 gray, any size.
            samples: 0 = one deterministic pass; K > 0 = MC dropout with K samples (dropout
                layers sampling, BatchNorm in eval; torch's global RNG), giving mean
                probabilities and their variance. The layers before the first dropout run
                once; only the rest runs K times, on the K copies batched (K = 8 costs
                about 3.6–3.9 one passes on 2 CPU cores, ``benchmarks/bench_mc_dropout.py``).

        Returns:
            The result at the image's size.

        Raises:
            ValueError: Wrong type, dtype, rank, channel count, an empty image, or
                ``samples < 0``.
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
        checked = [_check_image(im, i) for i, im in enumerate(images)]
        results: list[Driveability] = []
        for start in range(0, len(checked), self.batch_size):
            chunk = checked[start : start + self.batch_size]
            batch = np.stack([self._prepare(im) for im in chunk])
            mean, var = self._probs_at_input_size(batch, samples)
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
        x = self._to_tensor(self._prepare(_check_image(image, 0))[None])
        modes = _inference_modes(self.model, mc_dropout=False)
        with modes, torch.inference_mode(), inference_threads(x.shape):
            return self._forward_logits(x)[0].cpu().numpy()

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
        probs = torch.softmax(torch.from_numpy(z)[None] / t, dim=1)[0].numpy()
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
        """``(N, C, h, w)`` uint8 → float32 tensor on the model's device and memory format."""
        x = torch.from_numpy(batch).to(self.device, dtype=torch.float32)
        return x.contiguous(memory_format=self._memory_format)

    def _autocast(self) -> torch.autocast:
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)

    def _forward_logits(self, x: torch.Tensor) -> torch.Tensor:
        with self._autocast():
            return self.model(x).float()

    def _forward_probs(self, x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self._forward_logits(x) / self.temperature, dim=1)

    def _probs_at_input_size(
        self, batch: NDArray[np.uint8], samples: int
    ) -> tuple[NDArray[np.float32], NDArray[np.float32] | None]:
        """Softmax probabilities ``(N, 3, h, w)`` (MC mean) and the MC variance or None."""
        x = self._to_tensor(batch)
        modes = _inference_modes(self.model, mc_dropout=samples > 0)
        with modes, torch.inference_mode(), inference_threads((x.shape, samples)):
            if samples == 0:
                return self._forward_probs(x).cpu().numpy(), None
            n = x.shape[0]
            with self._autocast():
                stem = self.model.forward_stem(x)  # the layers before the first dropout: once
            group = max(1, _MC_BATCH // n)  # copies of the batch per forward of the tail
            draws = []
            for start in range(0, samples, group):
                copies = min(group, samples - start)
                with self._autocast():
                    logits = self.model.forward_tail(stem, copies).float()
                p = torch.softmax(logits / self.temperature, dim=1).cpu()
                draws.append(p.view(copies, n, *p.shape[1:]))
            # mean and population variance over the samples, float32, two-pass (stable; and
            # measured 20x faster than torch.var_mean over dim 0)
            stacked = torch.cat(draws)
            mean = stacked.mean(dim=0)
            var = (stacked - mean).square_().mean(dim=0)
            return mean.numpy(), var.numpy()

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
