"""Summaries, plots and an OMPL-format log of benchmark rows (see ``benchmark.py``).

Per (planner, time budget), over the episodes that had a goal:

* ``success_rate``: share of episodes whose path reached the goal without entering a
  ground-truth impossible cell; ``solved_rate``: share where the planner returned a path;
* ``regret_median``, ``regret_p25``, ``regret_p75``: regret quartiles over the successful
  episodes (regret of a failed episode is infinite and would only repeat the success rate);
* ``impossible_length_mean``: mean length inside ground-truth impossible cells [m] over the
  episodes with a path; ``unknown_share_mean``: mean share of the path the prediction did not
  see; ``plan_time_median`` and ``plan_time_mean`` [s];
* ``heading_change_per_m_median`` [rad/m] and ``max_turn_deg_median`` [°]: medians of the
  planned paths' smoothness over the episodes with a path.

Episodes without a goal are counted in ``no_goal_episodes`` and listed by number.

Over the whole run (the perception is the same for every planner): ``far_lethal`` and
``near_missed`` (:mod:`~sevnav.sim_env.grid_metrics`), cells pooled over the distinct replayed
frames (``grid_frames`` of them, episodes without a goal included), NaN (``null`` in JSON) when a
band holds no cell.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sevnav.files import atomic_path, json_safe, write_atomic
from sevnav.sim_env.grid_metrics import GRID_COUNT_KEYS, GridMetrics

__all__ = [
    "grid_summary",
    "markdown_table",
    "summarize",
    "write_markdown",
    "write_ompl_logs",
    "write_plots",
    "write_summary",
]


def _stat(values: list[float], q: float) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return float(np.percentile(vals, q)) if vals else math.nan


def _mean(values: list[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


def grid_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``far_lethal`` and ``near_missed`` pooled over the distinct frames of ``rows``.

    Rows without counts (NaN, written before the counts existed) are skipped.

    Returns:
        ``{"far_lethal", "near_missed", "grid_frames"}``: fractions (NaN for an empty band) and
        the number of frames pooled.
    """
    metrics = GridMetrics()
    seen: set[int] = set()
    for r in rows:
        counts = [r.get(k, math.nan) for k in GRID_COUNT_KEYS]
        if r["frame_index"] in seen or not all(math.isfinite(float(c)) for c in counts):
            continue
        seen.add(r["frame_index"])
        metrics.add_counts([int(c) for c in counts])
    return {**metrics.compute(), "grid_frames": metrics.n_frames}


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate benchmark rows per (planner, time budget), and the grid metrics of the run.

    Returns:
        ``{"episodes", "no_goal_episodes", "no_goal_episode_ids", "far_lethal", "near_missed",
        "grid_frames", "groups": [...]}``; each group holds ``planner``, ``time_limit``,
        ``episodes`` and the statistics of the module docstring.
    """
    no_goal = sorted({r["episode"] for r in rows if r["status"] == "no_goal"})
    groups: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["planner"], r["time_limit"]), []).append(r)
    out = []
    for (planner, budget), members in sorted(groups.items()):
        valid = [r for r in members if r["status"] != "no_goal"]
        solved = [r for r in valid if r["solved"]]
        success = [r for r in valid if r["success"]]
        regrets = [r["regret"] for r in success]
        n = len(valid)
        out.append(
            {
                "planner": planner,
                "time_limit": budget,
                "episodes": n,
                "solved_rate": len(solved) / n if n else math.nan,
                "success_rate": len(success) / n if n else math.nan,
                "regret_median": _stat(regrets, 50),
                "regret_p25": _stat(regrets, 25),
                "regret_p75": _stat(regrets, 75),
                "impossible_length_mean": _mean([r["impossible_length"] for r in solved]),
                "unknown_share_mean": _mean([r["unknown_share"] for r in solved]),
                "plan_time_median": _stat([r["plan_time"] for r in valid], 50),
                "plan_time_mean": _mean([r["plan_time"] for r in valid]),
                "heading_change_per_m_median": _stat(
                    [r.get("heading_change_per_m", math.nan) for r in solved], 50
                ),
                "max_turn_deg_median": _stat([r.get("max_turn_deg", math.nan) for r in solved], 50),
            }
        )
    return {
        "episodes": len({r["episode"] for r in rows}),
        "no_goal_episodes": len(no_goal),
        "no_goal_episode_ids": no_goal,
        **grid_summary(rows),
        "groups": out,
    }


def _atomic_write(path: Path, text: str) -> Path:
    return write_atomic(path, text)  # UTF-8, whatever the locale


def write_summary(summary: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write the summary as JSON (non-finite numbers as null), atomically."""
    return _atomic_write(Path(path), json.dumps(json_safe(summary), indent=2) + "\n")


def _fmt(value: float, digits: int = 3) -> str:
    return "–" if not math.isfinite(value) else f"{value:.{digits}f}"


def markdown_table(summary: dict[str, Any]) -> str:
    """The summary as a Markdown table (one line per planner and budget)."""
    lines = [
        "| planner | budget [s] | episodes | solved | success | regret median | regret IQR "
        "| impossible length [m] | unseen share | plan time median [s] | turning [rad/m] "
        "| largest turn [°] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g in summary["groups"]:
        iqr = f"{_fmt(g['regret_p25'])}–{_fmt(g['regret_p75'])}"
        lines.append(
            f"| {g['planner']} | {g['time_limit']:g} | {g['episodes']} | "
            f"{_fmt(100 * g['solved_rate'], 1)} % | {_fmt(100 * g['success_rate'], 1)} % | "
            f"{_fmt(g['regret_median'])} | {iqr} | {_fmt(g['impossible_length_mean'], 2)} | "
            f"{_fmt(g['unknown_share_mean'], 2)} | {_fmt(g['plan_time_median'], 3)} | "
            f"{_fmt(g['heading_change_per_m_median'], 3)} | {_fmt(g['max_turn_deg_median'], 1)} |"
        )
    lines.append("")
    lines.append(
        f"{summary['episodes']} episodes; {summary['no_goal_episodes']} without a goal "
        "(no reachable ground-truth level 2/3 cell in the distance range)"
        + (f": {summary['no_goal_episode_ids']}" if summary["no_goal_episode_ids"] else "")
        + "."
    )
    if summary.get("grid_frames"):
        far, near = summary["far_lethal"], summary["near_missed"]
        lines.append("")
        lines.append(
            f"Grid metrics over {summary['grid_frames']} frames: far_lethal "
            f"{_fmt(100 * far, 1)} % (ground-truth free cells at x 10–20 m the prediction makes "
            f"lethal), near_missed {_fmt(100 * near, 1)} % (ground-truth impossible cells at "
            "x 3–10 m it does not)."
        )
    return "\n".join(lines) + "\n"


def write_markdown(summary: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write :func:`markdown_table` of the summary to ``path``, atomically."""
    return _atomic_write(Path(path), markdown_table(summary))


def write_plots(rows: Sequence[dict[str, Any]], out_dir: str | os.PathLike[str]) -> list[Path]:
    """PNG plots: regret distribution, and success rate and regret against the time budget.

    Returns:
        The paths written: ``regret.png`` and ``budget.png`` in ``out_dir``.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    out = Path(out_dir)
    summary = summarize(rows)
    planners = sorted({g["planner"] for g in summary["groups"]})
    largest = max(g["time_limit"] for g in summary["groups"])
    fig, ax = plt.subplots(figsize=(1.6 + 1.2 * len(planners), 4.0))
    data = [
        [
            r["regret"]
            for r in rows
            if r["planner"] == p and r["time_limit"] == largest and r["success"]
        ]
        for p in planners
    ]
    ax.boxplot([d if d else [math.nan] for d in data], tick_labels=planners, showfliers=True)
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_ylabel("regret J / J* (successful episodes)")
    ax.set_title(f"Regret at a {largest:g} s budget")
    fig.tight_layout()
    regret_png = out / "regret.png"
    with atomic_path(regret_png) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)

    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    for p in planners:
        gs = sorted(
            (g for g in summary["groups"] if g["planner"] == p), key=lambda g: g["time_limit"]
        )
        xs = [g["time_limit"] for g in gs]
        ax_s.plot(xs, [100 * g["success_rate"] for g in gs], marker="o", label=p)
        ax_r.plot(xs, [g["regret_median"] for g in gs], marker="o", label=p)
    budgets = sorted({g["time_limit"] for g in summary["groups"]})
    for ax in (ax_s, ax_r):
        ax.set_xscale("log")
        ax.set_xticks(budgets, [f"{b:g}" for b in budgets])
        ax.minorticks_off()
        ax.set_xlabel("time budget [s]")
    ax_s.set_ylim(0.0, 105.0)
    ax_s.set_ylabel("success [%]")
    ax_r.set_ylabel("median regret J / J*")
    ax_r.legend(fontsize=8)
    fig.tight_layout()
    budget_png = out / "budget.png"
    with atomic_path(budget_png) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return [regret_png, budget_png]


_OMPL_PROPERTIES = (
    ("time", "REAL", "plan_time"),
    ("solved", "BOOLEAN", "solved"),
    ("success", "BOOLEAN", "success"),
    ("regret", "REAL", "regret"),
    ("gt cost", "REAL", "gt_cost"),
    ("optimal cost", "REAL", "optimal_cost"),
    ("best cost", "REAL", "predicted_cost"),
    ("solution length", "REAL", "length"),
    ("impossible length", "REAL", "impossible_length"),
    ("unknown share", "REAL", "unknown_share"),
    ("episode", "INTEGER", "episode"),
)


def write_ompl_logs(
    rows: Sequence[dict[str, Any]], out_dir: str | os.PathLike[str], *, experiment: str
) -> list[Path]:
    """Write one OMPL benchmark log per time budget (``ompl_<budget>s.log``).

    The logs follow OMPL's benchmark log format, so ``ompl_benchmark_statistics`` turns them
    into a Planner Arena database; every episode with a goal is one run of each planner.

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    paths = []
    for budget in sorted({r["time_limit"] for r in rows}):
        runs = [r for r in rows if r["time_limit"] == budget and r["status"] != "no_goal"]
        planners = sorted({r["planner"] for r in runs})
        lines = [
            "sevnav version 0.1.0",
            f"Experiment {experiment}_{budget:g}s",
            f"Running on {platform.node() or 'unknown'}",
            f"Starting at {time.strftime('%Y-%m-%d %H:%M:%S')}",
            "<<<|",
            # ASCII, as OMPL's own logs: its reader opens them in the locale's encoding
            "sevnav replay benchmark: J = integral of (length_weight + c) ds on the predicted "
            "costmap, scored on the ground truth",
            "|>>>",
            "0 is the random seed",
            f"{budget:g} seconds per run",
            "0 MB per run",
            f"{sum(r['plan_time'] for r in runs if math.isfinite(r['plan_time'])):g} "
            "seconds spent to collect the data",
            "0 enum types",
            f"{len(planners)} planners",
        ]
        for planner in planners:
            mine = sorted((r for r in runs if r["planner"] == planner), key=lambda r: r["episode"])
            lines += [planner, "0 common properties"]
            lines.append(f"{len(_OMPL_PROPERTIES)} properties for each run")
            lines += [f"{name} {kind}" for name, kind, _ in _OMPL_PROPERTIES]
            lines.append(f"{len(mine)} runs")
            for r in mine:
                values = [_ompl_value(r[key], kind) for _, kind, key in _OMPL_PROPERTIES]
                lines.append("".join(f"{v}; " for v in values))
            lines.append(".")
        path = out / f"ompl_{budget:g}s.log"
        paths.append(_atomic_write(path, "\n".join(lines) + "\n"))
    return paths


def _ompl_value(value: Any, kind: str) -> str:
    if kind == "BOOLEAN":
        return "1" if value else "0"
    if kind == "INTEGER":
        return str(int(value))
    v = float(value)
    return "nan" if math.isnan(v) else ("inf" if math.isinf(v) else repr(v))
