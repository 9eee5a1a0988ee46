"""How far a planner's wall time overruns its budget, per space and turning radius.

For every OMPL planner, space (``r2``, ``se2``, ``dubins``, ``reeds_shepp``), turning radius (the
curved spaces) and budget, ``plan()`` runs on the synthetic costmaps of ``bench_planning.py``
(200×200 cells of 0.1 m) from the robot at (0, 0) to the default goal (chosen before the clock
starts). The overrun is the wall time of the whole ``plan()`` call minus the budget [s]. Targets
(issue "failures that say what happened", bug 4): ≤ 0.1 s in r2 / se2, ≤ 0.2 s in Dubins and
Reeds–Shepp, also with a turning radius of 1e9 m.

Usage::

    python benchmarks/bench_time_bound.py [--maps 3] [--budgets 0.1,0.25] [--radii 1,1e9]
        [--planners rrtstar,...]

Prints a Markdown table: per space and radius, the runs, the median and largest overrun, and the
planner of the largest.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_planning import START, synthetic_costmap  # noqa: E402

from sevnav.planning import PLANNERS, NoPathFound, PlannerOptions, default_goal, plan  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=3)
    ap.add_argument("--budgets", default="0.1,0.25")
    ap.add_argument("--radii", default="1,1e9")
    ap.add_argument("--planners", default=",".join(p for p in PLANNERS if p != "grid"))
    args = ap.parse_args()
    budgets = [float(b) for b in args.budgets.split(",")]
    radii = [float(r) for r in args.radii.split(",")]
    cases = [("r2", None), ("se2", None)]
    cases += [(space, r) for space in ("dubins", "reeds_shepp") for r in radii]
    load_before = os.getloadavg()[0]
    maps = [synthetic_costmap(seed) for seed in range(args.maps)]
    goals = [default_goal(cm, START) for cm in maps]
    rows = []
    for space, radius in cases:
        overruns: list[tuple[float, str]] = []
        for cm, goal in zip(maps, goals, strict=True):
            for planner in args.planners.split(","):
                for budget in budgets:
                    options = PlannerOptions(planner, budget, 1, space=space, turning_radius=radius)
                    t0 = time.perf_counter()
                    try:
                        plan(cm, START, goal, options=options)
                    except NoPathFound:
                        pass
                    overruns.append((time.perf_counter() - t0 - budget, planner))
        print(f"# {space} radius {radius} done", file=sys.stderr)
        worst = max(overruns)
        rows.append(
            f"| {space} | {'–' if radius is None else f'{radius:g}'} | {len(overruns)} | "
            f"{statistics.median(o for o, _ in overruns):.3f} | {worst[0]:.3f} | {worst[1]} |"
        )
    print(
        f"budgets {budgets} s, {args.maps} synthetic maps; overrun = wall time of plan() − budget; "
        f"load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after "
        f"({os.cpu_count()} CPUs)"
    )
    print()
    print("| space | turning radius [m] | runs | median overrun [s] | max overrun [s] | planner |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
