import numpy as np
import pytest
import torch

from sevnav.perception.calibration import (
    collect_logits,
    fit_temperature,
    lethal_recall,
    level_nll,
    level_probs,
)
from sevnav.perception.datasets import Frame
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter


def _calibrated_sample(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Logits whose softmax is the true level distribution the labels are drawn from."""
    rng = np.random.default_rng(seed)
    logits = rng.normal(0.0, 2.0, (n, 3)).astype(np.float32)
    p = torch.softmax(torch.from_numpy(logits), dim=1).numpy().astype(np.float64)
    u = rng.random(n)[:, None]
    target = (u > np.cumsum(p, axis=1)).sum(axis=1).clip(0, 2)
    return logits, target.astype(np.int64)


@pytest.mark.parametrize("scale", [0.25, 1.0, 3.0])
def test_fit_recovers_the_temperature_of_scaled_logits(scale):
    logits, target = _calibrated_sample(40000)
    fitted = fit_temperature(logits * scale, target)  # dividing by `scale` calibrates them
    assert fitted == pytest.approx(scale, rel=0.06)


def test_fitted_temperature_lowers_nll():
    logits, target = _calibrated_sample(20000, seed=1)
    soft = logits * 0.3
    t = fit_temperature(soft, target)
    assert level_nll(soft, target, t) < level_nll(soft, target, 1.0)


def test_fit_rejects_empty_or_mismatched():
    with pytest.raises(ValueError, match="matching non-empty"):
        fit_temperature(np.zeros((0, 3), np.float32), np.zeros(0, np.int64))
    with pytest.raises(ValueError, match="matching non-empty"):
        fit_temperature(np.zeros((3, 3), np.float32), np.zeros(2, np.int64))


def test_collect_logits_skips_void_and_samples_per_frame():
    torch.manual_seed(0)
    seg = Segmenter.from_model(build_segnet(width=0.125), (32, 64), bf16=False)
    levels = np.zeros((40, 80), np.uint8)
    levels[20:, :] = 3  # bottom half preferable, top void
    frames = [Frame(np.full((40, 80, 3), 100, np.uint8), levels, "a")]
    z, t = collect_logits(seg, frames, pixels_per_frame=100)
    assert z.shape == (100, 3) and t.shape == (100,)
    assert (t == 2).all()
    with pytest.raises(ValueError, match="no labelled"):
        collect_logits(seg, [Frame(frames[0].image, np.zeros_like(levels), "v")])


@pytest.mark.parametrize("temperature", [0.15, 1.0, 20.0])
def test_level_probs_stay_finite_for_large_logits(temperature):
    z = np.array([[100.0, 0.0, 0.0], [13.7, 13.6, -5.0], [-200.0, 300.0, 0.0]], np.float32)
    p = level_probs(z, temperature)
    assert p.dtype == np.float32 and np.isfinite(p).all()
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-6)
    expected = torch.softmax(torch.from_numpy(z).double() / temperature, dim=1).numpy()
    np.testing.assert_allclose(p, expected, atol=1e-6)


def test_lethal_recall_counts_impossible_pixels_past_half_also_for_large_logits():
    rows = [[100.0, 0.0, 0.0], [14.0, 0.0, 0.0], [0.0, 5.0, 0.0], [9.0, 0.0, 0.0]]
    z = np.array(rows, np.float32)
    t = np.array([0, 0, 0, 1])  # three impossible pixels, the last one is not
    assert lethal_recall(z, t, 0.15) == pytest.approx(2 / 3)  # exp(100/0.15) overflows float32
    assert np.isnan(lethal_recall(z, np.array([1, 2, 1, 2]), 1.0))
