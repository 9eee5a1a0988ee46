"""Configuration of one training run (a frozen dataclass: it travels into files as a unit)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from sevnav.perception.model import MIN_INPUT_SIZE
from sevnav.perception.train_data import SplitSpec

__all__ = ["DEFAULT_LR", "LOSSES", "STAGES", "TrainConfig"]

STAGES = ("pretrain", "transfer", "finetune-lw")
"""Training stages of the paper, in order."""

LOSSES = ("sord", "onehot")
"""Loss of the levels stages: SORD soft labels or one-hot labels, both with the KL loss."""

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
        width: SegNet width multiplier (None: the init model's, else 1.0).
        input_size: Model input ``(h, w)`` [px] (None: the init model's, else (240, 480)).
        rgb: RGB input instead of gray (None: the init model's, else False).
        epochs: Epochs to run in this stage (a resumed run continues up to the same end).
        batch_size: Samples per step and process, a multiple of the number of training
            datasets (None: 8 for one dataset, else one sample per dataset as in the paper).
        lr: Adam learning rate (None: the stage's default, :data:`DEFAULT_LR`).
        seed: Seed of weights, sampling, augmentation and dropout.
        max_steps_per_epoch: Cap on steps per epoch (None: the smallest dataset decides).
        max_val_frames: Cap on validation frames per validation split (None: all).
        workers: DataLoader worker processes (0: load in the training process).
        augment: Apply the paper's augmentation to training samples.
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
    batch_size: int | None = None
    lr: float | None = None
    seed: int = 0
    max_steps_per_epoch: int | None = None
    max_val_frames: int | None = None
    workers: int = 0
    augment: bool = True
    device: str = "auto"
    resume: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"stage must be one of {STAGES}, got {self.stage!r}")
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if not self.datasets:
            raise ValueError("at least one training dataset is needed")
        if self.epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs}")
        n = len(self.datasets)
        if self.batch_size is not None and (self.batch_size < 1 or self.batch_size % n):
            raise ValueError(
                f"batch size must be a positive multiple of the {n} training datasets "
                f"(balanced batches), got {self.batch_size}"
            )
        size = self.input_size
        if size is not None and (len(size) != 2 or min(size) < MIN_INPUT_SIZE):
            raise ValueError(
                f"input size must be (h, w) of at least {MIN_INPUT_SIZE} px (five 2x2 poolings), "
                f"got {tuple(size)}"
            )
        if self.width is not None and not self.width > 0:
            raise ValueError(f"width must be > 0, got {self.width}")
        if self.lr is not None and not self.lr > 0:
            raise ValueError(f"learning rate must be > 0, got {self.lr}")
        for name in ("max_steps_per_epoch", "max_val_frames"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be >= 1 or None, got {value}")
        if self.workers < 0:
            raise ValueError(f"workers must be >= 0, got {self.workers}")
        if self.stage == "finetune-lw" and self.init is None and not self.resume:
            raise ValueError("stage finetune-lw continues a transfer model: give init (--init)")

    @property
    def effective_batch_size(self) -> int:
        """Samples per step and process after applying the default."""
        if self.batch_size is not None:
            return self.batch_size
        return 8 if len(self.datasets) == 1 else len(self.datasets)

    @property
    def effective_lr(self) -> float:
        """Learning rate after applying the stage default."""
        return DEFAULT_LR[self.stage] if self.lr is None else self.lr

    def to_json(self) -> dict[str, Any]:
        """Plain-typed form (specs as ``NAME:ROOT:SPLIT`` strings)."""
        out = asdict(self)
        out["datasets"] = [str(s) for s in self.datasets]
        out["val_datasets"] = [str(s) for s in self.val_datasets]
        out["input_size"] = list(self.input_size) if self.input_size else None
        return out
