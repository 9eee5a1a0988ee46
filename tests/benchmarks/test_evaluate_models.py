import json

import pytest

HEADER = "| model | validation set | images | R | Rw | P | Pw | MS | RMSE |\n|---|---|---|"


def test_every_set_evaluated_and_written(
    run_script, bundled_weights, synthetic_data, folder_dataset, tmp_path
):
    out = run_script(
        "evaluate_models.py",
        *("--data", synthetic_data, "--synthetic", folder_dataset, "--max-frames", "2"),
        *("--model", f"bundled={bundled_weights}", "--json", tmp_path / "m.json"),
    ).stdout
    assert out.startswith(HEADER)
    rows = [r.split("|") for r in out.splitlines() if r.startswith("| bundled |")]
    sets = ["camvid val", "idd-lite train hold-out", "ycor train hold-out", "synthetic val"]
    assert [r[2].strip() for r in rows] == sets
    assert all(1 <= int(r[3]) <= 2 for r in rows)  # --max-frames 2 (a hold-out may be smaller)
    metrics = json.loads((tmp_path / "m.json").read_text(encoding="utf-8"))
    assert list(metrics["bundled"]) == sets
    assert {"R", "Rw", "P", "Pw", "MS", "RMSE", "n_images"} <= set(metrics["bundled"]["camvid val"])


@pytest.mark.slow  # real data
def test_real_validation_sets(run_script, bundled_weights, real_data):
    out = run_script(
        "evaluate_models.py",
        *("--data", real_data, "--max-frames", "1", "--model", f"bundled={bundled_weights}"),
    ).stdout
    assert out.startswith(HEADER)
    assert [r.split("|")[3].strip() for r in out.splitlines() if r.startswith("| bundled |")] == [
        "1",
        "1",
        "1",
    ]
