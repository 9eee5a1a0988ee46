r"""Pack labelled splits into one small ``folder`` dataset, to train a teacher on another machine.

A paper-width teacher (width 1, 240×480) trains in minutes on a GPU, but a machine lent for that
may take only a small working tree. This writes the frames of each split as JPEG images of a
fixed size and their driveability levels as PNG labels (values 0 void, 1, 2, 3, with a
``mapping.yaml``), one ``folder`` split per source split:

* ``NAME_train``: the frames training trains on, hold-out removed (``--holdout F`` as
  ``sevnav train --val-fraction F`` takes it), so a teacher never sees a frame the student is
  validated on;
* ``NAME_holdout``: the held-out frames (with ``--holdout``), for the teacher's validation;
* ``NAME_SPLIT`` for splits given with ``--val`` (e.g. CamVid ``val``), whole.

Usage::

    python tools/pack_frames.py --out pack --size 240 480 --quality 70 --holdout 0.1 \
        --train camvid:DATA/camvid:train,idd-lite:DATA/idd20k_lite:train \
                ycor:DATA/yamaha_v0:train --val camvid:DATA/camvid:val

then, on the other machine::

    sevnav train --datasets folder:pack:camvid_train,folder:pack:idd-lite_train,... \
        --val-datasets folder:pack:camvid_val,folder:pack:idd-lite_holdout,... --val-fraction 0

Prints the frames and bytes written per split. Exit 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from sevnav.errors import InputError
from sevnav.perception.datasets import open_dataset
from sevnav.perception.training.data import (
    SplitSpec,
    holdout_frames,
    parse_dataset_specs,
    trained_frames,
)

MAPPING = """classes:
  - {value: 0, level: 0, name: void}
  - {value: 1, level: 1, name: impossible}
  - {value: 2, level: 2, name: possible}
  - {value: 3, level: 3, name: preferable}
"""


def _pack_split(frames, out: Path, split: str, size: tuple[int, int], quality: int) -> int:
    """Write ``frames`` as split ``split`` of the folder dataset ``out``; returns bytes written."""
    h, w = size
    images, labels = out / "images" / split, out / "labels" / split
    images.mkdir(parents=True, exist_ok=True)
    labels.mkdir(parents=True, exist_ok=True)
    total = 0
    for frame in frames:
        image = cv2.resize(frame.image, (w, h), interpolation=cv2.INTER_AREA)
        levels = cv2.resize(frame.levels, (w, h), interpolation=cv2.INTER_NEAREST)
        ok_i, jpg = cv2.imencode(".jpg", image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        png_options = [cv2.IMWRITE_PNG_COMPRESSION, 9]
        ok_l, png = cv2.imencode(".png", np.ascontiguousarray(levels), png_options)
        if not (ok_i and ok_l):
            raise InputError(f"could not encode frame {frame.name!r}")
        (images / f"{frame.name}.jpg").write_bytes(jpg.tobytes())
        (labels / f"{frame.name}.png").write_bytes(png.tobytes())
        total += jpg.nbytes + png.nbytes
    return total


def _packed_name(spec: SplitSpec, part: str) -> str:
    return f"{spec.name}_{part}"


def main(argv: list[str] | None = None) -> int:
    """Pack the splits of ``argv``; returns the exit code (0, or 2 on bad input)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", nargs="+", required=True, metavar="NAME:ROOT:SPLIT")
    parser.add_argument("--val", nargs="*", default=[], metavar="NAME:ROOT:SPLIT")
    parser.add_argument("--holdout", type=float, default=None, metavar="F")
    parser.add_argument("--size", type=int, nargs=2, default=(240, 480), metavar=("H", "W"))
    parser.add_argument("--quality", type=int, default=85, help="JPEG quality (default 85)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        if not 1 <= args.quality <= 100 or min(args.size) < 32:
            raise InputError("--quality must be in 1..100 and --size at least 32 32")
        if args.out.exists() and any(args.out.iterdir()):
            raise InputError(f"{args.out} is not empty")
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "mapping.yaml").write_text(MAPPING, encoding="utf-8")
        total = 0
        for spec in parse_dataset_specs(args.train):
            frames = open_dataset(spec.name, spec.root, split=spec.split)
            parts = {"train": frames}
            if args.holdout is not None:
                kw = {"dataset": spec.name, "split": spec.split}
                parts = {
                    "train": trained_frames(frames, args.holdout, **kw),
                    "holdout": holdout_frames(frames, args.holdout, **kw),
                }
            for part, subset in parts.items():
                n = _pack_split(subset, args.out, _packed_name(spec, part), args.size, args.quality)
                print(f"{_packed_name(spec, part)}: {len(subset)} frames, {n / 2**20:.1f} MiB")
                total += n
        for spec in parse_dataset_specs(args.val):
            frames = open_dataset(spec.name, spec.root, split=spec.split)
            name = _packed_name(spec, spec.split)
            n = _pack_split(frames, args.out, name, args.size, args.quality)
            print(f"{name}: {len(frames)} frames, {n / 2**20:.1f} MiB")
            total += n
    except (InputError, FileNotFoundError, OSError) as exc:
        print(f"pack_frames: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(f"total: {total / 2**20:.1f} MiB in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
