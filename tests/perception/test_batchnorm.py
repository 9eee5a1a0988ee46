from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from sevnav.errors import InputError
from sevnav.perception.batchnorm import (
    interleave,
    reestimate_batchnorm,
    reestimate_batchnorm_stats,
)
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter


class _ConvNormDrop(nn.Module):
    """conv → BN → dropout → conv → BN: the second BN sees the dropout's output."""

    def __init__(self) -> None:
        super().__init__()
        self.conv1, self.bn1 = nn.Conv2d(2, 3, 1), nn.BatchNorm2d(3)
        self.drop = nn.Dropout(0.5)
        self.conv2, self.bn2 = nn.Conv2d(3, 3, 1), nn.BatchNorm2d(3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.bn2(self.conv2(self.drop(self.bn1(self.conv1(x)))))


def _batches(n: int, seed: int = 0) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return [torch.randn(4, 2, 5, 6, generator=g) * 3 + 1 for _ in range(n)]


def test_running_stats_become_the_average_over_the_batches_with_dropout_off():
    torch.manual_seed(0)
    model = _ConvNormDrop()
    batches = _batches(5)
    assert reestimate_batchnorm_stats(model, batches) == 5
    # the inputs each BN saw, recomputed by hand with dropout off
    with torch.no_grad():
        a = [model.conv1(x) for x in batches]
        mean1 = torch.stack([t.mean(dim=(0, 2, 3)) for t in a]).mean(0)
        var1 = torch.stack([t.var(dim=(0, 2, 3), unbiased=True) for t in a]).mean(0)
        b = [
            model.conv2((t - t.mean(dim=(0, 2, 3), keepdim=True))
            / torch.sqrt(t.var(dim=(0, 2, 3), unbiased=False, keepdim=True) + model.bn1.eps)
            * model.bn1.weight[None, :, None, None] + model.bn1.bias[None, :, None, None])
            for t in a
        ]  # fmt: skip
        mean2 = torch.stack([t.mean(dim=(0, 2, 3)) for t in b]).mean(0)
    torch.testing.assert_close(model.bn1.running_mean, mean1, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(model.bn1.running_var, var1, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(model.bn2.running_mean, mean2, rtol=1e-4, atol=1e-5)


def test_weights_modes_and_momentum_are_left_as_they_were():
    torch.manual_seed(0)
    model = _ConvNormDrop()
    model.train()
    model.drop.eval()  # an unusual mix of modes, kept as it is
    weights = {k: v.clone() for k, v in model.state_dict().items() if "running" not in k}
    reestimate_batchnorm_stats(model, _batches(2))
    assert model.training and model.bn1.training and not model.drop.training
    assert model.bn1.momentum == 0.1 and model.bn2.momentum == 0.1
    for k, v in weights.items():
        if "num_batches" not in k:
            torch.testing.assert_close(model.state_dict()[k], v, rtol=0, atol=0)


def test_it_is_deterministic_although_the_model_has_dropout():
    torch.manual_seed(0)
    a, b = _ConvNormDrop(), _ConvNormDrop()
    b.load_state_dict(a.state_dict())
    reestimate_batchnorm_stats(a, _batches(3))
    torch.manual_seed(123)  # a different dropout stream: dropout is off, so it cannot matter
    reestimate_batchnorm_stats(b, _batches(3))
    torch.testing.assert_close(a.bn2.running_var, b.bn2.running_var, rtol=0, atol=0)


def test_no_batches_or_no_batchnorm_is_refused_and_changes_nothing():
    model = _ConvNormDrop()
    before = model.bn1.running_mean.clone()
    with pytest.raises(InputError, match="no frames"):
        reestimate_batchnorm_stats(model, [])
    torch.testing.assert_close(model.bn1.running_mean, before, rtol=0, atol=0)
    with pytest.raises(InputError, match="no BatchNorm"):
        reestimate_batchnorm_stats(nn.Conv2d(1, 1, 1), _batches(1))


def test_segnet_frames_are_prepared_as_predict_prepares_them():
    torch.manual_seed(0)
    seg = Segmenter.from_model(build_segnet(3, width=0.125, in_channels=3), (32, 64), bf16=False)
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (40 + i, 70, 3), dtype=np.uint8) for i in range(5)]
    assert reestimate_batchnorm(seg, iter(images), batch_size=2) == 5
    norms = [m for m in seg.model.modules() if isinstance(m, nn.BatchNorm2d)]
    x = torch.from_numpy(np.stack([seg._prepare(im) for im in images])).float()
    with torch.no_grad():
        conv = next(m for m in seg.model.modules() if isinstance(m, nn.Conv2d))
        out = conv(x)
    # the first BN sees the first conv's output: its mean is the average of 3 batch means
    chunks = [out[0:2], out[2:4], out[4:5]]
    expected = torch.stack([c.mean(dim=(0, 2, 3)) for c in chunks]).mean(0)
    torch.testing.assert_close(norms[0].running_mean, expected, rtol=1e-4, atol=1e-4)
    with pytest.raises(InputError, match="batch_size"):
        reestimate_batchnorm(seg, images, batch_size=0)


def test_interleave_takes_items_in_turn():
    assert list(interleave([1, 2, 3], [], [10])) == [1, 10, 2, 3]
    assert list(interleave()) == []
