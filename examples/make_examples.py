"""Render the shipped example frame and video, and write a synthetic training set.

The example frame ``examples/demo_frame.png`` and its camera ``examples/demo_camera.yaml`` (and
their copies in ``sevnav/cli/demo/``, shipped for ``plan-from-image --demo``) are rendered from
:func:`sevnav.sim_env.scene.demo_scene` (nothing is cut from a real dataset, so the project may
ship them). ``--video`` also renders ``examples/demo_drive.mp4``: the same camera
driving forward along the demo scene's road (``DRIVE_FRAMES`` frames at ``DRIVE_FPS``, the base
moving ``DRIVE_STEP_M`` per frame along +x), with the known base poses in
``examples/demo_drive_poses.csv`` (frame, t [s], x [m], y [m], yaw [rad] in the scene's frame).
With ``--dataset DIR`` it also writes ``N`` random rendered scenes as a ``folder`` dataset
(``DIR/images/<split>/``, ``DIR/labels/<split>/`` with level values as ids, ``DIR/mapping.yaml``)
that ``sevnav train`` reads beside the real datasets.

Usage::

    python examples/make_examples.py                      # the example frame and camera
    python examples/make_examples.py --video              # ... and the driving video
    python examples/make_examples.py --dataset /tmp/synthetic --frames 400
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from sevnav.costmap import CameraModel
from sevnav.sim_env.scene import demo_scene, random_scene, render_scene

HERE = Path(__file__).resolve().parent
PACKAGE_DEMO = HERE.parent / "sevnav" / "cli" / "demo"
DEMO_CAMERA = {"image_size": (360, 640), "hfov_deg": 70.0, "height": 1.3, "pitch_deg": 6.0}
DRIVE_FRAMES, DRIVE_FPS, DRIVE_STEP_M = 24, 6.0, 0.25


def write_example(out: Path) -> None:
    """Write ``demo_frame.png``, its ground-truth ``demo_levels.png`` and ``demo_camera.yaml``."""
    cam = CameraModel.from_fov(**DEMO_CAMERA)
    rendered = render_scene(demo_scene(), cam, seed=7)
    cv2.imwrite(str(out / "demo_frame.png"), cv2.cvtColor(rendered.image, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(out / "demo_levels.png"), rendered.levels)
    cam.save(out / "demo_camera.yaml")
    if out.resolve() == HERE:  # the package ships the same two files for `plan-from-image --demo`
        for name in ("demo_frame.png", "demo_camera.yaml"):
            shutil.copyfile(out / name, PACKAGE_DEMO / name)


def write_drive(out: Path) -> None:
    """Write ``demo_drive.mp4`` (mp4v) and ``demo_drive_poses.csv``: driving along +x."""
    scene = demo_scene()
    h, w = DEMO_CAMERA["image_size"]
    path = out / "demo_drive.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), DRIVE_FPS, (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write {path}")
    lines = ["frame,t_s,x_m,y_m,yaw_rad"]
    for i in tqdm(range(DRIVE_FRAMES), desc="drive frames"):
        x = DRIVE_STEP_M * i
        cam = CameraModel.from_fov(**DEMO_CAMERA, x=x)  # the base at (x, 0), yaw 0
        rendered = render_scene(scene, cam, seed=100 + i)
        writer.write(cv2.cvtColor(rendered.image, cv2.COLOR_RGB2BGR))
        lines.append(f"{i},{i / DRIVE_FPS:.6f},{x:.6f},0.0,0.0")
    writer.release()
    (out / "demo_drive_poses.csv").write_text("\n".join(lines) + "\n")


def write_dataset(root: Path, frames: int, seed: int, val_fraction: float) -> None:
    """Write ``frames`` rendered random scenes (varied cameras) as a ``folder`` dataset."""
    rng = np.random.default_rng(seed)
    n_val = int(round(frames * val_fraction))
    for i in tqdm(range(frames), desc="synthetic frames"):
        split = "val" if i < n_val else "train"
        cam = CameraModel.from_fov(
            (360, 640),
            hfov_deg=float(rng.uniform(55.0, 90.0)),
            height=float(rng.uniform(0.8, 1.8)),
            pitch_deg=float(rng.uniform(0.0, 12.0)),
            roll_deg=float(rng.uniform(-2.0, 2.0)),
        )
        rendered = render_scene(random_scene(seed + i), cam, seed=seed + i)
        for kind, image in (
            ("images", cv2.cvtColor(rendered.image, cv2.COLOR_RGB2BGR)),
            ("labels", rendered.levels),
        ):
            folder = root / kind / split
            folder.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(folder / f"scene_{seed + i:06d}.png"), image)
    mapping = {
        "classes": [
            {"value": 1, "level": 1, "name": "impossible"},
            {"value": 2, "level": 2, "name": "possible"},
            {"value": 3, "level": 3, "name": "preferable"},
        ]
    }
    (root / "mapping.yaml").write_text(yaml.safe_dump(mapping, sort_keys=False), encoding="utf-8")


def main() -> None:
    """Parse the command line and write the files."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="folder of the example frame")
    parser.add_argument("--video", action="store_true", help="also render demo_drive.mp4")
    parser.add_argument("--dataset", type=Path, help="also write a synthetic folder dataset here")
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--val-fraction", type=float, default=0.1)
    args = parser.parse_args()
    write_example(args.out)
    if args.video:
        write_drive(args.out)
    if args.dataset:
        write_dataset(args.dataset, args.frames, args.seed, args.val_fraction)


if __name__ == "__main__":
    main()
