"""``run_ablation.sh`` against a stand-in ``sevnav`` that records its arguments.

The real runs take hours; what drifts is the command line, so every recorded ``sevnav train``
call is parsed with the real ``train`` options.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sevnav.cli.train_command import add_arguments
from sevnav.perception.training.data import parse_dataset_specs

REPO = Path(__file__).resolve().parents[2]
SCRIPT = "benchmarks/run_ablation.sh"
RUNS = ["onehot", "sord", "sord4", "sord-lw"]


@pytest.fixture
def ablation(tmp_path):
    """``ablation(**env)`` runs the script once; returns the recorded calls (argument lists)."""
    stub_dir, log = tmp_path / "bin", tmp_path / "calls.jsonl"
    stub_dir.mkdir()
    stub = stub_dir / "sevnav"
    stub.write_text(
        f"#!{sys.executable}\nimport json, os, sys\n"
        "with open(os.environ['ABLATION_LOG'], 'a') as f:\n"
        "    f.write(json.dumps(sys.argv[1:]) + '\\n')\n"
        "os.makedirs(sys.argv[sys.argv.index('--out') + 1], exist_ok=True)\n",
        encoding="utf-8",
    )
    stub.chmod(0o755)
    env = {**os.environ, "PATH": f"{stub_dir}{os.pathsep}{os.environ['PATH']}"}
    env["ABLATION_LOG"] = str(log)

    def run(**extra: str) -> list[list[str]]:
        log.unlink(missing_ok=True)
        args = ["bash", SCRIPT, str(tmp_path / "data"), str(tmp_path / "synth"), str(tmp_path)]
        done = subprocess.run(
            args, cwd=REPO, env={**env, **extra}, capture_output=True, text=True, timeout=30
        )
        assert done.returncode == 0, done.stderr
        if not log.exists():
            return []
        return [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]

    return run


def _parse(call: list[str]) -> argparse.Namespace:
    assert call[0] == "train"
    parser = argparse.ArgumentParser(prog="sevnav train")
    add_arguments(parser)
    args, unknown = parser.parse_known_args(call[1:])
    assert unknown == [], f"options sevnav train does not know: {unknown}"
    return args


def test_four_train_calls_with_valid_options(ablation, tmp_path):
    calls = [_parse(c) for c in ablation()]
    assert [os.path.basename(a.out) for a in calls] == RUNS
    assert [(a.stage, a.loss, a.epochs) for a in calls] == [
        ("transfer", "onehot", 6),
        ("transfer", "sord", 6),
        ("transfer", "sord", 4),
        ("finetune-lw", "sord", 2),
    ]
    assert calls[3].init == str(tmp_path / "sord4" / "best.pt")
    for a in calls:
        assert not a.resume and a.width == 0.25 and a.input_size == [96, 192]
        names = [s.name for s in parse_dataset_specs(a.datasets)]
        assert names == ["camvid", "idd-lite", "ycor", "folder"]
        assert [s.name for s in parse_dataset_specs(a.val_datasets)] == ["camvid", "folder"]
    assert all((tmp_path / run / "done").is_file() for run in RUNS)


def test_rerun_skips_finished_runs_and_resumes_started_ones(ablation, tmp_path):
    ablation()
    assert ablation() == []  # everything done
    (tmp_path / "sord-lw" / "done").unlink()
    (tmp_path / "sord-lw" / "config.json").write_text("{}", encoding="utf-8")
    calls = [_parse(c) for c in ablation()]
    assert [(os.path.basename(a.out), a.resume) for a in calls] == [("sord-lw", True)]


def test_the_cosine_rgb_recipe_keeps_the_budgets_equal(ablation, tmp_path):
    calls = [_parse(c) for c in ablation(RECIPE="cosine-rgb", EPOCHS="9", LW_EPOCHS="2")]
    assert [(a.stage, a.loss, a.epochs) for a in calls] == [
        ("transfer", "onehot", 9),
        ("transfer", "sord", 9),
        ("transfer", "sord", 7),
        ("finetune-lw", "sord", 2),
    ]
    for a in calls:
        assert a.rgb and a.input_size == [120, 240] and a.schedule == "cosine" and a.bf16
        assert a.select == "rmse" and a.weight_decay == 1e-4
        assert a.cache_dir == str(tmp_path / "cache")


def test_an_unknown_recipe_is_refused(tmp_path):
    args = ["bash", SCRIPT, str(tmp_path), str(tmp_path), str(tmp_path / "out")]
    done = subprocess.run(
        args, cwd=REPO, env={**os.environ, "RECIPE": "nope"}, capture_output=True, text=True
    )
    assert done.returncode == 2 and "unknown RECIPE=nope" in done.stderr
