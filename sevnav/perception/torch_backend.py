"""The torch inference backend of :class:`~sevnav.perception.segmenter.Segmenter`.

It runs a :class:`~sevnav.perception.model.SegNet` in eval mode under
``torch.inference_mode()``: on the CPU in ``channels_last`` memory format (values unchanged,
measured faster) and under bf16 autocast where the CPU computes bf16 natively. It is the
backend of training, calibration and MC dropout (:meth:`TorchBackend.sampled_probs`); one
deterministic pass also runs on ONNX Runtime (:mod:`sevnav.perception.onnx_backend`).

The model's train/eval flags are restored after every call, so inference never leaves a side
effect; the model passed in is never changed (a converted private copy when needed).
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from sevnav.errors import InputError
from sevnav.perception.model import SegNet
from sevnav.perception.runtime import (
    apply_pending_torch_threads,
    cpu_has_native_bf16,
    inference_threads,
)

__all__ = ["TorchBackend"]

_DROPOUT = (nn.Dropout, nn.Dropout1d, nn.Dropout2d, nn.Dropout3d, nn.AlphaDropout)
_MC_BATCH = 16
"""Most images (inputs × MC copies) per forward of the layers after the first dropout."""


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


class TorchBackend:
    """A SegNet run by torch.

    Attributes:
        name: ``"torch"``.
        model: The network; on the CPU with ``channels_last`` weights (the model passed in
            when it already is, else a private converted copy).
        device: The model's device.
        bf16: Whether the forward pass runs under bf16 autocast.
        in_channels: Input channels of the model (1 or 3).
    """

    name = "torch"

    def __init__(self, model: SegNet, *, bf16: bool | None = None, copy_model: bool = True):
        """Wrap a model.

        Args:
            model: A 3-class SegNet with 1 or 3 input channels, on any device.
            bf16: bf16 autocast; None = on for CPUs with native bf16.
            copy_model: Convert a private copy to ``channels_last`` (False: convert ``model``
                itself, for a model nobody else holds, e.g. one just read from a file).

        Raises:
            ValueError: Not a 3-class SegNet with 1 or 3 input channels.
        """
        if not isinstance(model, SegNet) or model.num_classes != 3:
            got = model.num_classes if isinstance(model, SegNet) else type(model).__name__
            raise InputError(f"Segmenter needs a 3-class SegNet, got {got}")
        if model.in_channels not in (1, 3):
            raise InputError(f"Segmenter supports 1 or 3 input channels, got {model.in_channels}")
        apply_pending_torch_threads()
        self.in_channels = model.in_channels
        self.device = next(model.parameters()).device
        cpu = self.device.type == "cpu"
        self.bf16 = (cpu and cpu_has_native_bf16()) if bf16 is None else bool(bf16)
        self._memory_format = torch.channels_last if cpu else torch.contiguous_format
        if cpu and not _is_channels_last(model):
            target = copy.deepcopy(model) if copy_model else model
            # torch's stubs lack the memory_format overload of Module.to
            model = target.to(memory_format=torch.channels_last)  # type: ignore[call-overload, unused-ignore]
        self.model = model

    def describe(self) -> str:
        """A short description for ``repr``."""
        return f"width={self.model.width}, device={self.device}, bf16={self.bf16}"

    def to_tensor(self, batch: NDArray[np.uint8]) -> torch.Tensor:
        """``(N, C, h, w)`` uint8 → float32 tensor on the model's device and memory format."""
        x = torch.from_numpy(batch).to(self.device, dtype=torch.float32)
        return x.contiguous(memory_format=self._memory_format)

    def _autocast(self) -> torch.autocast:
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)

    def logits(self, batch: NDArray[np.uint8]) -> NDArray[np.float32]:
        """Raw logits of a prepared batch.

        Args:
            batch: ``(N, C, h, w)`` uint8 images at the model's input size.

        Returns:
            ``(N, 3, h, w)`` float32 logits.
        """
        x = self.to_tensor(batch)
        modes = _inference_modes(self.model, mc_dropout=False)
        with modes, torch.inference_mode(), inference_threads((x.shape, 0)):
            with self._autocast():
                z = self.model(x).float()
            return np.ascontiguousarray(z.cpu().numpy())

    def sampled_probs(
        self, batch: NDArray[np.uint8], samples: int, temperature: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """MC-dropout mean probabilities and their variance over ``samples`` draws.

        The layers before the first dropout run once; only the rest runs ``samples`` times,
        on the copies batched (:meth:`SegNet.forward_tail`).

        Args:
            batch: ``(N, C, h, w)`` uint8 images at the model's input size.
            samples: Draws, ≥ 1 (dropout layers sampling, BatchNorm in eval; torch's RNG).
            temperature: Divides the logits before the softmax.

        Returns:
            ``(mean, variance)``, each ``(N, 3, h, w)`` float32 (population variance).
        """
        x = self.to_tensor(batch)
        modes = _inference_modes(self.model, mc_dropout=True)
        with modes, torch.inference_mode(), inference_threads((x.shape, samples)):
            n = x.shape[0]
            with self._autocast():
                stem = self.model.forward_stem(x)  # the layers before the first dropout: once
            group = max(1, _MC_BATCH // n)  # copies of the batch per forward of the tail
            draws = []
            for start in range(0, samples, group):
                copies = min(group, samples - start)
                with self._autocast():
                    logits = self.model.forward_tail(stem, copies).float()
                p = torch.softmax(logits / temperature, dim=1).cpu()
                draws.append(p.view(copies, n, *p.shape[1:]))
            # mean and population variance over the samples, float32, two-pass (stable; and
            # measured 20x faster than torch.var_mean over dim 0)
            stacked = torch.cat(draws)
            mean = stacked.mean(dim=0)
            var = (stacked - mean).square_().mean(dim=0)
            return mean.numpy(), var.numpy()
