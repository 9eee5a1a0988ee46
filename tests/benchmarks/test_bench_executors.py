import pytest


def test_parts_and_scaling_model_on_a_tiny_split(run_script, synthetic_data):
    pytest.importorskip("ray", reason="the ray extra is not installed")
    args = ("--root", synthetic_data / "camvid", "--skip", "wall,chunks", "--parts-episodes", "2")
    out = run_script("bench_executors.py", *args, timeout=300).stdout
    for key in ("episode_s", "frame_read_s", "row_s", "sync_s", "ray_start_s", "task_s"):
        assert f"  {key}" in out
    assert "model: 40000 frames x 4 planners (grid + 3 OMPL at 0.5 s)" in out
    table = out[out.index(" nodes") :].splitlines()
    assert table[0].split() == ["nodes", *(f"k={k}" for k in (1, 2, 4, 8, 16, 32, 64)),
                                "best", "k", "time", "[min]", "limit"]  # fmt: skip
    rows = [line.split() for line in table[1:10]]
    assert [int(r[0]) for r in rows] == [1, 2, 4, 8, 16, 32, 64, 128, 256]
    assert all(r[1:8] == ["100%"] * 7 for r in rows[:1])  # one node is the reference
    minutes = [float(r[9]) for r in rows]
    assert minutes == sorted(minutes, reverse=True)  # more nodes never take longer


def test_chunk_sizes_of_evaluate_and_predict_on_a_tiny_split(run_script, synthetic_data):
    args = ("--root", synthetic_data / "camvid", "--skip", "wall,parts", "--chunk-sizes", "1,16",
            "--repeats", "1")  # fmt: skip
    out = run_script("bench_executors.py", *args, timeout=300).stdout
    table = out[out.index("command  ") :].splitlines()
    assert table[0].split() == ["command", "chunk", "median", "[s]", "vs", "16", "runs", "[s]"]
    rows = [line.split() for line in table[1:5]]
    assert [(r[0], r[1]) for r in rows] == [
        ("evaluate", "1"), ("evaluate", "16"), ("predict", "1"), ("predict", "16")
    ]  # fmt: skip
    assert all(float(r[2]) > 0 for r in rows) and rows[1][3] == rows[3][3] == "1.00"


def test_a_missing_dataset_exits_2(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_executors.py"
    done = subprocess.run(
        [sys.executable, str(script), "--root", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 2 and "no dataset at" in done.stderr
