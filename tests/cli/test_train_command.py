from __future__ import annotations

import json

import pytest
import torch

from sevnav.cli.main import main
from sevnav.perception.checkpoint import load_model
from sevnav.perception.segmenter import Segmenter


@pytest.fixture(autouse=True)
def _one_torch_thread():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)  # the command sets the process's thread count


@pytest.fixture(scope="module")
def camvid(tmp_path_factory, write_camvid):
    root = tmp_path_factory.mktemp("camvid")
    write_camvid(root, "train", 6, seed=0)
    write_camvid(root, "val", 2, seed=1)
    return root


def _args(camvid, out, *extra):
    return [
        "train", "--datasets", f"camvid:{camvid}:train", "--val-datasets", f"camvid:{camvid}:val",
        "--out", str(out), "--width", "0.125", "--input-size", "32", "64", "--epochs", "1",
        "--batch-size", "2", "--max-steps-per-epoch", "2", "--workers", "0", "--threads", "1",
        "--device", "cpu", "--no-progress", *extra,
    ]  # fmt: skip


def test_pretrain_then_transfer_writes_loadable_models(camvid, tmp_path, capsys):
    assert main(_args(camvid, tmp_path / "pre", "--stage", "pretrain")) == 0
    model, info = load_model(tmp_path / "pre" / "best.pt")
    assert model.num_classes == 11 and info["meta"]["outputs"] == "classes"
    assert info["meta"]["class_names"][3] == "road"
    init = str(tmp_path / "pre" / "best.pt")
    assert main(_args(camvid, tmp_path / "tr", "--init", init, "--loss", "onehot")) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1].endswith(str(tmp_path / "tr" / "best.pt"))
    seg = Segmenter.load(tmp_path / "tr" / "best.pt")
    assert seg.input_size == (32, 64) and seg.in_channels == 1
    rows = (tmp_path / "tr" / "metrics.jsonl").read_text().splitlines()
    assert len(rows) == 1 and json.loads(rows[0])["stage"] == "transfer"
    config = json.loads((tmp_path / "tr" / "config.json").read_text())
    assert config["loss"] == "onehot" and config["init"] == init


def test_batchnorm_frames_reach_the_run_configuration(camvid, tmp_path):
    assert main([*_args(camvid, tmp_path), "--batchnorm-frames", "4"]) == 0
    assert json.loads((tmp_path / "config.json").read_text())["batchnorm_frames"] == 4


def test_a_teacher_reaches_the_run_configuration_and_its_targets_the_run_folder(camvid, tmp_path):
    assert main(_args(camvid, tmp_path / "teacher")) == 0
    teacher = str(tmp_path / "teacher" / "best.pt")
    argv = [*_args(camvid, tmp_path / "student"), "--teacher", teacher, "--teacher-weight", "0.3"]
    assert main([*argv, "--teacher-temperature", "2"]) == 0
    config = json.loads((tmp_path / "student" / "config.json").read_text())
    assert config["teacher"] == teacher and config["teacher_weight"] == 0.3
    assert config["teacher_temperature"] == 2.0
    assert len(list((tmp_path / "student").glob("teacher-*/probs.npy"))) == 1


def test_draws_reach_the_run_configuration_and_fill_the_batches(camvid, tmp_path):
    splits = f"camvid:{camvid}:train,camvid:{camvid}:val"
    argv = [*_swap(_args(camvid, tmp_path), "--datasets", splits), "--draws", "1,2"]
    assert main(_swap(argv, "--batch-size", "3")) == 0
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["draws"] == [1, 2] and config["batch_size"] == 3
    # 1 train + 2 val frames per batch: val's 2 frames give one step (one of each would give 2)
    row = json.loads((tmp_path / "metrics.jsonl").read_text().splitlines()[0])
    assert row["steps"] == 1


def test_select_costmap_scores_every_epoch_on_the_grid_and_picks_by_it(camvid, tmp_path):
    from sevnav.sim_env.operating_point import SELECTION_TEMPERATURES

    assert main([*_args(camvid, tmp_path), "--select", "costmap", "--epochs", "2"]) == 0
    rows = [json.loads(r) for r in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    for row in rows:
        grid = row["val_grid"]
        assert grid["temperature"] in SELECTION_TEMPERATURES
        assert len(grid["ladder"]) == len(SELECTION_TEMPERATURES)
        assert grid["objective"] == min(r["objective"] for r in grid["ladder"])
        assert row["selection_score"] == grid["objective"]
        assert set(grid["splits"]) == {"camvid:val"}
    best = min(rows, key=lambda r: r["selection_score"])["epoch"]
    assert load_model(tmp_path / "best.pt")[1]["meta"]["epoch"] == best


def test_resume_continues_to_more_epochs(camvid, tmp_path):
    assert main(_args(camvid, tmp_path)) == 0
    assert main([*_args(camvid, tmp_path), "--resume", "--epochs", "2"]) == 0
    rows = [json.loads(r) for r in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a, t: _swap(a, "--datasets", f"camvid:{t}/missing:train"), "root folder"),
        (lambda a, t: _swap(a, "--datasets", f"nosuch:{t}:train"), "unknown dataset"),
        (lambda a, t: _swap(a, "--datasets", "camvid-no-split"), "NAME:ROOT:SPLIT"),
        (lambda a, t: [*a, "--init", str(t / "garbage.pt")], "not a sevnav model file"),
        (lambda a, t: [*a, "--resume"], "resume.pt"),
        (lambda a, t: [*a, "--stage", "finetune-lw"], "init"),
        (lambda a, t: _swap(a, "--batch-size", "0"), "batch size"),
        (lambda a, t: [*a, "--epochs", "0"], "epochs"),
        (lambda a, t: [*a, "--batchnorm-frames", "-1"], "batchnorm_frames"),
        (lambda a, t: [*a, "--draws", "1,x"], "expected positive integers"),
        (lambda a, t: [*a, "--select", "costmap", "--stage", "pretrain"], "not pretraining"),
        (lambda a, t: [*a, "--draws", "1,1"], "for each of the 1 training datasets"),
        (lambda a, t: [*a, "--teacher", str(t / "missing.pt")], "teacher model file not found"),
        (lambda a, t: [*a, "--teacher", str(t / "garbage.pt")], "not a sevnav model file"),
        (lambda a, t: [*a, "--teacher-weight", "2"], "teacher_weight must be in [0, 1]"),
        (lambda a, t: _swap(a, "--width", "1000"), "width must be in [0.001, 8], got 1000.0"),
        (lambda a, t: [*a, "--input-size", "100000", "100000"], "at most 4096 px"),
    ],
)
def test_bad_input_exits_2_with_one_line(camvid, tmp_path, capsys, change, message):
    (tmp_path / "garbage.pt").write_bytes(b"\x00not a model")
    argv = change(_args(camvid, tmp_path / "run"), tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sevnav train: error:")
    assert message in err[0]


def test_existing_run_without_resume_exits_2(camvid, tmp_path, capsys):
    assert main(_args(camvid, tmp_path)) == 0
    capsys.readouterr()
    assert main(_args(camvid, tmp_path)) == 2
    assert "pass --resume" in capsys.readouterr().err


def _swap(argv, flag, value):
    argv = list(argv)
    argv[argv.index(flag) + 1] = value
    return argv


def test_an_allocation_failure_is_exit_2_naming_the_size_options(
    camvid, tmp_path, capsys, monkeypatch
):
    from sevnav.perception import training

    def fail(config, scorer=None):
        raise RuntimeError(
            "[enforce fail at alloc_cpu.cpp:117] DefaultCPUAllocator: can't allocate memory"
        )

    monkeypatch.setattr(training, "train", fail)
    assert main(_args(camvid, tmp_path / "run")) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "out of memory" in line and "--batch-size, --input-size or --width" in line


@pytest.mark.parametrize("lr", ["inf", "nan", "-1"])
def test_non_finite_learning_rate_exits_2_before_any_file(camvid, tmp_path, capsys, lr):
    assert main([*_args(camvid, tmp_path / "run"), "--lr", lr]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "learning rate" in err[0]
    assert not (tmp_path / "run").exists()


def test_diverged_training_exits_1_and_names_no_missing_model(
    camvid, tmp_path, capsys, monkeypatch
):
    from sevnav.perception.training import loop

    real_loss = loop._loss
    monkeypatch.setattr(loop, "_loss", lambda *a: real_loss(*a) * float("nan"))
    assert main(_args(camvid, tmp_path / "run")) == 1
    captured = capsys.readouterr()
    assert "best.pt" not in captured.out
    err = [line for line in captured.err.splitlines() if line.startswith("sevnav train")]
    assert len(err) == 1 and "training diverged" in err[0] and "no model saved" in err[0]
    assert "Traceback" not in captured.err
    assert not (tmp_path / "run" / "best.pt").exists()
