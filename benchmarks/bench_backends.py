"""onnxruntime vs torch: the README demo's whole process, ``predict``'s set-up, start-up parts.

Every comparison runs its cases interleaved (A, B, A, B, ...; each case in a fresh process
where process state matters), so a change in the machine's other load affects both alike, and
reports medians (and minima) over ``--repeats`` rounds, with the load average before and after.

Cases:

* **demo**: the README demo as a user runs it, ``plan-from-image examples/demo_frame.png
  --camera examples/demo_camera.yaml --out TMP`` with ``--backend onnxruntime`` and with
  ``--backend torch``: wall time of the whole process (interpreter start, imports, model load,
  the frame, the files). Target: onnxruntime ≤ 0.5× torch.
* **video** / **bag**: ``plan-from-image examples/demo_drive.mp4 --planner grid`` and
  ``sevnav bag examples/demo_drive.mcap --plan`` on both backends: frames per second over the
  whole process. Target: onnxruntime not slower.
* **predict**: ``Segmenter.load().predict(demo frame)`` in a fresh process, without and with
  :func:`~sevnav.perception.runtime.configure_runtime` called first, per backend: median of
  ``--calls`` calls after 3 warm-up calls. Target: without ≤ 1.15× with (onnxruntime, the
  default).
* **agreement**: ``Segmenter.predict`` probabilities of onnxruntime and torch (exact fp32) on
  ``--frames`` real frames of CamVid, IDD-Lite and YCOR (``$SEVNAV_DATA``), when present.
* **parts**: in fresh processes, ``import onnxruntime`` vs ``import torch``; creating the
  session / loading the model (``Segmenter.load``); one forward pass of the network at the
  bundled model's 120×240 (``OnnxModel.run`` vs the SegNet under ``torch.inference_mode``,
  fp32, no runtime set-up).

Usage: ``python benchmarks/bench_backends.py [--repeats 7] [--calls 30] [--frames 60]
[--skip video,bag]``;
prints plain-text tables (docs/benchmarks.md quotes them).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "examples" / "demo_frame.png"
CAMERA = REPO / "examples" / "demo_camera.yaml"
VIDEO = REPO / "examples" / "demo_drive.mp4"
BAG = REPO / "examples" / "demo_drive.mcap"
BACKENDS = ("onnxruntime", "torch")

_PREDICT = """
import json, sys, time
import cv2
configure, backend, calls = sys.argv[1] == "1", sys.argv[2], int(sys.argv[3])
if configure:
    from sevnav.perception.runtime import configure_runtime
    configure_runtime()
from sevnav.perception import Segmenter
seg = Segmenter.load(backend=backend)
image = cv2.cvtColor(cv2.imread(sys.argv[4]), cv2.COLOR_BGR2RGB)
for _ in range(3):
    seg.predict(image)
times = []
for _ in range(calls):
    t = time.perf_counter(); seg.predict(image); times.append(time.perf_counter() - t)
times.sort()
print(json.dumps({"median": times[len(times) // 2], "min": times[0]}))
"""

_IMPORT = """
import json, sys, time
t = time.perf_counter()
__import__(sys.argv[1])
print(json.dumps({"s": time.perf_counter() - t}))
"""

_PARTS = """
import json, sys, time
import numpy as np
backend, calls = sys.argv[1], int(sys.argv[2])
__import__("onnxruntime" if backend == "onnxruntime" else "torch")
from sevnav.perception import Segmenter
t = time.perf_counter()
seg = Segmenter.load(backend=backend, **({} if backend == "onnxruntime" else {"bf16": False}))
load_s = time.perf_counter() - t
h, w = seg.input_size
x = (np.random.default_rng(0).random((1, seg.in_channels, h, w)) * 255).astype(np.float32)
if backend == "onnxruntime":
    forward = lambda: seg.model.run(x)
else:
    import torch
    xt = torch.from_numpy(x).contiguous(memory_format=torch.channels_last)
    def forward():
        with torch.inference_mode():
            return seg.model(xt)
for _ in range(3):
    forward()
times = []
for _ in range(calls):
    t = time.perf_counter(); forward(); times.append(time.perf_counter() - t)
times.sort()
print(json.dumps({"load_s": load_s, "forward_median": times[len(times) // 2],
                  "forward_min": times[0], "input_size": [h, w]}))
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return env


def _python(code: str, *args: str) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, env=_env(),
        check=True, timeout=600,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def _wall(argv: list[str]) -> float:
    """Wall time [s] of a whole command-line process (it must exit 0)."""
    t = time.perf_counter()
    subprocess.run(argv, capture_output=True, env=_env(), check=True, timeout=600)
    return time.perf_counter() - t


def _interleaved(cases: dict[str, Callable[[], float]], repeats: int) -> dict[str, list[float]]:
    """Each case's value per round, the cases taking turns (A, B, A, B, ...)."""
    values: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, case in cases.items():
            values[name].append(case())
    return values


def _row(name: str, values: list[float], unit: str = "s", scale: float = 1.0) -> str:
    med, low = statistics.median(values) * scale, min(values) * scale
    return f"  {name:<34} median {med:8.3f} {unit}   min {low:8.3f} {unit}   (n={len(values)})"


def _demo(repeats: int, tmp: Path) -> list[str]:
    # the console script as the README runs it (python -m when it is not installed)
    script = shutil.which("plan-from-image", path=str(Path(sys.executable).parent))
    command = [script] if script else [sys.executable, "-m", "sevnav.cli.plan_from_image"]

    def case(backend: str) -> Callable[[], float]:
        out = tmp / f"demo_{backend}"
        cmd = [*command, str(DEMO), "--camera", str(CAMERA), "--out", str(out),
               "--backend", backend]  # fmt: skip
        return lambda: _wall(cmd)

    values = _interleaved({b: case(b) for b in BACKENDS}, repeats)
    ratio = statistics.median(values["onnxruntime"]) / statistics.median(values["torch"])
    lines = [f"README demo, whole process ({Path(command[-1]).name} demo_frame.png --camera ...):"]
    lines += [_row(f"--backend {b}", values[b]) for b in BACKENDS]
    lines.append(f"  ratio onnxruntime / torch (medians): {ratio:.2f}  (target <= 0.5)")
    return lines


def _sequences(repeats: int, tmp: Path, skip: set[str]) -> list[str]:
    lines = []
    if "video" not in skip:
        import cv2

        capture = cv2.VideoCapture(str(VIDEO))
        frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        capture.release()

        def video(backend: str) -> Callable[[], float]:
            out = str(tmp / f"video_{backend}")
            cmd = [sys.executable, "-m", "sevnav.cli.plan_from_image", str(VIDEO), "--planner",
                   "grid", "--out", out, "--backend", backend]  # fmt: skip
            return lambda: frames / _wall(cmd)

        values = _interleaved({b: video(b) for b in BACKENDS}, repeats)
        lines.append(f"video, whole process ({VIDEO.name}, {frames} frames, --planner grid):")
        lines += [_row(f"--backend {b} [frames/s]", values[b], "f/s") for b in BACKENDS]
    if "bag" not in skip and BAG.is_file():

        def bag(backend: str) -> Callable[[], float]:
            def run() -> float:
                out = tmp / f"bag_{backend}_{time.monotonic_ns()}"
                cmd = [sys.executable, "-m", "sevnav.cli.main", "bag", str(BAG), "--out",
                       str(out), "--plan", "--backend", backend]  # fmt: skip
                return _wall(cmd)

            return run

        values = _interleaved({b: bag(b) for b in BACKENDS}, repeats)
        lines.append(f"sevnav bag, whole process ({BAG.name} --plan):")
        lines += [_row(f"--backend {b}", values[b]) for b in BACKENDS]
    return lines


def _predict(repeats: int, calls: int) -> list[str]:
    lines = ["Segmenter.predict(demo frame), fresh process, without / with configure_runtime():"]
    for backend in BACKENDS:
        cases = {
            f"{backend} {label}": lambda b=backend, c=flag: _python(
                _PREDICT, c, b, str(calls), str(DEMO)
            )["median"]
            for label, flag in (("without", "0"), ("with", "1"))
        }
        values = _interleaved(cases, repeats)
        lines += [_row(name, v, "ms", 1000) for name, v in values.items()]
        ratio = statistics.median(values[f"{backend} without"]) / statistics.median(
            values[f"{backend} with"]
        )
        lines.append(f"  ratio without / with ({backend}): {ratio:.2f}  (target <= 1.15)")
    return lines


def _parts(repeats: int, calls: int) -> list[str]:
    imports = _interleaved(
        {m: lambda m=m: _python(_IMPORT, m)["s"] for m in ("onnxruntime", "torch")}, repeats
    )
    runs: dict[str, list[dict[str, float]]] = {b: [] for b in BACKENDS}
    for _ in range(repeats):
        for b in BACKENDS:
            runs[b].append(_python(_PARTS, b, str(calls)))
    size = runs["onnxruntime"][0]["input_size"]
    lines = ["start-up parts, fresh processes, no runtime set-up:"]
    lines += [_row(f"import {m}", v) for m, v in imports.items()]
    for b in BACKENDS:
        lines.append(_row(f"Segmenter.load ({b})", [r["load_s"] for r in runs[b]], "ms", 1000))
    for b in BACKENDS:
        name = f"forward {size[0]}x{size[1]} ({b})"
        lines.append(_row(name, [r["forward_median"] for r in runs[b]], "ms", 1000))
    return lines


_REAL = (("camvid", "camvid", "val"), ("idd-lite", "idd20k_lite", "train"),
         ("ycor", "yamaha_v0", "train"))  # fmt: skip


def _agreement(frames_per_set: int) -> list[str]:
    """Probabilities of both backends (torch in exact fp32) on real frames, at image size."""
    import numpy as np

    from sevnav.perception import Segmenter, open_dataset

    data = Path(os.environ.get("SEVNAV_DATA", REPO.parent / "shared" / "data"))
    onnx_seg, torch_seg = Segmenter.load(), Segmenter.load(backend="torch", bf16=False)
    lines = [f"probabilities, onnxruntime vs torch fp32, {frames_per_set} frames per set:"]
    for name, folder, split in _REAL:
        if not (data / folder).is_dir():
            lines.append(f"  {name}: not found under {data} (set SEVNAV_DATA)")
            continue
        frames = open_dataset(name, data / folder, split)
        picks = np.linspace(0, len(frames) - 1, min(frames_per_set, len(frames))).astype(int)
        worst, share, levels = [], [], []
        for i in picks:
            image = frames[int(i)].image
            a, b = onnx_seg.predict(image), torch_seg.predict(image)
            dp = np.abs(a.probs - b.probs).max(axis=0)
            worst.append(float(dp.max()))
            share.append(float((dp > 1e-4).mean()))
            levels.append(float((a.levels == b.levels).mean()))
        within = sum(w <= 1e-4 for w in worst)
        lines.append(
            f"  {name}:{split}: max |dp| median {np.median(worst):.1e}, worst {max(worst):.1e}; "
            f"frames within 1e-4 everywhere {within}/{len(picks)}; pixels > 1e-4 mean "
            f"{100 * np.mean(share):.3f} %, worst frame {100 * max(share):.2f} %; levels agree "
            f"min {100 * min(levels):.3f} %"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="rounds per comparison (>= 5)")
    parser.add_argument("--calls", type=int, default=30, help="timed calls per process")
    parser.add_argument("--frames", type=int, default=60, help="real frames per data set")
    parser.add_argument(
        "--skip", default="", help="comma-separated: demo,predict,parts,video,bag,agreement"
    )
    args = parser.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}, "
          f"{len(os.sched_getaffinity(0))} CPUs", flush=True)  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="bench_backends_") as tmp:
        sections = [
            ("demo", lambda: _demo(args.repeats, Path(tmp))),
            ("predict", lambda: _predict(args.repeats, args.calls)),
            ("parts", lambda: _parts(args.repeats, args.calls)),
            ("sequences", lambda: _sequences(args.repeats, Path(tmp), skip)),
            ("agreement", lambda: _agreement(args.frames)),
        ]
        for name, section in sections:
            if name in skip:
                continue
            lines = section()
            if not lines:
                continue
            print("\n".join(lines), flush=True)
            print(f"  (load average now: {' '.join(f'{v:.2f}' for v in os.getloadavg())})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
