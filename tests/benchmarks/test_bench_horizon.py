"""``benchmarks/bench_horizon.py``: the synthetic table without a model, the paired replay."""

import re

import pytest


def test_synthetic_part_prints_the_error_of_each_scene_and_field_of_view(run_script):
    out = run_script("bench_horizon.py", "--seeds", "1", "--no-model").stdout
    for kind in ("open", "map30"):
        assert re.search(rf"\[{kind}\] oracle: n=27 \|err\| median [\d.]+ deg", out), out
        for hfov in (50, 60, 90):
            assert f"[{kind}]   oracle, margin 0.25, hfov {hfov}" in out
    assert "[real]" not in out  # no model: no real frames


@pytest.mark.slow
def test_replay_compares_both_cameras_on_the_same_episodes(run_script, real_data):
    out = run_script(
        "bench_horizon.py",
        "--replay",
        "camvid",
        "--split",
        "val",
        "--frames",
        "3",
        "--seeds",
        "1",
        "--data",
        real_data,
        timeout=300,
    ).stdout
    assert "'source': 'pitch estimated from the frame'" in out and "'pitch_held': True" in out
    assert re.search(r"assumed: success [\d.]+% over \d episodes \(3 frames x 1 seeds", out), out
    assert re.search(r"estimated - assumed, paired by \(frame, seed\): [+-][\d.]+ points", out)
