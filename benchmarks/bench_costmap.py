"""Costmap speed: ground projection, full costmap and fusion, against plain ``cv2.remap``.

For 240×480 probabilities (3 channels, contiguous float32) onto the default grid (200×200 at
0.1 m) and a 400×400 grid (0.05 m), measures per frame, median over repeats in one process:

* ``project``: :meth:`GroundProjector.project` of the 3 channels;
* ``costmap``: :meth:`GroundProjector.costmap` (projection + severity + lethal rule);
* ``3 remaps``: three single-channel ``cv2.remap`` calls (bilinear) of the same output size with
  the cell centres' image coordinates as maps — the one-sample-per-cell lower bound;
* ``fusion``: :meth:`RollingCostmap.update` with the projected grid, and ``window()``.

Targets: projection onto the default grid ≤ 1 ms and within 3× of the three remaps.

Usage: ``python benchmarks/bench_costmap.py [--repeats 200]``; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import cv2
import numpy as np

from sevnav.costmap import CameraModel, GroundProjector
from sevnav.costmap.rolling import RollingCostmap


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    for _ in range(max(3, repeats // 20)):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def remap_maps(proj: GroundProjector) -> tuple[np.ndarray, np.ndarray]:
    x, y = proj.spec.cell_centres()
    uv, _ = proj.camera.project(np.column_stack((x.ravel(), y.ravel(), np.zeros(x.size))))
    uv = np.nan_to_num(uv, nan=-10.0).astype(np.float32)
    shape = proj.spec.shape
    return uv[:, 0].reshape(shape), uv[:, 1].reshape(shape)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    cv2.setNumThreads(2)

    cam = CameraModel.from_fov((240, 480), hfov_deg=60.0, height=1.2, pitch_deg=5.0)
    rng = np.random.default_rng(0)
    probs = rng.random((3, 240, 480)).astype(np.float32)
    probs /= probs.sum(axis=0, keepdims=True)
    probs = np.ascontiguousarray(probs)

    print(
        "| grid | cells | build [ms] | project [ms] | costmap [ms] | 3 remaps [ms] "
        "| project / 3 remaps | fusion update [ms] | window() [ms] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for resolution in (0.1, 0.05):
        t0 = time.perf_counter()
        proj = GroundProjector(cam, resolution=resolution)
        build = 1e3 * (time.perf_counter() - t0)
        mx, my = remap_maps(proj)
        t_project = median_ms(lambda p=proj: p.project(probs), args.repeats)
        t_costmap = median_ms(lambda p=proj: p.costmap(probs), args.repeats)
        t_remap = median_ms(
            lambda mx=mx, my=my: [
                cv2.remap(probs[c], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
                for c in range(3)
            ],
            args.repeats,
        )
        grid = proj.project(probs)
        lethal = proj.costmap(probs).lethal
        rolling = RollingCostmap(size_m=(20.0, 20.0), resolution=resolution)
        poses = iter(np.linspace(0.0, 5.0, 100000))

        def update(p=proj, g=grid, r=rolling, lethal=lethal, poses=poses) -> None:
            x = next(poses)
            r.update(g, p.spec, (x, 0.1 * x, 0.01 * x), weight=p.pixel_counts, lethal=lethal)

        t_fusion = median_ms(update, args.repeats)
        t_window = median_ms(rolling.window, args.repeats)
        ny, nx = proj.spec.shape
        print(
            f"| {ny}×{nx} @ {resolution} m | {proj.known.sum()} known | {build:.1f} "
            f"| {t_project:.3f} | {t_costmap:.3f} | {t_remap:.3f} | {t_project / t_remap:.2f}× "
            f"| {t_fusion:.3f} | {t_window:.3f} |"
        )


if __name__ == "__main__":
    main()
