from __future__ import annotations

import cv2
import numpy as np
import pytest

from sevnav.perception.training.augment import apply_transform, train_transform, val_transform

SEEDS = range(24)


def _frame(height: int = 90, width: int = 160) -> tuple[np.ndarray, np.ndarray]:
    """Left half dark with level 1, right half bright with level 3, a void blob at the top."""
    image = np.zeros((height, width, 3), np.uint8)
    image[:, : width // 2] = (40, 30, 20)
    image[:, width // 2 :] = (220, 230, 210)
    levels = np.full((height, width), 1, np.uint8)
    levels[:, width // 2 :] = 3
    levels[: height // 4, width // 3 : width // 2] = 0
    return image, levels


@pytest.mark.parametrize(("rgb", "size"), [(False, (48, 96)), (True, (64, 80))])
def test_train_output_shapes_and_dtypes(rgb, size):
    image, levels = _frame()
    transform = train_transform(input_size=size, rgb=rgb)
    for seed in range(4):
        out_image, out_mask = apply_transform(transform, image, levels, seed=seed)
        assert out_image.shape == (size + (3,) if rgb else size)
        assert out_image.dtype == np.uint8
        assert out_mask.shape == size
        assert out_mask.dtype == np.uint8


def test_train_never_introduces_unknown_level_values():
    image, levels = _frame()
    transform = train_transform(input_size=(48, 96), void=0)
    for seed in SEEDS:
        _, mask = apply_transform(transform, image, levels, seed=seed)
        assert set(np.unique(mask)) <= {0, 1, 3}


@pytest.mark.parametrize(("label", "void"), [(0, 255), (3, 0)])
def test_train_pads_masks_with_void_never_a_real_class(label, void):
    # class 0 is a real class in class maps (e.g. BDD road): padding must not produce it.
    image = np.full((90, 160, 3), 200, np.uint8)
    mask = np.full(image.shape[:2], label, np.uint8)
    transform = train_transform(input_size=(48, 96), void=void)
    padded_values = []
    for seed in SEEDS:
        out_image, out_mask = apply_transform(transform, image, mask, seed=seed)
        assert set(np.unique(out_mask)) <= {label, void}
        padded_values.append(out_image[out_mask == void])
    padded = np.concatenate(padded_values)
    assert padded.size > 100, "too little padding in the tested seeds to detect a wrong fill"
    # padded pixels are black in the image too (image fill 0); only boundary pixels blend
    assert (padded < 100).mean() > 0.8


def test_train_moves_image_and_mask_together():
    image, levels = _frame()
    transform = train_transform(input_size=(48, 96))
    flipped_seen = False
    for seed in SEEDS:
        out_image, out_mask = apply_transform(transform, image, levels, seed=seed)
        dark = out_image[out_mask == 1].astype(float)
        bright = out_image[out_mask == 3].astype(float)
        assert np.median(dark) + 60 < np.median(bright)
        left = out_mask[:, :10]
        flipped_seen |= bool((left == 3).mean() > 0.5)
    assert flipped_seen, "HorizontalFlip never fired in the tested seeds"


def test_train_is_reproducible_per_seed_and_varies_across_seeds():
    image, levels = _frame()
    transform = train_transform(input_size=(48, 96))
    a = apply_transform(transform, image, levels, seed=5)
    b = apply_transform(train_transform(input_size=(48, 96)), image, levels, seed=5)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    others = [apply_transform(transform, image, levels, seed=s)[0] for s in range(6, 12)]
    assert any(not np.array_equal(a[0], o) for o in others)


def test_val_is_plain_resize_and_gray():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (50, 70, 3), dtype=np.uint8)
    mask = rng.integers(0, 4, (50, 70), dtype=np.uint8)
    out_image, out_mask = apply_transform(val_transform(input_size=(30, 40)), image, mask)
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    assert np.array_equal(out_image, cv2.resize(gray, (40, 30), interpolation=cv2.INTER_LINEAR))
    assert np.array_equal(out_mask, cv2.resize(mask, (40, 30), interpolation=cv2.INTER_NEAREST))
    rgb_image, _ = apply_transform(val_transform(input_size=(30, 40), rgb=True), image, mask)
    assert np.array_equal(rgb_image, cv2.resize(image, (40, 30), interpolation=cv2.INTER_LINEAR))


def test_bad_inputs_raise_value_error():
    image, levels = _frame()
    with pytest.raises(ValueError, match="input_size"):
        train_transform(input_size=(4, 96))
    with pytest.raises(ValueError, match="void"):
        train_transform(void=300)
    with pytest.raises(ValueError, match="image must be"):
        apply_transform(val_transform(), image[:, :, 0], levels)
    with pytest.raises(ValueError, match="mask must be"):
        apply_transform(val_transform(), image, levels[:10])
