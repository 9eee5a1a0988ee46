r"""``sevnav evaluate``: the paper's driveability metrics of a model on one labelled split.

Example::

    sevnav evaluate --dataset camvid --root DATA/camvid --split val --weights runs/lw/best.pt \\
        --json camvid_val.json

Prints a table on stdout; ``--json`` writes ``{"R", "Rw", "P", "Pw", "MS", "RMSE", "far_lethal",
"near_missed", "n_images", "n_pixels"}`` (fractions in [0, 1], RMSE in rank units, null where a
ratio has no pixel or cell). The two grid metrics (``sevnav.sim_env.grid_metrics``) are computed
on the default grid (0.1 m, x 0–20 m, y ±10 m) with the dataset's camera
(``sevnav.sim_env.cameras``), cells pooled over the split. Frames are segmented in chunks of
``--chunk-size`` on ``--executor local|ray`` (:mod:`sevnav.cli.executor_option`); the chunks'
sums are merged on the driver, so the metrics are the same either way. ``--per-class`` splits
them by the dataset class of each ground-truth cell: a second table, and ``"grid_per_class"``
in the JSON (``{class: {"far_free_cells", "far_lethal", "near_impossible_cells", "near_missed"}}``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from sevnav.cli.backend_option import add_backend_argument, backend_from_args
from sevnav.cli.errors import EXIT_OK, setup_logging
from sevnav.cli.executor_option import add_executor_arguments
from sevnav.errors import InputError
from sevnav.files import write_atomic

__all__ = ["JSON_KEYS", "add_arguments", "format_table", "run"]

_PERCENT = ("R", "Rw", "P", "Pw", "MS")
_GRID = ("far_lethal", "near_missed")
JSON_KEYS = ("R", "Rw", "P", "Pw", "MS", "RMSE", *_GRID, "n_images", "n_pixels")
"""Keys of the ``--json`` file, in order."""


def _device(text: str) -> str:
    kind, _, index = text.partition(":")
    if kind not in ("cpu", "cuda") or (index and (kind == "cpu" or not index.isdigit())):
        raise argparse.ArgumentTypeError(f"expected cpu, cuda or cuda:N, got {text!r}")
    return text


def add_dataset_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared with ``predict``: the split, the model, the runtime."""
    parser.add_argument("--dataset", required=True, metavar="NAME", help="dataset name")
    parser.add_argument("--root", required=True, metavar="DIR", help="dataset root folder")
    parser.add_argument("--split", required=True, metavar="SPLIT", help="split name")
    parser.add_argument(
        "--weights", default=None, metavar="FILE", help="model file (default: the bundled model)"
    )
    parser.add_argument("--limit", type=int, default=None, metavar="N", help="first N frames")
    parser.add_argument("--batch-size", type=int, default=8, help="frames per forward pass")
    parser.add_argument(
        "--device", type=_device, default="cpu", help="cpu, cuda or cuda:N (default cpu)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_argument(parser)
    add_executor_arguments(parser, unit="frames", chunk_size=16)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``evaluate`` options to ``parser``."""
    add_dataset_arguments(parser)
    parser.add_argument("--json", default=None, metavar="OUT", help="write the metrics here")
    parser.add_argument(
        "--holdout",
        type=float,
        default=None,
        metavar="F",
        help="evaluate only the frames that `sevnav train --val-fraction F` held out of this split",
    )
    parser.add_argument(
        "--per-class",
        action="store_true",
        help="also split far_lethal and near_missed by the dataset class of each cell",
    )


def format_table(label: str, metrics: dict[str, float | int]) -> str:
    """The metrics as a small text table (percentages for R, Rw, P, Pw, MS and grid metrics)."""
    lines = [f"{label}: {metrics['n_images']} images, {metrics['n_pixels']} labelled pixels"]
    for key in _PERCENT:
        value = float(metrics[key])
        lines.append(f"  {key:<5}{'n/a' if math.isnan(value) else f'{100 * value:7.2f} %'}")
    rmse = float(metrics["RMSE"])
    lines.append(f"  {'RMSE':<5}{'n/a' if math.isnan(rmse) else f'{rmse:7.3f}'}")
    for key in _GRID:
        if key in metrics:
            value = float(metrics[key])
            lines.append(f"  {key:<12}{'n/a' if math.isnan(value) else f'{100 * value:7.2f} %'}")
    return "\n".join(lines)


def format_class_table(per_class: dict[str, dict[str, float | int]]) -> str:
    """Per-class grid metrics as a text table (classes with a cell in either band)."""
    width = max([len("class"), *(len(name) for name in per_class)]) + 2
    lines = [f"  {'class':<{width}}{'near cells':>11}{'missed':>9}{'far cells':>11}{'lethal':>9}"]
    for name, m in per_class.items():
        near, far = int(m["near_impossible_cells"]), int(m["far_free_cells"])
        if not (near or far):
            continue
        missed, lethal = float(m["near_missed"]), float(m["far_lethal"])
        lines.append(f"  {name:<{width}}{near:>11}{_share(missed):>9}{far:>11}{_share(lethal):>9}")
    return "\n".join(lines)


def _share(value: float) -> str:
    return "-" if math.isnan(value) else f"{100 * value:.1f} %"


def open_split(args: argparse.Namespace):  # noqa: ANN201 - (segmenter, frames)
    """Load the model and open the split named by the shared options."""
    from sevnav.perception import Segmenter, open_dataset

    if args.limit is not None and args.limit < 1:
        raise InputError(f"--limit must be >= 1, got {args.limit}")
    if args.batch_size < 1:
        raise InputError(f"--batch-size must be >= 1, got {args.batch_size}")
    if args.device.startswith("cuda") and args.executor == "ray":  # tasks ask for CPUs only
        raise InputError(f"--device {args.device} runs locally: --executor ray uses CPUs only")
    if args.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise InputError(f"--device {args.device} asked for, but torch sees no CUDA device")
    frames = open_dataset(args.dataset, args.root, split=args.split)
    segmenter = Segmenter.load(args.weights, backend=backend_from_args(args), device=args.device)
    segmenter.batch_size = args.batch_size
    return segmenter, frames


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav evaluate`` with parsed arguments; returns the exit code."""
    import functools

    from sevnav.cli.executor_option import absolute_paths, executor_from_args
    from sevnav.cli.split_chunks import evaluate_chunk, run_chunks, split_setup
    from sevnav.perception.evaluation import METRIC_KEYS
    from sevnav.perception.metrics import DriveabilityMetrics
    from sevnav.sim_env.cameras import default_camera
    from sevnav.sim_env.grid_metrics import ProjectedGridMetrics

    setup_logging()
    absolute_paths(args)  # a Ray worker's folder is not this one
    segmenter, frames = open_split(args)
    class_names = tuple(getattr(frames, "class_names", ()))
    label = f"{args.dataset}:{args.split}"
    if args.holdout is not None:
        from sevnav.perception.training.data import holdout_frames

        frames = holdout_frames(frames, args.holdout, dataset=args.dataset, split=args.split)
        label += f"+holdout{args.holdout:g}"
    n = len(frames) if args.limit is None else min(args.limit, len(frames))
    if n == 0:
        raise InputError(f"{label}: no frames to evaluate")
    pixel = DriveabilityMetrics()
    grid = ProjectedGridMetrics(functools.partial(default_camera, args.dataset))
    with executor_from_args(args) as executor:
        setup = split_setup(args, frames, segmenter, executor, per_class=args.per_class)
        desc = f"evaluate {label}"
        for chunk_pixel, chunk_grid in run_chunks(
            executor, setup, evaluate_chunk, n, args.chunk_size, progress=not args.no_progress,
            desc=desc,
        ):  # fmt: skip
            pixel.merge(chunk_pixel)
            grid.merge(chunk_grid)
    pixel_metrics = pixel.compute()
    merged = {**{key: pixel_metrics[key] for key in METRIC_KEYS}, **grid.compute()}
    metrics: dict[str, object] = {key: merged[key] for key in JSON_KEYS}
    print(format_table(label, merged))
    if args.per_class:
        per_class = grid.compute_per_class(class_names or [str(i) for i in range(256)])
        print(format_class_table(per_class))
        metrics["grid_per_class"] = per_class
    if args.json is not None:
        write_atomic(Path(args.json), json.dumps(_json_safe(metrics), indent=2) + "\n")
    return EXIT_OK


def _json_safe(value: object) -> object:
    """``value`` with NaN floats turned into None, through dicts."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, float) and math.isnan(value):
        return None
    return value
