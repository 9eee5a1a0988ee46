r"""``sevnav predict``: per-frame level maps and expected driveability of a labelled split.

Example::

    sevnav predict --dataset camvid --root DATA/camvid --split val --out preds/ \\
        --weights runs/lw/best.pt

Writes, for every frame, at the frame's original size: ``<name>_levels.png`` (uint8 argmax
level, values 1..3), ``<name>_expected.npy`` (float32 expected driveability in [1, 3]) and
``<name>_probs.npy`` (``(3, H, W)`` float32 probabilities [impossible, possible, preferable],
12 bytes a pixel: what ``sevnav benchmark --perception cached`` replays). Frames are segmented
in chunks of ``--chunk-size`` on ``--executor local|ray`` (:mod:`sevnav.cli.executor_option`);
the driver alone writes the files.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sevnav.cli.errors import EXIT_OK, setup_logging
from sevnav.cli.evaluate_command import add_dataset_arguments, open_split
from sevnav.files import open_atomic

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``predict`` options to ``parser``."""
    add_dataset_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav predict`` with parsed arguments; returns the exit code."""
    from sevnav.cli.executor_option import absolute_paths, executor_from_args
    from sevnav.cli.split_chunks import predict_chunk, run_chunks, split_setup
    from sevnav.sim_env.predictors import save_probabilities

    setup_logging()
    absolute_paths(args)  # a Ray worker's folder is not this one
    segmenter, frames = open_split(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(frames) if args.limit is None else min(args.limit, len(frames))
    count = 0
    with executor_from_args(args) as executor:
        setup = split_setup(args, frames, segmenter, executor)
        for chunk in run_chunks(
            executor, setup, predict_chunk, n, args.chunk_size, progress=not args.no_progress,
            desc=f"predict {args.dataset}:{args.split}",
        ):  # fmt: skip
            for frame in chunk:  # the driver alone writes
                with open_atomic(out / f"{frame.name}_levels.png", "wb") as f:
                    f.write(frame.levels_png)
                with open_atomic(out / f"{frame.name}_expected.npy", "wb") as f:
                    np.save(f, frame.expected)
                save_probabilities(out, frame.name, frame.probs)
                count += 1
    print(f"{count} frames: {out}")
    return EXIT_OK
