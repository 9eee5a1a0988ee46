"""Tiny generated datasets in the CamVid (SegNet) layout, for training and CLI tests.

Each frame is a road scene: sky (class 0) on top, a building (1), pavement (4) on the left,
road (3) at the bottom, a car (8) on the road and an unlabelled (11 → void) patch. Class
intensities differ, with noise, so a small network can learn them.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

SKY, BUILDING, ROAD, PAVEMENT, CAR, UNLABELLED = 0, 1, 3, 4, 8, 11
_GRAY = {SKY: 220, BUILDING: 120, ROAD: 60, PAVEMENT: 160, CAR: 20, UNLABELLED: 90}


def scene(
    rng: np.random.Generator, size: tuple[int, int] = (40, 80)
) -> tuple[np.ndarray, np.ndarray]:
    """One (H, W, 3) uint8 RGB image and its (H, W) uint8 CamVid class map."""
    h, w = size
    label = np.full((h, w), BUILDING, np.uint8)
    horizon = int(rng.integers(h // 4, h // 3))
    label[:horizon] = SKY
    road_top = int(rng.integers(h // 2, 2 * h // 3))
    label[road_top:] = ROAD
    label[road_top:, : int(rng.integers(w // 6, w // 3))] = PAVEMENT
    cx = int(rng.integers(w // 3, 2 * w // 3))
    label[road_top + 2 : road_top + 8, cx : cx + 10] = CAR
    label[horizon : horizon + 4, w - 12 : w - 4] = UNLABELLED
    gray = np.vectorize(_GRAY.get)(label).astype(np.float64)
    gray += rng.normal(0.0, 8.0, size=gray.shape)
    gray = np.clip(gray, 0, 255).astype(np.uint8)
    tint = np.array([1.0, 0.95, 0.9])
    image = np.clip(gray[..., None] * tint, 0, 255).astype(np.uint8)
    return image, label


def write_camvid(
    root: Path, split: str, n: int, *, seed: int = 0, size: tuple[int, int] = (40, 80)
) -> Path:
    """Write ``n`` frames as ``root/<split>/fNNN.png`` and ``root/<split>annot/fNNN.png``."""
    rng = np.random.default_rng(seed)
    (root / split).mkdir(parents=True, exist_ok=True)
    (root / f"{split}annot").mkdir(parents=True, exist_ok=True)
    for i in range(n):
        image, label = scene(rng, size)
        cv2.imwrite(str(root / split / f"f{i:03d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(root / f"{split}annot" / f"f{i:03d}.png"), label)
    return root
