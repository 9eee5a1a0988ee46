"""Pitch from the frame (``sevnav.costmap.horizon.estimate_pitch``): error and safety.

Synthetic part: scenes rendered with a known pitch (−4° … +12°) and field of view (50°, 60°,
90°), camera 1.2 m high, frames 240×480; the estimate from the oracle levels of the render and
from the bundled model's prediction. Two kinds of scene:

* ``open``: ``random_scene``'s layout in the first 40 m, open grass (and the road) beyond it up
  to 400 m, so that the ground reaches near the horizon (a highway, a field);
* ``map30``: ``random_scene`` as the replay environment uses it (ground ends at 30 m, then
  impossible), where the top of the ground lies ``atan(1.2 / 30) ≈ 2.3°`` below the horizon.

Error = estimated − true pitch [deg] (negative = the estimate looks less down).

Real part: ``--real N`` evenly spaced frames of each split below with the model's prediction
and the dataset's documented intrinsics (``sevnav.sim_env.cameras``); a frame is *safe* when at
most 0.1 % of its ground-truth ground pixels (levels 2/3; at least one pixel allowed) lie on or
above the estimated horizon row (pixel centre at or above it); also shown with 1 % allowed.
Frames without an estimate use the dataset's default pitch. The first half of each split's
chosen frames (in the split's order) is the *tuning* half the margins were chosen on, the second
half is *held out*. The splits are CamVid val, IDD-Lite train and YCOR train: the data folder
holds no IDD-Lite val or YCOR valid, so those two are train frames the model was trained on.
Also per split: the pitch held as a sequence path holds it (``HorizonTracker`` over the chosen
frames in order) and the share of all chosen frames safe under that one held horizon.

Replay part (``--replay DATASET``): ``ReplayEnv`` with the dataset's assumed camera beside
``ReplayEnv(pitch="estimated")`` (the split's pitch estimated over its first frames from the
bundled model's prediction and held, :class:`~sevnav.costmap.horizon.HorizonTracker`; same
height and field of view), the grid planner on the model's costmap, the same frames and seeds
in both; success compared paired by (frame, seed), with a bootstrap CI over frames. The goal
is sampled on each camera's own ground truth, so a pair is the same frame and seed, not the
same metric goal.

Usage::

    python benchmarks/bench_horizon.py [--seeds 3] [--real 100] [--no-model] [--data DIR]
    python benchmarks/bench_horizon.py --replay camvid --split val --frames 101 --seeds 4
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from sevnav.costmap import CameraModel
from sevnav.costmap.horizon import HorizonTracker, estimate_pitch
from sevnav.sim_env.cameras import DATASET_CAMERAS
from sevnav.sim_env.scene import GroundScene, random_scene, render_scene

PITCHES = (-4.0, -2.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0)
HFOVS = (50.0, 60.0, 90.0)
SIZE = (240, 480)
REAL = (
    ("camvid", "camvid", "val"),
    ("idd-lite", "idd20k_lite", "train"),
    ("ycor", "yamaha_v0", "train"),
)


def open_scene(seed: int) -> GroundScene:
    """``random_scene(seed)`` at 0.5 m cells to 400 m, with impossible ground beyond 40 m opened."""
    scene = random_scene(seed, resolution=0.5, x_range=(0.0, 400.0), y_range=(-400.0, 400.0))
    levels = np.array(scene.levels)
    far = scene.origin[0] + (np.arange(levels.shape[1]) + 0.5) * scene.resolution > 40.0
    block = levels[:, far]
    block[block == 1] = 2
    levels[:, far] = block
    return GroundScene(levels, scene.resolution, scene.origin, scene.obstacles, scene.marking)


def _stats(name: str, err: list[float]) -> str:
    a = np.abs(np.asarray(err))
    s = np.asarray(err)
    return (
        f"{name}: n={len(a)} |err| median {np.median(a):.2f} deg, p90 {np.quantile(a, 0.9):.2f} "
        f"deg, max {a.max():.2f} deg; signed median {np.median(s):+.2f} deg"
    )


def synthetic(seeds: int, segmenter: object | None) -> None:
    for kind in ("open", "map30"):
        scenes = [open_scene(s) if kind == "open" else random_scene(s) for s in range(seeds)]
        errors: dict[str, list[float]] = {"oracle": [], "oracle, margin 0.25": [], "model": []}
        none = dict.fromkeys(errors, 0)
        per_fov: dict[float, list[float]] = {f: [] for f in HFOVS}
        for hfov in HFOVS:
            for pitch in PITCHES:
                cam = CameraModel.from_fov(SIZE, hfov_deg=hfov, height=1.2, pitch_deg=pitch)
                for i, scene in enumerate(scenes):
                    r = render_scene(scene, cam, seed=i)
                    sources = {"oracle": r.levels, "oracle, margin 0.25": r.levels}
                    if segmenter is not None:
                        sources["model"] = segmenter.predict(r.image)  # type: ignore[attr-defined]
                    for src, levels in sources.items():
                        margin = {"margin_deg": 0.25} if "0.25" in src else {}
                        if src == "model":
                            e = estimate_pitch(levels.levels, cam, probs=levels.probs)
                        else:
                            e = estimate_pitch(levels, cam, **margin)
                        if e is None:
                            none[src] += 1
                            continue
                        errors[src].append(e.pitch_deg - pitch)
                        if "0.25" in src:
                            per_fov[hfov].append(e.pitch_deg - pitch)
        for src, err in errors.items():
            if err:
                print(f"[{kind}] " + _stats(src, err) + f"; no estimate {none[src]}")
        for hfov, err in per_fov.items():
            print(f"[{kind}]   oracle, margin 0.25, hfov {hfov:g}" + _stats("", err))


def real(limit: int, segmenter: object, data: Path) -> None:
    """Safety on ``limit`` evenly spaced frames per split: first half tuning, second held out."""
    from sevnav.perception import open_dataset

    totals: dict[str, list[int]] = {"tuning": [0, 0, 0], "held out": [0, 0, 0]}
    for name, folder, split in REAL:
        root = data / folder
        if not root.is_dir():
            print(f"[real] {name}: {root} missing, skipped")
            continue
        frames = open_dataset(name, root, split=split)
        step = max(1, len(frames) // limit)
        chosen = list(range(0, len(frames), step))[:limit]
        halves = {"tuning": chosen[: len(chosen) // 2], "held out": chosen[len(chosen) // 2 :]}
        assumption = DATASET_CAMERAS[name]
        tracker = HorizonTracker(assumption.pitch_deg)  # as a sequence path holds it
        held_safe = 0
        for i in chosen:
            f = frames[i]
            pred = segmenter.predict(f.image) if not tracker.held else None  # type: ignore[attr-defined]
            if pred is not None:
                tracker.observe(pred.levels, assumption.level_camera(f.levels.shape), pred.probs)
        for i in chosen:
            cam = tracker.camera(assumption.level_camera(frames[i].levels.shape))
            rows = np.sort(np.nonzero(np.isin(frames[i].levels, (2, 3)))[0])
            held_safe += int((rows <= cam.horizon_row()).sum()) <= max(1, 0.001 * rows.size)
        print(
            f"[real] {name} {split}, held as a sequence ({tracker.record()['source']}, "
            f"{tracker.pitch_deg:.2f} deg after {tracker.frames} frames): "
            f"{held_safe}/{len(chosen)} frames safe ({held_safe / len(chosen):.1%})"
        )
        for part, indices in halves.items():
            safe = loose = n = fallback = 0
            pitches, confs, need = [], [], []
            for i in indices:
                f = frames[i]
                assumption = DATASET_CAMERAS[name]
                cam = assumption.camera(f.levels.shape)
                pred = segmenter.predict(f.image)  # type: ignore[attr-defined]
                e = estimate_pitch(pred.levels, cam, probs=pred.probs)
                if e is None:
                    fallback += 1
                    pitch = assumption.pitch_deg
                    row = cam.cy - cam.fy * math.tan(math.radians(pitch))
                else:
                    pitch, row = e.pitch_deg, e.horizon_row
                    pitches.append(pitch)
                    confs.append(e.confidence)
                gt = np.isin(f.levels, (2, 3))
                rows = np.sort(np.nonzero(gt)[0])
                if rows.size == 0:
                    continue
                above = int((rows <= row).sum())
                safe += above <= max(1, 0.001 * rows.size)
                loose += above <= max(1, 0.01 * rows.size)
                allowed = rows[min(rows.size - 1, int(max(1, 0.001 * rows.size)))]
                need.append(math.degrees(math.atan((row - allowed) / cam.fy)))
                n += 1
            for j, v in enumerate((safe, loose, n)):
                totals[part][j] += v
            q = np.quantile(need, [0.5, 0.9]) if need else [math.nan, math.nan]
            print(
                f"[real] {name} {split} {part} ({n} frames): {safe / max(n, 1):.1%} safe "
                f"({loose / max(n, 1):.1%} with 1 % of the ground allowed above); no estimate "
                f"{fallback}; pitch median {np.median(pitches):.1f} deg (p10 "
                f"{np.quantile(pitches, 0.1):.1f}, p90 {np.quantile(pitches, 0.9):.1f}; "
                f"assumed {DATASET_CAMERAS[name].pitch_deg:g}); confidence median "
                f"{np.median(confs):.2f}; GT ground above the horizon by (deg, > 0 unsafe) "
                f"median {q[0]:+.2f}, p90 {q[1]:+.2f}"
            )
    for part, (safe, loose, n) in totals.items():
        if n:
            print(
                f"[real] all, {part}: {safe}/{n} safe ({safe / n:.1%}; 1 % allowed: "
                f"{loose / n:.1%})"
            )


def replay(
    dataset: str, split: str, frames_n: int, seeds: int, segmenter: object, data: Path
) -> None:
    """Paired replay: the same frames and seeds with the assumed and the estimated pitch."""
    from sevnav.perception import open_dataset
    from sevnav.sim_env.benchmark import run_episode
    from sevnav.sim_env.predictors import ModelPredictor
    from sevnav.sim_env.replay_env import ReplayEnv

    folder = {name: f for name, f, _ in REAL}[dataset]
    frames = open_dataset(dataset, data / folder, split=split)
    predictor = ModelPredictor(segmenter)
    envs = {
        "assumed": ReplayEnv(frames, predictor, dataset=dataset),
        "estimated": ReplayEnv(frames, predictor, dataset=dataset, pitch="estimated"),
    }
    record = envs["estimated"].camera_record
    print(f"[replay] {dataset} {split}: camera {record} (assumed {envs['assumed'].camera_record})")
    step = max(1, len(frames) // frames_n)
    chosen = list(range(0, len(frames), step))[:frames_n]
    success: dict[str, np.ndarray] = {k: np.full((len(chosen), seeds), np.nan) for k in envs}
    for name, env in envs.items():
        for i, index in enumerate(chosen):
            for seed in range(seeds):
                (row,) = run_episode(env, (i * seeds + seed, index, seed, [("grid", 1.0)]))
                if row["status"] != "no_goal":
                    success[name][i, seed] = float(row["success"])
    both = np.isfinite(success["assumed"]) & np.isfinite(success["estimated"])
    diff = np.where(both, success["estimated"] - success["assumed"], np.nan)
    per_frame = np.nanmean(diff, axis=1)
    per_frame = per_frame[np.isfinite(per_frame)]
    rng = np.random.default_rng(0)
    boot = [rng.choice(per_frame, per_frame.size).mean() for _ in range(2000)]
    lo, hi = np.quantile(boot, [0.025, 0.975])
    for name in envs:
        s = success[name]
        print(
            f"[replay]   {name}: success {np.nanmean(s):.1%} over {int(np.isfinite(s).sum())} "
            f"episodes ({len(chosen)} frames x {seeds} seeds, grid planner); on the "
            f"{int(both.sum())} episodes both have: {s[both].mean():.1%}"
        )
    print(
        f"[replay]   estimated - assumed, paired by (frame, seed): {100 * per_frame.mean():+.1f} "
        f"points (95 % bootstrap CI over {per_frame.size} frames: {100 * lo:+.1f} .. "
        f"{100 * hi:+.1f})"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--real", type=int, default=100, help="frames per dataset (0: none)")
    p.add_argument("--no-model", action="store_true", help="oracle levels only")
    p.add_argument("--replay", metavar="DATASET", help="paired replay comparison only")
    p.add_argument("--split", default="val", help="split of --replay")
    p.add_argument("--frames", type=int, default=100, help="frames of --replay")
    default_data = os.environ.get("SEVNAV_DATA", "../shared/data")
    p.add_argument("--data", type=Path, default=Path(default_data), help="datasets folder")
    args = p.parse_args()
    segmenter = None
    if not args.no_model:
        from sevnav.perception import Segmenter
        from sevnav.perception.runtime import configure_runtime

        configure_runtime()
        segmenter = Segmenter.load()
    t = time.perf_counter()
    if args.replay is not None:
        replay(args.replay, args.split, args.frames, args.seeds, segmenter, args.data)
        print(f"total {time.perf_counter() - t:.0f} s")
        return
    synthetic(args.seeds, segmenter)
    if segmenter is not None and args.real > 0:
        real(args.real, segmenter, args.data)
    print(f"total {time.perf_counter() - t:.0f} s")


if __name__ == "__main__":
    main()
