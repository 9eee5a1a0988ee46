"""MC-dropout building blocks of the SegNet: sampled dropout, the stem, a shared unpooling.

Monte-Carlo dropout samples the network with its dropout layers active. Only the deepest blocks
have dropout, so :meth:`~sevnav.perception.model.SegNet.forward_stem` runs the layers before the
first one once (their output is a :class:`Stem`) and
:meth:`~sevnav.perception.model.SegNet.forward_tail` the rest on N copies in one batch; the
pieces here make that cheap: :class:`SampledDropout` draws masks from random bits and
:class:`SharedUnpool` unpools the copies with the stem's one set of indices.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["SampledDropout", "SharedUnpool", "Stem", "dropout_index", "is_channels_last"]


class SampledDropout(nn.Dropout):
    """``nn.Dropout`` whose masks for MC sampling at p = 0.5 come from random bits.

    In training with autograd, and for any other ``p`` or device, it is ``nn.Dropout``. Without
    autograd (``torch.inference_mode`` / ``no_grad``) in train mode at ``p = 0.5`` on the CPU it
    keeps each element with probability 1/2 and scales the kept ones by 2, as ``nn.Dropout``
    does, but draws one 64-bit integer from torch's generator per 64 elements (unpacked by
    numpy) instead of one Bernoulli draw per element: about 13× faster, and it was the largest
    single cost of MC dropout (``benchmarks/bench_mc_dropout.py``).
    """

    def forward(self, x: Tensor) -> Tensor:
        """Dropout of ``x`` (any shape); see the class docstring."""
        if not (self.training and self.p == 0.5 and x.device.type == "cpu"):
            return super().forward(x)
        if torch.is_grad_enabled() or x.numel() == 0:
            return super().forward(x)
        return _half_dropout(x)


def _half_dropout(x: Tensor) -> Tensor:
    """Keep each element of ``x`` with probability 1/2, times 2 (dense ``x``, any layout)."""
    n = x.numel()
    words = torch.randint(-(2**63), 2**63 - 1, ((n + 63) // 64,), dtype=torch.int64)
    bits = np.unpackbits(words.numpy().view(np.uint8), count=n)
    strides = x.stride() if x.is_contiguous() or is_channels_last(x) else None
    if strides is None:  # an unusual layout: a plain contiguous copy
        x = x.contiguous()
        strides = x.stride()
    mask = torch.from_numpy(bits).as_strided(x.shape, strides).to(x.dtype)
    return x * mask * 2.0


class Stem(NamedTuple):
    """What :meth:`SegNet.forward_stem` computed: the deterministic part of a forward pass.

    Attributes:
        features: ``(B, C, h, w)`` output of the layers before the first dropout.
        skips: ``(indices, pre-pool size)`` of the encoder blocks it completed, shallowest
            first (the decoders unpool with them).
    """

    features: Tensor
    skips: tuple[tuple[Tensor, tuple[int, int]], ...]


def dropout_index(layers: nn.Sequential) -> int:
    """Position of the first dropout layer in a block's layers."""
    return next(i for i, m in enumerate(layers) if isinstance(m, nn.Dropout))


def is_channels_last(t: Tensor) -> bool:
    """Whether a 4-D tensor is dense in ``channels_last`` order (and has more than 1 channel)."""
    return t.ndim == 4 and t.is_contiguous(memory_format=torch.channels_last) and t.shape[1] > 1


class SharedUnpool:
    """Max-unpooling of ``copies`` copies of a batch with the batch's one set of indices.

    Unpooling moves each value to its window's argmax and leaves zeros elsewhere, which is
    the nearest 2× upsampling times the 0/1 mask of the argmax positions: exactly the values
    of ``max_unpool2d`` (finite inputs), without repeating the indices per copy.
    """

    def __init__(self, indices: Tensor, size: tuple[int, int], copies: int) -> None:
        self.indices, self.size, self.copies = indices, size, copies

    def __call__(self, x: Tensor) -> Tensor:
        """Unpool ``(copies·B, C, h, w)`` (copy-major) to ``(copies·B, C, *size)``."""
        with torch.autocast(x.device.type, enabled=False):  # keep x's dtype (values only move)
            ones = torch.ones(self.indices.shape, dtype=x.dtype, device=x.device)
            mask = F.max_unpool2d(ones, self.indices, (2, 2), (2, 2), output_size=self.size)
            up = F.interpolate(x, scale_factor=2.0, mode="nearest")
            pad_h, pad_w = self.size[0] - up.shape[-2], self.size[1] - up.shape[-1]
            if pad_h or pad_w:  # odd sizes: the last row / column is outside every window
                up = F.pad(up, (0, pad_w, 0, pad_h))
            batch = self.indices.shape[0]
            if batch == 1:  # a plain broadcast (a 5-D one is measured 2x slower)
                return up * mask
            return (up.view(self.copies, batch, *up.shape[1:]) * mask).view(up.shape)
