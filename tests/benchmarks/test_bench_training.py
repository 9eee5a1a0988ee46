import pytest

HEADER = "| input | variant | samples/s |\n|---|---|---|\n"


def _variants(out: str) -> list[str]:
    return [r.split("|")[2].strip() for r in out.splitlines() if r.startswith("| 32x64 |")]


def test_data_pipeline_and_step_variants(run_script, synthetic_data):
    out = run_script(
        "bench_training.py",
        *("--data", synthetic_data, "--frames", "3", "--samples", "2", "--sizes", "32x64"),
        *("--widths", "0.125", "--batch", "2", "--steps", "1", "--threads", "1"),
        *("--variants", "fp32", "channels_last", "bf16"),
    ).stdout
    assert out.startswith("torch ") and HEADER in out
    assert _variants(out) == [
        "decode (1 process)",
        "decode+augment (1 process)",
        "cached+augment (1 process)",
        "step fp32, width 0.125",
        "step channels_last, width 0.125",
        "step bf16, width 0.125",
    ]


@pytest.mark.slow  # real data
def test_real_data_first_frames(run_script, real_data):
    out = run_script(
        "bench_training.py",
        *("--data", real_data, "--frames", "2", "--samples", "2", "--sizes", "32x64"),
        *("--widths", "0.125", "--batch", "2", "--steps", "1", "--threads", "1"),
    ).stdout
    assert _variants(out)[:3] == [
        "decode (1 process)",
        "decode+augment (1 process)",
        "cached+augment (1 process)",
    ]
