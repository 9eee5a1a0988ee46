"""BatchNorm re-estimation: running statistics measured the way the model is used.

Training leaves each BatchNorm layer with an exponential average (momentum 0.1) of the batch
statistics of its last few dozen steps, measured with dropout active. Both differ from
inference: the average is dominated by the last batches of 8 mixed-dataset samples, and the
SegNet's dropout (p = 0.5 in the six deepest blocks, before the next block's convolutions)
inflates the variance the following BatchNorm layers see, so at inference, with dropout off,
their inputs are narrower than the statistics they normalise with (the "variance shift" of
dropout before BatchNorm). Re-estimating the statistics over many frames with dropout off, as
a cumulative average (``momentum=None``, as :func:`torch.optim.swa_utils.update_bn` does),
removes both; the weights are untouched. ``sevnav calibrate --batchnorm-frames N`` does it
on training frames before fitting the temperature (docs/training.md has what it bought).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, TypeVar

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from sevnav.errors import InputError

if TYPE_CHECKING:
    from sevnav.perception.segmenter import Segmenter

T = TypeVar("T")

__all__ = ["evenly_spaced", "interleave", "reestimate_batchnorm", "reestimate_batchnorm_stats"]


def reestimate_batchnorm_stats(model: nn.Module, batches: Iterable[torch.Tensor]) -> int:
    """Replace every BatchNorm layer's running statistics by their average over ``batches``.

    Each BatchNorm layer's running mean and variance become the cumulative average over the
    batches of its per-batch mean and (unbiased) variance, measured in a forward pass with
    BatchNorm in training mode and every other module (dropout included) in eval mode, without
    autograd. Weights, biases and every module's mode are left as they were.

    Args:
        model: Any module with BatchNorm layers (a SegNet).
        batches: Model inputs, e.g. ``(N, C, h, w)`` float32 tensors on the model's device.

    Returns:
        The number of batches used.

    Raises:
        InputError: ``batches`` is empty, or the model has no BatchNorm layer.
    """
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    if not norms:
        raise InputError("the model has no BatchNorm layer to re-estimate")
    modes = {m: m.training for m in model.modules()}
    momenta = {m: m.momentum for m in norms}
    saved = {m: (m.running_mean.clone(), m.running_var.clone()) for m in norms}  # type: ignore[union-attr]
    count = 0
    try:
        model.eval()
        for m in norms:
            m.reset_running_stats()
            m.momentum = None  # cumulative average
            m.train()
        with torch.no_grad():
            for x in batches:
                model(x)
                count += 1
        if count == 0:
            raise InputError("no frames to re-estimate the BatchNorm statistics on")
    except BaseException:
        for m, (mean, var) in saved.items():
            m.running_mean.copy_(mean)  # type: ignore[union-attr]
            m.running_var.copy_(var)  # type: ignore[union-attr]
        raise
    finally:
        for m in norms:
            m.momentum = momenta[m]
        for module, training in modes.items():
            module.train(training)
    return count


def reestimate_batchnorm(
    segmenter: Segmenter, images: Iterable[NDArray[np.uint8]], *, batch_size: int = 8
) -> int:
    """Re-estimate ``segmenter.model``'s BatchNorm statistics on frames, prepared as in predict.

    The frames are resized and converted to the model's channels exactly as
    :meth:`~sevnav.perception.segmenter.Segmenter.predict` does, batched in order, and run in
    float32 (no bf16 autocast): see :func:`reestimate_batchnorm_stats`.

    Args:
        segmenter: The model to update (in place) and its input format.
        images: ``(H, W, 3)`` RGB or ``(H, W)`` gray uint8 frames of any size. For frames of
            several datasets, interleave them (:func:`interleave`) so that each batch mixes
            them, as the training batches did.
        batch_size: Frames per forward pass.

    Returns:
        The number of frames used.

    Raises:
        InputError: No frames, or a ``batch_size`` below 1.
    """
    if not isinstance(batch_size, int) or batch_size < 1:
        raise InputError(f"batch_size must be a positive int, got {batch_size!r}")
    used = 0

    def batches() -> Iterator[torch.Tensor]:
        nonlocal used
        chunk: list[NDArray[np.uint8]] = []
        for image in images:
            chunk.append(segmenter._prepare(image))
            if len(chunk) == batch_size:
                used += len(chunk)
                yield segmenter._to_tensor(np.stack(chunk))
                chunk = []
        if chunk:
            used += len(chunk)
            yield segmenter._to_tensor(np.stack(chunk))

    reestimate_batchnorm_stats(segmenter.model, batches())
    return used


def evenly_spaced(size: int, count: int) -> list[int]:
    """``count`` indices of ``range(size)`` evenly spaced from first to last (all when fewer).

    Example:
        >>> evenly_spaced(10, 3), evenly_spaced(2, 5)
        ([0, 4, 9], [0, 1])
    """
    if size <= count:
        return list(range(size))
    return [int(i) for i in np.linspace(0, size - 1, count).round()]


def interleave(*sequences: Sequence[T]) -> Iterator[T]:
    """Items of several sequences in turn (a0, b0, c0, a1, b1, ...), until all are spent.

    Example:
        >>> list(interleave("ab", "xyz"))
        ['a', 'x', 'b', 'y', 'z']
    """
    longest = max((len(s) for s in sequences), default=0)
    for i in range(longest):
        for s in sequences:
            if i < len(s):
                yield s[i]
