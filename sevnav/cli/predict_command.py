r"""``sevnav predict``: per-frame level maps and expected driveability of a labelled split.

Example::

    sevnav predict --dataset camvid --root DATA/camvid --split val --out preds/ \\
        --weights runs/lw/best.pt

Writes, for every frame, at the frame's original size: ``<name>_levels.png`` (uint8 argmax
level, values 1..3), ``<name>_expected.npy`` (float32 expected driveability in [1, 3]) and
``<name>_probs.npy`` (``(3, H, W)`` float32 probabilities [impossible, possible, preferable],
12 bytes a pixel: what ``sevnav benchmark --perception cached`` replays).
"""

from __future__ import annotations

import argparse
import errno
from pathlib import Path

import numpy as np

from sevnav.cli.errors import EXIT_OK, setup_logging
from sevnav.cli.evaluate_command import add_dataset_arguments, open_split
from sevnav.errors import InputError
from sevnav.files import open_atomic

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``predict`` options to ``parser``."""
    add_dataset_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav predict`` with parsed arguments; returns the exit code."""
    import cv2

    from sevnav.perception.evaluation import iter_predictions
    from sevnav.sim_env.predictors import save_probabilities

    setup_logging()
    segmenter, frames = open_split(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    count = 0
    for frame, pred in iter_predictions(
        segmenter,
        frames,
        limit=args.limit,
        batch_size=args.batch_size,
        progress=not args.no_progress,
        desc=f"predict {args.dataset}:{args.split}",
    ):
        if "/" in frame.name or "\\" in frame.name:
            raise InputError(f"frame name {frame.name!r} must not contain a path separator")
        levels_png = out / f"{frame.name}_levels.png"
        ok, png = cv2.imencode(".png", pred.levels)  # encoded in memory: no name reaches OpenCV
        if not ok:
            raise OSError(errno.EIO, "OpenCV could not encode the level map", str(levels_png))
        with open_atomic(levels_png, "wb") as f:
            f.write(png.tobytes())
        with open_atomic(out / f"{frame.name}_expected.npy", "wb") as f:
            np.save(f, pred.expected.astype(np.float32))
        save_probabilities(out, frame.name, pred.probs)
        count += 1
    print(f"{count} frames: {out}")
    return EXIT_OK
