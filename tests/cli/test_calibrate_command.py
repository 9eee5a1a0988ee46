from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from sevnav.cli.main import main
from sevnav.perception.checkpoint import load_model, save_model
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter


@pytest.fixture(scope="module")
def camvid(tmp_path_factory, write_camvid):
    root = tmp_path_factory.mktemp("camvid")
    write_camvid(root, "val", 4, seed=3)
    return root


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "model.pt"
    return save_model(path, build_segnet(3, width=0.125), input_size=(32, 64), meta={"epoch": 3})


def test_calibrate_writes_a_model_with_its_temperature(camvid, weights, tmp_path, capsys):
    out = tmp_path / "calibrated.pt"
    args = ["calibrate", "--weights", str(weights), "--out", str(out),
            "--datasets", f"camvid:{camvid}:val", "--pixels-per-frame", "500"]  # fmt: skip
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["pixels"] == 4 * 500
    assert report["nll_after"] <= report["nll_before"] + 1e-6
    _, info = load_model(out)
    assert info["meta"]["temperature"] == pytest.approx(report["temperature"])
    assert info["meta"]["epoch"] == 3  # the rest of the meta is kept
    assert Segmenter.load(out).temperature == pytest.approx(report["temperature"])


def test_half_weights_store_float16_parameters(camvid, weights, tmp_path, capsys):
    out = tmp_path / "half.pt"
    args = ["calibrate", "--weights", str(weights), "--out", str(out), "--half-weights",
            "--datasets", f"camvid:{camvid}:val", "--pixels-per-frame", "500"]  # fmt: skip
    assert main(args) == 0
    temperature = json.loads(capsys.readouterr().out)["temperature"]
    state = torch.load(out, weights_only=True)["state_dict"]
    assert state["classifier.weight"].dtype == torch.float16
    assert state["encoders.0.features.1.running_var"].dtype == torch.float32
    assert Segmenter.load(out).temperature == pytest.approx(temperature)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--holdout", "1.0"], "--holdout"),
        (["--pixels-per-frame", "0"], "--pixels-per-frame"),
        (["--temperature", "0"], "--temperature"),
        (["--temperature", "nan"], "--temperature"),
    ],
)
def test_calibrate_bad_input_exits_2(camvid, weights, tmp_path, capsys, extra, message):
    args = ["calibrate", "--weights", str(weights), "--out", str(tmp_path / "x.pt"),
            "--datasets", f"camvid:{camvid}:val", *extra]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.pt").exists()


def test_the_report_is_finite_for_a_model_with_large_logits(camvid, tmp_path, capsys):
    torch.manual_seed(0)
    model = build_segnet(3, width=0.125)
    with torch.no_grad():
        model.classifier.weight.zero_()
        model.classifier.bias.copy_(torch.tensor([100.0, 0.0, 0.0]))  # "impossible", certain
    weights = save_model(tmp_path / "sure.pt", model, input_size=(32, 64))
    args = ["calibrate", "--weights", str(weights), "--out", str(tmp_path / "out.pt"),
            "--datasets", f"camvid:{camvid}:val", "--pixels-per-frame", "200"]  # fmt: skip
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["impossible_p_ge_0.5_before"] == 1.0  # exp(100) overflowed float32 here
    assert report["impossible_p_ge_0.5_after"] == 1.0


@pytest.fixture(scope="module")
def camvid_train(tmp_path_factory, write_camvid):
    root = tmp_path_factory.mktemp("camvid_train")
    write_camvid(root, "train", 12, seed=5)
    return root


def test_batchnorm_frames_reestimate_on_the_frames_not_held_out(
    camvid_train, weights, tmp_path, capsys
):
    out = tmp_path / "bn.pt"
    args = ["calibrate", "--weights", str(weights), "--out", str(out), "--holdout", "0.3",
            "--datasets", f"camvid:{camvid_train}:train", "--pixels-per-frame", "200",
            "--batchnorm-frames", "5"]  # fmt: skip
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    from sevnav.perception import open_dataset
    from sevnav.perception.training.data import holdout_frames, trained_frames

    frames = open_dataset("camvid", camvid_train, split="train")
    held = holdout_frames(frames, 0.3, dataset="camvid", split="train")
    kept = trained_frames(frames, 0.3, dataset="camvid", split="train")
    assert len(held) + len(kept) == 12 and not {f.name for f in held} & {f.name for f in kept}
    assert report["batchnorm"]["frames"] == min(5, len(kept))
    assert report["batchnorm"]["frames_from"] == "not held out"
    assert report["pixels"] == len(held) * 200  # the temperature is fitted on the hold-out
    before, _ = load_model(weights)
    after, info = load_model(out)
    norm = "encoders.0.features.1"
    b, a = before.state_dict(), after.state_dict()
    assert not torch.equal(b[f"{norm}.running_mean"], a[f"{norm}.running_mean"])
    assert torch.equal(
        b["encoders.0.features.0.weight"], a["encoders.0.features.0.weight"]
    )  # weights kept
    assert info["meta"]["calibration"]["batchnorm"]["frames"] == report["batchnorm"]["frames"]


def test_bad_batchnorm_frames_exit_2(camvid, weights, tmp_path, capsys):
    args = ["calibrate", "--weights", str(weights), "--out", str(tmp_path / "x.pt"),
            "--datasets", f"camvid:{camvid}:val", "--batchnorm-frames", "-1"]  # fmt: skip
    assert main(args) == 2
    assert "--batchnorm-frames must be >= 0" in capsys.readouterr().err


def test_costmap_objective_writes_the_ladder_temperature_with_the_lowest_objective(
    camvid, weights, tmp_path, capsys
):
    out = tmp_path / "calibrated.pt"
    args = ["calibrate", "--weights", str(weights), "--out", str(out), "--objective", "costmap",
            "--datasets", f"camvid:{camvid}:val", "--pixels-per-frame", "500"]  # fmt: skip
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["objective"] == "costmap"
    table = report["costmap_fit"]["table"]
    assert len(table) == 17 and report["costmap_fit"]["tolerances"] == [0.1, 0.2]
    temperatures = [row["temperature"] for row in table]
    ratios = np.array(temperatures[1:]) / np.array(temperatures[:-1])
    assert ratios == pytest.approx([2**0.25] * 16)
    assert table[4]["temperature"] == pytest.approx(report["nll_temperature"])
    best = min(table, key=lambda row: row["objective"])
    assert report["temperature"] == pytest.approx(best["temperature"])
    assert set(table[0]["splits"][f"camvid:{camvid}:val"]) == {"far_lethal", "near_missed"}
    assert Segmenter.load(out).temperature == pytest.approx(report["temperature"])


@pytest.mark.parametrize("tolerances", [("0.1", "0"), ("inf", "inf"), ("nan", "0.2")])
def test_bad_tolerances_exit_2(camvid, weights, tmp_path, capsys, tolerances):
    args = ["calibrate", "--weights", str(weights), "--out", str(tmp_path / "x.pt"),
            "--datasets", f"camvid:{camvid}:val", "--objective", "costmap",
            "--tolerances", *tolerances]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "--tolerances" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.pt").exists()


def test_a_given_temperature_is_written_and_the_fit_still_reported(
    camvid, weights, tmp_path, capsys
):
    out = tmp_path / "chosen.pt"
    args = ["calibrate", "--weights", str(weights), "--out", str(out), "--objective", "costmap",
            "--datasets", f"camvid:{camvid}:val", "--pixels-per-frame", "500"]  # fmt: skip
    assert main([*args, "--temperature", "0.37"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["temperature"] == 0.37
    fitted = min(report["costmap_fit"]["table"], key=lambda row: row["objective"])
    assert report["fitted_temperature"] == pytest.approx(fitted["temperature"])
    assert Segmenter.load(out).temperature == pytest.approx(0.37)
    assert main(args) == 0  # without it, the fit is written and no second temperature reported
    assert "fitted_temperature" not in json.loads(capsys.readouterr().out)


def test_weights_with_nan_exit_2_naming_the_file_and_write_nothing(camvid, tmp_path, capsys):
    model = build_segnet(3, width=0.125)
    with torch.no_grad():
        model.classifier.weight.fill_(float("nan"))
    damaged = save_model(tmp_path / "damaged.pt", model, input_size=(32, 64))
    out = tmp_path / "calibrated.pt"
    args = ["calibrate", "--weights", str(damaged), "--out", str(out),
            "--datasets", f"camvid:{camvid}:val", "--pixels-per-frame", "100"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and f"{damaged} is a damaged model file" in err[0]
    assert not out.exists()
