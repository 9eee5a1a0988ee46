"""Training the driveability SegNet: the paper's three stages, resumable, data-parallel.

Stages (the paper's):

* ``pretrain``: the datasets' own classes, one-hot KL loss (= cross-entropy), Adam lr 1e-3;
  datasets with different class lists get one head each
  (:mod:`~sevnav.perception.training.class_heads`).
* ``transfer``: a new 3-class head on a pretrained model (``init``; from scratch without it),
  SORD (``loss="sord"``) or one-hot (``loss="onehot"``) KL on driveability levels, lr 1e-4.
* ``finetune-lw``: continue a 3-class model (``init``) with the LW map (range (0, 10)) as
  per-pixel loss weights; the epoch counter and the Adam state carry over from the optimizer
  file next to ``init`` (``best.pt`` → ``best_optimizer.pt``) when there is one.

Adam (AdamW with ``weight_decay``), a constant or warm-up + cosine learning rate set per step,
optional bfloat16 autocast and a decoded-frame cache
(:mod:`~sevnav.perception.training.frame_cache`); optional distillation from a teacher's
probabilities on every training frame (:mod:`~sevnav.perception.training.teacher_targets`),
mixed into the targets of the levels stages; batches balanced across datasets
(:mod:`~sevnav.perception.training.data`). The best model by validation loss, validation RMSE
or a validation scorer's objective such as the costmap's grid errors (``best.pt``) and the
last one (``last.pt``) are model files that ``Segmenter.load`` reads; ``resume.pt`` continues
a killed run (:mod:`~sevnav.perception.training.state`). Under ``torchrun`` every process
trains on its share of the batches with ``DistributedDataParallel``;
rank 0 validates and writes all files while the others wait.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader
from tqdm import tqdm

from sevnav.errors import InputError
from sevnav.perception.checkpoint import save_model
from sevnav.perception.model import SegNet
from sevnav.perception.training.class_heads import restrict_to_head
from sevnav.perception.training.config import TrainConfig
from sevnav.perception.training.data import BalancedBatchSampler, SegmentationSamples
from sevnav.perception.training.distributed import (
    DistContext,
    init_distributed,
    shutdown_distributed,
)
from sevnav.perception.training.frame_cache import cache_frames, cache_size_for
from sevnav.perception.training.setup import (
    RunSetup,
    Sources,
    log_sources,
    prepare_model,
    prepare_sources,
)
from sevnav.perception.training.sord import driveability_loss
from sevnav.perception.training.state import (
    BEST_FILE,
    CONFIG_FILE,
    LAST_FILE,
    METRICS_FILE,
    RESUME_FILE,
    capture_rng,
    optimizer_file,
    restore_rng,
    save_state,
    write_json_atomic,
    write_metrics_log,
)
from sevnav.perception.training.teacher_targets import TeacherTargets, teacher_targets
from sevnav.perception.training.validation import (
    ValidationScorer,
    reestimate_batchnorm_on_training_frames,
    validate,
)

__all__ = ["TrainConfig", "TrainResult", "train"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class TrainResult:
    """What a finished run produced.

    Attributes:
        model: The trained network after the last epoch (unwrapped, on its device).
        epoch: Epoch counter at the end (carried over epochs included).
        best_epoch: Epoch of ``best.pt``.
        best_val_loss: Its validation loss.
        history: One metrics dict per finished epoch of this run folder.
        out_dir: The run folder.
    """

    model: SegNet
    epoch: int
    best_epoch: int
    best_val_loss: float
    history: list[dict[str, Any]]
    out_dir: Path


def _loss(
    config: TrainConfig, logits: torch.Tensor, batch: dict[str, torch.Tensor]
) -> torch.Tensor:
    soft = config.stage != "pretrain" and config.loss == "sord"
    logits = logits.float()
    if "head" in batch:
        logits = restrict_to_head(logits, batch["head"])
    return driveability_loss(
        logits,
        batch["target"],
        soft=soft,
        weights=batch.get("weights"),
        alpha=config.sord_alpha,
        teacher=batch.get("teacher"),
        teacher_weight=config.teacher_weight,
    )


def _autocast(config: TrainConfig, device: torch.device) -> contextlib.AbstractContextManager:
    """bfloat16 autocast when ``config.bf16``, else a no-op."""
    if not config.bf16:
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def _to(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def _worker_init(_: int) -> None:
    # Each loader worker works on one sample at a time: no nested thread pools.
    import cv2

    cv2.setNumThreads(1)
    torch.set_num_threads(1)


def _train_epoch(
    config: TrainConfig,
    ctx: DistContext,
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    loader: DataLoader,
    epoch: int,
    *,
    stage_start: int,
) -> tuple[float, int]:
    """One pass over the epoch's batches; returns (mean batch loss over all ranks, steps).

    The learning rate is set before every step from ``config.lr_at`` at the fractional
    position ``epoch − 1 − stage_start + step / steps`` [epochs].

    Raises:
        FloatingPointError: The loss became NaN or infinite (training diverged).
    """
    model.train()
    total, steps = 0.0, 0
    n_steps = max(len(loader), 1)
    bar = tqdm(
        loader,
        desc=f"epoch {epoch} train",
        file=sys.stderr,
        disable=not (config.progress and ctx.is_main),
        dynamic_ncols=True,
    )
    for batch in bar:
        lr = config.lr_at(epoch - 1 - stage_start + steps / n_steps)
        for group in optimizer.param_groups:
            group["lr"] = lr
        batch = _to(batch, ctx.device)
        image = batch["image"]
        if config.bf16:
            image = image.contiguous(memory_format=torch.channels_last)
        with _autocast(config, ctx.device):
            logits = model(image)
        loss = _loss(config, logits, batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        value = float(loss.detach())
        if not math.isfinite(value):
            raise FloatingPointError(
                f"training diverged: loss {value} at epoch {epoch}, step {steps + 1} "
                f"(learning rate {lr:.3g})"
            )
        total += value
        steps += 1
        bar.set_postfix(loss=f"{value:.4f}")
    sums = ctx.all_gather_object((total, steps))
    all_total, all_steps = sum(s[0] for s in sums), sum(s[1] for s in sums)
    return all_total / max(all_steps, 1), steps


def _save_epoch(setup: RunSetup, improved: bool) -> None:
    """Write last.pt (and best.pt with its optimizer state), resume.pt and the metrics log."""
    out, model, state = setup.out_dir, setup.model, setup.state
    meta = setup.model_meta(epoch=state["epoch"], val_loss=state["history"][-1]["val_loss"])
    save_model(out / LAST_FILE, model, input_size=setup.input_size, meta=meta)
    if improved:
        save_model(out / BEST_FILE, model, input_size=setup.input_size, meta=meta)
        save_state(
            optimizer_file(out / BEST_FILE),
            {"optimizer": state["optimizer"], "epoch": state["epoch"]},
            kind="optimizer",
        )
    save_state(out / RESUME_FILE, {**state, "model": model.state_dict()}, kind="resume")
    write_metrics_log(out / METRICS_FILE, state["history"])


def _selection_score(config: TrainConfig, row: dict[str, Any]) -> float:
    """Lower is better: the validation loss, the mean per-split RMSE, or the scorer's objective."""
    if config.select == "loss":
        return float(row["val_loss"])
    if config.select == "costmap":
        return float(row["val_grid"]["objective"])
    rmses = [
        m["RMSE"] for m in row.get("val_metrics_per_dataset", {}).values()
        if m.get("RMSE") is not None
    ]  # fmt: skip
    return float(sum(rmses) / len(rmses)) if rmses else float(row["val_loss"])


def _end_epoch(setup: RunSetup, row: dict[str, Any], rng: list[dict[str, Any]]) -> None:
    """Update the run state with a finished epoch and write the run's files (rank 0)."""
    state, epoch = setup.state, row["epoch"]
    score = _selection_score(setup.config, row)
    row["selection_score"] = score
    row["best"] = score < state.get("best_score", state["best_val_loss"])
    if row["best"]:
        state["best_val_loss"], state["best_epoch"] = row["val_loss"], epoch
        state["best_score"] = score
    state.update(epoch=epoch, rng=rng, optimizer=setup.optimizer.state_dict())
    state["history"].append(row)
    _save_epoch(setup, row["best"])
    _log.info(
        "epoch %d: train loss %.4f, val loss %.4f%s (%.1f s)",
        epoch,
        row["train_loss"],
        row["val_loss"],
        " (best)" if row["best"] else "",
        row["time_s"],
    )


def _teacher_targets(
    config: TrainConfig, ctx: DistContext, setup: RunSetup, train_frames: list
) -> list[TeacherTargets]:
    """The teacher's probabilities on every training split, built by rank 0 when missing.

    They are kept in the frame-cache folder, else in the run folder, at the cache size.
    """
    teacher = config.teacher
    assert teacher is not None
    root = Path(config.cache_dir) if config.cache_dir is not None else setup.out_dir
    size = cache_size_for(setup.input_size)

    def build(progress: bool) -> list[TeacherTargets]:
        return teacher_targets(
            train_frames,
            teacher,
            root,
            size=size,
            temperature=config.teacher_temperature,
            progress=progress,
        )

    targets = build(config.progress) if ctx.is_main else []
    ctx.barrier()
    return targets if ctx.is_main else build(False)


def _check_scorer(config: TrainConfig, sources: Sources, scorer: ValidationScorer | None) -> None:
    """``select="costmap"`` needs a scorer that covers at least one validation split."""
    if config.select != "costmap":
        return
    if scorer is None:
        raise InputError("select 'costmap' needs a validation scorer (sevnav train hands one in)")
    if not any(scorer.covers(v.dataset) for v in sources.val):
        names = sorted({v.dataset for v in sources.val})
        raise InputError(
            f"select 'costmap' scores the costmap with a dataset's camera, and no validation "
            f"split has one (datasets {names})"
        )


def _run(config: TrainConfig, ctx: DistContext, scorer: ValidationScorer | None) -> TrainResult:
    torch.manual_seed(config.seed)
    if config.teacher is not None and not Path(config.teacher).is_file():
        raise FileNotFoundError(f"teacher model file not found: {config.teacher}")
    sources = prepare_sources(config)
    _check_scorer(config, sources, scorer)
    setup = prepare_model(config, sources, device=ctx.device, is_main=ctx.is_main)
    model, optimizer, state = setup.model, setup.optimizer, setup.state
    if ctx.is_main:
        log_sources(config, sources)
        write_json_atomic(setup.out_dir / CONFIG_FILE, setup.describe())
    if state["rng"] and len(state["rng"]) == ctx.world_size:
        restore_rng(state["rng"][ctx.rank])
    else:
        torch.manual_seed(config.seed + 1 + ctx.rank)  # dropout differs between ranks
    train_frames = sources.train
    if config.cache_dir is not None:
        size = cache_size_for(setup.input_size)
        if ctx.is_main:  # rank 0 builds missing caches, the others open them after
            train_frames = [
                cache_frames(f, config.cache_dir, size=size, progress=config.progress)
                for f in sources.train
            ]
        ctx.barrier()
        if not ctx.is_main:
            train_frames = [
                cache_frames(f, config.cache_dir, size=size, progress=False) for f in sources.train
            ]
    teacher = None
    if config.teacher is not None:
        teacher = _teacher_targets(config, ctx, setup, train_frames)
    train_samples = SegmentationSamples(
        train_frames,
        sources.train_positions,
        target=setup.target,
        input_size=setup.input_size,
        rgb=setup.rgb,
        lw_range=setup.lw_range,
        heads=sources.train_heads or None,
        teacher=teacher,
    )
    sampler = BalancedBatchSampler(
        train_samples.sizes(),
        per_source=config.samples_per_source,
        seed=config.seed,
        rank=ctx.rank,
        world_size=ctx.world_size,
        max_steps=config.max_steps_per_epoch,
        augment=config.augment,
    )
    loader = DataLoader(
        train_samples,
        batch_sampler=sampler,
        num_workers=config.workers,
        worker_init_fn=_worker_init if config.workers else None,
        pin_memory=ctx.device.type == "cuda",
    )
    wrapped: nn.Module = model
    if ctx.distributed:
        ids = [ctx.device.index] if ctx.device.type == "cuda" else None
        wrapped = DistributedDataParallel(model, device_ids=ids)
    end_epoch = state["stage_start_epoch"] + config.epochs
    for epoch in range(state["epoch"] + 1, end_epoch + 1):
        start = time.perf_counter()
        sampler.set_epoch(epoch)
        train_loss, steps = _train_epoch(
            config, ctx, wrapped, optimizer, loader, epoch, stage_start=state["stage_start_epoch"]
        )
        ctx.broadcast_buffers(model)
        val: dict[str, Any] = {}
        if ctx.is_main:
            if config.batchnorm_frames:
                reestimate_batchnorm_on_training_frames(
                    model,
                    train_samples,
                    config.batchnorm_frames,
                    batch_size=config.effective_batch_size,
                    device=ctx.device,
                )
            val = validate(
                model, sources.val, setup, config, epoch=epoch, device=ctx.device, scorer=scorer
            )
        # after validation: its loaders draw from torch's RNG too, and a resumed run skips them
        rng = ctx.all_gather_object(capture_rng())
        if ctx.is_main:
            row = {
                "epoch": epoch,
                "stage": config.stage,
                "train_loss": train_loss,
                **val,
                "steps": steps * ctx.world_size,
                "lr": optimizer.param_groups[0]["lr"],
                "time_s": time.perf_counter() - start,
            }
            _end_epoch(setup, row, rng)
        state["epoch"] = epoch
        ctx.barrier()
    state = ctx.broadcast_object(
        {k: state[k] for k in ("epoch", "best_epoch", "best_val_loss", "history")}
    )
    return TrainResult(
        model=model,
        epoch=state["epoch"],
        best_epoch=state["best_epoch"],
        best_val_loss=state["best_val_loss"],
        history=state["history"],
        out_dir=setup.out_dir,
    )


def train(
    config: TrainConfig,
    ctx: DistContext | None = None,
    *,
    scorer: ValidationScorer | None = None,
) -> TrainResult:
    """Run (or resume) one training stage.

    Args:
        config: The run's configuration.
        ctx: Process-group context; None joins the one ``torchrun`` set up (or runs as a
            world of one) and leaves it at the end.
        scorer: Scores every validation of a levels stage beyond the pixel metrics (its result
            is ``val_grid`` in ``metrics.jsonl``); required by ``select="costmap"``.

    Returns:
        The result; files are in ``config.out_dir`` (see :mod:`~sevnav.perception.training.state`).

    Raises:
        FileNotFoundError: A dataset root, the init model or (``resume``) ``resume.pt``
            is missing.
        ValueError: Inconsistent configuration, datasets or files (the message says which).
    """
    own = ctx is None
    ctx = init_distributed(config.device) if ctx is None else ctx
    try:
        return _run(config, ctx, scorer)
    finally:
        if own:
            shutdown_distributed(ctx)
