"""Configuration of one training run (a frozen dataclass: it travels into files as a unit)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from sevnav.errors import InputError
from sevnav.perception.checkpoint import CONFIG_LIMITS
from sevnav.perception.model import MIN_INPUT_SIZE
from sevnav.perception.training.data import SplitSpec

__all__ = ["DEFAULT_LR", "LOSSES", "SCHEDULES", "SELECTIONS", "STAGES", "TrainConfig"]

STAGES = ("pretrain", "transfer", "finetune-lw")
"""Training stages of the paper, in order."""

LOSSES = ("sord", "onehot")
"""Loss of the levels stages: SORD soft labels or one-hot labels, both with the KL loss."""

SCHEDULES = ("constant", "cosine")
"""Learning-rate schedules: constant (the paper's), or linear warm-up then cosine decay."""

SELECTIONS = ("loss", "rmse", "costmap")
"""What picks ``best.pt``: the validation loss, the mean per-split validation RMSE, or a
validation scorer's objective (the costmap's grid errors, handed in by ``sevnav train``)."""

DEFAULT_LR = {"pretrain": 1e-3, "transfer": 1e-4, "finetune-lw": 1e-4}
"""Adam learning rate of each stage in the paper."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs (saved as ``config.json`` and in ``resume.pt``).

    Attributes:
        datasets: Training dataset splits.
        out_dir: Run folder (created; must not already hold a run unless ``resume``).
        stage: ``"pretrain"``, ``"transfer"`` or ``"finetune-lw"``.
        loss: ``"sord"`` or ``"onehot"`` (levels stages; pretraining is always one-hot).
        val_datasets: Explicit validation splits.
        val_fraction: Share of each training split held out for validation by a hash of the
            frame name; None: 0.1 without ``val_datasets``, else 0.
        init: Model file to start from (required for ``finetune-lw``).
        width: SegNet width multiplier in [0.001, 8] (None: the init model's, else 1.0); wider
            than the init model widens it by :func:`~sevnav.perception.model.widen_segnet`.
        input_size: Model input ``(h, w)`` [px], each side in [32, 4096] (None: the init
            model's, else (240, 480)).
        rgb: RGB input instead of gray (None: the init model's, else False).
        epochs: Epochs to run in this stage (a resumed run continues up to the same end).
        draws: Relative share of each training split in every batch, in ``datasets`` order
            (positive integers; empty: 1 each, the paper's balance). A batch of ``B`` samples
            holds ``draws[i]·B/sum(draws)`` samples of split ``i``.
        batch_size: Samples per step and process, a multiple of ``sum(draws)`` (None: 8 for
            one dataset, else ``sum(draws)``: one sample per dataset as in the paper).
        lr: Adam learning rate (None: the stage's default, :data:`DEFAULT_LR`).
        seed: Seed of weights, sampling, augmentation and dropout.
        max_steps_per_epoch: Cap on steps per epoch (None: the smallest dataset decides).
        max_val_frames: Cap on validation frames per validation split (None: all).
        workers: DataLoader worker processes (0: load in the training process).
        augment: Apply the paper's augmentation to training samples.
        weight_decay: Decoupled weight decay (AdamW); 0 is plain Adam as in the paper.
        schedule: ``"constant"`` or ``"cosine"`` (per step, after ``warmup_epochs`` of linear
            warm-up, down to ``min_lr_ratio`` × lr at the end of the stage).
        warmup_epochs: Epochs of linear warm-up from 0 (cosine schedule only).
        min_lr_ratio: Final learning rate of the cosine schedule, as a share of ``lr``.
        sord_alpha: SORD sharpness α inside φ (the paper's ``--dist_alpha``, 1).
        teacher: Model file of a teacher for distillation
            (:mod:`~sevnav.perception.training.teacher_targets`): its probabilities on every
            training frame, computed once, join the labels' targets (levels stages only).
        teacher_weight: λ in [0, 1], the teacher's share of the target
            ``(1 − λ)·q_label + λ·q_teacher``.
        teacher_temperature: The teacher's logits are divided by it (> 1 softens); its
            file's calibrated temperature is not used.
        bf16: Run forward and backward under CPU/CUDA bfloat16 autocast, channels-last
            (weights and optimizer stay float32).
        cache_dir: Folder of decoded-frame caches (:mod:`~sevnav.perception.training.frame_cache`)
            for the training splits; None reads the dataset files every time.
        select: What picks ``best.pt``: ``"loss"`` (validation loss), ``"rmse"`` (mean of
            the per-split validation RMSE) or ``"costmap"`` (the ``"objective"`` of the
            :class:`~sevnav.perception.training.validation.ValidationScorer` given to
            ``train``, which it then requires).
        batchnorm_frames: Before each validation, re-estimate every BatchNorm layer's running
            statistics on this many unaugmented training frames with dropout off
            (:func:`~sevnav.perception.batchnorm.reestimate_batchnorm_stats`), so validation,
            selection and the saved models use them; 0 keeps the running averages of training.
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        resume: Continue the run in ``out_dir`` from its ``resume.pt``.
        progress: Show tqdm progress bars on stderr (rank 0 only).
    """

    datasets: tuple[SplitSpec, ...]
    out_dir: str
    stage: str = "transfer"
    loss: str = "sord"
    val_datasets: tuple[SplitSpec, ...] = ()
    val_fraction: float | None = None
    init: str | None = None
    width: float | None = None
    input_size: tuple[int, int] | None = None
    rgb: bool | None = None
    epochs: int = 1
    draws: tuple[int, ...] = ()
    batch_size: int | None = None
    lr: float | None = None
    seed: int = 0
    max_steps_per_epoch: int | None = None
    max_val_frames: int | None = None
    workers: int = 0
    augment: bool = True
    weight_decay: float = 0.0
    schedule: str = "constant"
    warmup_epochs: float = 0.0
    min_lr_ratio: float = 0.01
    sord_alpha: float = 1.0
    teacher: str | None = None
    teacher_weight: float = 0.5
    teacher_temperature: float = 1.0
    bf16: bool = False
    cache_dir: str | None = None
    select: str = "loss"
    batchnorm_frames: int = 0
    device: str = "auto"
    resume: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise InputError(f"stage must be one of {STAGES}, got {self.stage!r}")
        if self.loss not in LOSSES:
            raise InputError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if not self.datasets:
            raise InputError("at least one training dataset is needed")
        if self.epochs < 1:
            raise InputError(f"epochs must be >= 1, got {self.epochs}")
        self._check_draws()
        size = self.input_size
        if size is not None and (len(size) != 2 or min(size) < MIN_INPUT_SIZE):
            raise InputError(
                f"input size must be (h, w) of at least {MIN_INPUT_SIZE} px (five 2x2 poolings), "
                f"got {tuple(size)}"
            )
        # the limits a model file must meet (a model trained beyond them could not be loaded),
        # checked before any tensor is allocated
        top_side = CONFIG_LIMITS["input_size"][1]
        if size is not None and max(size) > top_side:
            raise InputError(
                f"input size must be (h, w) of at most {top_side} px, got {tuple(size)}"
            )
        low, high = CONFIG_LIMITS["width"]
        if self.width is not None and not (math.isfinite(self.width) and low <= self.width <= high):
            raise InputError(f"width must be in [{low:g}, {high:g}], got {self.width}")
        if self.lr is not None and not (math.isfinite(self.lr) and self.lr > 0):
            raise InputError(f"learning rate must be a finite number > 0, got {self.lr}")
        for name in ("max_steps_per_epoch", "max_val_frames"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise InputError(f"{name} must be >= 1 or None, got {value}")
        self._check_optimisation()
        if self.workers < 0:
            raise InputError(f"workers must be >= 0, got {self.workers}")
        if self.batchnorm_frames < 0:
            raise InputError(f"batchnorm_frames must be >= 0, got {self.batchnorm_frames}")
        if self.stage == "finetune-lw" and self.init is None and not self.resume:
            raise InputError("stage finetune-lw continues a transfer model: give init (--init)")

    def _check_draws(self) -> None:
        """Validate the per-split draws and the batch size they divide."""
        n = len(self.datasets)
        draws = tuple(int(d) for d in self.draws)
        if draws and (len(draws) != n or min(draws) < 1):
            raise InputError(
                f"draws must give a positive integer for each of the {n} training datasets, "
                f"got {list(self.draws)}"
            )
        object.__setattr__(self, "draws", draws or (1,) * n)
        total = sum(self.draws)
        if self.batch_size is not None and (self.batch_size < 1 or self.batch_size % total):
            what = f"the {n} training datasets" if total == n else f"the draws' sum {total}"
            raise InputError(
                f"batch size must be a positive multiple of {what} (balanced batches), "
                f"got {self.batch_size}"
            )

    def _check_optimisation(self) -> None:
        """Validate the schedule, regularisation and selection settings."""
        if self.schedule not in SCHEDULES:
            raise InputError(f"schedule must be one of {SCHEDULES}, got {self.schedule!r}")
        if self.select not in SELECTIONS:
            raise InputError(f"select must be one of {SELECTIONS}, got {self.select!r}")
        finite = {
            "weight_decay": (self.weight_decay, 0.0),
            "warmup_epochs": (self.warmup_epochs, 0.0),
            "min_lr_ratio": (self.min_lr_ratio, 0.0),
        }
        for name, (value, low) in finite.items():
            if not (math.isfinite(value) and value >= low):
                raise InputError(f"{name} must be a finite number >= {low}, got {value}")
        if not self.min_lr_ratio <= 1.0:
            raise InputError(f"min_lr_ratio must be <= 1, got {self.min_lr_ratio}")
        if not (math.isfinite(self.sord_alpha) and self.sord_alpha > 0):
            raise InputError(f"sord_alpha must be a finite number > 0, got {self.sord_alpha}")
        self._check_teacher()

    def _check_teacher(self) -> None:
        """Validate the distillation settings."""
        if not (math.isfinite(self.teacher_weight) and 0.0 <= self.teacher_weight <= 1.0):
            raise InputError(f"teacher_weight must be in [0, 1], got {self.teacher_weight}")
        t = self.teacher_temperature
        if not (math.isfinite(t) and t > 0):
            raise InputError(f"teacher_temperature must be a finite number > 0, got {t}")
        if self.select == "costmap" and self.stage == "pretrain":
            raise InputError("select 'costmap' scores driveability levels, not pretraining classes")
        if self.teacher is not None and self.stage == "pretrain":
            raise InputError(
                "a teacher gives driveability levels: distil in the transfer or finetune-lw "
                "stage, not in pretrain"
            )

    @property
    def effective_batch_size(self) -> int:
        """Samples per step and process after applying the default."""
        if self.batch_size is not None:
            return self.batch_size
        return 8 if len(self.datasets) == 1 else sum(self.draws)

    @property
    def samples_per_source(self) -> tuple[int, ...]:
        """Samples of each training split in every batch (``datasets`` order)."""
        unit = self.effective_batch_size // sum(self.draws)
        return tuple(unit * d for d in self.draws)

    @property
    def effective_lr(self) -> float:
        """Learning rate after applying the stage default."""
        return DEFAULT_LR[self.stage] if self.lr is None else self.lr

    def lr_at(self, progress: float) -> float:
        """Learning rate at ``progress`` [epochs since the stage started, fractional].

        Constant schedule: ``effective_lr``. Cosine: linear warm-up over ``warmup_epochs``,
        then ``min + (lr − min)·(1 + cos(π·t))/2`` with ``t`` the share of the remaining
        epochs done and ``min = min_lr_ratio·lr``. A pure function of the position, so a
        resumed run follows the same curve.
        """
        lr = self.effective_lr
        if self.schedule == "constant":
            return lr
        if progress < self.warmup_epochs:
            return lr * max(progress, 0.0) / self.warmup_epochs
        span = max(self.epochs - self.warmup_epochs, 1e-9)
        t = min(max((progress - self.warmup_epochs) / span, 0.0), 1.0)
        low = self.min_lr_ratio * lr
        return low + (lr - low) * 0.5 * (1.0 + math.cos(math.pi * t))

    def to_json(self) -> dict[str, Any]:
        """Plain-typed form (specs as ``NAME:ROOT:SPLIT`` strings)."""
        out = asdict(self)
        out["datasets"] = [str(s) for s in self.datasets]
        out["val_datasets"] = [str(s) for s in self.val_datasets]
        out["draws"] = list(self.draws)
        out["input_size"] = list(self.input_size) if self.input_size else None
        return out
