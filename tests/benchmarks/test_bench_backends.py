import pytest


def test_times_the_start_up_parts_of_both_backends(run_script):
    args = ("--repeats", "1", "--calls", "2", "--skip", "demo,predict,video,bag,agreement")
    out = run_script("bench_backends.py", *args).stdout
    assert out.startswith("load average before: ")
    lines = [line.split(" median ")[0].strip() for line in out.splitlines() if " median " in line]
    assert lines == [
        "import onnxruntime", "import torch", "Segmenter.load (onnxruntime)",
        "Segmenter.load (torch)", "forward 120x240 (onnxruntime)", "forward 120x240 (torch)",
    ]  # fmt: skip
    assert "README demo" not in out and "video" not in out


@pytest.mark.slow
def test_compares_the_demo_and_predicts_set_up(run_script):
    args = ("--repeats", "1", "--calls", "2", "--skip", "parts,video,bag", "--frames", "1")
    out = run_script("bench_backends.py", *args, timeout=300).stdout
    assert "ratio onnxruntime / torch (medians):" in out
    assert "ratio without / with (onnxruntime):" in out and "ratio without / with (torch):" in out
    assert "probabilities, onnxruntime vs torch fp32, 1 frames per set:" in out
