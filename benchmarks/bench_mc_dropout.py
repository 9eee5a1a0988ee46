"""MC-dropout cost: ``Segmenter.predict`` with N samples against one deterministic pass.

Each repeat times, interleaved (so a busy machine slows all of them alike):

* ``one pass``: ``seg.predict(image)``;
* ``N samples``: ``seg.predict(image, samples=N)``: the layers before the first dropout run
  once, the rest on the N copies batched in one forward;
* ``N sequential``: N full forward passes with ``nn.Dropout`` sampling, one after the other
  (how ``predict(samples=N)`` worked before; model forward only, for reference).

It prints the wall-time median and minimum [ms] of each, the process CPU-time median, and the
ratios of the medians to one pass. On a shared machine the CPU time (with ``--threads 1``) is
the steadier figure: other processes stretch the wall time, not the work done.

It makes the documented runtime set-up (:func:`sevnav.perception.runtime.configure_runtime`,
``--threads`` passed on) before torch is imported, as the command line does.

Usage::

    python benchmarks/bench_mc_dropout.py --samples 8 --repeats 21 --threads 1
    python benchmarks/bench_mc_dropout.py --weights FILE.pt --image examples/demo_frame.png
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import statistics
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from sevnav.perception.runtime import configure_runtime

if TYPE_CHECKING:
    import torch

    from sevnav.perception.segmenter import Segmenter

_DEMO = Path(__file__).resolve().parents[1] / "examples" / "demo_frame.png"


@contextlib.contextmanager
def _torch_dropout(model: torch.nn.Module) -> Iterator[None]:
    """Temporarily make every ``SampledDropout`` a plain ``nn.Dropout`` (per-element draws)."""
    import torch

    from sevnav.perception.model import SampledDropout

    swapped = [m for m in model.modules() if isinstance(m, SampledDropout)]
    try:
        for m in swapped:
            m.__class__ = torch.nn.Dropout
        yield
    finally:
        for m in swapped:
            m.__class__ = SampledDropout


def _sequential(seg: Segmenter, image: np.ndarray, samples: int) -> Callable[[], object]:
    """The previous ``predict(samples=N)``: N full passes, one after the other, nn.Dropout."""
    import torch

    from sevnav.perception.torch_backend import _inference_modes

    x = seg._to_tensor(seg._prepare(image)[None])

    def run() -> None:
        with (
            _torch_dropout(seg.model),
            _inference_modes(seg.model, mc_dropout=True),
            torch.inference_mode(),
        ):
            for _ in range(samples):
                with torch.autocast(seg.device.type, dtype=torch.bfloat16, enabled=seg.bf16):
                    logits = seg.model(x).float()
                torch.softmax(logits / seg.temperature, dim=1).cpu()

    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, help="model file (default: the bundled model)")
    parser.add_argument("--image", type=Path, default=_DEMO, help="an RGB image")
    parser.add_argument("--samples", type=int, default=8, help="MC samples N (default 8)")
    parser.add_argument("--repeats", type=int, default=21, help="timed repeats (default 21)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed repeats (default 3)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads")
    args = parser.parse_args(argv)

    configure_runtime(args.threads)  # the documented set-up, before torch is imported
    import torch

    from sevnav.perception.segmenter import Segmenter

    seg = Segmenter.load(args.weights, backend="torch")  # MC dropout runs on torch
    image = np.asarray(Image.open(args.image).convert("RGB"))
    n = args.samples
    cases: dict[str, Callable[[], object]] = {
        "one pass": lambda: seg.predict(image),
        f"{n} samples": lambda: seg.predict(image, samples=n),
        f"{n} sequential": _sequential(seg, image, n),
    }
    wall: dict[str, list[float]] = {k: [] for k in cases}
    cpu: dict[str, list[float]] = {k: [] for k in cases}
    for r in range(args.warmup + args.repeats):
        for name, fn in cases.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            if r >= args.warmup:
                wall[name].append((time.perf_counter() - t0) * 1e3)
                cpu[name].append((time.process_time() - c0) * 1e3)

    print(
        f"# {seg!r}; image {image.shape[1]}x{image.shape[0]}; torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads; {platform.processor() or platform.machine()}; "
        f"{args.repeats} repeats"
    )
    base_wall, base_cpu = statistics.median(wall["one pass"]), statistics.median(cpu["one pass"])
    print("| case | wall median [ms] | wall min [ms] | / one pass | CPU median [ms] | / one pass |")
    print("|---|---|---|---|---|---|")
    for name in cases:
        w, c = statistics.median(wall[name]), statistics.median(cpu[name])
        print(
            f"| {name} | {w:.1f} | {min(wall[name]):.1f} | {w / base_wall:.2f} | {c:.1f} "
            f"| {c / base_cpu:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
