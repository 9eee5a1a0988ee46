from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from sevnav.cli.main import main
from sevnav.perception.checkpoint import save_model
from sevnav.perception.datasets import open_dataset
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter


@pytest.fixture(scope="module")
def camvid(tmp_path_factory, write_camvid):
    root = tmp_path_factory.mktemp("camvid")
    write_camvid(root, "val", 3, seed=3, size=(45, 70))  # not the model's size
    return root


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    torch.manual_seed(1)
    path = tmp_path_factory.mktemp("model") / "model.pt"
    return save_model(path, build_segnet(3, width=0.125), input_size=(32, 64))


def _args(camvid, weights, out, *extra):
    return [
        "predict", "--dataset", "camvid", "--root", str(camvid), "--split", "val",
        "--weights", str(weights), "--out", str(out), "--no-progress", *extra,
    ]  # fmt: skip


def test_predict_writes_levels_and_expected_at_the_original_size(camvid, weights, tmp_path, capsys):
    out = tmp_path / "pred"
    assert main(_args(camvid, weights, out)) == 0
    assert "3 frames" in capsys.readouterr().out
    frames = open_dataset("camvid", camvid, split="val")
    segmenter = Segmenter.load(weights)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{f.name}_{kind}" for f in frames for kind in ("levels.png", "expected.npy", "probs.npy")
    )
    for frame in frames:
        levels = cv2.imread(str(out / f"{frame.name}_levels.png"), cv2.IMREAD_UNCHANGED)
        expected = np.load(out / f"{frame.name}_expected.npy")
        assert levels.dtype == np.uint8 and levels.shape == (45, 70)
        assert set(np.unique(levels)) <= {1, 2, 3}
        assert expected.dtype == np.float32 and expected.shape == (45, 70)
        assert 1.0 <= expected.min() and expected.max() <= 3.0
        direct = segmenter.predict(frame.image)
        assert np.array_equal(levels, direct.levels)
        np.testing.assert_allclose(expected, direct.expected, rtol=0, atol=1e-6)
        probs = np.load(out / f"{frame.name}_probs.npy")
        assert probs.dtype == np.float32 and probs.shape == (3, 45, 70)
        np.testing.assert_allclose(probs, direct.probs, rtol=0, atol=1e-6)


def test_cached_replay_of_predict_outputs_matches_the_model(camvid, weights, tmp_path):
    from sevnav.sim_env.replay_env import ReplayEnv

    out = tmp_path / "pred"
    assert main(_args(camvid, weights, out, "--batch-size", "1")) == 0  # as model mode predicts
    frames = open_dataset("camvid", camvid, split="val")
    model = ReplayEnv(frames, perception="model", weights=weights, dataset="camvid")
    cached = ReplayEnv(frames, perception="cached", predictions=out, dataset="camvid")
    for i in range(len(frames)):
        a, b = model.costmaps(i)[1], cached.costmaps(i)[1]
        assert a.known.any()
        assert np.array_equal(a.lethal, b.lethal)
        assert np.array_equal(a.cost, b.cost, equal_nan=True)


def test_predict_limit(camvid, weights, tmp_path):
    assert main(_args(camvid, weights, tmp_path, "--limit", "1")) == 0
    assert len(list(tmp_path.glob("*_levels.png"))) == 1


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a, t: _swap(a, "--root", str(t / "missing")), "root folder"),
        (lambda a, t: _swap(a, "--dataset", "nosuch"), "unknown dataset"),
        (lambda a, t: _swap(a, "--weights", str(t / "garbage.pt")), "not a sevnav model file"),
    ],
)
def test_bad_input_exits_2_with_one_line(camvid, weights, tmp_path, capsys, change, message):
    (tmp_path / "garbage.pt").write_bytes(b"\x00not a model")
    assert main(change(_args(camvid, weights, tmp_path / "out"), tmp_path)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sevnav predict: error:")
    assert message in err[0]
    assert not (tmp_path / "out").exists()


def _swap(argv, flag, value):
    argv = list(argv)
    argv[argv.index(flag) + 1] = value
    return argv


def test_planted_links_in_out_are_replaced_never_written_through(camvid, weights, tmp_path):
    out = tmp_path / "pred"
    out.mkdir()
    victims = {}
    for suffix in ("_probs.npy", "_levels.png", "_expected.npy"):
        victim = tmp_path / f"victim{suffix}"
        victim.write_bytes(b"precious")
        (out / f"f001{suffix}").symlink_to(victim)
        victims[suffix] = victim
    assert main(_args(camvid, weights, out)) == 0
    for suffix, victim in victims.items():
        assert victim.read_bytes() == b"precious"
        assert not (out / f"f001{suffix}").is_symlink()
    assert np.load(out / "f001_probs.npy").shape == (3, 45, 70)
    assert len(list(out.iterdir())) == 9  # three files a frame, no temporary file


def test_non_utf8_file_names_are_read_and_written_without_reaching_opencv(
    camvid, weights, tmp_path
):
    # OpenCV crashes (signal 11) on a file name that does not encode as UTF-8; a subprocess
    # shows such a crash as a negative return code instead of taking the test run with it.
    import os
    import shutil
    import subprocess
    import sys

    root = tmp_path / "camvid"
    shutil.copytree(camvid, root)
    odd = os.fsdecode(b"f\xff000")  # the bytes 'f', 0xff, '000': not UTF-8
    for folder in ("val", "valannot"):
        os.rename(root / folder / "f000.png", root / folder / f"{odd}.png")
    out = tmp_path / os.fsdecode(b"out\xfe")
    args = [str(a) for a in _args(root, weights, out)]
    code = "import sys; from sevnav.cli.main import main; raise SystemExit(main(sys.argv[1:]))"
    run = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, timeout=300)
    assert run.returncode == 0, run.stderr.decode(errors="replace")
    named = "f%FF000"  # the frame's name: valid UTF-8, the odd byte written out
    assert (out / f"{named}_levels.png").is_file() and (out / f"{named}_probs.npy").is_file()
    levels = cv2.imdecode(np.fromfile(out / f"{named}_levels.png", np.uint8), -1)
    assert levels.shape == (45, 70) and set(np.unique(levels)) <= {1, 2, 3}
