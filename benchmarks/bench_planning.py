"""Planner quality against the grid optimum, and ``plan-from-image`` stage timings.

Quality: on a fixed set of costmaps on the default grid (200×200 cells of 0.1 m, x 0–20 m,
y −10–10 m), every planner plans from the robot at (0, 0) to the default goal
(``sevnav.planning.default_goal``) at each time budget; its J (``cost.path_cost``, length weight
0.1, unknown cells at 1.0) is divided by the exact 8-connected grid optimum's J on the same map.
Maps:

* ``synthetic``: smooth random severity cost, random lethal discs, and the camera's blind
  areas unknown (outside a 60° wedge, and the first 3 m) — seeds 0..N−1;
* ``camvid`` (when the data folder is present): ground-truth levels of CamVid val frames
  projected with ``GroundProjector.project_labels`` and the documented CamVid camera
  (``sevnav.sim_env.cameras``), cost from ``cost_from_levels``, level 1 lethal.

End to end: ``plan-from-image`` in-process on one frame (a CamVid frame read in place when the
data is present, else a synthetic road image), after one warm-up call; median per stage. The
model is the bundled one when installed, else a random-weight width-0.25 SegNet at 240×480
(same compute; the output is then meaningless, the timing is not).

Usage::

    python benchmarks/bench_planning.py [--maps 6] [--real 4] [--budgets 0.1,0.25,0.5,1,2]
        [--planners rrtstar,...] [--e2e 5] [--data DIR]

Prints Markdown tables. The data folder defaults to ``$SEVNAV_DATA`` or ``../shared/data``
relative to the repository root.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from sevnav.costmap import DEFAULT_GRID, Costmap, GroundProjector, cost_from_levels
from sevnav.planning import PLANNERS, NoPathFound, PlannerOptions, default_goal, plan

REPO = Path(__file__).resolve().parents[1]
SPEC = DEFAULT_GRID
START = (0.0, 0.0)


def synthetic_costmap(seed: int) -> Costmap:
    rng = np.random.default_rng(seed)
    x, y = SPEC.cell_centres()
    noise = ndimage.gaussian_filter(rng.random(SPEC.shape), 10)
    cost = (noise - noise.min()) / (noise.max() - noise.min())
    lethal = np.zeros(SPEC.shape, bool)
    for _ in range(14):
        cx, cy, r = rng.uniform(4, 19), rng.uniform(-8, 8), rng.uniform(0.3, 1.2)
        lethal |= (x - cx) ** 2 + (y - cy) ** 2 < r * r
    blind = (np.abs(np.arctan2(y, x)) > math.radians(30)) | (x < 3.0)
    cost[blind] = np.nan
    lethal &= ~blind
    cost[lethal] = 1.0
    return Costmap(cost.astype(np.float32), lethal, SPEC.resolution, SPEC.origin)


def camvid_costmaps(root: Path, n: int) -> list[tuple[str, Costmap]]:
    from sevnav.perception import open_dataset
    from sevnav.sim_env.cameras import default_camera

    frames = open_dataset("camvid", root / "camvid", split="val")
    out = []
    projector = None
    for i in np.linspace(0, len(frames) - 1, n).round().astype(int):
        frame = frames[int(i)]
        if projector is None:
            camera = default_camera("camvid", frame.levels.shape)
            projector = GroundProjector(camera, SPEC.resolution, SPEC.x_range, SPEC.y_range)
        levels = projector.project_labels(frame.levels)
        cm = Costmap(cost_from_levels(levels), levels == 1, SPEC.resolution, SPEC.origin)
        out.append((f"camvid:{frame.name}", cm))
    return out


def quality_rows(maps, planners, budgets) -> list[dict]:
    rows = []
    for name, cm in maps:
        try:
            goal = default_goal(cm, START)
            optimum = plan(cm, START, goal, options=PlannerOptions("grid")).cost
        except NoPathFound:
            print(f"# {name}: no goal reachable, skipped", file=sys.stderr)
            continue
        for planner in planners:
            for budget in budgets:
                try:
                    options = PlannerOptions(planner, budget, 1)
                    path = plan(cm, START, goal, options=options)
                    ratio, solved, t = path.cost / optimum, True, path.solve_time
                except NoPathFound:
                    ratio, solved, t = math.inf, False, budget
                rows.append(
                    dict(
                        map=name,
                        planner=planner,
                        budget=budget,
                        ratio=ratio,
                        solved=solved,
                        solve_time=t,
                        optimum=optimum,
                    )
                )
            print(f"# {name} {planner} done", file=sys.stderr)
    return rows


def quality_table(rows) -> str:
    lines = [
        "| planner | budget [s] | maps | solved | J / J_grid median | p25–p75 | max |",
        "|---|---|---|---|---|---|---|",
    ]
    keys = sorted(
        {(r["planner"], r["budget"]) for r in rows},
        key=lambda k: (list(PLANNERS).index(k[0]), k[1]),
    )
    for planner, budget in keys:
        sel = [r for r in rows if r["planner"] == planner and r["budget"] == budget]
        ratios = np.array([r["ratio"] for r in sel])
        ok = ratios[np.isfinite(ratios)]
        solved = f"{len(ok)}/{len(sel)}"
        if len(ok):
            p25, p50, p75 = np.percentile(ok, [25, 50, 75])
            stats = f"{p50:.3f} | {p25:.3f}–{p75:.3f} | {ok.max():.3f}"
        else:
            stats = "– | – | –"
        lines.append(f"| {planner} | {budget:g} | {len(sel)} | {solved} | {stats} |")
    return "\n".join(lines)


def _frame(data: Path | None, tmp: Path) -> tuple[Path, str]:
    """The frame of the end-to-end run and where it comes from."""
    if data is not None and (data / "camvid" / "val").is_dir():
        return sorted((data / "camvid" / "val").glob("*.png"))[0], "CamVid val, read in place"
    img = np.full((240, 480, 3), (90, 140, 200), np.uint8)  # sky
    img[110:] = (60, 120, 60)  # grass
    road = np.array([[100, 239], [380, 239], [255, 110], [225, 110]], np.int32)
    cv2.fillPoly(img, [road], (110, 110, 110))
    path = tmp / "synthetic_road.png"
    cv2.imwrite(str(path), img)
    return path, "synthetic"


def _weights(tmp: Path) -> tuple[Path | None, str]:
    from importlib.resources import files

    if (files("sevnav.perception") / "weights" / "default.pt").is_file():
        return None, "bundled model"
    import torch

    from sevnav.perception.checkpoint import save_model
    from sevnav.perception.model import build_segnet

    torch.manual_seed(0)
    path = save_model(tmp / "random_w025.pt", build_segnet(width=0.25), input_size=(240, 480))
    return path, "random-weight SegNet width 0.25 at 240×480 (no bundled model installed)"


def e2e_table(data: Path | None, runs: int) -> str:
    from sevnav.cli.plan_from_image import main

    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        frame, source = _frame(data, tmp)
        weights, model_note = _weights(tmp)
        argv = [str(frame), "--out", str(tmp / "out")]  # the default goal rule
        if weights is not None:
            argv += ["--weights", str(weights)]
        timings, walls, solved = [], [], 0
        for i in range(runs + 1):
            t0 = time.perf_counter()
            rc = main(argv)
            wall = time.perf_counter() - t0
            record = json.loads(
                (tmp / "out" / f"{frame.stem}_plan.json").read_text(encoding="utf-8")
            )
            if i:  # the first call is the warm-up
                timings.append(record["timings_s"])
                walls.append(wall)
                solved += rc == 0
    stages = list(timings[0])
    lines = [
        f"Frame `{frame.name}` ({source}), "
        f"{model_note}; default planner, `--time-limit 0.25`, default goal; "
        f"{runs} warm runs ({solved} solved), medians:",
        "",
        "| " + " | ".join(s.removesuffix("_s") for s in stages) + " | wall |",
        "|" + "---|" * (len(stages) + 1),
        "| "
        + " | ".join(f"{statistics.median(t[s] for t in timings):.3f}" for s in stages)
        + f" | {statistics.median(walls):.3f} |",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=6, help="synthetic maps")
    parser.add_argument("--real", type=int, default=4, help="CamVid val frames (if present)")
    parser.add_argument("--budgets", default="0.1,0.25,0.5,1,2")
    default_planners = ",".join(n for n, s in PLANNERS.items() if s.make_ompl is not None)
    parser.add_argument("--planners", default=default_planners)
    parser.add_argument("--e2e", type=int, default=5, help="warm plan-from-image runs (0: skip)")
    parser.add_argument("--data", type=Path, default=None)
    args = parser.parse_args()
    data = args.data or Path(os.environ.get("SEVNAV_DATA", REPO.parent / "shared" / "data"))
    data = data if data.is_dir() else None
    budgets = [float(b) for b in args.budgets.split(",")]
    planners = args.planners.split(",")

    maps = [(f"synthetic:{s}", synthetic_costmap(s)) for s in range(args.maps)]
    if data is not None and args.real > 0:
        maps += camvid_costmaps(data, args.real)
    t0 = time.perf_counter()
    rows = quality_rows(maps, planners, budgets)
    print(
        f"## Path cost against the grid optimum ({len(maps)} maps, "
        f"{time.perf_counter() - t0:.0f} s)\n"
    )
    print(quality_table(rows))
    if args.e2e > 0:
        print("\n## plan-from-image stage timings [s]\n")
        print(e2e_table(data, args.e2e))


if __name__ == "__main__":
    main()
