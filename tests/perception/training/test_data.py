from __future__ import annotations

import numpy as np
import pytest
import torch

from sevnav.perception.datasets import Frame
from sevnav.perception.training.data import (
    BalancedBatchSampler,
    SegmentationSamples,
    SplitSpec,
    holdout_mask,
    parse_dataset_specs,
    sequential_batches,
)


def test_split_spec_parses_roots_with_colons_and_lists():
    specs = parse_dataset_specs(["camvid:/data/a:b/camvid:train,ycor:rel/yamaha:valid", "x:r:s"])
    assert specs == (
        SplitSpec("camvid", "/data/a:b/camvid", "train"),
        SplitSpec("ycor", "rel/yamaha", "valid"),
        SplitSpec("x", "r", "s"),
    )
    assert str(specs[0]) == "camvid:/data/a:b/camvid:train"


@pytest.mark.parametrize("text", ["camvid", "camvid:root", ":root:train", "camvid:root:"])
def test_split_spec_rejects_malformed(text):
    with pytest.raises(ValueError, match="NAME:ROOT:SPLIT"):
        SplitSpec.parse(text)


def test_split_spec_rejects_duplicates():
    with pytest.raises(ValueError, match="more than once"):
        parse_dataset_specs(["a:r:s", "a:r:s"])


def test_holdout_is_stable_order_independent_and_salted():
    names = [f"frame{i:04d}" for i in range(2000)]
    mask = holdout_mask(names, 0.1, salt="camvid:train")
    assert 0.08 < mask.mean() < 0.12
    reordered = holdout_mask(names[::-1], 0.1, salt="camvid:train")[::-1]
    assert np.array_equal(mask, reordered)
    other = holdout_mask(names, 0.1, salt="ycor:train")
    assert not np.array_equal(mask, other)
    assert not holdout_mask(names, 0.0, salt="s").any()
    larger = holdout_mask(names, 0.3, salt="camvid:train")
    assert (larger | ~mask).all(), "a larger fraction keeps every frame of a smaller one"
    with pytest.raises(ValueError, match="fraction"):
        holdout_mask(names, 1.0, salt="s")


def _keys(sampler):
    return [key for batch in sampler for key in batch]


@pytest.mark.parametrize("per_source", [1, 2])
def test_balanced_batches_have_equal_counts_per_source(per_source):
    sizes = [5, 9, 13]
    sampler = BalancedBatchSampler(sizes, per_source=per_source, seed=3)
    batches = list(sampler)
    assert len(batches) == len(sampler) == 5 // per_source  # the smallest source decides
    for batch in batches:
        counts = np.bincount([s for s, _, _ in batch], minlength=3)
        assert counts.tolist() == [per_source] * 3
    for source, size in enumerate(sizes):
        positions = [p for s, p, _ in _keys(sampler) if s == source]
        assert len(set(positions)) == len(positions), "no frame twice in one epoch"
        assert all(0 <= p < size for p in positions)


def test_balanced_batches_are_reproducible_per_epoch_and_reshuffled_across_epochs():
    sampler = BalancedBatchSampler([6, 40], per_source=2, seed=1)
    sampler.set_epoch(1)
    first = _keys(sampler)
    again = BalancedBatchSampler([6, 40], per_source=2, seed=1)
    again.set_epoch(1)
    assert _keys(again) == first
    sampler.set_epoch(2)
    assert _keys(sampler) != first
    seeds = [seed for _, _, seed in first]
    assert min(seeds) >= 0 and len(set(seeds)) == len(seeds)


def test_balanced_batches_shard_disjointly_and_equally_over_ranks():
    sizes = [7, 11]
    ranks = [
        BalancedBatchSampler(sizes, per_source=1, seed=0, rank=r, world_size=3) for r in range(3)
    ]
    lengths = [len(list(s)) for s in ranks]
    assert lengths == [2, 2, 2]  # 7 batches dealt to 3 ranks, cut to the same count
    keys = [set(_keys(s)) for s in ranks]
    assert not (keys[0] & keys[1]) and not (keys[1] & keys[2]) and not (keys[0] & keys[2])
    for s in ranks:
        for batch in s:
            assert sorted(k[0] for k in batch) == [0, 1]


def test_balanced_batches_cap_steps_and_disable_augmentation():
    sampler = BalancedBatchSampler([20, 20], per_source=2, seed=0, max_steps=3, augment=False)
    batches = list(sampler)
    assert len(batches) == 3
    assert all(seed == -1 for batch in batches for _, _, seed in batch)


def test_unequal_draws_give_fixed_counts_and_the_scarcest_source_sets_the_epoch():
    sizes = [12, 12, 30]
    sampler = BalancedBatchSampler(sizes, per_source=[1, 3, 2], seed=5)
    batches = list(sampler)
    assert len(batches) == len(sampler) == 4  # source 1: 12 frames // 3 per batch
    for batch in batches:
        assert np.bincount([s for s, _, _ in batch], minlength=3).tolist() == [1, 3, 2]
    for source in range(3):
        positions = [p for s, p, _ in _keys(sampler) if s == source]
        assert len(set(positions)) == len(positions), "no frame twice in one epoch"
    seeds = [seed for _, _, seed in _keys(sampler)]
    assert len(set(seeds)) == len(seeds)


def test_equal_draws_reproduce_the_single_count_sampler():
    one = BalancedBatchSampler([9, 14], per_source=2, seed=4)
    per = BalancedBatchSampler([9, 14], per_source=[2, 2], seed=4)
    one.set_epoch(3)
    per.set_epoch(3)
    assert _keys(one) == _keys(per)  # runs from before per-source draws sample the same


@pytest.mark.parametrize("per_source", [[1], [1, 0], 0])
def test_bad_draw_counts_are_refused(per_source):
    with pytest.raises(ValueError, match="count >= 1 per source"):
        BalancedBatchSampler([5, 5], per_source=per_source, seed=0)


def test_balanced_batches_reject_too_small_sources():
    with pytest.raises(ValueError, match="at least"):
        BalancedBatchSampler([3, 10], per_source=2, seed=0, world_size=2)


def test_sequential_batches_cover_in_order_with_limit():
    batches = sequential_batches(7, 4, 3)
    assert [[p for _, p, _ in b] for b in batches] == [[0, 1, 2], [3, 4, 5], [6]]
    assert all(s == 4 and seed == -1 for b in batches for s, _, seed in b)
    assert sum(len(b) for b in sequential_batches(7, 0, 3, limit=4)) == 4


def _frames(n=3, size=(40, 64)):
    rng = np.random.default_rng(0)
    frames = []
    for i in range(n):
        levels = np.ones(size, np.uint8)
        levels[size[0] // 2 :] = 3
        levels[:4, :8] = 0
        classes = np.where(levels == 3, 2, 0).astype(np.uint8)
        classes[levels == 0] = 255
        image = rng.integers(0, 256, (*size, 3), dtype=np.uint8)
        frames.append(Frame(image=image, levels=levels, name=f"f{i}", classes=classes))
    return frames


def test_samples_give_images_targets_and_weights():
    frames = _frames()
    samples = SegmentationSamples(
        [frames], [[2, 0]], target="levels", input_size=(32, 48), rgb=False, lw_range=(0.0, 10.0)
    )
    item = samples[(0, 0, -1)]  # position 0 → frame 2, unaugmented
    assert item["image"].shape == (1, 32, 48) and item["image"].dtype == torch.float32
    assert 0.0 <= float(item["image"].min()) and float(item["image"].max()) <= 255.0
    target = item["target"]
    assert target.shape == (32, 48) and target.dtype == torch.int64
    assert set(target.unique().tolist()) == {-1, 0, 2}
    assert target[0, 0] == -1 and target[-1, -1] == 2
    weights = item["weights"]
    assert weights.shape == (32, 48) and float(weights.min()) == 0.0
    assert float(weights.max()) == pytest.approx(10.0)
    rgb = SegmentationSamples([frames], [[0]], target="levels", input_size=(32, 48), rgb=True)
    assert rgb[(0, 0, 7)]["image"].shape == (3, 32, 48)
    assert "weights" not in rgb[(0, 0, 7)]


def test_samples_class_targets_map_void_to_minus_one():
    frames = _frames()
    samples = SegmentationSamples([frames], [[0]], target="classes", input_size=(32, 48), rgb=False)
    for seed in (-1, 0, 1, 2):
        target = samples[(0, 0, seed)]["target"]
        assert set(target.unique().tolist()) <= {-1, 0, 2}
    assert samples[(0, 0, -1)]["target"][0, 0] == -1
    with pytest.raises(ValueError, match="level maps"):
        SegmentationSamples(
            [frames], [[0]], target="classes", input_size=(32, 48), rgb=False, lw_range=(0, 1)
        )[(0, 0, -1)]


def test_samples_offset_class_targets_into_their_sources_head():
    frames = _frames()  # classes 0 and 2, 255 void
    samples = SegmentationSamples(
        [frames, frames],
        [[0], [0]],
        target="classes",
        input_size=(32, 48),
        rgb=False,
        heads=[(0, 3), (3, 7)],
    )
    first, second = samples[(0, 0, -1)], samples[(1, 0, -1)]
    assert first["head"].tolist() == [0, 3] and second["head"].tolist() == [3, 7]
    valid = first["target"] >= 0
    assert torch.equal(second["target"] >= 0, valid)
    assert torch.equal(second["target"][valid], first["target"][valid] + 3)
    assert set(second["target"].unique().tolist()) == {-1, 3, 5}
    assert (
        "head"
        not in SegmentationSamples(
            [frames], [[0]], target="classes", input_size=(32, 48), rgb=False
        )[(0, 0, -1)]
    )


def test_samples_refuse_class_heads_that_do_not_fit():
    frames = _frames()
    narrow = SegmentationSamples(
        [frames], [[0]], target="classes", input_size=(32, 48), rgb=False, heads=[(0, 2)]
    )
    with pytest.raises(ValueError, match="class 2, beyond its dataset's 2 classes"):
        narrow[(0, 0, -1)]
    with pytest.raises(ValueError, match="1 sources but 2 class heads"):
        SegmentationSamples(
            [frames], [[0]], target="classes", input_size=(32, 48), rgb=False,
            heads=[(0, 3), (3, 5)],
        )  # fmt: skip
    with pytest.raises(ValueError, match="class heads are for class targets"):
        SegmentationSamples(
            [frames], [[0]], target="levels", input_size=(32, 48), rgb=False, heads=[(0, 3)]
        )


def _one_hot_teacher(frames, folder, size=None):
    """Teacher targets that are the frames' own levels, one-hot (void: all zeros)."""
    from sevnav.perception.training.teacher_targets import TeacherTargets

    probs = []
    for f in frames:
        levels = f.levels
        if size is not None:
            import cv2

            levels = cv2.resize(levels, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)
        q = np.zeros((*levels.shape, 3), np.uint8)
        for level in (1, 2, 3):
            q[levels == level, level - 1] = 255
        probs.append(q)
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "probs.npy", np.stack(probs))
    return TeacherTargets(folder)


def test_samples_warp_the_teacher_with_the_levels(tmp_path):
    frames = _frames()
    teacher = _one_hot_teacher(frames, tmp_path / "t")
    samples = SegmentationSamples(
        [frames], [[2, 0]], target="levels", input_size=(32, 48), rgb=False, teacher=[teacher]
    )
    for seed in (-1, 0, 1, 2, 3, 4, 5):
        item = samples[(0, 1, seed)]
        probs, target = item["teacher"], item["target"]
        assert probs.shape == (3, 32, 48) and probs.dtype == torch.float32
        valid = target >= 0
        # the same geometry: the one-hot teacher still names each valid pixel's level
        assert torch.equal(probs.argmax(0)[valid], target[valid])
        torch.testing.assert_close(probs.sum(0)[valid], torch.ones(int(valid.sum())))
        assert torch.all(probs.sum(0)[~valid] == 0)  # void or brought in from outside
    plain = SegmentationSamples([frames], [[2, 0]], target="levels", input_size=(32, 48), rgb=False)
    for seed in (-1, 3):
        assert torch.equal(plain[(0, 1, seed)]["image"], samples[(0, 1, seed)]["image"])
        assert torch.equal(plain[(0, 1, seed)]["target"], samples[(0, 1, seed)]["target"])
    assert "teacher" not in plain[(0, 1, 3)]


def test_samples_resize_a_teacher_stored_at_another_size(tmp_path):
    frames = _frames(size=(40, 64))
    teacher = _one_hot_teacher(frames, tmp_path / "t", size=(20, 32))
    samples = SegmentationSamples(
        [frames], [[0]], target="levels", input_size=(40, 64), rgb=False, teacher=[teacher]
    )
    item = samples[(0, 0, -1)]
    assert item["teacher"].shape == (3, 40, 64)
    # the bottom half is preferable in the labels, and so in the resized teacher
    assert (
        float(item["teacher"][2, 24:].min()) > 0.99 and float(item["teacher"][2, :16].max()) < 0.01
    )


def test_samples_refuse_a_teacher_that_does_not_fit(tmp_path):
    frames = _frames()
    teacher = _one_hot_teacher(frames[:2], tmp_path / "t")
    with pytest.raises(ValueError, match="teacher targets of 2 frames for a split of 3"):
        SegmentationSamples(
            [frames], [[0]], target="levels", input_size=(32, 48), rgb=False, teacher=[teacher]
        )
    with pytest.raises(ValueError, match="1 sources but 2 teacher targets"):
        SegmentationSamples(
            [frames], [[0]], target="levels", input_size=(32, 48), rgb=False, teacher=[teacher] * 2
        )
    with pytest.raises(ValueError, match="not class targets"):
        SegmentationSamples(
            [frames], [[0]], target="classes", input_size=(32, 48), rgb=False, teacher=[teacher]
        )
