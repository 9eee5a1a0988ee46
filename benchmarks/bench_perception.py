"""Perception speed on the CPU: ms per frame of the SegNet forward pass, per width and variant.

For each width the model (random weights, eval mode, ``torch.inference_mode``) runs batch 1 at
the given input size in three variants: fp32 NCHW, fp32 ``channels_last``, and ``channels_last``
under ``torch.autocast("cpu", torch.bfloat16)``. The table gives the median and minimum time
after warm-up, the analytically counted conv GFLOP per forward, the achieved GFLOP/s and that as
a fraction of a large fp32 matmul's GFLOP/s measured in the same process, and the share of
pixels whose argmax agrees with fp32 NCHW (random weights with BatchNorm statistics taken from a
synthetic road-like image, so the prediction is not one class everywhere).

With ``--weights FILE --images DIR`` it also runs a trained model file through
``Segmenter.predict`` on real frames, fp32 and bf16, and reports their argmax agreement.

Usage::

    python benchmarks/bench_perception.py --repeats 20 --warmup 3 --threads 2
    python benchmarks/bench_perception.py --widths 0.25 --size 120x240 --weights FILE.pt
        --images ../shared/data/camvid/val --max-images 50      # (one command line)
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import torch

from sevnav.perception.model import build_segnet, conv_flops
from sevnav.perception.runtime import configure_runtime
from sevnav.perception.segmenter import Segmenter

VARIANTS = ("fp32", "channels_last", "channels_last+bf16")


def _times_ms(fn: Callable[[], object], repeats: int, warmup: int) -> list[float]:
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def matmul_gflops(n: int, repeats: int, warmup: int) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    times = _times_ms(lambda: torch.mm(a, b), repeats, 4 * warmup)
    return 2 * n**3 / (statistics.median(times) * 1e-3) / 1e9


def _synthetic_image(size: tuple[int, int]) -> torch.Tensor:
    """A smooth 0..255 gray image (a horizon, a road trapezoid, some texture)."""
    h, w = size
    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.where(v < 0.4 * h, 200.0, 90.0) + 40.0 * (np.abs(u - w / 2) < (v - 0.4 * h) * 0.8)
    img = img + rng.normal(0.0, 8.0, size).astype(np.float32)
    return torch.from_numpy(np.clip(img, 0, 255).astype(np.float32))[None, None]


@contextlib.contextmanager
def _variant(name: str) -> Iterator[None]:
    if name.endswith("bf16"):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            yield
    else:
        yield


@torch.no_grad()
def _calibrate_bn(model: torch.nn.Module, x: torch.Tensor) -> None:
    """Set BN running statistics from ``x`` so random-weight outputs vary across the image.

    With PyTorch's default running statistics (mean 0, var 1) and raw 0..255 input, a random
    network predicts one class everywhere, which makes an argmax comparison meaningless.
    """
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.reset_running_stats()
            m.momentum = None  # cumulative average
    model.train()
    model(x)
    model.eval()


def bench_width(
    width: float, size: tuple[int, int], repeats: int, warmup: int
) -> list[dict[str, object]]:
    torch.manual_seed(0)
    model = build_segnet(width=width).eval()
    x = _synthetic_image(size)
    _calibrate_bn(model, x)
    gflop = conv_flops(model, size) / 1e9
    rows: list[dict[str, object]] = []
    reference: torch.Tensor | None = None
    ref_probs: torch.Tensor | None = None
    for name in VARIANTS:
        cl = name.startswith("channels_last")
        m = model.to(memory_format=torch.channels_last if cl else torch.contiguous_format)
        xi = x.contiguous(memory_format=torch.channels_last) if cl else x

        def forward(
            m: torch.nn.Module = m, xi: torch.Tensor = xi, name: str = name
        ) -> torch.Tensor:
            with torch.inference_mode(), _variant(name):
                return m(xi)

        times = _times_ms(forward, repeats, warmup)
        probs = forward().float().softmax(1)
        argmax = probs.argmax(1)
        if reference is None or ref_probs is None:
            reference, ref_probs = argmax, probs
        med = statistics.median(times)
        rows.append(
            {
                "width": width,
                "variant": name,
                "median_ms": med,
                "min_ms": min(times),
                "gflop": gflop,
                "gflops": gflop / (med * 1e-3),
                "argmax_agree": float((argmax == reference).float().mean()),
                "max_dp": float((probs - ref_probs).abs().max()),
                "class_share": np.bincount(argmax.flatten().numpy(), minlength=3) / argmax.numel(),
            }
        )
    return rows


def bench_segmenter(
    width: float, size: tuple[int, int], repeats: int, warmup: int
) -> dict[str, object]:
    """End to end: ``Segmenter.predict`` on a 360×480 RGB frame (gray, resize, softmax, back)."""
    torch.manual_seed(0)
    model = build_segnet(width=width).eval()
    seg = Segmenter.from_model(model, size)
    gray = _synthetic_image((360, 480))[0, 0].numpy().astype(np.uint8)
    frame = np.repeat(gray[:, :, None], 3, axis=2)
    times = _times_ms(lambda: seg.predict(frame), repeats, warmup)
    return {"width": width, "bf16": seg.bf16, "median_ms": statistics.median(times)}


def _read_rgb(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FileNotFoundError(f"cannot read image {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def bench_trained(weights: Path, images: Path, max_images: int) -> dict[str, object]:
    """fp32 vs bf16 ``Segmenter.predict`` of a model file on real frames: time and agreement."""
    paths = sorted(p for p in images.rglob("*") if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    if not paths:
        raise FileNotFoundError(f"no .png/.jpg images under {images}")
    frames = [_read_rgb(p) for p in paths[:max_images]]
    fp32 = Segmenter.load(weights, bf16=False)
    bf16 = Segmenter.load(weights, bf16=True)
    fp32.predict(frames[0]), bf16.predict(frames[0])  # warm-up
    agree, n, max_dp, t32, t16 = 0, 0, 0.0, [], []
    for frame in frames:
        t0 = time.perf_counter()
        a = fp32.predict(frame)
        t1 = time.perf_counter()
        b = bf16.predict(frame)
        t32.append((t1 - t0) * 1e3)
        t16.append((time.perf_counter() - t1) * 1e3)
        agree += int((a.levels == b.levels).sum())
        n += a.levels.size
        max_dp = max(max_dp, float(np.abs(a.probs - b.probs).max()))
    return {
        "model": repr(fp32),
        "n_images": len(frames),
        "frame": frames[0].shape,
        "agree": agree / n,
        "max_dp": max_dp,
        "fp32_ms": statistics.median(t32),
        "bf16_ms": statistics.median(t16),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=20, help="timed forwards per cell")
    parser.add_argument("--warmup", type=int, default=3, help="untimed forwards first")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: all)")
    parser.add_argument("--widths", default="1.0,0.5,0.25,0.125", help="comma-separated widths")
    parser.add_argument("--size", default="240x480", help="input HxW [px]")
    parser.add_argument("--matmul", type=int, default=2048, help="n of the n×n fp32 matmul")
    parser.add_argument("--weights", type=Path, default=None, help="a trained model file")
    parser.add_argument("--images", type=Path, default=None, help="frames for --weights")
    parser.add_argument("--max-images", type=int, default=50, help="frames used from --images")
    args = parser.parse_args(argv)
    if (args.weights is None) != (args.images is None):
        parser.error("--weights and --images go together")
    settings = configure_runtime(args.threads)
    load_before = os.getloadavg()[0]
    h, w = (int(s) for s in args.size.lower().split("x"))
    widths = [float(s) for s in args.widths.split(",")]
    peak_before = matmul_gflops(args.matmul, args.repeats, args.warmup)
    rows = [r for wd in widths for r in bench_width(wd, (h, w), args.repeats, args.warmup)]
    e2e = [bench_segmenter(wd, (h, w), args.repeats, args.warmup) for wd in widths]
    trained = None
    if args.weights is not None:
        trained = bench_trained(args.weights, args.images, args.max_images)
    peak_after = matmul_gflops(args.matmul, args.repeats, args.warmup)
    peak = max(peak_before, peak_after)  # the fraction below uses the better of the two
    for r in rows:
        r["frac_peak"] = float(r["gflops"]) / peak

    print(
        f"torch {torch.__version__}, {platform.processor() or platform.machine()}, "
        f"threads {settings.threads}, malloc tuned {settings.malloc_tuned}, "
        f"cpu capability {torch.backends.cpu.get_cpu_capability()}, "
        f"load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after"
    )
    print(
        f"input 1×1×{h}×{w}; {args.repeats} timed forwards after {args.warmup} warm-up; "
        f"fp32 {args.matmul}² matmul: {peak_before:.0f} GFLOP/s before, {peak_after:.0f} after "
        f'("of matmul" uses {peak:.0f})\n'
    )
    print(
        "| width | variant | median ms | min ms | conv GFLOP | GFLOP/s | of matmul | "
        "argmax = fp32 | max abs Δp | argmax share 1/2/3 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['width']} | {r['variant']} | {r['median_ms']:.1f} | {r['min_ms']:.1f} | "
            f"{r['gflop']:.2f} | {r['gflops']:.0f} | {r['frac_peak']:.0%} | "
            f"{r['argmax_agree']:.2%} | {r['max_dp']:.1e} | "
            + "/".join(f"{v:.2f}" for v in r["class_share"])
            + " |"
        )
    print(
        "\n`Segmenter.predict` end to end on a 360×480 RGB frame (channels_last, default bf16):\n"
    )
    print("| width | bf16 | median ms |")
    print("|---|---|---|")
    for r in e2e:
        print(f"| {r['width']} | {r['bf16']} | {r['median_ms']:.1f} |")
    if trained is not None:
        print(
            f"\nTrained model {trained['model']} on {trained['n_images']} frames of "
            f"{args.images} (first frame {trained['frame']}): levels agree bf16 vs fp32 on "
            f"{trained['agree']:.2%} of pixels, max abs Δp {trained['max_dp']:.3f}; "
            f"median {trained['fp32_ms']:.1f} ms fp32, {trained['bf16_ms']:.1f} ms bf16 per frame"
        )
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
