import pytest
import torch
import torch.nn.functional as F

from sevnav.perception.mc_dropout import SampledDropout, SharedUnpool, dropout_index
from sevnav.perception.model import build_segnet


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_the_model_uses_sampled_dropout():
    model = build_segnet(width=0.125)
    drops = [m for m in model.modules() if isinstance(m, torch.nn.Dropout)]
    assert len(drops) == 6 and all(isinstance(m, SampledDropout) for m in drops)
    assert dropout_index(model.encoders[2].features) == len(model.encoders[2].features) - 1


@pytest.mark.parametrize(("batch", "size"), [(1, (6, 8)), (2, (7, 9)), (3, (5, 4))])
def test_shared_unpool_equals_max_unpool_of_repeated_indices(batch, size):
    torch.manual_seed(1)
    pre = torch.randn(batch, 4, *size)
    _, indices = F.max_pool2d(pre, 2, 2, return_indices=True)
    x = torch.randn(3 * batch, 4, size[0] // 2, size[1] // 2)  # 3 copies, copy-major
    expected = F.max_unpool2d(x, indices.repeat(3, 1, 1, 1), 2, 2, output_size=size)
    assert torch.equal(SharedUnpool(indices, size, 3)(x), expected)


def test_sampled_dropout_at_inference_keeps_half_and_doubles():
    drop = SampledDropout(0.5).train()
    x = (torch.rand(4, 8, 30, 20) + 1.0).contiguous(memory_format=torch.channels_last)
    with torch.inference_mode():
        torch.manual_seed(5)
        a = drop(x)
        torch.manual_seed(5)
        b = drop(x)
        c = drop(x)
    kept = a != 0
    assert torch.equal(a[kept], 2 * x[kept])
    assert abs(kept.float().mean().item() - 0.5) < 0.01  # 19,200 fair coins
    assert torch.equal(a, b) and not torch.equal(a, c)  # torch's generator decides
    assert a.is_contiguous(memory_format=torch.channels_last)
    # per-channel masks are not correlated with the layout: every channel keeps about half
    per_channel = kept.float().mean(dim=(0, 2, 3))
    assert per_channel.min() > 0.4 and per_channel.max() < 0.6


def test_sampled_dropout_is_torch_dropout_with_autograd_and_in_eval():
    drop = SampledDropout(0.5).train()
    x = torch.rand(3, 5, requires_grad=True)
    y = drop(x)
    y.sum().backward()
    assert torch.equal(x.grad, (y != 0).float() * 2)
    assert torch.equal(drop.eval()(x), x)
