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
