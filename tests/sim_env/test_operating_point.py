import math

import numpy as np
import pytest
import torch

from sevnav.perception.datasets import Frame
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter
from sevnav.sim_env.operating_point import (
    costmap_objective,
    fit_costmap_temperature,
    temperature_ladder,
)

# logits (1, 0, 0) everywhere: P(impossible) = e^(1/T) / (e^(1/T) + 2) >= 0.5 iff T <= 1 / ln 2
EDGE = 1 / math.log(2)


@pytest.fixture(scope="module")
def constant_segmenter():
    model = build_segnet(3, width=0.125)
    with torch.no_grad():
        model.classifier.weight.zero_()
        model.classifier.bias.copy_(torch.tensor([1.0, 0.0, 0.0]))
    return Segmenter.from_model(model.eval(), (32, 64), bf16=False)


def _frames(level: int, n: int = 1) -> list[Frame]:
    image = np.full((120, 160, 3), 128, np.uint8)
    return [Frame(image, np.full((120, 160), level, np.uint8), f"{level}_{i}") for i in range(n)]


def test_the_ladder_is_geometric_around_its_centre():
    ladder = temperature_ladder(0.15)
    assert ladder[0] == pytest.approx(0.075) and ladder[-1] == pytest.approx(1.2)
    assert 0.15 in [pytest.approx(t) for t in ladder]
    ratios = np.array(ladder[1:]) / np.array(ladder[:-1])
    np.testing.assert_allclose(ratios, 2**0.25)
    with pytest.raises(ValueError, match="centre"):
        temperature_ladder(0.0)


def test_objective_scales_each_error_by_its_tolerance_and_drops_empty_bands():
    splits = {"a": {"far_lethal": 0.1, "near_missed": 0.4}, "b": {"far_lethal": 0.3,
              "near_missed": math.nan}}  # fmt: skip
    assert costmap_objective(splits) == pytest.approx(((1 + 2) + 3) / 2)
    assert costmap_objective(splits, (0.2, 0.4)) == pytest.approx(((0.5 + 1) + 1.5) / 2)
    with pytest.raises(ValueError, match="no split"):
        costmap_objective({"a": {"far_lethal": math.nan, "near_missed": math.nan}})


def test_the_fit_trades_the_two_errors_by_their_tolerances(constant_segmenter):
    # one split all free (only far_lethal counts), one all impossible (only near_missed)
    splits = [("free", "camvid", _frames(3)), ("walls", "camvid", _frames(1))]
    ladder = temperature_ladder(1.0, low=0.5, high=4.0, steps_per_doubling=2)
    fit = fit_costmap_temperature(constant_segmenter, splits, temperatures=ladder)
    below = [t for t in ladder if t <= EDGE]
    above = [t for t in ladder if t > EDGE]
    assert fit.temperature == pytest.approx(above[0])  # far_lethal weighs double: soften
    rows = {round(r["temperature"], 6): r for r in fit.table}
    low = rows[round(below[-1], 6)]["splits"]
    assert low["free"]["far_lethal"] == 1.0 and low["walls"]["near_missed"] == 0.0
    assert math.isnan(low["free"]["near_missed"]) and math.isnan(low["walls"]["far_lethal"])
    high = rows[round(above[0], 6)]["splits"]
    assert high["free"]["far_lethal"] == 0.0 and high["walls"]["near_missed"] == 1.0
    assert fit.objective == pytest.approx(5.0 / 2)  # (0 + 1 / 0.2) / 2

    swapped = fit_costmap_temperature(
        constant_segmenter, splits, temperatures=ladder, tolerances=(0.2, 0.1)
    )
    assert swapped.temperature == pytest.approx(ladder[0])  # near_missed weighs double: sharpen


def test_the_fit_rejects_a_dataset_without_a_camera_and_empty_input(constant_segmenter):
    with pytest.raises(ValueError, match="no camera assumption"):
        fit_costmap_temperature(
            constant_segmenter, [("x", "nosuch", _frames(3))], temperatures=[1.0]
        )
    with pytest.raises(ValueError, match="positive"):
        fit_costmap_temperature(
            constant_segmenter, [("x", "camvid", _frames(3))], temperatures=[0.0]
        )
    with pytest.raises(ValueError, match="no frames"):
        fit_costmap_temperature(constant_segmenter, [("x", "camvid", [])], temperatures=[1.0])
