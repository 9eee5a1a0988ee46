"""Writing plan-from-image's files: atomic writes, summary rows, the panel video."""

import csv
import os

import cv2
import numpy as np
import pytest

from sevnav.cli.plan_outputs import (
    SUMMARY_COLUMNS,
    PanelVideo,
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


def test_panel_video_resizes_to_the_first_even_size(tmp_path):
    target = tmp_path / "panels.mp4"
    video = PanelVideo(target, fps=4.0)
    rng = np.random.default_rng(0)
    video.write(rng.integers(0, 255, (51, 81, 3), dtype=np.uint8))  # odd: trimmed to 50 × 80
    video.write(np.zeros((30, 40, 3), np.uint8))  # another size: resized
    assert not target.exists()  # written under a temporary name until closed
    assert video.close() == target
    capture = cv2.VideoCapture(str(target))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 2
    assert (capture.get(cv2.CAP_PROP_FRAME_WIDTH), capture.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (
        80,
        50,
    )
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(4.0)
    capture.release()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["panels.mp4"]


def test_panel_video_discard_and_bad_arguments(tmp_path):
    video = PanelVideo(tmp_path / "p.avi", fps=10.0)
    video.write(np.zeros((20, 20, 3), np.uint8))
    video.discard()
    assert list(tmp_path.iterdir()) == []
    assert PanelVideo(tmp_path / "q.mp4", 1.0).close() is None  # nothing written: no file
    with pytest.raises(ValueError, match="must end in .mp4 or .avi"):
        PanelVideo(tmp_path / "p.gif", 10.0)
    with pytest.raises(ValueError, match="frame rate"):
        PanelVideo(tmp_path / "p.mp4", 0.0)


def _panels(video, n=6):
    rng = np.random.default_rng(1)
    for _ in range(n):
        video.write(rng.integers(0, 255, (90, 160, 3), dtype=np.uint8))


@pytest.mark.parametrize("suffix", [".mp4", ".avi"])
def test_a_video_cut_short_is_an_error_naming_it_and_is_not_kept(tmp_path, suffix):
    from sevnav.cli import plan_outputs

    whole = PanelVideo(tmp_path / f"whole{suffix}", 5.0)
    _panels(whole)
    data = whole.close().read_bytes()
    assert plan_outputs._video_is_whole(tmp_path / f"whole{suffix}")
    for keep in (len(data) // 3, len(data) - 7):
        cut = tmp_path / f"cut{suffix}"
        cut.write_bytes(data[:keep])
        assert not plan_outputs._video_is_whole(cut)
    video = PanelVideo(tmp_path / f"full{suffix}", 5.0)
    _panels(video)
    tmp = video._tmp

    def full_disk_release(real=video._writer.release):
        real()
        with tmp.open("r+b") as f:  # what a full disk leaves: the end never written
            f.truncate(tmp.stat().st_size // 2)

    video._writer = type("W", (), {"release": staticmethod(full_disk_release)})()
    with pytest.raises(OSError, match="could not be written whole") as info:
        video.close()
    assert info.value.filename == str(tmp_path / f"full{suffix}")
    assert not (tmp_path / f"full{suffix}").exists() and not tmp.exists()


def test_a_full_disk_under_the_video_exits_with_an_error_in_a_subprocess(tmp_path):
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    code = textwrap.dedent(
        f"""
        import resource, signal
        from pathlib import Path
        import numpy as np
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, resource.RLIM_INFINITY))
        from sevnav.cli.plan_outputs import PanelVideo
        video = PanelVideo(Path({str(tmp_path / "v.mp4")!r}), 5.0)
        rng = np.random.default_rng(1)
        for _ in range(20):
            video.write(rng.integers(0, 255, (90, 160, 3), dtype=np.uint8))
        try:
            print("closed", video.close().stat().st_size)
        except OSError as exc:
            print("error", exc.filename)
        """
    )
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, check=False
    )
    assert proc.stdout.strip() == f"error {tmp_path / 'v.mp4'}", proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_temporary_video_of_a_killed_run_is_removed_by_the_next(tmp_path):
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    left = tmp_path / f".panels.{dead.pid}.partial.mp4"
    left.write_bytes(b"cut short by kill -9")
    video = PanelVideo(tmp_path / "panels.mp4", 5.0)
    _panels(video, 2)
    assert not left.exists()
    assert video.close() == tmp_path / "panels.mp4"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["panels.mp4"]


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
