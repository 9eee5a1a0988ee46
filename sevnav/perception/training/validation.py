"""Validation during training: loss and metrics on the validation splits at the input size.

The validation loss of a split is the loss function of the stage summed over all its valid
pixels and divided by their number (LW weights included in ``finetune-lw``, as in the paper, so
compare validation losses only within one stage); the run's ``val_loss`` is the unweighted mean
over the splits, so every dataset counts the same. Levels stages also report the paper's
metrics (R, Rw, P, Pw, MS, RMSE) over all validation frames; pretraining reports pixel accuracy.

A :class:`ValidationScorer` handed to :func:`validate` also sees every validated frame's logits
and levels at the input size and scores them beyond the pixels (``sevnav train --select
costmap`` hands in the costmap objective of :mod:`sevnav.sim_env.operating_point`; perception
itself imports nothing above it).

With ``batchnorm_frames`` set, :func:`reestimate_batchnorm_on_training_frames` first replaces
the BatchNorm running statistics by their average over that many unaugmented training frames
with dropout off (why: :mod:`sevnav.perception.batchnorm`), so what is validated, selected and
saved is the model as inference will use it.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray
from torch.utils.data import DataLoader
from tqdm import tqdm

from sevnav.perception.batchnorm import evenly_spaced, interleave, reestimate_batchnorm_stats
from sevnav.perception.metrics import DriveabilityMetrics
from sevnav.perception.model import SegNet
from sevnav.perception.training.class_heads import restrict_to_head
from sevnav.perception.training.data import SampleKey, SegmentationSamples, sequential_batches
from sevnav.perception.training.sord import driveability_loss

if TYPE_CHECKING:
    from sevnav.perception.training.config import TrainConfig
    from sevnav.perception.training.setup import RunSetup, ValSource

__all__ = [
    "ValidationScorer",
    "batchnorm_keys",
    "reestimate_batchnorm_on_training_frames",
    "validate",
]


class ValidationScorer(Protocol):
    """Scores validation predictions of a levels stage beyond the pixel metrics.

    :func:`validate` calls :meth:`reset`, then :meth:`update` once per validation frame of every
    split whose dataset it :meth:`covers`, then :meth:`compute`; the result is the epoch's
    ``val_grid`` in ``metrics.jsonl`` and, with ``select="costmap"``, its ``"objective"``
    picks ``best.pt``.
    """

    def covers(self, dataset: str) -> bool:
        """Whether frames of ``dataset`` (a dataset name such as ``"camvid"``) can be scored."""
        ...

    def reset(self) -> None:
        """Forget the frames of the previous validation."""
        ...

    def update(
        self, split: str, dataset: str, levels: NDArray[np.uint8], logits: NDArray[np.float32]
    ) -> None:
        """Add one frame: ``(h, w)`` levels (0 void, 1..3) and ``(3, h, w)`` logits, input size."""
        ...

    def compute(self) -> dict[str, Any]:
        """The scores; ``"objective"`` (float, lower is better) is what selection uses."""
        ...


def batchnorm_keys(sizes: Sequence[int], count: int) -> list[SampleKey]:
    """Unaugmented sample keys of ``count`` training frames spread over every source.

    Each source gives an equal share (its frames evenly spaced over its positions, all of them
    when it has fewer), and the keys alternate between sources (a0, b0, c0, a1, ...) so that
    every batch mixes the datasets as the balanced training batches do.

    Args:
        sizes: Frames per source (:meth:`SegmentationSamples.sizes`).
        count: Frames wanted in all (fewer when the sources hold fewer).

    Returns:
        Keys ``(source, position, -1)``.

    Example:
        >>> batchnorm_keys([3, 10], 4)
        [(0, 0, -1), (1, 0, -1), (0, 2, -1), (1, 9, -1)]
    """
    share = -(-count // max(len(sizes), 1))
    per_source = [[(s, p, -1) for p in evenly_spaced(n, share)] for s, n in enumerate(sizes)]
    return list(interleave(*per_source))[:count]


@torch.inference_mode()
def reestimate_batchnorm_on_training_frames(
    model: SegNet,
    samples: SegmentationSamples,
    count: int,
    *,
    batch_size: int,
    device: torch.device,
) -> int:
    """Re-estimate ``model``'s BatchNorm statistics on ``count`` unaugmented training frames.

    The frames are :func:`batchnorm_keys` of ``samples``, run in float32 batches of
    ``batch_size`` through :func:`~sevnav.perception.batchnorm.reestimate_batchnorm_stats`
    (dropout off); weights and module modes are unchanged. Draws nothing from torch's RNG.

    Returns:
        The number of frames used.
    """
    keys = batchnorm_keys(samples.sizes(), count)
    chunks = [keys[i : i + batch_size] for i in range(0, len(keys), batch_size)]
    batches = (torch.stack([samples[k]["image"] for k in chunk]).to(device) for chunk in chunks)
    reestimate_batchnorm_stats(model, batches)
    return len(keys)


def _update_metrics(
    metrics: DriveabilityMetrics, logits: torch.Tensor, target: torch.Tensor
) -> None:
    pred = (logits.argmax(dim=1) + 1).to(torch.uint8).cpu().numpy()
    gt = (target + 1).to(torch.uint8).cpu().numpy()  # void −1 → 0
    for p, g in zip(pred, gt, strict=True):
        metrics.update(p, g)


def _update_scorer(
    scorer: ValidationScorer, source: ValSource, logits: torch.Tensor, target: torch.Tensor
) -> None:
    levels = (target + 1).to(torch.uint8).cpu().numpy()  # void −1 → 0
    values = logits.float().cpu().numpy()
    for lv, lg in zip(levels, values, strict=True):
        scorer.update(source.label, source.dataset, lv, lg)


def _class_heads(sources: Sequence[ValSource], setup: RunSetup) -> list[tuple[int, int]]:
    """Per validation split, its head's output channels (all of them when it has none)."""
    return [s.head or (0, len(setup.class_names)) for s in sources]


@torch.inference_mode()
def validate(
    model: SegNet,
    sources: Sequence[ValSource],
    setup: RunSetup,
    config: TrainConfig,
    *,
    epoch: int,
    device: torch.device,
    scorer: ValidationScorer | None = None,
) -> dict[str, Any]:
    """Validation loss per split and overall, and validation metrics.

    Args:
        model: The unwrapped network; put in eval mode here and back in train mode after.
        sources: Validation splits.
        setup: The run (stage, input size, colour, LW range).
        config: The run's configuration (batch size, loss, caps, workers, progress).
        epoch: Epoch number shown on the progress bar.
        device: Device of ``model``.
        scorer: Also scores the levels stages' predictions (None: pixel metrics only).

    Returns:
        ``{"val_loss": float, "val_loss_per_dataset": {label: float}, "val_metrics": dict,
        "val_metrics_per_dataset": {label: dict}}`` (the last empty when pretraining); the
        metrics are those of ``DriveabilityMetrics.compute`` for levels stages and
        ``{"accuracy", "n_pixels"}`` for pretraining. With a scorer (levels stages), also
        ``"val_grid"``: its :meth:`ValidationScorer.compute`.
    """
    model.eval()
    if setup.target != "levels":
        scorer = None
    if scorer is not None:
        scorer.reset()
    soft = config.stage != "pretrain" and config.loss == "sord"
    samples = SegmentationSamples(
        [s.frames for s in sources],
        [s.positions for s in sources],
        target=setup.target,
        input_size=setup.input_size,
        rgb=setup.rgb,
        lw_range=setup.lw_range,
        heads=_class_heads(sources, setup) if setup.target == "classes" else None,
    )
    metrics = DriveabilityMetrics()
    metrics_per_dataset: dict[str, dict[str, Any]] = {}
    correct = valid_total = 0
    per_dataset: dict[str, float] = {}
    autocast = (
        torch.autocast(device.type, dtype=torch.bfloat16)
        if config.bf16
        else contextlib.nullcontext()
    )
    bs = config.effective_batch_size
    for index, source in enumerate(sources):
        batches = sequential_batches(len(source.positions), index, bs, limit=config.max_val_frames)
        loader = DataLoader(samples, batch_sampler=batches, num_workers=config.workers)
        loss_sum, n_valid = 0.0, 0
        split_metrics = DriveabilityMetrics()
        bar = tqdm(
            loader,
            desc=f"epoch {epoch} val {source.label}",
            file=sys.stderr,
            disable=not config.progress,
            dynamic_ncols=True,
        )
        for batch in bar:
            batch = {k: v.to(device) for k, v in batch.items()}
            image = batch["image"]
            if config.bf16:
                image = image.contiguous(memory_format=torch.channels_last)
            with autocast:
                logits = model(image).float()
            if "head" in batch:
                logits = restrict_to_head(logits, batch["head"])
            target = batch["target"]
            n = int((target >= 0).sum())
            loss = driveability_loss(
                logits, target, soft=soft, weights=batch.get("weights"), alpha=config.sord_alpha
            )
            loss_sum += float(loss) * n
            n_valid += n
            if setup.target == "levels":
                _update_metrics(metrics, logits, target)
                _update_metrics(split_metrics, logits, target)
                if scorer is not None and scorer.covers(source.dataset):
                    _update_scorer(scorer, source, logits, target)
            else:
                mask = target >= 0
                correct += int((logits.argmax(dim=1)[mask] == target[mask]).sum())
                valid_total += n
        per_dataset[source.label] = loss_sum / n_valid if n_valid else float("nan")
        if setup.target == "levels":
            metrics_per_dataset[source.label] = split_metrics.compute()
    model.train()
    losses = [v for v in per_dataset.values() if np.isfinite(v)]
    val_loss = float(np.mean(losses)) if losses else float("nan")
    if setup.target == "levels":
        val_metrics: dict[str, Any] = metrics.compute()
    else:
        accuracy = correct / valid_total if valid_total else float("nan")
        val_metrics = {"accuracy": accuracy, "n_pixels": valid_total}
    result = {
        "val_loss": val_loss,
        "val_loss_per_dataset": per_dataset,
        "val_metrics": val_metrics,
        "val_metrics_per_dataset": metrics_per_dataset,
    }
    if scorer is not None:
        result["val_grid"] = scorer.compute()
    return result
