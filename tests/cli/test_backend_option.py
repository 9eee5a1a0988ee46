"""``--backend``: the default path runs without torch; MC dropout goes to torch."""

from __future__ import annotations

import argparse
import importlib.resources
import json
import subprocess
import sys
from pathlib import Path

import pytest

from sevnav.cli.backend_option import add_backend_argument, backend_from_args

REPO = Path(__file__).resolve().parents[2]
WEIGHTS = importlib.resources.files("sevnav.perception") / "weights"


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_backend_argument(parser)
    parser.add_argument("--samples", type=int, default=1)
    return parser.parse_args(list(argv))


def test_backend_from_args():
    assert backend_from_args(_args()) is None  # Segmenter.load decides (onnxruntime, or torch)
    assert backend_from_args(_args("--backend", "torch")) == "torch"
    assert backend_from_args(_args("--backend", "onnxruntime")) == "onnxruntime"
    assert backend_from_args(_args("--samples", "4")) == "torch"  # MC dropout runs on torch
    assert backend_from_args(_args("--samples", "4", "--backend", "torch")) == "torch"
    with pytest.raises(ValueError, match="--samples 4 .*torch only"):
        backend_from_args(_args("--samples", "4", "--backend", "onnxruntime"))
    with pytest.raises(SystemExit):
        _args("--backend", "tensorrt")


def test_plan_from_image_refuses_onnxruntime_with_samples(tmp_path, capsys):
    from sevnav.cli.plan_from_image import main

    frame = str(REPO / "examples" / "demo_frame.png")
    argv = [frame, "--out", str(tmp_path), "--samples", "3", "--backend", "onnxruntime"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "runs on torch only" in err[0]


def test_the_demo_runs_without_torch_and_records_its_backend(tmp_path):
    if not (WEIGHTS / "default.onnx").is_file():
        pytest.skip("the bundled model is not installed")
    code = (
        "import sys; from sevnav.cli.plan_from_image import main; "
        "rc = main(sys.argv[1:]); print(rc, 'torch' in sys.modules)"
    )
    argv = [
        str(REPO / "examples" / "demo_frame.png"), "--camera",
        str(REPO / "examples" / "demo_camera.yaml"), "--out", str(tmp_path),
        "--planner", "grid",
    ]  # fmt: skip
    out = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["0", "False"]  # exit 0, torch never imported
    plan = json.loads((tmp_path / "demo_frame_plan.json").read_text())
    assert plan["parameters"]["backend"] == "onnxruntime"


def test_evaluate_refuses_a_torch_file_on_onnxruntime(tmp_path, write_camvid, capsys):
    import torch

    from sevnav.cli.main import main
    from sevnav.perception.checkpoint import save_model
    from sevnav.perception.model import build_segnet

    write_camvid(tmp_path / "camvid", "val", 2, seed=1)
    torch.manual_seed(0)
    weights = save_model(tmp_path / "m.pt", build_segnet(width=0.125), input_size=(32, 64))
    base = ["evaluate", "--dataset", "camvid", "--root", str(tmp_path / "camvid"),
            "--split", "val", "--weights", str(weights), "--no-progress"]  # fmt: skip
    assert main([*base, "--backend", "onnxruntime"]) == 2
    err = capsys.readouterr().err
    assert "m.pt is a torch model file" in err and "sevnav export" in err
    assert main([*base, "--backend", "torch"]) == 0
