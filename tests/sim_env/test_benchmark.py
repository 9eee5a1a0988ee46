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

from sevnav.perception import Frame
from sevnav.sim_env.benchmark import COLUMNS, read_rows, run_benchmark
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
frames = SyntheticFrames(4, image_size=(60, 120), seed=10)
make = functools.partial(ReplayEnv, frames, camera=frames.camera, resolution=0.2,
                         x_range=(0.0, 12.0), y_range=(-6.0, 6.0), goal_range=(4.0, 10.0))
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
    kw = {k: v for k, v in small_env_kwargs.items() if k != "max_waypoints"}
    rows = run_benchmark(_make_env(small_frames, kw), ["grid"], n, out, progress=False)
    assert _keys(rows) == [(e, "grid", 0.5) for e in range(n)]
    assert [r["plan_time"] for r in rows[: len(before)]] == [r["plan_time"] for r in before]


_PARENT_OF_WORKERS = """
import multiprocessing, os, time
from concurrent.futures import ProcessPoolExecutor
from sevnav.sim_env.benchmark import _init_worker
pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"),
                           initializer=_init_worker, initargs=(os.getpid, os.getpid()))
busy = [pool.submit(time.sleep, 120) for _ in range(2)]
while len(pool._processes) < 2:
    time.sleep(0.05)
time.sleep(1.0)  # both workers initialised and sleeping in their task
print(" ".join(str(pid) for pid in pool._processes), flush=True)
time.sleep(120)
"""


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_the_benchmark_process_is_killed():
    proc = subprocess.Popen(
        [sys.executable, "-c", _PARENT_OF_WORKERS], stdout=subprocess.PIPE, text=True
    )
    try:
        workers = [int(pid) for pid in proc.stdout.readline().split()]
        assert len(workers) == 2 and all(_alive(pid) for pid in workers)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    deadline = time.monotonic() + 30  # waits for an event: the tasks would sleep 120 s
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    lingering = [pid for pid in workers if _alive(pid)]
    for pid in lingering:
        os.kill(pid, signal.SIGKILL)
    assert lingering == []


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

    make = _make_env(small_frames, small_env_kwargs, perception="model", segmenter=AllImpossible())
    rows = run_benchmark(make, ["grid"], 2, tmp_path, progress=False)
    assert [r["status"] for r in rows] == ["blocked", "blocked"]
    assert not any(r["success"] for r in rows) and all(r["optimal_cost"] > 0 for r in rows)


@pytest.mark.slow
def test_worker_processes_give_the_same_rows(tmp_path):
    frames = SyntheticFrames(3, image_size=(60, 120), seed=10)
    kw = {
        "camera": frames.camera,
        "resolution": 0.2,
        "x_range": (0.0, 12.0),
        "y_range": (-6.0, 6.0),
        "goal_range": (4.0, 10.0),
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
    (tmp_path / "episodes.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="not a sevnav benchmark file"):
        run_benchmark(make, ["grid"], 1, tmp_path, progress=False)
