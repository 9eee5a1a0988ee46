"""``tools/pack_frames.py`` run as a user runs it, on a generated CamVid layout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "perception"))
from synthetic_camvid import write_camvid  # noqa: E402

from sevnav.perception.datasets import open_dataset  # noqa: E402
from sevnav.perception.training.data import holdout_frames, trained_frames  # noqa: E402


def _pack(*args):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run(
        [sys.executable, str(REPO / "tools" / "pack_frames.py"), *args],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )


@pytest.fixture(scope="module")
def camvid(tmp_path_factory):
    root = tmp_path_factory.mktemp("camvid")
    write_camvid(root, "train", 12, seed=0)
    write_camvid(root, "val", 3, seed=1)
    return root


def test_packed_splits_keep_levels_and_the_holdout_apart(camvid, tmp_path):
    out = tmp_path / "pack"
    done = _pack(
        "--out", str(out), "--size", "48", "64", "--quality", "90", "--holdout", "0.25",
        "--train", f"camvid:{camvid}:train", "--val", f"camvid:{camvid}:val",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1].startswith("total: ")
    frames = open_dataset("camvid", camvid, split="train")
    held = holdout_frames(frames, 0.25, dataset="camvid", split="train")
    kept = trained_frames(frames, 0.25, dataset="camvid", split="train")
    packed = {s: open_dataset("folder", out, split=f"camvid_{s}") for s in ("train", "holdout")}
    assert sorted(packed["holdout"].names) == sorted(f.name for f in held)
    assert sorted(packed["train"].names) == sorted(f.name for f in kept)
    assert len(open_dataset("folder", out, split="camvid_val")) == 3
    # levels survive exactly (nearest resize, lossless PNG); the image is the frame, resized
    by_name = {f.name: f for f in kept}
    got = packed["train"][0]
    original = by_name[got.name]
    assert got.image.shape == (48, 64, 3) and got.levels.shape == (48, 64)
    assert set(np.unique(got.levels)) <= set(np.unique(original.levels))
    import cv2

    want = cv2.resize(original.levels, (64, 48), interpolation=cv2.INTER_NEAREST)
    assert np.array_equal(got.levels, want)
    small = cv2.resize(original.image, (64, 48), interpolation=cv2.INTER_AREA).astype(int)
    assert np.abs(got.image.astype(int) - small).mean() < 8  # JPEG at quality 90


def test_a_folder_that_holds_files_is_refused_with_one_line(camvid, tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    done = _pack("--out", str(tmp_path), "--train", f"camvid:{camvid}:train")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"pack_frames: error: {tmp_path} is not empty"]
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_the_teacher_script_trains_on_a_pack_and_returns_float16_parts(camvid, tmp_path):
    """``tools/teacher_on_gpu.sh`` end to end on the CPU, at a toy width and size."""
    import torch

    from sevnav.perception.segmenter import Segmenter

    pack = tmp_path / "pack"
    done = _pack(
        "--out", str(pack), "--size", "48", "64", "--holdout", "0.25",
        "--train", f"camvid:{camvid}:train", "--val", f"camvid:{camvid}:val",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    env = {
        **os.environ,
        "WIDTH": "0.125", "SIZE": "32 64", "BATCH": "2", "WORKERS": "0", "DEVICE": "cpu",
        "EXTRA": "--max-steps-per-epoch 2 --max-val-frames 2 --threads 1",
    }  # fmt: skip
    out = tmp_path / "out"
    run = subprocess.run(
        ["bash", str(REPO / "tools" / "teacher_on_gpu.sh"), str(pack), str(out), "1"],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    parts = sorted(out.glob("teacher.pt.part*"))
    assert parts and (out / "teacher_metrics.jsonl").is_file()
    joined = tmp_path / "teacher.pt"
    joined.write_bytes(b"".join(p.read_bytes() for p in parts))
    seg = Segmenter.load(joined)
    assert seg.input_size == (32, 64) and seg.in_channels == 3
    state = torch.load(joined, weights_only=True)["state_dict"]
    assert state["classifier.weight"].dtype == torch.float16
    rows = (out / "teacher_metrics.jsonl").read_text().splitlines()
    validated = json.loads(rows[0])["val_loss_per_dataset"]
    # every split but *_train validates
    assert sorted(validated) == ["folder:camvid_holdout", "folder:camvid_val"]


def test_the_teacher_script_refuses_a_pack_without_training_splits(tmp_path):
    (tmp_path / "pack" / "images" / "camvid_val").mkdir(parents=True)
    run = subprocess.run(
        ["bash", str(REPO / "tools" / "teacher_on_gpu.sh"), str(tmp_path / "pack"), str(tmp_path)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 2
    assert run.stderr.strip().endswith("needs *_train splits and at least one other split")
