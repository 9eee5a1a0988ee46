from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from synthetic_camvid import write_camvid

from sevnav.perception.training.distributed import DistContext, init_distributed

WORKER = Path(__file__).with_name("ddp_worker.py")


def test_world_of_one_without_torchrun_env(monkeypatch):
    for name in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(name, raising=False)
    ctx = init_distributed("cpu")
    assert ctx == DistContext(0, 1, 0, torch.device("cpu"))
    assert ctx.is_main and not ctx.distributed
    assert ctx.all_gather_object({"a": 1}) == [{"a": 1}]
    assert ctx.broadcast_object(5) == 5
    ctx.barrier()


def test_bad_environment_and_device_are_value_errors(monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "two")
    with pytest.raises(ValueError, match="WORLD_SIZE"):
        init_distributed("cpu")
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "2")
    with pytest.raises(ValueError, match="RANK"):
        init_distributed("cpu")
    monkeypatch.setenv("RANK", "0")
    with pytest.raises(ValueError, match="device"):
        init_distributed("tpu")


def test_torchrun_two_cpu_processes_end_with_identical_weights(tmp_path):
    data = write_camvid(tmp_path / "camvid", "train", 8, seed=0)
    write_camvid(data, "val", 2, seed=1)
    out, weights = tmp_path / "run", tmp_path / "weights"
    weights.mkdir()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        str(WORKER), str(weights),
        "--datasets", f"camvid:{data}:train", "--val-datasets", f"camvid:{data}:val",
        "--out", str(out), "--width", "0.125", "--input-size", "64", "64",
        "--epochs", "2", "--batch-size", "2", "--max-steps-per-epoch", "2",
        "--workers", "0", "--device", "cpu", "--threads", "1", "--no-progress",
    ]  # fmt: skip
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rank0 = torch.load(weights / "rank0.pt", weights_only=True)
    rank1 = torch.load(weights / "rank1.pt", weights_only=True)
    for key, value in rank0.items():
        assert torch.equal(value, rank1[key]), key
    initial = torch.load(out / "resume.pt", weights_only=True)
    assert initial["epoch"] == 2 and len(initial["rng"]) == 2  # every rank's RNG is kept
    # 8 frames, 2 per step and rank, 2 ranks: 2 steps per epoch and rank, 4 batches in all
    assert [row["steps"] for row in initial["history"]] == [4, 4]
    # only rank 0 wrote, and nothing was left half-written
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        ["best.pt", "best_optimizer.pt", "last.pt", "resume.pt", "metrics.jsonl", "config.json"]
    )
    assert proc.stdout.count("best epoch") == 1
