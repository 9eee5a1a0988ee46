import json
import math
import sqlite3

import pytest

from sevnav.sim_env.benchmark import COLUMNS
from sevnav.sim_env.report import (
    grid_summary,
    markdown_table,
    summarize,
    write_markdown,
    write_ompl_logs,
    write_plots,
    write_summary,
)


def _row(episode, planner, status="ok", success=True, regret=1.0, time_limit=0.5, **kw):
    row = {k: math.nan for k in COLUMNS}
    row.update(
        episode=episode,
        seed=episode,
        frame=f"f{episode}",
        frame_index=episode,
        planner=planner,
        time_limit=time_limit,
        status=status,
        solved=status == "ok",
        success=success,
        regret=regret,
        gt_cost=2.0 * regret,
        optimal_cost=2.0,
        predicted_cost=2.0,
        length=5.0,
        impossible_length=0.0,
        unknown_share=0.25,
        plan_time=0.1,
    )
    row.update(kw)
    return row


@pytest.fixture
def rows():
    return [
        _row(0, "grid"),
        _row(1, "grid"),
        _row(2, "grid", status="no_goal", success=False, regret=math.nan),
        _row(0, "rrtstar", regret=1.2, plan_time=0.5),
        _row(1, "rrtstar", success=False, regret=math.inf, impossible_length=0.4, plan_time=0.5),
        _row(2, "rrtstar", status="no_goal", success=False, regret=math.nan),
        _row(0, "rrtstar", regret=1.1, time_limit=1.0, plan_time=1.0),
        _row(1, "rrtstar", regret=1.3, time_limit=1.0, plan_time=1.0),
    ]


def test_summary_statistics_by_hand(rows):
    s = summarize(rows)
    assert s["episodes"] == 3 and s["no_goal_episodes"] == 1 and s["no_goal_episode_ids"] == [2]
    by = {(g["planner"], g["time_limit"]): g for g in s["groups"]}
    grid = by[("grid", 0.5)]
    assert grid["episodes"] == 2 and grid["success_rate"] == 1.0 and grid["regret_median"] == 1.0
    rrt = by[("rrtstar", 0.5)]
    assert rrt["success_rate"] == 0.5 and rrt["solved_rate"] == 1.0
    assert rrt["regret_median"] == pytest.approx(1.2)  # over the successful episode only
    assert rrt["impossible_length_mean"] == pytest.approx(0.2)
    slow = by[("rrtstar", 1.0)]
    assert slow["regret_median"] == pytest.approx(1.2)
    assert slow["regret_p25"] == pytest.approx(1.15) and slow["regret_p75"] == pytest.approx(1.25)
    assert slow["plan_time_median"] == 1.0


def test_markdown_and_json(tmp_path, rows):
    s = summarize(rows)
    table = markdown_table(s)
    lines = table.splitlines()
    assert lines[0].startswith("| planner | budget [s] |") and len(lines) == 2 + 3 + 2
    assert "| rrtstar | 0.5 | 2 | 100.0 % | 50.0 % | 1.200 |" in table
    assert "1 without a goal" in table and "[2]" in table
    write_markdown(s, tmp_path / "summary.md")
    assert (tmp_path / "summary.md").read_text() == table
    write_summary(s, tmp_path / "summary.json")
    loaded = json.loads((tmp_path / "summary.json").read_text())
    assert loaded["groups"][0]["planner"] == "grid" and loaded["no_goal_episodes"] == 1


def test_plots_are_png(tmp_path, rows):
    paths = write_plots(rows, tmp_path)
    assert [p.name for p in paths] == ["regret.png", "budget.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ompl_logs_load_with_ompls_own_reader(tmp_path, rows, capsys):
    stats = pytest.importorskip("ompl._benchmark_statistics")
    paths = write_ompl_logs(rows, tmp_path, experiment="demo")
    assert [p.name for p in paths] == ["ompl_0.5s.log", "ompl_1s.log"]
    for path in paths:  # OMPL's reader opens them in the locale's encoding (LC_ALL=C: ASCII)
        path.read_bytes().decode("ascii")
    db = tmp_path / "bench.db"
    stats.readBenchmarkLog(str(db), [str(p) for p in paths], False)
    con = sqlite3.connect(db)
    experiments = con.execute("SELECT name, timelimit FROM experiments ORDER BY id").fetchall()
    assert experiments == [("demo_0.5s", 0.5), ("demo_1s", 1.0)]
    runs = con.execute(
        "SELECT p.name, r.regret, r.success, r.episode FROM runs r "
        "JOIN plannerConfigs p ON p.id = r.plannerid WHERE r.experimentid = 1 "
        "ORDER BY p.name, r.episode"
    ).fetchall()
    # the no-goal episode 2 is not a run; an infinite regret is stored as NULL
    assert runs == [
        ("grid", 1.0, 1, 0),
        ("grid", 1.0, 1, 1),
        ("rrtstar", 1.2, 1, 0),
        ("rrtstar", None, 0, 1),
    ]


def _counts(far_free, far_lethal, near_impossible, near_missed):
    return dict(
        far_free_cells=far_free,
        far_lethal_cells=far_lethal,
        near_impossible_cells=near_impossible,
        near_missed_cells=near_missed,
    )


def test_grid_metrics_pool_the_distinct_frames_of_the_run(tmp_path):
    rows = [
        _row(0, "grid", **_counts(10, 1, 4, 3)),
        _row(0, "rrtstar", **_counts(10, 1, 4, 3)),  # same frame, other planner: counted once
        _row(1, "grid", **_counts(30, 0, 0, 0)),
        _row(2, "grid", status="no_goal", success=False, **_counts(0, 0, 4, 0)),
        _row(3, "grid"),  # a row of an older file, without counts: skipped
    ]
    rows.append({**rows[0], "episode": 4})  # frame 0 replayed again by a later episode
    s = grid_summary(rows)
    assert s == {"far_lethal": 1 / 40, "near_missed": 3 / 8, "grid_frames": 3}
    summary = summarize(rows)
    assert summary["far_lethal"] == 1 / 40 and summary["grid_frames"] == 3
    assert "Grid metrics over 3 frames: far_lethal 2.5 %" in markdown_table(summary)
    assert "near_missed 37.5 %" in markdown_table(summary)


def test_empty_grid_band_is_null_in_the_json(tmp_path):
    s = summarize([_row(0, "grid", **_counts(5, 5, 0, 0))])
    assert s["far_lethal"] == 1.0 and math.isnan(s["near_missed"])
    assert "near_missed – %" in markdown_table(s)
    write_summary(s, tmp_path / "summary.json")
    loaded = json.loads((tmp_path / "summary.json").read_text())
    assert loaded["far_lethal"] == 1.0 and loaded["near_missed"] is None
