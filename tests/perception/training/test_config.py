import math

import pytest

from sevnav.perception.training.config import TrainConfig
from sevnav.perception.training.data import SplitSpec

SPLIT = (SplitSpec("camvid", "root", "train"),)


def _config(**kw):
    return TrainConfig(datasets=SPLIT, out_dir="run", **kw)


def test_constant_schedule_is_the_learning_rate_everywhere():
    cfg = _config(lr=3e-4, epochs=4)
    assert [cfg.lr_at(p) for p in (0.0, 1.5, 4.0)] == [3e-4, 3e-4, 3e-4]


def test_cosine_warms_up_linearly_then_decays_to_the_floor():
    cfg = _config(lr=1e-3, epochs=11, schedule="cosine", warmup_epochs=1.0, min_lr_ratio=0.1)
    assert cfg.lr_at(0.0) == 0.0
    assert cfg.lr_at(0.25) == pytest.approx(2.5e-4)  # a quarter into the warm-up
    assert cfg.lr_at(1.0) == pytest.approx(1e-3)  # the peak, where the decay starts
    assert cfg.lr_at(6.0) == pytest.approx(1e-4 + 0.9e-3 * 0.5)  # half way: the mean
    assert cfg.lr_at(11.0) == pytest.approx(1e-4)  # the floor, min_lr_ratio × lr
    assert cfg.lr_at(20.0) == pytest.approx(1e-4)  # beyond the stage: stays at the floor
    values = [cfg.lr_at(1.0 + 0.5 * k) for k in range(21)]
    assert all(a > b for a, b in zip(values[:-1], values[1:], strict=True))  # decreasing


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"lr": math.inf}, "learning rate"),
        ({"schedule": "step"}, "schedule"),
        ({"weight_decay": -1.0}, "weight_decay"),
        ({"min_lr_ratio": 2.0}, "min_lr_ratio"),
        ({"sord_alpha": 0.0}, "sord_alpha"),
        ({"select": "loss+"}, "select"),
    ],
)
def test_bad_optimisation_settings_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        _config(**kw)


TWO = (SplitSpec("camvid", "root", "train"), SplitSpec("ycor", "root", "train"))


def test_draws_split_every_batch_in_proportion():
    cfg = TrainConfig(datasets=TWO, out_dir="run", draws=(1, 3), batch_size=8)
    assert cfg.samples_per_source == (2, 6)
    assert cfg.to_json()["draws"] == [1, 3]
    default = TrainConfig(datasets=TWO, out_dir="run", draws=(1, 3))
    assert default.effective_batch_size == 4 and default.samples_per_source == (1, 3)


def test_no_draws_mean_one_of_each_as_in_the_paper():
    cfg = TrainConfig(datasets=TWO, out_dir="run", batch_size=6)
    assert cfg.draws == (1, 1) and cfg.samples_per_source == (3, 3)
    assert TrainConfig(datasets=TWO, out_dir="run").effective_batch_size == 2


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"draws": (1,)}, "for each of the 2 training datasets"),
        ({"draws": (1, 0)}, "positive integer"),
        ({"draws": (1, 2), "batch_size": 4}, "multiple of the draws' sum 3"),
        ({"batch_size": 3}, "multiple of the 2 training datasets"),
    ],
)
def test_bad_draws_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        TrainConfig(datasets=TWO, out_dir="run", **kw)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"width": 1000.0}, r"width must be in \[0.001, 8\], got 1000.0"),
        ({"width": 0.0}, r"width must be in \[0.001, 8\]"),
        ({"width": math.nan}, r"width must be in"),
        ({"input_size": (100000, 100000)}, r"at most 4096 px, got \(100000, 100000\)"),
        ({"input_size": (240, 4097)}, "at most 4096 px"),
        ({"input_size": (16, 480)}, "at least 32 px"),
    ],
)
def test_model_size_is_bounded_before_any_tensor_exists(kw, message):
    with pytest.raises(ValueError, match=message):
        _config(**kw)
    assert _config(width=8.0, input_size=(4096, 32)).width == 8.0  # the bounds are inclusive
