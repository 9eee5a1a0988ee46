"""The bundled model: loads without a path, and segments the shipped example frame sensibly."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from sevnav.perception import Segmenter

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def example():
    image = cv2.cvtColor(cv2.imread(str(EXAMPLES / "demo_frame.png")), cv2.COLOR_BGR2RGB)
    levels = cv2.imread(str(EXAMPLES / "demo_levels.png"), cv2.IMREAD_UNCHANGED)
    return image, levels


def test_bundled_model_loads_calibrated():
    seg = Segmenter.load()
    assert seg.input_size == (120, 240)
    assert 0.0 < seg.temperature < 1.0  # SORD outputs are sharpened by calibration


def test_bundled_model_on_the_example_frame(example):
    image, truth = example
    d = Segmenter.load().predict(image)
    assert d.probs.shape == (3, *image.shape[:2])
    agree = (d.levels == truth)[truth > 0].mean()
    assert agree > 0.8, f"only {agree:.1%} of the example's pixels right"
    road = truth == 3
    sky_and_obstacles = truth == 1
    assert np.median(d.expected[road]) > np.median(d.expected[sky_and_obstacles]) + 1.0
    assert (d.probs[0][sky_and_obstacles] >= 0.5).mean() > 0.8  # lethal evidence where it belongs
