"""Throughput of ``plan-from-image`` on a video: the whole command, start-up included.

Renders a short driving video of the synthetic demo scene (:func:`sevnav.sim_env.scene.
demo_scene`, the camera moving forward along the road) at 960×540 into a temporary folder,
then runs, as a user would, ``python -m sevnav.cli.plan_from_image VIDEO --planner grid --out
DIR`` (every frame; panels and JSON written, the bundled model) several times and reports the
median frames per second over the wall time of each whole process (interpreter start, imports,
model load, every frame). From the run's ``summary.csv`` it also reports the median time per
stage and the start-up (the first frame's ``total_s`` minus its own stages).

On a shared machine the wall time depends on the other load, so it also reports the CPU time
(user + system) the command used: per run, and once for a one-frame clip (the start-up), from
which the CPU per further frame follows. The command spreads a frame's work over three threads
(decode and perception, planning, drawing and writing), so with two idle cores its wall time
lies between ``start-up + frames · cpu_per_frame / 2`` (perfect overlap) and ``start-up +
frames · cpu_per_frame`` (none); both bounds are printed as frames/s.

Rendering 960×540 frames is slow (ray casting), so ``--keyframes`` poses are rendered at half
size, upscaled to 960×540, and played forward and back to make ``--frames`` frames; the
command's cost does not depend on the content beyond the costmap's layout.

Target (issue 11): ≥ 8 frames/s on the 2 cores, start-up included.

Usage: ``python benchmarks/bench_sequence.py [--frames 100] [--runs 3]``; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2

from sevnav.costmap import CameraModel
from sevnav.sim_env.scene import demo_scene, render_scene

SIZE = (540, 960)  # (h, w) of the video
STAGES = ("read_s", "perception_s", "projection_s", "goal_s", "planning_s", "write_s", "total_s")


def render_video(path: Path, frames: int, keyframes: int, fps: float = 10.0) -> None:
    """Write a forward-driving video of the demo scene, ``frames`` frames of 960×540."""
    scene = demo_scene()
    h, w = SIZE
    keys = []
    for i in range(keyframes):
        cam = CameraModel.from_fov(
            (h // 2, w // 2), hfov_deg=70.0, height=1.3, pitch_deg=6.0, x=0.25 * i
        )
        image = render_scene(scene, cam, seed=i).image
        keys.append(cv2.resize(image, (w, h), interpolation=cv2.INTER_LINEAR))
    order = list(range(keyframes)) + list(range(keyframes - 2, 0, -1))  # forward and back
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write {path}")
    for k in range(frames):
        writer.write(cv2.cvtColor(keys[order[k % len(order)]], cv2.COLOR_RGB2BGR))
    writer.release()


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_command(video: Path, out: Path, extra: list[str]) -> tuple[float, float]:
    """Wall time and CPU time [s] of one whole ``plan-from-image`` process on ``video``."""
    argv = [sys.executable, "-m", "sevnav.cli.plan_from_image", str(video), "--planner", "grid"]
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    done = subprocess.run(
        [*argv, "--out", str(out), *extra], capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - t0
    if done.returncode not in (0, 1):
        raise RuntimeError(f"plan-from-image exited {done.returncode}: {done.stderr[-2000:]}")
    return wall, _children_cpu() - cpu0


def stage_medians(summary: Path) -> tuple[dict[str, float], float, int]:
    """Median stage times [s] over the frames after the first, the start-up [s], solved count."""
    with open(summary, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    first = rows[0]
    startup = float(first["total_s"]) - sum(float(first[s]) for s in STAGES[:-1])
    medians = {s: statistics.median(float(r[s]) for r in rows[1:]) for s in STAGES}
    return medians, startup, sum(r["solved"] == "1" for r in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100, help="video frames (default 100)")
    parser.add_argument("--runs", type=int, default=3, help="runs of the command (default 3)")
    parser.add_argument("--keyframes", type=int, default=12, help="rendered poses (default 12)")
    parser.add_argument("--video-out", action="store_true", help="also time --video-out")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="sevnav-bench-seq-") as tmp:
        folder = Path(tmp)
        video = folder / "drive.mp4"
        render_video(video, args.frames, args.keyframes)
        one = folder / "one.mp4"
        render_video(one, 1, 1)
        extra = ["--video-out", str(folder / "panels.mp4")] if args.video_out else []
        loads, walls, cpus = [], [], []
        for k in range(args.runs):
            wall, cpu = run_command(video, folder / f"out{k}", extra)
            walls.append(wall)
            cpus.append(cpu)
            loads.append(os.getloadavg()[0])
        _, startup_cpu = run_command(one, folder / "one", extra)
        medians, startup, solved = stage_medians(folder / f"out{args.runs - 1}" / "summary.csv")

    wall, cpu = statistics.median(walls), statistics.median(cpus)
    fps = args.frames / wall
    per_frame = (cpu - startup_cpu) / max(1, args.frames - 1)
    overlap = args.frames / (startup_cpu + args.frames * per_frame / 2)
    serial = args.frames / (startup_cpu + args.frames * per_frame)
    print(f"plan-from-image on a {SIZE[1]}×{SIZE[0]} video, {args.frames} frames, --planner grid")
    print(
        f"(load average {min(loads):.1f}–{max(loads):.1f} on {os.cpu_count()} CPUs after the "
        "runs: a shared machine)\n"
    )
    print("| runs | wall [s] (median) | frames/s | start-up [s] | solved | target ≥ 8 frames/s |")
    print("|---:|---:|---:|---:|---:|---|")
    verdict = "met" if fps >= 8 else "missed (under this load)"
    walls_text = ", ".join(f"{w:.2f}" for w in walls)
    print(
        f"| {args.runs} | {wall:.2f} ({walls_text}) | {fps:.2f} | {startup:.2f} | "
        f"{solved}/{args.frames} | {verdict} |"
    )
    print("\nCPU time of the command (user + system, median of the runs):\n")
    print("| CPU [s] | start-up CPU [s] (1-frame clip) | CPU per further frame [ms] | "
          "2 idle cores: frames/s, full overlap … none |")  # fmt: skip
    print("|---:|---:|---:|---|")
    print(
        f"| {cpu:.2f} | {startup_cpu:.2f} | {1e3 * per_frame:.1f} | {overlap:.1f} … {serial:.1f} |"
    )
    print("\nPer frame (median over frames 2…N of the last run) [ms]:\n")
    print("| " + " | ".join(s.removesuffix("_s") for s in STAGES) + " |")
    print("|" + "---:|" * len(STAGES))
    print("| " + " | ".join(f"{1e3 * medians[s]:.1f}" for s in STAGES) + " |")


if __name__ == "__main__":
    main()
