"""Render the shipped example frame and write a synthetic training set in ``folder`` layout.

The example frame ``examples/demo_frame.png`` and its camera ``examples/demo_camera.yaml`` are
rendered from :func:`sevnav.sim_env.scene.demo_scene` (nothing is cut from a real dataset, so the
project may ship them). With ``--dataset DIR`` it also writes ``N`` random rendered scenes as a
``folder`` dataset (``DIR/images/<split>/``, ``DIR/labels/<split>/`` with level values as ids,
``DIR/mapping.yaml``) that ``sevnav train`` reads beside the real datasets.

Usage::

    python examples/make_examples.py                      # the example frame and camera
    python examples/make_examples.py --dataset /tmp/synthetic --frames 400
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from sevnav.costmap import CameraModel
from sevnav.sim_env.scene import demo_scene, random_scene, render_scene

HERE = Path(__file__).resolve().parent
DEMO_CAMERA = {"image_size": (360, 640), "hfov_deg": 70.0, "height": 1.3, "pitch_deg": 6.0}


def write_example(out: Path) -> None:
    """Write ``demo_frame.png``, its ground-truth ``demo_levels.png`` and ``demo_camera.yaml``."""
    cam = CameraModel.from_fov(**DEMO_CAMERA)
    rendered = render_scene(demo_scene(), cam, seed=7)
    cv2.imwrite(str(out / "demo_frame.png"), cv2.cvtColor(rendered.image, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(out / "demo_levels.png"), rendered.levels)
    cam.save(out / "demo_camera.yaml")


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
    parser.add_argument("--dataset", type=Path, help="also write a synthetic folder dataset here")
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--val-fraction", type=float, default=0.1)
    args = parser.parse_args()
    write_example(args.out)
    if args.dataset:
        write_dataset(args.dataset, args.frames, args.seed, args.val_fraction)


if __name__ == "__main__":
    main()
