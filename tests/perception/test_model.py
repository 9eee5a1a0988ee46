from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from sevnav.perception.model import (
    SegNet,
    build_segnet,
    conv_flops,
    segnet_channels,
    widen_segnet,
)


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny tensors: one torch thread is as fast, and stays fast on a busy machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _tiny(**kwargs) -> SegNet:
    torch.manual_seed(0)
    return build_segnet(width=0.125, **kwargs)


def test_forward_backward_shape_and_finite_gradients():
    model = _tiny()
    x = torch.rand(2, 1, 64, 64) * 255
    out = model(x)
    assert out.shape == (2, 3, 64, 64)
    out.square().mean().backward()
    grads = [p.grad for p in model.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert any(g.abs().sum() > 0 for g in grads)


def test_parameter_count_width_1_matches_reference():
    # reference §5: 18,819,075 (1 channel, 3 classes); 18,834,654 with 30 classes; +1,152 for RGB
    assert sum(p.numel() for p in build_segnet().parameters()) == 18_819_075
    assert sum(p.numel() for p in build_segnet(num_classes=30).parameters()) == 18_834_654
    assert sum(p.numel() for p in build_segnet(in_channels=3).parameters()) == 18_819_075 + 1_152


def test_twenty_convs_and_dropout_in_the_three_deepest_blocks_each_side():
    model = _tiny()
    assert sum(isinstance(m, nn.Conv2d) for m in model.modules()) == 20
    enc_drop = [any(isinstance(m, nn.Dropout) for m in e.modules()) for e in model.encoders]
    dec_drop = [any(isinstance(m, nn.Dropout) for m in d.modules()) for d in model.decoders]
    assert enc_drop == [False, False, True, True, True]
    assert dec_drop == [True, True, True, False, False]
    assert all(m.p == 0.5 for m in model.modules() if isinstance(m, nn.Dropout))
    assert all(m.bias is not None for m in model.modules() if isinstance(m, nn.Conv2d))


@pytest.mark.parametrize("size", [(60, 90), (33, 47), (32, 32), (95, 64)])
def test_odd_sizes_round_trip_through_unpool(size):
    model = _tiny().eval()
    with torch.no_grad():
        out = model(torch.rand(1, 1, *size) * 255)
    assert out.shape == (1, 3, *size)


@pytest.mark.parametrize("size", [(7, 9), (8, 10), (15, 30)])
def test_unpool_is_max_unpool2d_with_its_gradient(size):
    from sevnav.perception.model import _max_unpool

    x = torch.randn(2, 3, *size, requires_grad=True)
    pooled, indices = torch.nn.functional.max_pool2d(x, 2, 2, return_indices=True)
    ref = torch.nn.functional.max_unpool2d(pooled, indices, (2, 2), (2, 2), output_size=size)
    out = _max_unpool(pooled, indices, size)
    assert torch.equal(out, ref)
    weights = torch.arange(out.numel(), dtype=out.dtype).view_as(out)
    (grad,) = torch.autograd.grad((out * weights).sum(), x, retain_graph=True)
    (ref_grad,) = torch.autograd.grad((ref * weights).sum(), x)
    assert torch.equal(grad, ref_grad) and grad.abs().sum() > 0
    half = pooled.detach().to(torch.bfloat16)
    assert _max_unpool(half, indices, size).dtype == torch.bfloat16


def test_rgb_input_and_channel_mismatch():
    model = _tiny(in_channels=3).eval()
    with torch.no_grad():
        assert model(torch.rand(1, 3, 64, 64)).shape == (1, 3, 64, 64)
    with pytest.raises(ValueError, match=r"expects input \(B, 3, H, W\)"):
        model(torch.rand(1, 1, 64, 64))


def test_too_small_input_raises():
    with pytest.raises(ValueError, match="H, W >= 32"):
        _tiny()(torch.rand(1, 1, 31, 64))


def test_replace_head_keeps_body_and_changes_classes():
    model = _tiny(num_classes=30)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    old_head = model.classifier.weight.detach().clone()
    model.replace_head(3)
    after = model.state_dict()
    assert model.num_classes == 3 and model.classifier.out_channels == 3
    assert model.classifier.in_channels == model.channels[0]
    body = [k for k in before if not k.startswith("classifier.")]
    assert all(torch.equal(before[k], after[k]) for k in body)
    assert model.classifier.weight.shape != old_head.shape
    assert model(torch.rand(1, 1, 64, 64)).shape == (1, 3, 64, 64)
    with pytest.raises(ValueError, match="positive int"):
        model.replace_head(0)


def test_eval_is_deterministic_and_train_dropout_is_not():
    model = _tiny()
    x = torch.rand(1, 1, 64, 64) * 255
    with torch.no_grad():
        model.eval()
        assert torch.equal(model(x), model(x))
        model.train()
        torch.manual_seed(1)
        a = model(x)
        b = model(x)
    assert not torch.equal(a, b)


@pytest.mark.parametrize(
    ("width", "expected"),
    [(1.0, (64, 128, 256, 512, 512)), (0.125, (8, 16, 32, 64, 64)), (0.001, (1, 1, 1, 1, 1))],
)
def test_segnet_channels(width, expected):
    assert segnet_channels(width) == expected


@pytest.mark.parametrize("width", [0.0, -1.0, float("inf"), float("nan")])
def test_bad_width_raises(width):
    with pytest.raises(ValueError, match="width must be a positive finite number"):
        segnet_channels(width)


def test_conv_flops_matches_hook_count():
    model = _tiny().eval()
    counted = []

    def hook(module, _inputs, output):
        h, w = output.shape[-2:]
        counted.append(2 * h * w * module.in_channels * module.out_channels * 9)

    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            m.register_forward_hook(hook)
    with torch.no_grad():
        model(torch.zeros(1, 1, 60, 90))
    assert len(counted) == 20
    assert conv_flops(model, (60, 90)) == sum(counted)


@pytest.mark.parametrize("size", [(64, 96), (33, 47)])
def test_split_forward_equals_the_plain_forward(size):
    model = _tiny().eval()
    x = torch.rand(2, 1, *size) * 255
    with torch.no_grad():
        plain = model(x)
        stem = model.forward_stem(x)
        once = model.forward_tail(stem, copies=1)
        three = model.forward_tail(stem, copies=3)
    assert torch.equal(once, plain)  # the same layers in the same order: bit for bit
    assert three.shape == (6, 3, *size)
    for k in range(3):  # copy-major; batched convolutions may round differently
        torch.testing.assert_close(three[2 * k : 2 * k + 2], plain, rtol=1e-5, atol=1e-5)


def test_stem_stops_at_the_first_dropout():
    model = _tiny()
    stem = model.forward_stem(torch.rand(1, 1, 64, 64) * 255)
    assert len(stem.skips) == 2  # enc1 and enc2 complete; enc3's convs only
    assert stem.features.shape == (1, model.channels[2], 16, 16)
    assert [size for _, size in stem.skips] == [(64, 64), (32, 32)]


def test_forward_tail_rejects_bad_copies():
    model = _tiny().eval()
    stem = model.forward_stem(torch.rand(1, 1, 32, 32) * 255)
    with pytest.raises(ValueError, match="copies must be an int >= 1"):
        model.forward_tail(stem, copies=0)


def test_gray_model_expanded_to_rgb_computes_the_same_function():
    import cv2

    torch.manual_seed(0)
    gray = build_segnet(num_classes=3, width=0.125, in_channels=1).eval()
    rgb = build_segnet(num_classes=3, width=0.125, in_channels=1).eval()
    rgb.load_state_dict(gray.state_dict())
    rgb.expand_gray_to_rgb()
    assert rgb.in_channels == 3
    image = np.random.default_rng(1).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    image[:, :40] = (250, 20, 90)  # a saturated block: colour channels far apart
    gray_image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    with torch.no_grad():
        a = gray(torch.from_numpy(gray_image)[None, None])
        b = rgb(torch.from_numpy(image.astype(np.float32)).permute(2, 0, 1)[None])
    assert (a.argmax(1) == b.argmax(1)).float().mean() > 0.99  # gray rounding only
    torch.testing.assert_close(a, b, atol=0.05, rtol=0.01)
    with pytest.raises(ValueError, match="1-channel"):
        rgb.expand_gray_to_rgb()


def _with_batchnorm_statistics(model: SegNet, seed: int) -> SegNet:
    """``model`` after a few train-mode forwards, so its running statistics are not 0 and 1."""
    generator = torch.Generator().manual_seed(seed)
    model.train()
    with torch.no_grad():
        for _ in range(3):
            model(torch.rand(2, model.in_channels, 64, 96, generator=generator) * 255)
    return model.eval()


def test_widened_model_computes_the_same_function_and_keeps_its_settings():
    torch.manual_seed(0)
    narrow = _with_batchnorm_statistics(build_segnet(3, width=0.125, in_channels=3), seed=1)
    wide = widen_segnet(narrow, 0.25)
    assert wide.channels == (16, 32, 64, 128, 128) and narrow.channels == (8, 16, 32, 64, 64)
    assert (wide.num_classes, wide.in_channels, wide.drop_rate) == (3, 3, 0.5)
    assert not wide.training and wide.width == 0.25
    x = torch.rand(2, 3, 45, 70) * 255  # odd sizes: the unpool indices of the old channels
    with torch.no_grad():
        expected = narrow(x)
        torch.testing.assert_close(wide(x), expected, atol=1e-5, rtol=1e-4)
    assert expected.abs().max() > 0.01  # not a trivially zero function
    assert narrow.channels == (8, 16, 32, 64, 64)  # the input model is untouched


def test_widened_model_can_use_its_new_channels():
    torch.manual_seed(0)
    wide = widen_segnet(build_segnet(3, width=0.125), 0.25).train()
    optimizer = torch.optim.Adam(wide.parameters(), lr=1e-2)
    x = torch.rand(2, 1, 32, 64) * 255
    target = torch.randint(0, 3, (2, 32, 64))
    for _ in range(2):
        optimizer.zero_grad()
        nn.functional.cross_entropy(wide(x), target).backward()
        optimizer.step()
    # the zero kernels from new channels into old ones (and into the classifier) have moved
    assert wide.classifier.weight[:, 8:].abs().max() > 0
    first_decoder_conv = wide.decoders[0].features[0]
    assert first_decoder_conv.weight[:64, 64:].abs().max() > 0


def test_widening_refuses_to_narrow():
    with pytest.raises(ValueError, match="narrows"):
        widen_segnet(build_segnet(3, width=0.25), 0.125)
