import csv
import functools
import math
import os
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import GridSpec
from sevnav.perception import Frame
from sevnav.sim_env.benchmark import COLUMNS, GRID_COUNT_COLUMNS, read_rows, run_benchmark
from sevnav.sim_env.episode import EpisodeOptions
from sevnav.sim_env.predictors import ModelPredictor
from sevnav.sim_env.replay_env import ReplayEnv
from sevnav.sim_env.synthetic import SyntheticFrames


def _make_env(frames, kwargs, **extra):
    return functools.partial(ReplayEnv, frames, **kwargs, **extra)


def _keys(rows):
    return [(r["episode"], r["planner"], r["time_limit"]) for r in rows]


def test_rows_per_episode_planner_and_budget(tmp_path, small_frames, small_env_kwargs):
    rows = run_benchmark(
        _make_env(small_frames, small_env_kwargs),
        ["grid"],
        3,
        tmp_path,
        time_limits=(0.1, 0.2),
        progress=False,
    )
    assert _keys(rows) == [(e, "grid", t) for e in range(3) for t in (0.1, 0.2)]
    assert all(set(r) == set(COLUMNS) for r in rows)
    assert all(r["status"] == "ok" and r["success"] and r["regret"] == 1.0 for r in rows)
    assert rows[0]["optimal_cost"] == rows[1]["optimal_cost"]  # both budgets: the same episode
    assert len({r["frame"] for r in rows}) == 3  # a permutation of the frames
    on_disk = read_rows(tmp_path / "episodes.csv")
    assert _keys(on_disk) == _keys(rows)
    assert on_disk[2]["gt_cost"] == rows[2]["gt_cost"] and on_disk[2]["frame"] == rows[2]["frame"]
    with (tmp_path / "episodes.csv").open() as fh:
        assert tuple(next(csv.reader(fh))) == COLUMNS


def test_oracle_mode_scores_every_planner_on_the_costmap_it_planned_on(
    tmp_path, small_frames, small_env_kwargs
):
    pytest.importorskip("ompl")
    rows = run_benchmark(
        _make_env(small_frames, small_env_kwargs),
        ["grid", "rrtconnect"],
        2,
        tmp_path,
        time_limits=(0.05,),
        progress=False,
    )
    assert {r["planner"] for r in rows} == {"grid", "rrtconnect"}
    for r in rows:
        assert r["status"] == "ok" and r["success"]
        assert r["gt_cost"] == pytest.approx(r["predicted_cost"], rel=1e-12)  # same costmap
        assert r["regret"] == pytest.approx(r["gt_cost"] / r["optimal_cost"])
        assert 0.0 < r["plan_time"] < 5.0
    assert all(r["regret"] == 1.0 for r in rows if r["planner"] == "grid")


def test_resume_skips_rows_already_written(tmp_path, small_frames, small_env_kwargs):
    make = _make_env(small_frames, small_env_kwargs)
    first = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    again = run_benchmark(make, ["grid"], 3, tmp_path, progress=False)
    assert _keys(again) == [(e, "grid", 0.5) for e in range(3)]
    assert [r["plan_time"] for r in again[:2]] == [r["plan_time"] for r in first]  # not rerun
    assert len(read_rows(tmp_path / "episodes.csv")) == 3


def test_a_resumed_run_returns_what_it_was_asked_and_keeps_the_rest(tmp_path, small_frames,
                                                                    small_env_kwargs):  # fmt: skip
    make = _make_env(small_frames, small_env_kwargs)
    run_benchmark(make, ["grid"], 3, tmp_path, time_limits=(0.5, 1.0), progress=False)
    fewer = run_benchmark(make, ["grid"], 2, tmp_path, time_limits=(1.0,), progress=False)
    assert _keys(fewer) == [(0, "grid", 1.0), (1, "grid", 1.0)]  # not the other budget's
    assert len(read_rows(tmp_path / "episodes.csv")) == 6  # nothing written is lost


def test_torn_last_line_is_dropped_and_rerun(tmp_path, small_frames, small_env_kwargs):
    make = _make_env(small_frames, small_env_kwargs)
    full = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    path = tmp_path / "episodes.csv"
    text = path.read_text()
    path.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 1] + "1,1,scene_0000")  # torn
    assert len(read_rows(path)) == 1
    resumed = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    assert _keys(resumed) == _keys(full)
    assert resumed[1]["gt_cost"] == full[1]["gt_cost"]
    assert path.read_text().count("\n") == 3  # header + 2 rows, no torn fragment left


_KILLED_RUN = """
import functools, sys
from sevnav.sim_env.benchmark import run_benchmark
from sevnav.sim_env.replay_env import ReplayEnv
from sevnav.sim_env.synthetic import SyntheticFrames
from sevnav.costmap import GridSpec
from sevnav.sim_env.episode import EpisodeOptions
frames = SyntheticFrames(4, image_size=(60, 120), seed=10)
grid = GridSpec.from_ranges(0.2, (0.0, 12.0), (-6.0, 6.0))
episodes = EpisodeOptions(goal_range=(4.0, 10.0))
make = functools.partial(
    ReplayEnv, frames, camera=frames.camera, grid=grid, episode_options=episodes
)
run_benchmark(make, ["grid"], 400, sys.argv[1], progress=False)
"""


def test_resume_after_a_kill(tmp_path, small_frames, small_env_kwargs):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_RUN, str(out)])
    csv_path = out / "episodes.csv"
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if csv_path.is_file() and csv_path.read_text().count("\n") >= 4:
                break
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    before = read_rows(csv_path)
    assert 3 <= len(before) < 400
    n = len(before) + 2
    kw = {**small_env_kwargs, "episode_options": EpisodeOptions(goal_range=(4.0, 10.0))}
    rows = run_benchmark(_make_env(small_frames, kw), ["grid"], n, out, progress=False)
    assert _keys(rows) == [(e, "grid", 0.5) for e in range(n)]
    assert [r["plan_time"] for r in rows[: len(before)]] == [r["plan_time"] for r in before]


def test_episodes_without_goal_are_rows_not_dropped(tmp_path, small_frames, small_env_kwargs):
    blocked = Frame(np.zeros((60, 120, 3), np.uint8), np.ones((60, 120), np.uint8), "blocked")
    frames = [blocked, small_frames[0]]
    rows = run_benchmark(_make_env(frames, small_env_kwargs), ["grid"], 4, tmp_path, progress=False)
    statuses = {r["frame"]: r["status"] for r in rows}
    assert statuses == {"blocked": "no_goal", small_frames[0].name: "ok"}
    no_goal = [r for r in rows if r["status"] == "no_goal"]
    assert len(no_goal) == 2 and not any(r["solved"] or r["success"] for r in no_goal)
    assert all(math.isnan(r["regret"]) for r in no_goal)


def test_lethal_goal_in_the_prediction_is_blocked(tmp_path, small_frames, small_env_kwargs):
    class AllImpossible:
        def predict(self, image):
            probs = np.zeros((3, *image.shape[:2]), np.float32)
            probs[0] = 1.0
            return SimpleNamespace(probs=probs)

    make = _make_env(small_frames, small_env_kwargs, predictor=ModelPredictor(AllImpossible()))
    rows = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    assert [r["status"] for r in rows] == ["blocked", "blocked"]
    assert not any(r["success"] for r in rows) and all(r["optimal_cost"] > 0 for r in rows)


@pytest.mark.slow
def test_worker_processes_give_the_same_rows(tmp_path):
    frames = SyntheticFrames(3, image_size=(60, 120), seed=10)
    kw = {
        "camera": frames.camera,
        "grid": GridSpec.from_ranges(0.2, (0.0, 12.0), (-6.0, 6.0)),
        "episode_options": EpisodeOptions(goal_range=(4.0, 10.0)),
    }
    serial = run_benchmark(_make_env(frames, kw), ["grid"], 4, tmp_path / "a", progress=False)
    parallel = run_benchmark(
        _make_env(frames, kw), ["grid"], 4, tmp_path / "b", workers=2, progress=False
    )
    drop = ("plan_time",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in parallel] == [
        {k: v for k, v in r.items() if k not in drop} for r in serial
    ]


def test_bad_arguments(tmp_path, small_frames, small_env_kwargs):
    make = _make_env(small_frames, small_env_kwargs)
    with pytest.raises(ValueError, match="unknown planner 'astar'; valid names: grid"):
        run_benchmark(make, ["grid", "astar"], 1, tmp_path, progress=False)
    with pytest.raises(ValueError, match="time limits"):
        run_benchmark(make, ["grid"], 1, tmp_path, time_limits=(0.0,), progress=False)
    with pytest.raises(ValueError, match="episodes"):
        run_benchmark(make, ["grid"], 0, tmp_path, progress=False)
    for foreign in ("a,b,c\n1,2,3\n", "\nepisode,seed\n0,1\n", "episode,seed\n0,1\n"):
        (tmp_path / "episodes.csv").write_text(foreign)  # a blank first line, a short prefix
        with pytest.raises(ValueError, match="not a sevnav benchmark file"):
            run_benchmark(make, ["grid"], 1, tmp_path, progress=False)
        assert (tmp_path / "episodes.csv").read_text() == foreign  # left as it was


def test_rows_carry_the_frames_grid_counts(tmp_path, small_frames, small_env_kwargs):
    from sevnav.sim_env.grid_metrics import grid_counts
    from sevnav.sim_env.report import summarize

    class Blind:  # sees every pixel preferable: misses every obstacle
        def predict(self, image):
            probs = np.zeros((3, *image.shape[:2]), np.float32)
            probs[2] = 1.0
            return SimpleNamespace(probs=probs)

    oracle = run_benchmark(
        _make_env(small_frames, small_env_kwargs), ["grid"], 3, tmp_path / "o", progress=False
    )
    make = _make_env(small_frames, small_env_kwargs, predictor=ModelPredictor(Blind()))
    blind = run_benchmark(make, ["grid"], 3, tmp_path / "b", progress=False)
    env = make()
    for r in blind:
        counts = grid_counts(
            env.ground_truth_levels(r["frame_index"]), env.costmaps(r["frame_index"])[1]
        )
        assert tuple(r[k] for k in GRID_COUNT_COLUMNS) == counts
    assert sum(r["near_impossible_cells"] for r in read_rows(tmp_path / "b" / "episodes.csv")) > 0
    exact = summarize(oracle)
    assert exact["far_lethal"] == 0.0 and exact["near_missed"] == 0.0  # the harness check
    assert exact["grid_frames"] == 3
    assert summarize(blind)["near_missed"] == 1.0


def test_a_file_without_grid_counts_is_resumed(tmp_path, small_frames, small_env_kwargs):
    make = _make_env(small_frames, small_env_kwargs)
    run_benchmark(make, ["grid"], 1, tmp_path, progress=False)
    path = tmp_path / "episodes.csv"
    with path.open() as fh:
        table = list(csv.reader(fh))
    width = len(COLUMNS) - len(GRID_COUNT_COLUMNS)
    path.write_text("".join(",".join(line[:width]) + "\n" for line in table))  # an older file
    assert math.isnan(read_rows(path)[0]["far_free_cells"])
    rows = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    assert _keys(rows) == [(0, "grid", 0.5), (1, "grid", 0.5)]
    assert math.isnan(rows[0]["far_free_cells"]) and rows[1]["far_free_cells"] >= 0


def test_smooth_rows_carry_the_smoothness_and_never_lose_to_the_raw_grid_path(
    tmp_path, small_frames, small_env_kwargs
):
    make = _make_env(small_frames, small_env_kwargs)
    raw = run_benchmark(make, ["grid"], 3, tmp_path / "raw", progress=False)
    smooth = run_benchmark(make, ["grid"], 3, tmp_path / "smooth", progress=False, smooth=True)
    for r, s in zip(raw, smooth, strict=True):
        assert r["frame"] == s["frame"] and s["success"]
        assert s["gt_cost"] <= r["gt_cost"] and s["regret"] <= 1.0  # against the raw optimum
        assert 0.0 <= s["heading_change_per_m"] <= r["heading_change_per_m"]
        assert 0.0 <= s["max_turn_deg"] <= 180.0


def test_a_file_from_before_the_smoothness_columns_is_resumed(
    tmp_path, small_frames, small_env_kwargs
):
    make = _make_env(small_frames, small_env_kwargs)
    run_benchmark(make, ["grid"], 1, tmp_path, progress=False)
    path = tmp_path / "episodes.csv"
    width = COLUMNS.index("heading_change_per_m")  # the columns up to plan_time
    old = [line.split(",")[:width] for line in path.read_text().splitlines()]
    path.write_text("".join(",".join(cells) + "\n" for cells in old))
    assert math.isnan(read_rows(path)[0]["max_turn_deg"])
    rows = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    assert [r["episode"] for r in rows] == [0, 1]
    assert math.isnan(rows[0]["max_turn_deg"]) and math.isfinite(rows[1]["max_turn_deg"])
    with path.open() as fh:
        assert tuple(next(csv.reader(fh))) == COLUMNS
