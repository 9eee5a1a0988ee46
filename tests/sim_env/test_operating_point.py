import math

import numpy as np
import pytest
import torch

from sevnav.perception.datasets import Frame
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter
from sevnav.sim_env.operating_point import (
    SELECTION_TEMPERATURES,
    CostmapObjectiveScorer,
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


def _constant_logits(shape=(120, 160)) -> np.ndarray:
    return np.broadcast_to(np.array([1.0, 0.0, 0.0], np.float32)[:, None, None], (3, *shape))


def test_the_scorer_agrees_with_the_fit_on_the_same_logits(constant_segmenter):
    splits = [("free", "camvid", _frames(3, 2)), ("walls", "camvid", _frames(1))]
    ladder = temperature_ladder(1.0, low=0.5, high=4.0, steps_per_doubling=2)
    fit = fit_costmap_temperature(constant_segmenter, splits, temperatures=ladder)
    scorer = CostmapObjectiveScorer(temperatures=ladder)
    for label, dataset, frames in splits:
        for frame in frames:
            scorer.update(label, dataset, frame.levels, _constant_logits())
    result = scorer.compute()
    assert result["temperature"] == pytest.approx(fit.temperature)
    assert result["objective"] == pytest.approx(fit.objective)
    best = next(r for r in fit.table if r["temperature"] == pytest.approx(fit.temperature))
    assert result["splits"]["free"] == {"far_lethal": 0.0, "near_missed": None}  # JSON-ready
    assert result["splits"]["walls"]["near_missed"] == best["splits"]["walls"]["near_missed"]
    assert [r["temperature"] for r in result["ladder"]] == pytest.approx(ladder)
    for mine, theirs in zip(result["ladder"], fit.table, strict=True):
        assert mine["objective"] == pytest.approx(theirs["objective"])


def test_the_scorer_sharpens_when_misses_weigh_more_and_forgets_on_reset():
    scorer = CostmapObjectiveScorer(temperatures=(0.5, 1.0, 2.0), tolerances=(0.2, 0.1))
    walls = np.full((120, 160), 1, np.uint8)
    scorer.update("walls", "camvid", walls, _constant_logits())
    scorer.update("free", "camvid", np.full((120, 160), 3, np.uint8), _constant_logits())
    result = scorer.compute()
    assert result["temperature"] == 0.5  # lethal everywhere: no miss, every free cell lost
    assert result["objective"] == pytest.approx((1 / 0.2 + 0) / 2)
    scorer.reset()
    with pytest.raises(ValueError, match="at least one validated frame"):
        scorer.compute()
    scorer.update("walls", "camvid", walls, _constant_logits())
    assert scorer.compute()["splits"].keys() == {"walls"}


def test_the_scorer_refuses_uncovered_datasets_and_mismatched_shapes():
    scorer = CostmapObjectiveScorer()
    assert scorer.temperatures == sorted(SELECTION_TEMPERATURES)
    assert scorer.covers("ycor") and not scorer.covers("nosuch")
    levels = np.full((120, 160), 3, np.uint8)
    with pytest.raises(ValueError, match="no camera assumption"):
        scorer.update("x", "nosuch", levels, _constant_logits())
    with pytest.raises(ValueError, match=r"\(3, h, w\)"):
        scorer.update("x", "camvid", levels, _constant_logits((60, 80)))
    with pytest.raises(ValueError, match="positive"):
        CostmapObjectiveScorer(temperatures=(0.0,))
    with pytest.raises(ValueError, match="tolerances"):
        CostmapObjectiveScorer(tolerances=(0.0, 0.2))
