"""Writing plan-from-image's files: atomic writes, summary rows."""

import csv
import os

import pytest

from sevnav.cli.plan_outputs import (
    SUMMARY_COLUMNS,
    summary_row,
    write_atomic,
    write_summary,
)


def test_write_atomic_replaces_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "a.json"
    target.write_text("old")
    write_atomic(target, b"new")
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_write_atomic_cleans_up_when_the_rename_fails(tmp_path, monkeypatch):
    target = tmp_path / "a.json"
    target.write_text("old")

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="No space"):
        write_atomic(target, b"new")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def _record(solved):
    path = {"cost": 3.5, "length_m": 12.25} if solved else None
    return {
        "name": "clip_000004",
        "frame": "/data/clip.mp4",
        "index": 4,
        "solved": solved,
        "status": "Exact solution" if solved else "No goal",
        "path": path,
        "goal_m": [15.05, -1.25] if solved else None,
        "timings_s": {"read_s": 0.01, "perception_s": 0.02, "write_s": 0.03, "total_s": 0.1},
    }


def test_summary_rows_and_csv(tmp_path):
    rows = [summary_row(_record(True)), summary_row(_record(False))]
    assert rows[0]["J"] == 3.5 and rows[0]["goal_y_m"] == -1.25 and rows[0]["solved"] == 1
    assert rows[1]["J"] == "" and rows[1]["goal_x_m"] == "" and rows[1]["solved"] == 0
    assert rows[0]["goal_s"] == ""  # a stage the record lacks stays empty
    write_summary(tmp_path / "summary.csv", rows)
    with open(tmp_path / "summary.csv", newline="", encoding="utf-8") as f:
        read = list(csv.DictReader(f))
    assert tuple(read[0]) == SUMMARY_COLUMNS
    assert [r["index"] for r in read] == ["4", "4"] and read[1]["status"] == "No goal"


def test_lock_outputs_makes_a_second_run_on_one_folder_fail_naming_the_first(tmp_path):
    from sevnav.cli.plan_outputs import lock_outputs
    from sevnav.files import FolderInUseError

    out = tmp_path / "out"
    with lock_outputs(out):
        with pytest.raises(FolderInUseError, match=rf"plan-from-image run \(process {os.getpid()}"):
            with lock_outputs(out):
                pass
    with lock_outputs(out), lock_outputs(None):
        pass
