"""Training throughput on the CPU: samples/s of the data pipeline alone and of whole steps.

For each input size it measures, in one process:

* ``decode``: reading one frame from disk (image decode + label remap), samples/s;
* ``decode+augment``: a training sample as ``SegmentationSamples`` serves it (decode, the
  paper's augmentation, resize, target), samples/s;
* ``cached+augment``: the same sample served from the decoded-frame cache (as ``sevnav
  train --cache-dir``; frames decoded once at a fixed size, into a temporary folder;
  ``--no-cache`` skips it), samples/s;
* ``step`` (per width and ``--variants``): forward, SORD loss, backward and AdamW on a batch
  of random inputs, samples/s (the network alone, no data loading): ``fp32`` NCHW,
  ``channels_last``, and ``bf16`` (channels-last under bfloat16 autocast, as ``--bf16``).

A step is data-bound when the loader's samples/s (with ``--workers`` processes) is below the
network's. Usage::

    python benchmarks/bench_training.py --data ../shared/data --sizes 120x240 240x480 \
        --widths 0.25 0.375 --batch 8 --samples 40
    python benchmarks/bench_training.py --data ../shared/data --no-data --widths 0.25 \
        --variants fp32 channels_last bf16

``--frames N`` uses the first N frames of each split only (the cache variant decodes every
frame it uses once, before timing).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from sevnav.perception.datasets import open_dataset
from sevnav.perception.model import build_segnet
from sevnav.perception.training.data import FrameSubset, SegmentationSamples
from sevnav.perception.training.sord import driveability_loss


def _rate(fn, n: int) -> float:
    fn(0)  # warm-up
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        fn(i)
    return n / (time.perf_counter() - t0)


def _frames(data: Path, limit: int | None = None) -> list:
    """The three training splits; with ``limit``, the first ``limit`` frames of each."""
    splits = [
        open_dataset("camvid", data / "camvid", split="train"),
        open_dataset("idd-lite", data / "idd20k_lite", split="train"),
        open_dataset("ycor", data / "yamaha_v0", split="train"),
    ]
    if limit is None:
        return splits
    return [FrameSubset(s, np.arange(min(limit, len(s)))) for s in splits]


def data_rates(
    data: Path, size: tuple[int, int], n: int, cache_dir: Path | None, limit: int | None = None
) -> dict:
    sources = _frames(data, limit)
    positions = [np.arange(len(s)) for s in sources]
    out = {}
    out["decode"] = _rate(lambda i: sources[i % 3][i % len(sources[i % 3])].levels, n)
    samples = SegmentationSamples(sources, positions, target="levels", input_size=size, rgb=False)

    def key(i: int) -> tuple[int, int, int]:  # source, position (of the first 300), seed
        return i % 3, i % min(300, len(positions[i % 3])), i

    out["decode+augment"] = _rate(lambda i: samples[key(i)], n)
    if cache_dir is not None:
        from sevnav.perception.training.frame_cache import cache_frames

        cached = [cache_frames(s, cache_dir, size=size, progress=False) for s in sources]
        samples_c = SegmentationSamples(
            cached, positions, target="levels", input_size=size, rgb=False
        )
        out["cached+augment"] = _rate(lambda i: samples_c[key(i)], n)
    return out


VARIANTS = ("fp32", "channels_last", "bf16")


def step_rate(
    width: float, size: tuple[int, int], batch: int, steps: int, variant: str = "fp32"
) -> float:
    torch.manual_seed(0)
    model = build_segnet(in_channels=1, num_classes=3, width=width)
    model.train()
    x = torch.rand(batch, 1, *size) * 255
    if variant != "fp32":
        model = model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        x = x.contiguous(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    y = torch.randint(0, 3, (batch, *size))

    def one(_: int) -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=variant == "bf16"):
            logits = model(x)
        loss = driveability_loss(logits.float(), y, soft=True)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    times = []
    one(0)
    for i in range(steps):
        t0 = time.perf_counter()
        one(i)
        times.append(time.perf_counter() - t0)
    return batch / statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--data", type=Path, required=True, help="folder with camvid/, idd20k_lite/, yamaha_v0/"
    )
    p.add_argument("--sizes", nargs="+", default=["120x240", "240x480"])
    p.add_argument("--widths", nargs="+", type=float, default=[0.25])
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--samples", type=int, default=40, help="samples timed per data variant")
    p.add_argument("--steps", type=int, default=5, help="steps timed per width")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-cache", action="store_true", help="skip the decoded-frame cache variant")
    p.add_argument("--no-data", action="store_true", help="time the steps only")
    p.add_argument(
        "--frames",
        type=int,
        default=None,
        help="use the first N frames of each split (default: all; the cache decodes them all)",
    )
    p.add_argument("--variants", nargs="+", choices=VARIANTS, default=["fp32"])
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} threads, batch {args.batch}")
    print("| input | variant | samples/s |")
    print("|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for text in args.sizes:
            h, w = (int(v) for v in text.split("x"))
            cache = None if args.no_cache else Path(tmp) / text
            if not args.no_data:
                for name, rate in data_rates(
                    args.data, (h, w), args.samples, cache, args.frames
                ).items():
                    print(f"| {h}x{w} | {name} (1 process) | {rate:.1f} |", flush=True)
            for width in args.widths:
                for variant in args.variants:
                    rate = step_rate(width, (h, w), args.batch, args.steps, variant)
                    print(f"| {h}x{w} | step {variant}, width {width} | {rate:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
