r"""``sevnav train``: train the driveability SegNet (stages, datasets, resume; runs under torchrun).

Examples::

    sevnav train --stage pretrain --datasets cityscapes:DATA/cityscapes:train \\
        --val-datasets cityscapes:DATA/cityscapes:val --epochs 300 --out runs/pretrain
    sevnav train --stage transfer --init runs/pretrain/best.pt \\
        --datasets camvid:DATA/camvid:train,idd-lite:DATA/idd20k_lite:train --out runs/sord
    sevnav train --stage finetune-lw --init runs/sord/best.pt --datasets ... --out runs/lw
    sevnav train ... --out runs/sord --resume            # continue after a kill
    torchrun --nproc_per_node=4 -m sevnav.cli.main train ...   # data-parallel, same flags

Progress and logs go to stderr; the last line on stdout names the best model file. Exit 1 when
the loss becomes NaN or infinite (training diverged): one line on stderr says where, and names the
best model of earlier epochs if there is one; stdout stays empty.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from sevnav.cli.errors import EXIT_NO_RESULT, EXIT_OK, setup_logging
from sevnav.errors import InputError

__all__ = ["add_arguments", "run"]

_STAGE_EPOCHS = {"pretrain": 300, "transfer": 90, "finetune-lw": 110}
"""Default epochs per stage: the paper's 300 and 90, and LW fine-tuning to epoch 200."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``train`` options to ``parser``."""
    g = parser.add_argument_group("stage and data")
    g.add_argument(
        "--stage", choices=("pretrain", "transfer", "finetune-lw"), default="transfer",
        help="pretrain: dataset classes (one head per class list), one-hot, lr 1e-3; "
        "transfer: new 3-level head, lr 1e-4; "
        "finetune-lw: continue a 3-level model with LW loss weights (default: transfer)",
    )  # fmt: skip
    g.add_argument(
        "--loss", choices=("sord", "onehot"), default="sord",
        help="loss of the level stages (default: sord)",
    )  # fmt: skip
    g.add_argument(
        "--datasets", action="append", required=True, metavar="NAME:ROOT:SPLIT[,...]",
        help="training splits, comma-separated or repeated; batches take the same number of "
        "samples from each (see --draws)",
    )  # fmt: skip
    g.add_argument(
        "--draws", default=None, metavar="K[,K...]",
        help="relative share of each training split in every batch, in --datasets order "
        "(default: 1 each); split i gives K_i x B / sum(K) samples to a batch of B",
    )  # fmt: skip
    g.add_argument(
        "--val-datasets", action="append", default=[], metavar="NAME:ROOT:SPLIT[,...]",
        help="validation splits (each counts equally in the validation loss)",
    )  # fmt: skip
    g.add_argument(
        "--val-fraction", type=float, default=None, metavar="F",
        help="hold out this share of every training split for validation, by a hash of the "
        "frame name (default: 0.1 without --val-datasets, else 0)",
    )  # fmt: skip
    g.add_argument("--init", default=None, metavar="MODEL", help="model file to start from")
    g.add_argument("--out", required=True, metavar="DIR", help="run folder")
    g.add_argument("--resume", action="store_true", help="continue the run in --out")
    m = parser.add_argument_group("model")
    m.add_argument(
        "--width", type=float, default=None,
        help="SegNet width multiplier (default 1.0, or the --init model's; wider than the "
        "--init model widens it, keeping its function)",
    )  # fmt: skip
    m.add_argument(
        "--input-size", type=int, nargs=2, default=None, metavar=("H", "W"),
        help="model input size [px] (default 240 480, or the --init model's)",
    )  # fmt: skip
    m.add_argument(
        "--rgb", action=argparse.BooleanOptionalAction, default=None,
        help="RGB input instead of gray (default: gray, or the --init model's)",
    )  # fmt: skip
    o = parser.add_argument_group("optimisation")
    o.add_argument(
        "--epochs", type=int, default=None,
        help="epochs of this stage (default: 300 pretrain, 90 transfer, 110 finetune-lw)",
    )  # fmt: skip
    o.add_argument(
        "--batch-size", type=int, default=None,
        help="samples per step and process, a multiple of the number of datasets (of the "
        "sum of --draws) (default: 8 for one dataset, else one sample of each draw)",
    )  # fmt: skip
    o.add_argument(
        "--lr", type=float, default=None,
        help="Adam learning rate (default: 1e-3 pretrain, 1e-4 transfer and finetune-lw)",
    )  # fmt: skip
    o.add_argument("--seed", type=int, default=0, help="seed of everything random (default 0)")
    o.add_argument(
        "--max-steps-per-epoch", type=int, default=None, metavar="N",
        help="cap on steps per epoch (default: the smallest dataset decides)",
    )  # fmt: skip
    o.add_argument(
        "--max-val-frames", type=int, default=None, metavar="N",
        help="validate on the first N frames of every validation split (default: all)",
    )  # fmt: skip
    o.add_argument("--no-augment", action="store_true", help="train without augmentation")
    o.add_argument(
        "--weight-decay", type=float, default=0.0,
        help="decoupled weight decay (AdamW; default 0: Adam as in the paper)",
    )  # fmt: skip
    o.add_argument(
        "--schedule", choices=("constant", "cosine"), default="constant",
        help="learning rate: constant (the paper's) or warm-up then cosine decay per step",
    )  # fmt: skip
    o.add_argument(
        "--warmup-epochs", type=float, default=0.0, metavar="E",
        help="epochs of linear warm-up (cosine schedule; default 0)",
    )  # fmt: skip
    o.add_argument(
        "--min-lr-ratio", type=float, default=0.01, metavar="R",
        help="final cosine learning rate as a share of --lr (default 0.01)",
    )  # fmt: skip
    o.add_argument(
        "--sord-alpha", type=float, default=1.0, metavar="A",
        help="SORD sharpness alpha inside phi (default 1, the paper's)",
    )  # fmt: skip
    o.add_argument(
        "--select", choices=("loss", "rmse", "costmap"), default="loss",
        help="what picks best.pt: validation loss, mean per-split validation RMSE, or the "
        "costmap objective (far_lethal / 0.10 + near_missed / 0.20, mean over the validation "
        "splits with a dataset camera, at the best temperature of a ladder 0.125-2)",
    )  # fmt: skip
    o.add_argument(
        "--batchnorm-frames", type=int, default=0, metavar="N",
        help="before each validation, re-estimate the BatchNorm statistics on N unaugmented "
        "training frames with dropout off (default 0: keep training's running averages)",
    )  # fmt: skip
    d = parser.add_argument_group("distillation")
    d.add_argument(
        "--teacher", default=None, metavar="WEIGHTS",
        help="a teacher model file: its probabilities on every training frame (computed once, "
        "kept beside the frame cache) join the labels' targets",
    )  # fmt: skip
    d.add_argument(
        "--teacher-weight", type=float, default=0.5, metavar="L",
        help="the teacher's share of the target, in [0, 1] (default 0.5)",
    )  # fmt: skip
    d.add_argument(
        "--teacher-temperature", type=float, default=1.0, metavar="T",
        help="divide the teacher's logits by T (> 1 softens; default 1; its file's calibrated "
        "temperature is not used)",
    )  # fmt: skip
    r = parser.add_argument_group("runtime")
    r.add_argument("--workers", type=int, default=2, help="data loader processes (default 2)")
    r.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    r.add_argument(
        "--threads", type=int, default=None,
        help="torch threads per process (default: the CPUs divided among local processes)",
    )  # fmt: skip
    r.add_argument(
        "--bf16", action="store_true",
        help="bfloat16 autocast and channels-last (2-3x faster on CPUs with AMX/AVX512-BF16)",
    )  # fmt: skip
    r.add_argument(
        "--cache-dir", default=None, metavar="DIR",
        help="decode training frames once into memory-mapped arrays here (rebuilt when the "
        "data change)",
    )  # fmt: skip
    r.add_argument("--no-progress", action="store_true", help="no progress bars")


def _draws(text: str | None) -> tuple[int, ...]:
    """Parse ``--draws``: comma-separated positive integers (None: one of each split)."""
    if text is None:
        return ()
    try:
        draws = tuple(int(t) for t in text.split(","))
    except ValueError:
        draws = ()
    if not draws or min(draws) < 1:
        raise InputError(f"--draws: expected positive integers K[,K...], got {text!r}")
    return draws


def _threads(requested: int | None) -> int:
    if requested is not None:
        return requested
    local = max(1, int(os.environ.get("LOCAL_WORLD_SIZE", "1")))
    return max(1, len(os.sched_getaffinity(0)) // local)


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav train`` with parsed arguments; returns the exit code."""
    from sevnav.perception.runtime import configure_runtime
    from sevnav.perception.training import TrainConfig, train
    from sevnav.perception.training.data import parse_dataset_specs
    from sevnav.perception.training.state import BEST_FILE

    rank = int(os.environ.get("RANK", "0"))
    setup_logging()
    if rank != 0:
        logging.getLogger().setLevel(logging.WARNING)
    configure_runtime(_threads(args.threads))
    config = TrainConfig(
        datasets=parse_dataset_specs(args.datasets),
        out_dir=args.out,
        stage=args.stage,
        loss=args.loss,
        val_datasets=parse_dataset_specs(args.val_datasets),
        val_fraction=args.val_fraction,
        init=args.init,
        width=args.width,
        input_size=tuple(args.input_size) if args.input_size else None,
        rgb=args.rgb,
        epochs=_STAGE_EPOCHS[args.stage] if args.epochs is None else args.epochs,
        draws=_draws(args.draws),
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        max_steps_per_epoch=args.max_steps_per_epoch,
        max_val_frames=args.max_val_frames,
        workers=args.workers,
        augment=not args.no_augment,
        weight_decay=args.weight_decay,
        schedule=args.schedule,
        warmup_epochs=args.warmup_epochs,
        min_lr_ratio=args.min_lr_ratio,
        sord_alpha=args.sord_alpha,
        teacher=args.teacher,
        teacher_weight=args.teacher_weight,
        teacher_temperature=args.teacher_temperature,
        bf16=args.bf16,
        cache_dir=args.cache_dir,
        select=args.select,
        batchnorm_frames=args.batchnorm_frames,
        device=args.device,
        resume=args.resume,
        progress=not args.no_progress,
    )
    scorer = None
    if config.select == "costmap":
        from sevnav.sim_env.operating_point import CostmapObjectiveScorer

        scorer = CostmapObjectiveScorer()
    try:
        result = train(config, scorer=scorer)
    except RuntimeError as exc:  # torch's allocators: CUDA's OutOfMemoryError, the CPU's
        if not ("out of memory" in str(exc) or "can't allocate memory" in str(exc)):
            raise
        raise MemoryError(
            f"a batch of {config.batch_size} at input size "
            f"{config.input_size or 'default'} and width {config.width or 'default'}: lower "
            "--batch-size, --input-size or --width"
        ) from None
    except FloatingPointError as exc:  # the loss became NaN or infinite
        if rank == 0:
            best = Path(args.out) / BEST_FILE
            kept = f"; {best} of an earlier epoch is kept" if best.is_file() else "; no model saved"
            print(f"sevnav train: {' '.join(str(exc).split())}{kept}", file=sys.stderr)
        return EXIT_NO_RESULT
    if rank == 0:
        print(
            f"best epoch {result.best_epoch}, val loss {result.best_val_loss:.4f}: "
            f"{result.out_dir / 'best.pt'}"
        )
    return EXIT_OK
