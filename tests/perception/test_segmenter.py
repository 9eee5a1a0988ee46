from __future__ import annotations

import copy
import functools
import importlib.resources

import cv2
import numpy as np
import pytest
import torch

from sevnav.perception import model_files, torch_backend
from sevnav.perception.checkpoint import save_model
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Driveability, Segmenter
from sevnav.perception.training.sord import driveability_loss

SIZE = (64, 64)


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny tensors: one torch thread is as fast, and stays fast on a busy machine.

    Segmenter.load also configures the process's threads; restoring keeps other tests unaffected.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _image(shape, seed: int = 0) -> np.ndarray:
    """Smooth blobs: a 6×6 random image upsampled; RGB channels differ."""
    rng = np.random.default_rng(seed)
    base = cv2.resize(rng.integers(0, 256, (6, 6), dtype=np.uint8), (shape[1], shape[0]))
    img = base if len(shape) == 2 else np.stack([base, base[::-1], 255 - base], axis=-1)
    return np.ascontiguousarray(img)


@functools.cache
def _fitted_gray_model():
    """A tiny SegNet fitted (20 steps, 32×32) to 'level = brightness band', so argmax varies."""
    torch.manual_seed(0)
    model = build_segnet(width=0.125)
    opt = torch.optim.Adam(model.parameters(), 1e-2)
    for step in range(20):
        x = torch.stack([torch.from_numpy(_image((32, 32), 4 * step + k)) for k in range(4)])
        x = x.float()[:, None]
        target = (x[:, 0] >= 85).long() + (x[:, 0] >= 170).long()
        loss = driveability_loss(model(x), target, soft=False)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return model.eval()


def _model(in_channels: int = 1):
    if in_channels == 1:
        return copy.deepcopy(_fitted_gray_model())
    torch.manual_seed(0)
    model = build_segnet(width=0.125, in_channels=in_channels)
    with torch.no_grad():  # BN statistics from data rather than the defaults
        model.train()
        model(torch.rand(4, in_channels, *SIZE) * 255)
    return model.eval()


def _segmenter(in_channels: int = 1, **kwargs) -> Segmenter:
    return Segmenter.from_model(_model(in_channels), SIZE, bf16=False, **kwargs)


def _check_result(d: Driveability, size) -> None:
    assert d.probs.shape == (3, *size) and d.probs.dtype == np.float32
    assert d.levels.shape == size and d.levels.dtype == np.uint8
    assert d.expected.shape == size and d.expected.dtype == np.float32
    np.testing.assert_allclose(d.probs.sum(axis=0), 1.0, atol=1e-5)
    assert d.probs.min() >= 0.0
    np.testing.assert_array_equal(d.levels, d.probs.argmax(axis=0) + 1)
    assert d.expected.min() >= 1.0 and d.expected.max() <= 3.0
    np.testing.assert_allclose(
        d.expected, np.tensordot([1.0, 2.0, 3.0], d.probs, axes=(0, 0)), atol=1e-5
    )


@pytest.mark.parametrize("shape", [(37, 53), (81, 45, 3), (5, 7), (64, 64, 3)])
def test_predict_returns_results_at_the_input_size(shape):
    d = _segmenter().predict(_image(shape))
    _check_result(d, shape[:2])
    assert d.variance is None


@pytest.mark.parametrize("shape", [(64, 64), (37, 53, 3)])
def test_predictions_vary_across_the_image(shape):
    d = _segmenter().predict(_image(shape, 99))
    assert set(np.unique(d.levels)) == {1, 2, 3}


def test_rgb_is_converted_with_opencv_luma():
    seg = _segmenter()
    rgb = _image((50, 70, 3))
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    np.testing.assert_array_equal(seg.predict(rgb).probs, seg.predict(gray).probs)


def test_three_channel_model_accepts_gray_and_rgb():
    seg = _segmenter(in_channels=3)
    assert seg.in_channels == 3
    _check_result(seg.predict(_image((40, 90))), (40, 90))
    _check_result(seg.predict(_image((40, 90, 3))), (40, 90))


def test_at_the_input_size_probs_are_the_softmax_of_the_model():
    # The reference runs in the Segmenter's own memory layout: max-pooling picks among tied
    # maxima by layout-dependent order (plateaus of a smooth image give exact ties), and the
    # unpooling then places values elsewhere, so NCHW vs channels_last may differ by far more
    # than rounding on a random model, whatever the torch release.
    model = _model().to(memory_format=torch.channels_last)
    seg = Segmenter.from_model(model, SIZE, bf16=False)
    img = _image(SIZE)
    x = torch.from_numpy(img).float()[None, None].contiguous(memory_format=torch.channels_last)
    with torch.no_grad():
        ref = torch.softmax(model(x), dim=1)[0]
    np.testing.assert_allclose(seg.predict(img).probs, ref.numpy(), atol=1e-5)


def test_resizing_follows_opencv_bilinear():
    seg = _segmenter()
    img = _image((48, 100))
    small = cv2.resize(img, (SIZE[1], SIZE[0]), interpolation=cv2.INTER_LINEAR)
    p_small = seg.predict(small).probs
    back = cv2.resize(p_small.transpose(1, 2, 0), (100, 48), interpolation=cv2.INTER_LINEAR)
    back = back / back.sum(axis=-1, keepdims=True)
    np.testing.assert_allclose(seg.predict(img).probs, back.transpose(2, 0, 1), atol=1e-6)


def test_mc_dropout_variance_and_no_side_effects():
    seg = _segmenter()
    img = _image((30, 41, 3))
    before = seg.predict(img)
    torch.manual_seed(0)
    d = seg.predict(img, samples=4)
    _check_result(d, (30, 41))
    assert d.variance is not None and d.variance.shape == (3, 30, 41)
    assert d.variance.dtype == np.float32
    assert d.variance.min() >= 0.0 and d.variance.max() > 0.0
    assert not np.allclose(d.probs, before.probs)
    assert not any(m.training for m in seg.model.modules())
    np.testing.assert_array_equal(seg.predict(img).probs, before.probs)


def test_mc_dropout_is_reproducible_with_the_torch_seed():
    seg = _segmenter()
    img = _image((30, 41))
    torch.manual_seed(3)
    a = seg.predict(img, samples=3)
    torch.manual_seed(3)
    b = seg.predict(img, samples=3)
    np.testing.assert_array_equal(a.probs, b.probs)
    np.testing.assert_array_equal(a.variance, b.variance)


def _without_dropout(seg: Segmenter) -> Segmenter:
    for m in seg.model.modules():
        if isinstance(m, torch.nn.Dropout):
            m.p = 0.0
    return seg


def test_mc_dropout_without_dropout_equals_one_pass_with_zero_variance(monkeypatch):
    # p = 0: every sample is the deterministic pass, so the batched copies, their grouping and
    # the copy-major order are checked exactly (up to float rounding of batched convolutions).
    seg = _without_dropout(_segmenter())
    monkeypatch.setattr(torch_backend, "_MC_BATCH", 2)  # 2 images: one copy per forward
    images = [_image((30, 41, 3)), _image((50, 37), seed=1)]
    plain = seg.predict_batch(images)
    sampled = seg.predict_batch(images, samples=3)
    for p, s in zip(plain, sampled, strict=True):
        np.testing.assert_allclose(s.probs, p.probs, atol=1e-5)
        assert s.variance is not None and s.variance.max() < 1e-9
        assert s.std is not None and s.std.shape == s.probs.shape


def test_driveability_std_is_the_square_root_of_the_variance():
    seg = _segmenter()
    torch.manual_seed(1)
    d = seg.predict(_image((30, 41)), samples=4)
    assert d.std is not None and d.std.dtype == np.float32
    np.testing.assert_allclose(d.std**2, d.variance, rtol=1e-5, atol=1e-12)
    assert seg.predict(_image((30, 41))).std is None


def test_predict_restores_a_model_left_in_train_mode():
    model = _model()
    seg = Segmenter.from_model(model, SIZE, bf16=False)
    img = _image((50, 50))
    expected = seg.predict(img).probs
    model.train()
    np.testing.assert_array_equal(seg.predict(img).probs, expected)  # ran in eval mode
    assert all(m.training for m in model.modules())  # and left as it was


def _noise(shape, seed: int) -> np.ndarray:
    """Pixel noise: no two 3×3 patches alike, so no max-pool window holds a tie."""
    return np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)


def test_predict_batch_equals_single_predictions():
    # Noise, not smooth blobs: in flat regions the first convolution's outputs tie exactly,
    # and oneDNN sums in a batch-size-dependent order on some CPUs, which breaks those ties
    # (and so the max-pool indices the decoder unpools with) differently in a batch.
    seg = _segmenter(batch_size=2)
    images = [_noise((97, 53), 1), _noise((64, 64, 3), 2), _noise((70, 190), 3)]
    batch = seg.predict_batch(images)
    assert len(batch) == 3
    for im, d in zip(images, batch, strict=True):
        np.testing.assert_allclose(d.probs, seg.predict(im).probs, atol=1e-5)
    assert seg.predict_batch([]) == []


def test_bf16_autocast_gives_valid_probabilities():
    seg = Segmenter.from_model(_model(), SIZE, bf16=True)
    assert seg.bf16
    _check_result(seg.predict(_image((40, 40))), (40, 40))


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((8, 8), np.float32), "must be uint8"),
        (np.zeros((8, 8, 4), np.uint8), r"must be \(H, W, 3\) RGB or \(H, W\) gray"),
        (np.zeros((8,), np.uint8), r"must be \(H, W, 3\) RGB or \(H, W\) gray"),
        (np.zeros((0, 8), np.uint8), "is empty"),
        ([[0, 1], [2, 3]], "must be a numpy array"),
    ],
)
def test_bad_images_raise(image, match):
    with pytest.raises(ValueError, match=match):
        _segmenter().predict(image)


def test_bad_image_in_a_batch_is_named_by_index():
    good = _image((10, 10))
    with pytest.raises(ValueError, match="image 1 must be uint8"):
        _segmenter().predict_batch([good, good.astype(np.float64)])


def test_negative_samples_raise():
    with pytest.raises(ValueError, match="samples must be an int >= 0"):
        _segmenter().predict(_image((10, 10)), samples=-1)


def test_only_three_class_models():
    with pytest.raises(ValueError, match="3-class SegNet"):
        Segmenter.from_model(build_segnet(num_classes=30, width=0.125), SIZE)


def test_load_reads_input_size_and_weights_from_the_file(tmp_path):
    model = _model()
    path = save_model(tmp_path / "m.pt", model, input_size=(32, 96))
    seg = Segmenter.load(path, bf16=False)
    assert seg.input_size == (32, 96)
    assert not seg.model.training
    ref = Segmenter.from_model(model, (32, 96), bf16=False)
    img = _image((45, 77, 3))
    np.testing.assert_allclose(seg.predict(img).probs, ref.predict(img).probs, atol=1e-6)


def test_load_missing_file_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="model file not found"):
        Segmenter.load(tmp_path / "absent.pt")


@pytest.mark.parametrize("backend", ["onnxruntime", "torch"])
def test_load_without_bundled_weights_raises(monkeypatch, backend):
    names = {"onnxruntime": "not-installed.onnx", "torch": "not-installed.pt"}
    monkeypatch.setattr(model_files, "_BUNDLED_NAMES", names)
    with pytest.raises(FileNotFoundError, match="no bundled model is installed"):
        Segmenter.load(backend=backend)


def test_load_default_follows_what_is_installed():
    bundled = importlib.resources.files("sevnav.perception") / "weights"
    if (bundled / "default.onnx").is_file():
        assert Segmenter.load().backend == "onnxruntime"
    else:
        with pytest.raises(FileNotFoundError, match="pass a weights file"):
            Segmenter.load()


def test_temperature_sharpens_probs_but_keeps_levels(tmp_path):
    at_input_size = _image((*SIZE, 3), seed=3)
    plain = Segmenter.from_model(_model(), SIZE, bf16=False).predict(at_input_size)
    sharp = Segmenter.from_model(_model(), SIZE, bf16=False, temperature=0.2).predict(at_input_size)
    assert np.array_equal(plain.levels, sharp.levels)  # exact at the model's input size
    image = _image((48, 80, 3), seed=3)
    resized = [
        Segmenter.from_model(_model(), SIZE, bf16=False, temperature=t).predict(image).levels
        for t in (1.0, 0.2)
    ]
    assert (resized[0] == resized[1]).mean() > 0.97  # resizing back moves a few boundary pixels
    assert sharp.probs.max(axis=0).mean() > plain.probs.max(axis=0).mean()
    sharp = Segmenter.from_model(_model(), SIZE, bf16=False, temperature=0.2).predict(image)
    path = save_model(tmp_path / "m.pt", _model(), input_size=SIZE, meta={"temperature": 0.2})
    loaded = Segmenter.load(path, bf16=False)
    assert loaded.temperature == pytest.approx(0.2)
    assert np.allclose(loaded.predict(image).probs, sharp.probs, atol=1e-5)
    with pytest.raises(ValueError, match="temperature"):
        Segmenter.from_model(_model(), SIZE, temperature=0.0)


def test_logits_are_raw_at_input_size():
    seg = Segmenter.from_model(_model(), SIZE, bf16=False, temperature=0.5)
    z = seg.logits(_image((48, 80)))
    assert z.shape == (3, *SIZE) and z.dtype == np.float32
    probs = torch.softmax(torch.from_numpy(z) / 0.5, dim=0).numpy()
    with torch.inference_mode():
        x = torch.from_numpy(cv2.resize(_image((48, 80)), SIZE[::-1])[None, None]).float()
        expected = torch.softmax(seg.model(x)[0] / 0.5, dim=0).numpy()
    assert np.allclose(probs, expected, atol=1e-4)


# -- the library leaves the process and the caller's model alone (issue 10) --------------------


def test_load_changes_neither_threads_nor_malloc(tmp_path, monkeypatch):
    path = save_model(tmp_path / "m.pt", _model(), input_size=SIZE)
    torch.set_num_threads(1)

    def forbidden(*args, **kwargs):
        raise AssertionError("Segmenter.load touched process-wide state")

    from sevnav.perception import runtime

    monkeypatch.setattr(torch, "set_num_threads", forbidden)
    monkeypatch.setattr(runtime, "tune_malloc", forbidden)
    monkeypatch.setattr(runtime.ctypes, "CDLL", forbidden)  # mallopt goes through ctypes
    monkeypatch.setattr(runtime, "configure_runtime", forbidden)
    seg = Segmenter.load(path)
    assert torch.get_num_threads() == 1
    assert seg.predict(_image((40, 56))).levels.shape == (40, 56)


def test_constructor_does_not_convert_the_callers_model():
    model = _model()
    before = {name: (p.data_ptr(), p.stride(), p.detach().clone()) for name, p in
              model.named_parameters()}  # fmt: skip
    seg = Segmenter.from_model(model, SIZE, bf16=False)
    for name, p in model.named_parameters():
        ptr, stride, value = before[name]
        assert (p.data_ptr(), p.stride()) == (ptr, stride), name
        assert torch.equal(p.detach(), value), name
        if p.dim() == 4 and p.shape[1] > 1 and p.shape[-1] > 1:
            assert p.is_contiguous() and not p.is_contiguous(memory_format=torch.channels_last)
    assert seg.model is not model
    conv = next(p for p in seg.model.parameters() if p.dim() == 4 and p.shape[1] > 1)
    assert conv.is_contiguous(memory_format=torch.channels_last)
    # the private copy computes what the caller's model does
    image = _image((48, 72))
    with torch.no_grad():
        ref = model.eval()(torch.from_numpy(seg._prepare(image)[None]).float())[0].numpy()
    np.testing.assert_allclose(seg.logits(image), ref, rtol=1e-4, atol=1e-4)


def test_a_channels_last_model_is_shared_not_copied():
    model = _model().to(memory_format=torch.channels_last)
    assert Segmenter.from_model(model, SIZE, bf16=False).model is model


def test_from_logits_gives_what_predict_gives_at_any_temperature():
    image = _image((90, 120, 3), seed=7)  # not the input size: the result is resized back
    seg = _segmenter(temperature=0.3)
    logits = seg.logits(image)
    same = seg.from_logits(logits, image.shape[:2])
    direct = seg.predict(image)
    np.testing.assert_allclose(same.probs, direct.probs, atol=1e-6)
    np.testing.assert_array_equal(same.levels, direct.levels)
    softer = seg.from_logits(logits, image.shape[:2], temperature=0.9)
    reference = _segmenter(temperature=0.9).predict(image)
    np.testing.assert_allclose(softer.probs, reference.probs, atol=1e-6)
    assert softer.probs[0].max() < same.probs[0].max()  # softer: less certain everywhere
    assert seg.temperature == 0.3  # the segmenter is unchanged


@pytest.mark.parametrize(
    ("logits_shape", "size", "temperature", "message"),
    [
        ((3, 32, 32), (10, 10), None, "logits must have shape"),
        ((3, *SIZE), (0, 10), None, "image_size"),
        ((3, *SIZE), (10, 10), 0.0, "temperature"),
    ],
)
def test_from_logits_rejects_bad_input(logits_shape, size, temperature, message):
    with pytest.raises(ValueError, match=message):
        _segmenter().from_logits(np.zeros(logits_shape, np.float32), size, temperature)
