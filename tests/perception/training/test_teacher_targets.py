from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from sevnav.perception.checkpoint import save_model
from sevnav.perception.datasets import Frame
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter
from sevnav.perception.training.teacher_targets import dequantize, teacher_targets

SIZE = (32, 64)


def _frames(n=3):
    out = []
    for i in range(n):
        image = np.zeros((40, 80, 3), np.uint8)
        image[:, : 20 + 10 * i] = (200, 100, 50)  # a left block, wider per frame
        levels = np.full((40, 80), 3, np.uint8)
        levels[:10] = 1
        out.append(Frame(image, levels, f"f{i}"))
    return out


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    torch.manual_seed(0)
    model = build_segnet(3, width=0.125)
    with torch.no_grad():
        model.classifier.weight.mul_(30.0)  # confident, input-dependent outputs
    return save_model(tmp_path_factory.mktemp("teacher") / "t.pt", model, input_size=SIZE)


def test_dequantize_sums_to_one_and_keeps_empty_pixels_empty():
    q = np.array([[[255, 0, 0], [85, 85, 85], [0, 0, 0], [128, 127, 1]]], np.uint8)
    p = dequantize(q)
    assert p.dtype == np.float32 and p.shape == (1, 4, 3)
    np.testing.assert_allclose(p[0, [0, 1, 3]].sum(-1), 1.0, rtol=1e-6)
    assert (p[0, 2] == 0).all()
    np.testing.assert_allclose(p[0, 1], 1 / 3, rtol=1e-6)


def test_targets_are_the_teachers_probabilities_at_the_stored_size(teacher, tmp_path):
    frames = _frames()
    (got,) = teacher_targets([frames], teacher, tmp_path, size=(20, 40), progress=False)
    assert len(got) == 3 and got.size == (20, 40)
    seg = Segmenter.load(teacher, bf16=False)
    seg.temperature = 1.0
    for i in (0, 2):
        want = seg.predict(frames[i].image).probs.transpose(1, 2, 0)  # (40, 80, 3)
        want = cv2.resize(want, (40, 20), interpolation=cv2.INTER_LINEAR)
        p = got[i]
        assert p.shape == (20, 40, 3)
        np.testing.assert_allclose(p.sum(-1), 1.0, rtol=1e-5)
        np.testing.assert_allclose(p, want, atol=0.01)  # 8-bit storage
    # frames differ (the block widens), so do their targets
    assert np.abs(got[0] - got[2]).max() > 1e-3


def test_a_higher_temperature_softens_the_targets(teacher, tmp_path):
    frames = _frames(1)
    sharp = teacher_targets([frames], teacher, tmp_path, size=(20, 40), progress=False)[0]
    soft = teacher_targets(
        [frames], teacher, tmp_path, size=(20, 40), temperature=4.0, progress=False
    )[0]
    entropy = [float(-(p * np.log(np.clip(p, 1e-6, 1))).sum(-1).mean()) for p in (sharp, soft)]
    assert entropy[1] > entropy[0]


def test_targets_are_reused_and_rebuilt_for_another_teacher_split_or_temperature(
    teacher, tmp_path, monkeypatch
):
    calls = []
    real = Segmenter.predict_batch

    def counting(self, images, *args, **kwargs):
        calls.append(len(images))
        return real(self, images, *args, **kwargs)

    monkeypatch.setattr(Segmenter, "predict_batch", counting)
    teacher_targets([_frames()], teacher, tmp_path, size=(20, 40), progress=False)
    assert sum(calls) == 3
    teacher_targets([_frames()], teacher, tmp_path, size=(20, 40), progress=False)
    assert sum(calls) == 3  # the same fingerprint: reused, nothing predicted
    changed = _frames()
    changed[1].levels[:] = 2
    teacher_targets([changed], teacher, tmp_path, size=(20, 40), progress=False)
    teacher_targets([_frames()], teacher, tmp_path, size=(20, 40), temperature=2.0, progress=False)
    other = save_model(tmp_path / "other.pt", build_segnet(3, width=0.125), input_size=SIZE)
    teacher_targets([_frames()], other, tmp_path, size=(20, 40), progress=False)
    assert sum(calls) == 12
    assert len(list(tmp_path.glob("teacher-*"))) == 4
    assert not list(tmp_path.rglob("*.tmp"))


def test_bad_teacher_split_size_or_temperature_is_refused(teacher, tmp_path):
    with pytest.raises(FileNotFoundError, match="teacher model file not found"):
        teacher_targets([_frames()], tmp_path / "missing.pt", tmp_path, size=(20, 40))
    with pytest.raises(ValueError, match="empty"):
        teacher_targets([_frames(), []], teacher, tmp_path, size=(20, 40))
    with pytest.raises(ValueError, match="positive"):
        teacher_targets([_frames()], teacher, tmp_path, size=(0, 40))
    with pytest.raises(ValueError, match="temperature"):
        teacher_targets([_frames()], teacher, tmp_path, size=(20, 40), temperature=0.0)
    classes = save_model(tmp_path / "c.pt", build_segnet(11, width=0.125), input_size=SIZE)
    with pytest.raises(ValueError, match="3-class"):
        teacher_targets([_frames()], classes, tmp_path, size=(20, 40), progress=False)


def test_targets_pickle_without_their_mapping_for_loader_workers(teacher, tmp_path):
    import pickle

    (got,) = teacher_targets([_frames()], teacher, tmp_path, size=(20, 40), progress=False)
    first = got[1]  # maps the file
    copy = pickle.loads(pickle.dumps(got))
    assert copy._probs is None  # the worker maps the file itself
    np.testing.assert_array_equal(copy[1], first)
    np.testing.assert_array_equal(copy.quantized(1), got.quantized(1))


def test_the_teacher_is_read_once_for_all_splits_and_not_loaded_when_all_exist(
    teacher, tmp_path, monkeypatch
):
    loads = []
    real = Segmenter.load

    def counting(path, *args, **kwargs):
        loads.append(path)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(Segmenter, "load", staticmethod(counting))
    splits = [_frames(3), _frames(2)]
    first = teacher_targets(splits, teacher, tmp_path, size=(20, 40), progress=False)
    assert [len(t) for t in first] == [3, 2] and len(loads) == 1
    again = teacher_targets(splits, teacher, tmp_path, size=(20, 40), progress=False)
    assert len(loads) == 1  # every split had its targets: the teacher is not loaded
    np.testing.assert_array_equal(again[1][0], first[1][0])
