from __future__ import annotations

import math

import numpy as np
import pytest

from sevnav.perception.datasets import Frame
from sevnav.perception.evaluation import METRIC_KEYS, evaluate, iter_predictions
from sevnav.perception.segmenter import Driveability


class _Stub:
    """A segmenter whose prediction is a function of the frame (oracle or constant)."""

    def __init__(self, predict):
        self.predict = predict
        self.batches = []

    def predict_batch(self, images):
        self.batches.append(len(images))
        out = []
        for image in images:
            levels = self.predict(image).astype(np.uint8)
            probs = np.stack([(levels == k).astype(np.float32) for k in (1, 2, 3)])
            out.append(Driveability(probs, levels, levels.astype(np.float32)))
        return out


def _frames(n=5):
    rng = np.random.default_rng(0)
    frames = []
    for i in range(n):
        h, w = 30 + 2 * i, 40 + i  # sizes differ: metrics are taken at each frame's size
        levels = np.ones((h, w), np.uint8)
        levels[h // 3 :] = 2
        levels[2 * h // 3 :, : w // 2] = 3
        levels[:3, :5] = 0
        image = np.zeros((h, w, 3), np.uint8)
        image[..., 0] = levels * 60  # the oracle reads the level back from the image
        image[..., 1] = rng.integers(0, 255, (h, w))
        frames.append(Frame(image=image, levels=levels, name=f"f{i}"))
    return frames


def _oracle(image):
    return np.maximum(image[..., 0] // 60, 1)


def test_perfect_prediction_scores_perfectly():
    frames = _frames()
    result = evaluate(_Stub(_oracle), frames, progress=False)
    assert tuple(result) == METRIC_KEYS
    assert result["R"] == result["Rw"] == result["P"] == result["Pw"] == 1.0
    assert result["RMSE"] == 0.0 and math.isnan(result["MS"])  # no mistakes at all
    assert result["n_images"] == 5
    assert result["n_pixels"] == sum(int((f.levels > 0).sum()) for f in frames)


def test_all_impossible_prediction_matches_hand_computed_metrics():
    frames = _frames()
    result = evaluate(_Stub(lambda im: np.ones(im.shape[:2])), frames, progress=False)
    gt = np.concatenate([f.levels[f.levels > 0] for f in frames]).astype(float)
    assert result["R"] == 1.0 and math.isnan(result["P"])  # nothing predicted preferable
    assert result["RMSE"] == pytest.approx(np.sqrt(np.mean((gt - 1.0) ** 2)))
    assert result["MS"] == pytest.approx(np.sum(gt == 3) / np.sum(gt != 1))


def test_limit_and_batches():
    stub = _Stub(_oracle)
    frames = _frames()
    result = evaluate(stub, frames, limit=3, batch_size=2, progress=False)
    assert result["n_images"] == 3 and stub.batches == [2, 1]
    names = [f.name for f, _ in iter_predictions(_Stub(_oracle), frames, progress=False)]
    assert names == [f.name for f in frames]
    with pytest.raises(ValueError, match="limit"):
        evaluate(stub, frames, limit=0)
    with pytest.raises(ValueError, match="batch_size"):
        list(iter_predictions(stub, frames, batch_size=0))
