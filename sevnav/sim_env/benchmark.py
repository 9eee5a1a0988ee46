"""Planner benchmark on replayed frames: one CSV row per (episode, planner, time budget).

Episode ``e`` replays frame ``order[e mod n]`` (``order`` a permutation of the ``n`` frames
drawn from ``seed``) with environment and planner seed ``seed + e``, so every planner and budget
of an episode gets the same frame, start and goal. Each planner plans on the episode's
predicted costmap; the path is scored by :meth:`ReplayEnv.step`.

Episodes run in chunks on an executor (:mod:`sevnav.executors`: local worker processes, OMPL
holding the GIL during a solve, or a Ray cluster), each worker with its own environment; the
driver alone appends the rows to ``episodes.csv`` as chunks come back, so a killed run resumes
where it stopped: rows already in the file are skipped, a torn last line is dropped. A chunk
whose worker died is run again whole, so no row is lost or written twice.

Row ``status``: ``ok`` (a path was planned), ``no_path`` (the planner found none in the budget),
``blocked`` (the start or goal is lethal in the prediction, so no planner can be asked),
``no_goal`` (no goal can be sampled in the episode's frame: reported, never dropped).

Every row also carries its frame's grid-metric cell counts (``far_free_cells``,
``far_lethal_cells``, ``near_impossible_cells``, ``near_missed_cells``; see
:mod:`~sevnav.sim_env.grid_metrics`) of the predicted against the ground-truth costmap, so the
summary can pool ``far_lethal`` and ``near_missed`` over the replayed frames.
"""

from __future__ import annotations

import csv
import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sevnav.errors import InputError
from sevnav.executors import Executor, chunked
from sevnav.executors.local import LocalExecutor
from sevnav.files import open_atomic
from sevnav.planning import PLANNERS, NoPathFound, PlannerOptions, plan
from sevnav.planning.smoothing import smoothness
from sevnav.sim_env.grid_metrics import GRID_COUNT_KEYS, grid_counts
from sevnav.sim_env.replay_env import ReplayEnv

__all__ = [
    "COLUMNS",
    "GRID_COUNT_COLUMNS",
    "EpisodeTask",
    "read_rows",
    "run_benchmark",
    "run_chunk",
    "run_episode",
]

GRID_COUNT_COLUMNS = GRID_COUNT_KEYS
"""Per-frame counts of :func:`~sevnav.sim_env.grid_metrics.grid_counts`, in its order."""

_log = logging.getLogger(__name__)

COLUMNS = (
    "episode",
    "seed",
    "frame",
    "frame_index",
    "planner",
    "time_limit",
    "status",
    "solved",
    "success",
    "regret",
    "gt_cost",
    "optimal_cost",
    "predicted_cost",
    "length",
    "impossible_length",
    "share_impossible",
    "share_possible",
    "share_preferable",
    "share_gt_unknown",
    "unknown_share",
    "goal_error",
    "goal_x",
    "goal_y",
    "plan_time",
    "heading_change_per_m",
    "max_turn_deg",
    *GRID_COUNT_COLUMNS,
)
"""Columns of ``episodes.csv``; ``plan_time`` is the wall time of ``plan()`` [s] (smoothing
included); ``heading_change_per_m`` [rad/m] and ``max_turn_deg`` [°] are the planned path's
:func:`~sevnav.planning.smoothing.smoothness`; the last four are the frame's grid-metric cell
counts (:data:`GRID_COUNT_COLUMNS`). Files written with fewer of the last columns still read
(the missing values are NaN)."""

EpisodeTask = tuple[int, int, int, list[tuple[str, float]]]
"""``(episode, frame_index, seed, [(planner, time_limit), ...])`` still to run."""


class _EpisodeSetup:
    """Builds a worker's context: its own environment, and whether paths are smoothed.

    Holds the driver's environment for a run in the driver's process; a pickled copy (sent
    to a worker) leaves it behind and builds its own.
    """

    def __init__(self, make_env: Callable[[], ReplayEnv], smooth: bool, env: ReplayEnv) -> None:
        self.make_env, self.smooth, self.env = make_env, smooth, env

    def __getstate__(self) -> dict[str, Any]:
        return {"make_env": self.make_env, "smooth": self.smooth, "env": None}

    def __call__(self) -> tuple[ReplayEnv, bool]:
        return (self.env if self.env is not None else self.make_env()), self.smooth


def run_chunk(
    context: tuple[ReplayEnv, bool], tasks: list[EpisodeTask]
) -> list[list[dict[str, Any]]]:
    """The rows of each episode of ``tasks`` (one list per episode), in a worker."""
    env, smooth = context
    return [run_episode(env, task, smooth=smooth) for task in tasks]


def run_episode(env: ReplayEnv, task: EpisodeTask, *, smooth: bool = False) -> list[dict[str, Any]]:
    """Run the (planner, budget) pairs of one episode and return their rows.

    With ``smooth`` the planners smooth their paths (``plan(smooth=True)``).
    """
    episode, index, seed, jobs = task
    base = {"episode": episode, "seed": seed, "frame": env.frame_name(index), "frame_index": index}
    counts = grid_counts(env.ground_truth_levels(index), env.costmaps(index)[1])
    base.update(zip(GRID_COUNT_COLUMNS, counts, strict=True))
    if len(env.goal_candidates(index)) == 0:
        return [
            _row(base, planner=p, time_limit=t, status="no_goal", solved=False, success=False)
            for p, t in jobs
        ]
    rows = []
    for planner, time_limit in jobs:
        _, info = env.reset(seed=seed, options={"frame": index})
        cm, goal = env.predicted_costmap, env.goal
        predicted_cost, status, turning = math.nan, "ok", None
        t0 = time.perf_counter()
        if cm.lethal_at([env.start, goal]).any():
            action, status = env.no_path_action(), "blocked"
        else:
            try:
                options = PlannerOptions(planner, time_limit, seed, smooth=smooth)
                path = plan(cm, env.start, goal, options=options, cost_model=env.cost_model)
                action, predicted_cost = env.encode_path(path.waypoints), path.cost
                turning = smoothness(path.waypoints)
            except NoPathFound:
                action, status = env.no_path_action(), "no_path"
        plan_time = time.perf_counter() - t0
        _, _, _, _, score = env.step(action)
        fields = {k: score[k] for k in COLUMNS if k in score}
        rows.append(
            _row(
                base,
                **fields,
                planner=planner,
                time_limit=time_limit,
                status=status,
                predicted_cost=predicted_cost,
                goal_x=goal[0],
                goal_y=goal[1],
                plan_time=plan_time,
                heading_change_per_m=math.nan if turning is None else turning.per_metre,
                max_turn_deg=math.nan if turning is None else math.degrees(turning.max_turn),
            )
        )
    return rows


def _row(base: dict[str, Any], **fields: Any) -> dict[str, Any]:
    row = {k: math.nan for k in COLUMNS}
    row.update(base)
    row.update(fields)
    return row


def _format(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)


def read_rows(csv_path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Rows of an ``episodes.csv`` (numbers parsed), dropping a torn last line.

    Raises:
        ValueError: The file's header is not the benchmark's columns.
    """
    path = Path(csv_path)
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # killed mid-write
    reader = csv.reader(lines)
    header = next(reader, None)
    if header is None:
        return []
    # an older release's file holds a prefix of today's columns, at least through "status";
    # anything else (a blank first line included) is not rewritten: it may be someone's data
    older = (
        COLUMNS.index("status") < len(header) < len(COLUMNS)
        and tuple(header) == COLUMNS[: len(header)]
    )
    if tuple(header) != COLUMNS and not older:
        raise InputError(
            f"{path} is not a sevnav benchmark file: expected columns {', '.join(COLUMNS)}, "
            f"got {', '.join(header)}"
        )
    rows = []
    for values in reader:
        if len(values) != len(header):
            continue
        row = dict.fromkeys(COLUMNS, math.nan)
        row.update({k: _parse(k, v) for k, v in zip(header, values, strict=True)})
        rows.append(row)
    return rows


def _parse(key: str, value: str) -> Any:
    if key in ("frame", "planner", "status"):
        return value
    if key in ("episode", "seed", "frame_index"):
        return int(value)
    if key in ("solved", "success"):
        return value == "1"
    return float(value)


def _rewrite(csv_path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """Write ``rows`` to ``csv_path`` atomically (header first)."""
    with open_atomic(csv_path, newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([_format(row[k]) for k in COLUMNS])


def _check(planners: Sequence[str], time_limits: Sequence[float], episodes: int) -> None:
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown or not planners:
        raise InputError(
            f"unknown planner {', '.join(map(repr, unknown)) or '(none given)'}; "
            f"valid names: {', '.join(PLANNERS)}"
        )
    if not time_limits or not all(math.isfinite(t) and t > 0 for t in time_limits):
        raise InputError(f"time limits must be positive seconds, got {list(time_limits)}")
    if int(episodes) != episodes or episodes < 1:
        raise InputError(f"episodes must be a count >= 1, got {episodes!r}")


def run_benchmark(
    make_env: Callable[[], ReplayEnv],
    planners: Sequence[str],
    episodes: int,
    out_dir: str | os.PathLike[str],
    *,
    time_limits: Sequence[float] = (0.5,),
    workers: int = 1,
    seed: int = 0,
    progress: bool = True,
    smooth: bool = False,
    executor: Executor | None = None,
    chunk_size: int = 1,
) -> list[dict[str, Any]]:
    """Benchmark ``planners`` on ``episodes`` replayed episodes; rows go to ``episodes.csv``.

    Args:
        make_env: Builds the environment (picklable, e.g. ``functools.partial(ReplayEnv, ...)``:
            each worker process calls it once; the driver once, for the frame count).
        planners: Keys of ``PLANNERS``.
        episodes: Number of episodes, ≥ 1.
        out_dir: Output folder (created); an existing ``episodes.csv`` there is resumed.
        time_limits: Planner time budgets [s]; every planner runs once per budget.
        workers: Worker processes of the default (local) executor (1: run in this process).
        seed: Seed of the frame order and of the episodes.
        progress: Show a tqdm bar on stderr.
        smooth: Plan with ``smooth=True`` (regret stays against the unsmoothed grid optimum).
        executor: Where episodes run (:mod:`sevnav.executors`); None: local, ``workers``.
        chunk_size: Episodes per chunk handed to a worker; a chunk's rows are written when
            the whole chunk is back (a chunk whose worker died is run again, whole).

    Returns:
        The rows of this run's episodes × planners × budgets (resumed and new), sorted by
        episode, planner, budget. Rows of an earlier run with other settings stay in
        ``episodes.csv`` but are not returned, so the summaries are of what was asked.

    Raises:
        ValueError: Unknown planner, bad budgets or counts, or a foreign ``episodes.csv``.
    """
    _check(planners, time_limits, episodes)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "episodes.csv"
    done_rows = read_rows(csv_path)
    _rewrite(csv_path, done_rows)  # drops a torn line, writes the header of a new file
    done = {(r["episode"], r["planner"], r["time_limit"]) for r in done_rows}

    env = make_env()
    n_frames = len(env.frames)
    order = np.random.default_rng(seed).permutation(n_frames)
    tasks: list[EpisodeTask] = []
    for e in range(int(episodes)):
        jobs = [
            (p, float(t)) for p in planners for t in time_limits if (e, p, float(t)) not in done
        ]
        if jobs:
            tasks.append((e, int(order[e % n_frames]), seed + e, jobs))
    _log.info(
        "%d episodes x %d planners x %d budgets: %d episodes to run (%d rows resumed)",
        episodes,
        len(planners),
        len(time_limits),
        len(tasks),
        len(done_rows),
    )

    new_rows: list[dict[str, Any]] = []
    bar = tqdm(total=len(tasks), desc="benchmark", unit="episode", disable=not progress)
    with csv_path.open("a", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")

        def record(chunk_rows: list[list[dict[str, Any]]]) -> None:
            """Append a chunk's rows, then flush and sync once (one sync per chunk)."""
            for rows in chunk_rows:
                for row in rows:
                    writer.writerow([_format(row[k]) for k in COLUMNS])
                new_rows.extend(rows)
            fh.flush()
            os.fsync(fh.fileno())
            bar.update(len(chunk_rows))

        pool = executor if executor is not None else LocalExecutor(workers)
        setup = _EpisodeSetup(make_env, smooth, env)
        for _, chunk_rows in pool.map_chunks(setup, run_chunk, chunked(tasks, chunk_size)):
            record(chunk_rows)
    bar.close()
    wanted = {(e, p, float(t)) for e in range(int(episodes)) for p in planners for t in time_limits}
    rows = [
        r for r in done_rows + new_rows if (r["episode"], r["planner"], r["time_limit"]) in wanted
    ]
    rows.sort(key=lambda r: (r["episode"], r["planner"], r["time_limit"]))
    return rows
