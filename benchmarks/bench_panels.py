"""What the readable panel and the browser video cost: drawing and encoding time per panel.

Renders the synthetic demo scene (:func:`sevnav.sim_env.scene.demo_scene`) at 960×540 with the
demo camera, predicts it with the bundled model, plans once (grid planner) and then times, per
panel, in one process:

* ``draw_plan`` (the whole panel: overlay, bird's-eye view, axes, colour bar, legend and
  caption lines) and, of it, the scales alone (x axis, y axis, colour bar);
* writing the panels as a video: OpenCV's MPEG-4 Part 2 (``mp4v``, what ``--video-out`` wrote
  before; no browser plays it) against PyAV's H.264 (``.mp4``) and VP9 (``.webm``): the wall
  and process CPU time of the whole video (opened, every panel, flushed, index written) per
  panel, and the file size per panel. Each writer gets the same ``--panels`` panels (the goal
  moved a little per panel, so consecutive panels differ). The encoders may use threads, so
  CPU can exceed wall.

Drawing: medians over the panels after the first ``--warmup`` [ms]; video: totals per panel;
the ratios are against ``mp4v`` in the same run. Then (``--command-runs R``, 0 to skip) the whole
``plan-from-image`` on ``examples/demo_drive.mp4`` (grid planner) without ``--video-out`` and
with ``.mp4`` and ``.webm``, ``R`` runs each, interleaved: median wall and CPU time [s] of the
process, and their ratios to the run without a video.

Usage: ``python benchmarks/bench_panels.py [--panels 40] [--warmup 3] [--command-runs 3]``;
prints Markdown tables.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from sevnav.cli import panel_scales, viz
from sevnav.cli.panel_video import PanelVideo
from sevnav.costmap import CameraModel
from sevnav.sim_env.scene import demo_scene, render_scene

SIZE = (540, 960)
REPO = Path(__file__).resolve().parents[1]


def _median_ms(times: list[float]) -> float:
    return 1e3 * statistics.median(times)


def _panels(n: int) -> tuple[list[np.ndarray], list[float], list[float]]:
    """``n`` panels of the demo frame, with the draw and scale times [s] of each."""
    from sevnav.perception import Segmenter
    from sevnav.pipeline import plan_from_frame
    from sevnav.planning import PlannerOptions

    cam = CameraModel.from_fov(SIZE, hfov_deg=70.0, height=1.3, pitch_deg=6.0)
    image = render_scene(demo_scene(), cam, seed=7).image
    result = plan_from_frame(image, cam, Segmenter.load(), options=PlannerOptions("grid"))
    path = None if result.path is None else result.path.waypoints
    info = {"source": "default from_fov", "pitch_deg": 6.0}
    panels, draw, scales = [], [], []
    for i in range(n):
        goal = None if result.goal is None else (result.goal[0], result.goal[1] + 0.05 * i)
        t0 = time.perf_counter()
        panel = viz.draw_plan(
            image,
            result.prediction.levels,
            cam,
            result.planning_costmap,
            start=(0.0, 0.0),
            goal=goal,
            waypoints=path,
            caption=["grid: J = 1.00 m", viz.camera_line(info, cam)],
            frame_text=viz.frame_line(i, i / 10.0),
        )
        draw.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        x_ticks, y_ticks = viz._scales(result.planning_costmap, SIZE[0], SIZE[0])
        panel_scales.x_axis(SIZE[0], x_ticks)
        panel_scales.y_axis(SIZE[0], y_ticks)
        panel_scales.colour_bar(SIZE[0], viz._cost_colours)
        scales.append(time.perf_counter() - t0)
        panels.append(panel)
    return panels, draw, scales


def _opencv_mp4v(path: Path, panels: list[np.ndarray]) -> None:
    h, w = panels[0].shape[:2]
    size = (w - w % 2, h - h % 2)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, size)
    for panel in panels:
        writer.write(cv2.cvtColor(panel[: size[1], : size[0]], cv2.COLOR_RGB2BGR))
    writer.release()


def _pyav(path: Path, panels: list[np.ndarray]) -> None:
    video = PanelVideo(path, 10.0)
    for panel in panels:
        video.write(panel)
    video.close()


def _per_panel(run, path: Path, panels: list[np.ndarray]) -> tuple[float, float]:
    """Wall and CPU time [ms] per panel of writing the whole video (opening, flushing, index)."""
    wall, cpu = time.perf_counter(), time.process_time()
    run(path, panels)
    n = len(panels)
    return 1e3 * (time.perf_counter() - wall) / n, 1e3 * (time.process_time() - cpu) / n


def _command(video_suffix: str | None, tmp: Path) -> tuple[float, float]:
    """Wall and CPU time [s] of one whole ``plan-from-image`` run on the demo video."""
    out = Path(tempfile.mkdtemp(dir=tmp))
    argv = [sys.executable, "-m", "sevnav.cli.plan_from_image", str(REPO / "examples" /
            "demo_drive.mp4"), "--camera", str(REPO / "examples" / "demo_camera.yaml"),
            "--planner", "grid", "--out", str(out)]  # fmt: skip
    if video_suffix is not None:
        argv += ["--video-out", str(out / f"panels{video_suffix}")]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu


def _commands(runs: int) -> None:
    """The whole command on the demo video without and with ``--video-out``, interleaved."""
    configs = [("no video", None), ("--video-out .mp4", ".mp4"), ("--video-out .webm", ".webm")]
    walls: dict[str, list[float]] = {name: [] for name, _ in configs}
    cpus: dict[str, list[float]] = {name: [] for name, _ in configs}
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(runs):
            for name, suffix in configs[run % 3 :] + configs[: run % 3]:  # rotated: load drifts
                wall, cpu = _command(suffix, Path(tmp))
                walls[name].append(wall)
                cpus[name].append(cpu)
    print(f"\nplan-from-image examples/demo_drive.mp4 (24 frames of 640×360), {runs} runs each,")
    print(f"--planner grid, interleaved; load average {os.getloadavg()[0]:.2f}\n")
    print("| command | wall [s] (median) | × no video | CPU [s] (median) | × no video |")
    print("|---|---:|---:|---:|---:|")
    base_wall = statistics.median(walls["no video"])
    base_cpu = statistics.median(cpus["no video"])
    for name, _ in configs:
        wall, cpu = statistics.median(walls[name]), statistics.median(cpus[name])
        print(
            f"| {name} | {wall:.2f} | {wall / base_wall:.2f} | {cpu:.2f} | {cpu / base_cpu:.2f} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--panels", type=int, default=40)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--command-runs", type=int, default=3, help="0: skip the whole command")
    args = parser.parse_args()
    panels, draw, scales = _panels(args.panels)
    h, w = panels[0].shape[:2]
    print(f"panels of a {SIZE[1]}×{SIZE[0]} frame: {w}×{h} px, {args.panels} per video")
    print(f"load average {os.getloadavg()[0]:.2f}\n")
    print("| step | median [ms] |")
    print("|---|---:|")
    print(f"| draw_plan (whole panel) | {_median_ms(draw[args.warmup :]):.1f} |")
    print(f"| of it: axes and colour bar | {_median_ms(scales[args.warmup :]):.2f} |\n")
    print(
        "| writer | codec | wall per panel [ms] | CPU per panel [ms] | CPU × mp4v | KiB per panel |"
    )
    print("|---|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [
            ("OpenCV (before)", "mp4v", _opencv_mp4v, Path(tmp, "old.mp4")),
            ("PyAV", "h264", _pyav, Path(tmp, "panels.mp4")),
            ("PyAV", "vp9", _pyav, Path(tmp, "panels.webm")),
        ]
        base = None
        for writer, codec, run, path in rows:
            wall, cpu = _per_panel(run, path, panels)
            base = base or cpu
            kib = path.stat().st_size / 1024 / len(panels)
            print(f"| {writer} | {codec} | {wall:.1f} | {cpu:.1f} | {cpu / base:.2f} | {kib:.1f} |")
    if args.command_runs > 0:
        _commands(args.command_runs)


if __name__ == "__main__":
    main()
