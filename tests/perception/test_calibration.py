import numpy as np
import pytest
import torch

from sevnav.perception.calibration import collect_logits, fit_temperature, level_nll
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
