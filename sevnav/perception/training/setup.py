"""Setting up a training run: open the datasets, build or load the model, restore state.

:func:`prepare_sources` opens the training and validation splits and holds out part of the
training splits for validation. :func:`prepare_model` builds the network for the stage (a fresh
one, a pretrained one with a new head, or a 3-class one to fine-tune), creates Adam, and, for a
resumed run, restores model, optimizer, epoch, best validation loss, history and RNG states
from ``resume.pt``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.perception.checkpoint import load_model
from sevnav.perception.datasets import Frame, open_dataset
from sevnav.perception.loss_weights import TRAIN_RANGE
from sevnav.perception.model import SegNet, build_segnet, widen_segnet
from sevnav.perception.training.class_heads import ClassHeads, group_class_heads
from sevnav.perception.training.config import TrainConfig
from sevnav.perception.training.data import SplitSpec, Target, holdout_mask
from sevnav.perception.training.state import RESUME_FILE, load_state, optimizer_file

__all__ = [
    "RunSetup",
    "Sources",
    "ValSource",
    "prepare_model",
    "log_sources",
    "prepare_sources",
]

_log = logging.getLogger(__name__)

NUM_LEVELS = 3
DEFAULT_INPUT_SIZE = (240, 480)
_RESUME_KEYS = (
    "stage", "loss", "datasets", "draws", "val_datasets", "val_fraction", "seed", "augment",
    "sord_alpha", "select", "teacher", "teacher_weight", "teacher_temperature",
)  # fmt: skip
_KEY_DEFAULTS = {
    f.name: f.default for f in fields(TrainConfig) if f.name in _RESUME_KEYS
}  # a key missing from an older run's resume.pt had its default


@dataclass(frozen=True, eq=False)
class ValSource:
    """One validation split: frames and the indices used.

    Attributes:
        label: Name in logs (``NAME:SPLIT``, ``+holdout`` for a hold-out of a training split).
        frames: The split's frames.
        positions: Frame indices that are validation frames.
        head: Output channels ``[start, stop)`` of the split's class head (``pretrain``;
            None otherwise).
        dataset: Dataset name as ``open_dataset`` knows it (``camvid``, ...); empty if unknown.
    """

    label: str
    frames: Sequence[Frame]
    positions: NDArray[np.int64]
    head: tuple[int, int] | None = None
    dataset: str = ""


@dataclass(frozen=True, eq=False)
class Sources:
    """Opened datasets of a run.

    Attributes:
        train: Frames of each training split.
        train_positions: Per training split, the indices trained on (hold-out removed).
        val: Validation splits.
        class_names: The pretraining model's output classes: the training splits' class
            list, or with several lists one block per list (:mod:`.class_heads`).
        train_heads: Per training split, the output channels ``[start, stop)`` of its class
            head (``pretrain``; empty otherwise).
    """

    train: list[Sequence[Frame]]
    train_positions: list[NDArray[np.int64]]
    val: list[ValSource]
    class_names: tuple[str, ...]
    train_heads: list[tuple[int, int]] = field(default_factory=list)


def _names(frames: Sequence[Frame]) -> Sequence[str]:
    names = getattr(frames, "names", None)  # LabelledDataset lists names without reading files
    return names if names is not None else [f.name for f in frames]


def _open(spec: SplitSpec) -> Sequence[Frame]:
    return open_dataset(spec.name, spec.root, split=spec.split)


def _class_list(frames: Sequence[Frame]) -> tuple[str, ...]:
    return tuple(getattr(frames, "class_names", ()))


def _with_class_heads(
    config: TrainConfig, train: list[Sequence[Frame]], val: list[ValSource]
) -> tuple[ClassHeads, list[tuple[int, int]], list[ValSource]]:
    """The pretraining heads, each training split's head, and the validation splits with theirs.

    Raises:
        ValueError: A split has no class list, or a validation split's class list is not one of
            the training splits'.
    """
    train_splits = [
        (str(spec), spec.name, _class_list(frames))
        for spec, frames in zip(config.datasets, train, strict=True)
    ]
    heads, train_head_of = group_class_heads(train_splits)
    _, val_head_of = group_class_heads(
        train_splits + [(v.label, v.label, _class_list(v.frames)) for v in val]
    )
    val_head_of = val_head_of[len(train_splits) :]
    for v, head in zip(val, val_head_of, strict=True):
        if head >= len(heads.slices):
            raise InputError(
                f"validation split {v.label} has classes {list(_class_list(v.frames))}, which "
                "no training split has: pretraining can only validate the heads it trains"
            )
    val = [replace(v, head=heads.slices[h]) for v, h in zip(val, val_head_of, strict=True)]
    return heads, [heads.slices[h] for h in train_head_of], val


def prepare_sources(config: TrainConfig) -> Sources:
    """Open the splits of ``config`` and split off the validation hold-out.

    Raises:
        FileNotFoundError: A dataset root does not exist.
        ValueError: Unknown dataset, no validation frames, or (``pretrain``) a split without
            a class list or a validation split whose class list no training split has.
    """
    fraction = config.val_fraction
    if fraction is None:
        fraction = 0.0 if config.val_datasets else 0.1
    train, positions, val = [], [], []
    for spec in config.datasets:
        frames = _open(spec)
        held = holdout_mask(_names(frames), fraction, salt=f"{spec.name}:{spec.split}")
        if held.all():
            raise InputError(f"validation hold-out took every frame of {spec}")
        train.append(frames)
        positions.append(np.flatnonzero(~held))
        if held.any():
            label = f"{spec.name}:{spec.split}+holdout"
            val.append(ValSource(label, frames, np.flatnonzero(held), dataset=spec.name))
    for spec in config.val_datasets:
        frames = _open(spec)
        label = f"{spec.name}:{spec.split}"
        val.append(ValSource(label, frames, np.arange(len(frames)), dataset=spec.name))
    if not val:
        raise InputError(
            "no validation frames: give validation datasets (--val-datasets) or a larger "
            f"hold-out fraction (--val-fraction, now {fraction})"
        )
    if config.stage != "pretrain":
        class_names = _class_list(train[0])
        return Sources(train=train, train_positions=positions, val=val, class_names=class_names)
    heads, train_heads, val = _with_class_heads(config, train, val)
    if len(heads.slices) > 1:
        _log.info(
            "pretraining %d class heads (one per class list): %s",
            len(heads.slices),
            ", ".join(f"{heads.names[a].split('/')[0]} {b - a}" for a, b in heads.slices),
        )
    return Sources(
        train=train,
        train_positions=positions,
        val=val,
        class_names=heads.names,
        train_heads=train_heads,
    )


def log_sources(config: TrainConfig, sources: Sources) -> None:
    """Log the number of training and validation frames of every split."""
    for spec, pos in zip(config.datasets, sources.train_positions, strict=True):
        _log.info("train %s: %d frames", spec, len(pos))
    cap = config.max_val_frames
    for v in sources.val:
        n = len(v.positions)
        used = "" if cap is None or cap >= n else f" ({cap} used: --max-val-frames)"
        _log.info("val %s: %d frames%s", v.label, n, used)


@dataclass(eq=False)
class RunSetup:
    """The model, optimizer and run state of a training run.

    Attributes:
        config: The run's configuration.
        out_dir: Run folder.
        model: The network (on its device, unwrapped).
        optimizer: Adam over the model's parameters.
        state: Run state (``epoch``, ``stage_start_epoch``, ``best_val_loss``, ``best_epoch``,
            ``history``, ``rng``, ``model_config``, ``config``), saved in ``resume.pt``.
        input_size: Model input ``(h, w)`` [px].
        class_names: Class names of the model's outputs.
    """

    config: TrainConfig
    out_dir: Path
    model: SegNet
    optimizer: torch.optim.Optimizer
    state: dict[str, Any]
    input_size: tuple[int, int]
    class_names: tuple[str, ...] = field(default=())

    @property
    def target(self) -> Target:
        """``"classes"`` when pretraining, else ``"levels"``."""
        return "classes" if self.config.stage == "pretrain" else "levels"

    @property
    def rgb(self) -> bool:
        """Whether the model takes 3 colour channels."""
        return self.model.in_channels == 3

    @property
    def lw_range(self) -> tuple[float, float] | None:
        """``out_range`` of the LW loss weights, None outside ``finetune-lw``."""
        return TRAIN_RANGE if self.config.stage == "finetune-lw" else None

    def model_meta(self, *, epoch: int, val_loss: float) -> dict[str, Any]:
        """Plain-typed ``meta`` of the model files."""
        return {
            "stage": self.config.stage,
            "loss": "onehot" if self.config.stage == "pretrain" else self.config.loss,
            "loss_weights": self.lw_range is not None,
            "epoch": epoch,
            "val_loss": val_loss,
            "outputs": "classes" if self.target == "classes" else "levels",
            "class_names": list(self.class_names),
            "datasets": [str(s) for s in self.config.datasets],
            "seed": self.config.seed,
            "sord_alpha": self.config.sord_alpha,
            **(
                {}
                if self.config.teacher is None
                else {
                    "teacher": self.config.teacher,
                    "teacher_weight": self.config.teacher_weight,
                    "teacher_temperature": self.config.teacher_temperature,
                }
            ),
        }

    def describe(self) -> dict[str, Any]:
        """The resolved configuration written to ``config.json``."""
        return {**self.config.to_json(), "resolved": self.state["model_config"]}


def _model_config(model: SegNet, input_size: tuple[int, int]) -> dict[str, Any]:
    return {
        "num_classes": model.num_classes,
        "width": model.width,
        "in_channels": model.in_channels,
        "drop_rate": model.drop_rate,
        "input_size": list(input_size),
    }


def _check_like(config: TrainConfig, model: SegNet, origin: str) -> None:
    if config.width is not None and not math.isclose(config.width, model.width):
        raise InputError(f"width {config.width} given, but {origin} has width {model.width}")
    if config.rgb is not None and config.rgb != (model.in_channels == 3):
        raise InputError(
            f"{'RGB' if config.rgb else 'gray'} input asked for, but {origin} takes "
            f"{model.in_channels} channel(s)"
        )


def _fresh_model(
    config: TrainConfig, num_classes: int
) -> tuple[SegNet, tuple[int, int], int, dict[str, Any] | None]:
    """Model, input size, start epoch, optimizer state (or None) of a new run."""
    if config.init is None:
        if config.stage == "transfer":
            _log.info("no init model: training the 3-level model from scratch")
        model = build_segnet(
            num_classes=num_classes,
            width=1.0 if config.width is None else config.width,
            in_channels=3 if config.rgb else 1,
        )
        h, w = config.input_size or DEFAULT_INPUT_SIZE
        return model, (h, w), 0, None
    model, info = load_model(config.init)
    if config.rgb and model.in_channels == 1:
        _log.info("init model %s takes gray input: expanding its first conv to RGB", config.init)
        model.expand_gray_to_rgb()
    if (
        config.width is not None
        and config.width > model.width
        and not math.isclose(config.width, model.width)
        and config.stage != "finetune-lw"
    ):
        _log.info(
            "init model %s has width %g: widening it to %g (same function, zero-linked new "
            "channels)",
            config.init,
            model.width,
            config.width,
        )
        model = widen_segnet(model, config.width)
    _check_like(config, model, f"init model {config.init}")
    h, w = config.input_size or info["config"]["input_size"]
    size = (int(h), int(w))
    if config.stage != "finetune-lw":
        # transfer from a class model (pretrain) gets a new 3-level head; a 3-level init keeps
        # its head, so transfer can also continue a level model (e.g. at a lower lr).
        is_level_model = (info.get("meta") or {}).get("outputs") == "levels"
        keep = model.num_classes == num_classes and (config.stage != "transfer" or is_level_model)
        if not keep:
            model.replace_head(num_classes)
        return model, size, 0, None
    if model.num_classes != NUM_LEVELS:
        raise InputError(
            f"finetune-lw continues a 3-level model; {config.init} has {model.num_classes} outputs"
        )
    opt_path = optimizer_file(config.init)
    if not opt_path.is_file():
        _log.warning("no %s next to %s: starting Adam afresh", opt_path.name, config.init)
        return model, size, int(info["meta"].get("epoch", 0) or 0), None
    opt_state = load_state(opt_path, kind="optimizer")
    return model, size, int(opt_state["epoch"]), opt_state["optimizer"]


def _new_state(
    config: TrainConfig, model: SegNet, size: tuple[int, int], epoch: int
) -> dict[str, Any]:
    return {
        "epoch": epoch,
        "stage_start_epoch": epoch,
        "best_val_loss": math.inf,
        "best_epoch": epoch,
        "history": [],
        "rng": [],
        "model_config": _model_config(model, size),
        "config": config.to_json(),
    }


def _resume(config: TrainConfig, out_dir: Path) -> tuple[SegNet, dict[str, Any]]:
    state = load_state(out_dir / RESUME_FILE, kind="resume")
    saved, now = state["config"], config.to_json()
    saved = {k: saved.get(k, _KEY_DEFAULTS.get(k)) for k in _RESUME_KEYS}
    if not saved["draws"]:  # a run from before draws existed drew one of each
        saved["draws"] = [1] * len(saved["datasets"])
    diff = [k for k in _RESUME_KEYS if saved[k] != now.get(k)]
    if diff:
        raise InputError(
            f"--resume with settings that differ from the run in {out_dir}: "
            + ", ".join(f"{k}: {saved.get(k)!r} there, {now.get(k)!r} now" for k in diff)
        )
    mc = state["model_config"]
    model = SegNet(
        int(mc["num_classes"]), float(mc["width"]), int(mc["in_channels"]), float(mc["drop_rate"])
    )
    model.load_state_dict(state.pop("model"))
    return model, state


def prepare_model(
    config: TrainConfig, sources: Sources, *, device: torch.device, is_main: bool = True
) -> RunSetup:
    """Build (or restore) the model, optimizer and run state for ``config``.

    Raises:
        FileNotFoundError: ``init`` or (``resume``) ``resume.pt`` does not exist.
        ValueError: ``out_dir`` already holds a run (without ``resume``), or the init model,
            optimizer state or resumed run does not fit the configuration.
    """
    out_dir = Path(config.out_dir)
    pretrain = config.stage == "pretrain"
    num_classes = len(sources.class_names) if pretrain else NUM_LEVELS
    class_names = sources.class_names if pretrain else ("impossible", "possible", "preferable")
    opt_state = None
    if config.resume:
        model, state = _resume(config, out_dir)
        opt_state = state.pop("optimizer")
        size = tuple(state["model_config"]["input_size"])
        _log.info("resuming %s after epoch %d", out_dir, state["epoch"])
    else:
        if (out_dir / RESUME_FILE).exists():
            raise InputError(
                f"{out_dir} already holds a training run; pass --resume to continue it "
                "or choose another --out"
            )
        model, size, epoch, opt_state = _fresh_model(config, num_classes)
        state = _new_state(config, model, size, epoch)
    model.to(device)
    if config.bf16:
        model.to(memory_format=torch.channels_last)  # type: ignore[call-overload, unused-ignore]  # torch stubs
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=config.effective_lr, weight_decay=config.weight_decay
    )
    if opt_state is not None:
        try:
            optimizer.load_state_dict(opt_state)
        except (ValueError, KeyError, RuntimeError) as exc:
            raise InputError(f"optimizer state does not fit the model: {exc}") from exc
    for group in optimizer.param_groups:
        group["lr"] = config.effective_lr
        group["weight_decay"] = config.weight_decay
        if "decoupled_weight_decay" in group:  # an Adam state loaded into AdamW
            group["decoupled_weight_decay"] = True
    if is_main:
        out_dir.mkdir(parents=True, exist_ok=True)
    return RunSetup(
        config, out_dir, model, optimizer, state, (int(size[0]), int(size[1])), class_names
    )
