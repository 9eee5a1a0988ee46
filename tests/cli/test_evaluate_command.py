from __future__ import annotations

import functools
import json
import math

import pytest
import torch

from sevnav.cli.evaluate_command import JSON_KEYS, format_table
from sevnav.cli.main import main
from sevnav.perception.checkpoint import save_model
from sevnav.perception.datasets import open_dataset
from sevnav.perception.evaluation import evaluate
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter
from sevnav.sim_env.cameras import default_camera
from sevnav.sim_env.grid_metrics import ProjectedGridMetrics

KEYS = {"R", "Rw", "P", "Pw", "MS", "RMSE", "far_lethal", "near_missed", "n_images", "n_pixels"}


@pytest.fixture(scope="module")
def camvid(tmp_path_factory, write_camvid):
    root = tmp_path_factory.mktemp("camvid")
    write_camvid(root, "val", 5, seed=2)
    return root


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "model.pt"
    return save_model(path, build_segnet(3, width=0.125), input_size=(32, 64))


def _args(camvid, weights, *extra):
    return [
        "evaluate", "--dataset", "camvid", "--root", str(camvid), "--split", "val",
        "--weights", str(weights), "--no-progress", *extra,
    ]  # fmt: skip


def test_evaluate_prints_a_table_and_writes_the_documented_json(camvid, weights, tmp_path, capsys):
    out = tmp_path / "sub" / "metrics.json"
    assert main(_args(camvid, weights, "--json", str(out))) == 0
    table = capsys.readouterr().out
    assert "camvid:val: 5 images" in table
    for key in ("R", "Rw", "P", "Pw", "MS", "RMSE"):
        assert f"  {key}" in table
    written = json.loads(out.read_text())
    assert list(written) == list(JSON_KEYS) and set(written) == KEYS
    grid = ProjectedGridMetrics(functools.partial(default_camera, "camvid"))
    expected = evaluate(
        Segmenter.load(weights),
        open_dataset("camvid", camvid, split="val"),
        progress=False,
        on_prediction=lambda frame, pred: grid.update(frame.levels, pred.probs),
    )
    expected.update(grid.compute())
    assert grid.metrics.n_frames == 5
    for key in KEYS:
        if isinstance(expected[key], float) and math.isnan(expected[key]):
            assert written[key] is None
        else:
            assert written[key] == pytest.approx(expected[key])
    assert written["n_images"] == 5 and written["n_pixels"] > 0
    for key in ("R", "Rw", "P", "Pw", "MS", "far_lethal", "near_missed"):
        assert written[key] is None or 0.0 <= written[key] <= 1.0
    assert "far_lethal" in table and "near_missed" in table


def test_evaluate_per_class_splits_the_grid_counts_by_dataset_class(
    camvid, weights, tmp_path, capsys
):
    out = tmp_path / "per_class.json"
    assert main(_args(camvid, weights, "--per-class", "--json", str(out))) == 0
    table = capsys.readouterr().out
    written = json.loads(out.read_text())
    assert list(written)[: len(JSON_KEYS)] == list(JSON_KEYS)
    per_class = written["grid_per_class"]
    names = open_dataset("camvid", camvid, split="val").class_names
    assert per_class and set(per_class) <= set(names)
    assert "road" in per_class and "road" in table and "near cells" in table
    grid = ProjectedGridMetrics(functools.partial(default_camera, "camvid"))
    evaluate(
        Segmenter.load(weights),
        open_dataset("camvid", camvid, split="val"),
        progress=False,
        on_prediction=lambda frame, pred: grid.update(frame.levels, pred.probs),
    )
    totals = grid.metrics
    assert sum(m["near_impossible_cells"] for m in per_class.values()) == totals.near_impossible
    assert sum(m["far_free_cells"] for m in per_class.values()) == totals.far_free
    missed = sum(
        round((m["near_missed"] or 0.0) * m["near_impossible_cells"]) for m in per_class.values()
    )
    lethal = sum(round((m["far_lethal"] or 0.0) * m["far_free_cells"]) for m in per_class.values())
    assert (missed, lethal) == (totals.near_missed, totals.far_lethal)


def test_table_shows_empty_grid_bands_as_n_a():
    metrics = dict.fromkeys(JSON_KEYS, 0.5) | {"n_images": 1, "n_pixels": 10}
    metrics["near_missed"] = math.nan
    table = format_table("x", metrics)
    assert "far_lethal    50.00 %" in table and "near_missed n/a" in table


def test_evaluate_limit(camvid, weights, tmp_path):
    out = tmp_path / "m.json"
    assert main(_args(camvid, weights, "--limit", "2", "--json", str(out))) == 0
    assert json.loads(out.read_text())["n_images"] == 2


def test_evaluate_holdout_takes_the_training_hold_out(camvid, weights, tmp_path):
    from sevnav.perception.training.data import holdout_mask

    frames = open_dataset("camvid", camvid, split="val")
    held = holdout_mask([f.name for f in frames], 0.5, salt="camvid:val")
    out = tmp_path / "h.json"
    assert main(_args(camvid, weights, "--holdout", "0.5", "--json", str(out))) == 0
    assert json.loads(out.read_text())["n_images"] == int(held.sum())
    assert 0 < held.sum() < len(frames)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a, t: _swap(a, "--root", str(t / "missing")), "root folder"),
        (lambda a, t: _swap(a, "--dataset", "nosuch"), "unknown dataset"),
        (lambda a, t: _swap(a, "--split", "test"), "split"),
        (lambda a, t: _swap(a, "--weights", str(t / "garbage.pt")), "not a sevnav model file"),
        (lambda a, t: _swap(a, "--weights", str(t / "none.pt")), "not found"),
        (lambda a, t: [*a, "--limit", "0"], "--limit"),
        (lambda a, t: [*a, "--holdout", "1.5"], "--holdout"),
        (lambda a, t: [*a, "--json", str(t / "garbage.pt" / "m.json")], "garbage.pt: not a folder"),
    ],
)
def test_bad_input_exits_2_with_one_line(camvid, weights, tmp_path, capsys, change, message):
    (tmp_path / "garbage.pt").write_bytes(b"\x00not a model")
    assert main(change(_args(camvid, weights), tmp_path)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sevnav evaluate: error:")
    assert message in err[0]


def _swap(argv, flag, value):
    argv = list(argv)
    argv[argv.index(flag) + 1] = value
    return argv


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message without CUDA")
def test_cuda_without_a_gpu_exits_2(camvid, weights, capsys):
    assert main([*_args(camvid, weights), "--device", "cuda"]) == 2
    assert "no CUDA device" in capsys.readouterr().err


def test_unknown_device_is_a_usage_error(camvid, weights, capsys):
    assert main([*_args(camvid, weights), "--device", "gpu"]) == 2
    assert "expected cpu, cuda or cuda:N" in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["truncated image", "image bomb", "label bomb"])
def test_a_damaged_or_oversized_frame_exits_2_naming_its_file(
    camvid, weights, tmp_path, capfd, damage
):
    import shutil
    import struct
    import zlib

    root = tmp_path / "camvid"
    shutil.copytree(camvid, root)
    image, label = root / "val" / "f002.png", root / "valannot" / "f002.png"
    if damage == "truncated image":
        image.write_bytes(image.read_bytes()[:200])
        target = image
    else:  # a PNG that declares 20000 × 20000 px (400 MP) in 60 bytes

        def chunk(kind, data):
            return (
                struct.pack(">I", len(data))
                + kind
                + data
                + struct.pack(">I", zlib.crc32(kind + data))
            )

        ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0)
        target = image if damage == "image bomb" else label
        target.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    capfd.readouterr()
    assert main(_args(root, weights)) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sevnav evaluate: error:"), err
    assert str(target) in err[0]
