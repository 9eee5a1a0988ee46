"""Paired smoothing benchmark: each planned path against its own smoothed version.

On the replay episodes of ``sevnav benchmark`` (oracle perception: the planner plans on the
ground-truth costmap; the same frame order and goals for the same ``--seed``), every planner
plans once; the path is then smoothed with ``sevnav.planning.smoothing.smooth_path``, so both
versions come from the same solve (``sevnav benchmark --smooth`` compares separate solves,
which differ for OMPL's planners). Per planner it prints the medians of regret (J / J of the
unsmoothed grid optimum), heading change per metre and largest turn, unsmoothed and smoothed,
the pooled heading change per metre (all paths' heading change over all their length), the
number of paths whose J rose (must be 0) and the median smoothing time.

Usage::

    python benchmarks/bench_smoothing.py --dataset camvid --root ../shared/data/camvid
        --split val --planners grid,bitstar,rrtstar --time-limit 0.25 --episodes 40
        # (one command line)
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from sevnav.planning import NoPathFound, PlannerOptions, path_cost, plan
from sevnav.planning.smoothing import smooth_path, smoothness
from sevnav.sim_env.replay_env import ReplayEnv


def _median(values: list[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return statistics.median(vals) if vals else math.nan


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--root", required=True, type=Path)
    parser.add_argument("--split", required=True)
    parser.add_argument("--planners", default="grid,bitstar,rrtstar")
    parser.add_argument("--time-limit", type=float, default=0.25)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    env = ReplayEnv(dataset=args.dataset, root=args.root, split=args.split, perception="oracle")
    kw = {"cost_model": env.cost_model}
    order = np.random.default_rng(args.seed).permutation(len(env.frames))
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    stats: dict[str, dict[str, list[float]]] = {p: {} for p in planners}
    for e in range(args.episodes):
        index = int(order[e % len(order)])
        if len(env.goal_candidates(index)) == 0:
            continue
        for name in planners:
            _, info = env.reset(seed=args.seed + e, options={"frame": index})
            gt, goal = env.ground_truth_costmap, env.goal
            try:
                options = PlannerOptions(name, args.time_limit, args.seed + e)
                path = plan(gt, env.start, goal, options=options, **kw)
            except NoPathFound:
                continue
            t0 = time.perf_counter()
            pts, _ = smooth_path(gt, path.waypoints, path.headings, space=path.space, **kw)
            dt = time.perf_counter() - t0
            raw_j, smooth_j = path_cost(gt, path.waypoints, **kw), path_cost(gt, pts, **kw)
            raw_s, smooth_s = smoothness(path.waypoints), smoothness(pts)
            s = stats[name]
            for key, value in (
                ("regret_raw", raw_j / info["optimal_cost"]),
                ("regret_smooth", smooth_j / info["optimal_cost"]),
                ("turn_raw", raw_s.per_metre),
                ("turn_smooth", smooth_s.per_metre),
                ("max_raw", math.degrees(raw_s.max_turn)),
                ("max_smooth", math.degrees(smooth_s.max_turn)),
                ("heading_raw", raw_s.heading_change),
                ("heading_smooth", smooth_s.heading_change),
                ("length_raw", path.length),
                ("length_smooth", float(np.hypot(*np.diff(pts, axis=0).T).sum())),
                ("rose", float(smooth_j > raw_j)),
                ("time", dt),
            ):
                s.setdefault(key, []).append(value)

    print(
        f"# {args.dataset} {args.split}, oracle, {args.episodes} episodes, seed {args.seed}, "
        f"budget {args.time_limit:g} s"
    )
    print(
        "| planner | paths | regret raw | regret smoothed | turning raw [rad/m] "
        "| turning smoothed [rad/m] | pooled turning raw → smoothed [rad/m] | largest turn raw [°] "
        "| largest turn smoothed [°] | J rose | smoothing time [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in planners:
        s = stats[name]
        if not s:
            print(f"| {name} | 0 | – | – | – | – | – | – | – | – | – |")
            continue
        pooled_raw = sum(s["heading_raw"]) / sum(s["length_raw"])
        pooled_smooth = sum(s["heading_smooth"]) / sum(s["length_smooth"])
        change = f"× {pooled_smooth / pooled_raw:.2f}" if pooled_raw > 0 else "straight"
        print(
            f"| {name} | {len(s['time'])} | {_median(s['regret_raw']):.3f} "
            f"| {_median(s['regret_smooth']):.3f} | {_median(s['turn_raw']):.3f} "
            f"| {_median(s['turn_smooth']):.3f} | {pooled_raw:.3f} → {pooled_smooth:.3f} "
            f"({change}) "
            f"| {_median(s['max_raw']):.1f} | {_median(s['max_smooth']):.1f} "
            f"| {int(sum(s['rose']))} | {_median(s['time']):.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
