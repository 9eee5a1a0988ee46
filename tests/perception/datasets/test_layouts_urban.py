from __future__ import annotations

import numpy as np
import pytest

from sevnav.perception.datasets import open_dataset

from .fixtures import (
    H,
    W,
    assert_unknown_value,
    colour_pattern,
    expected,
    pattern,
    write_ids,
    write_palette,
    write_photo,
    write_rgb,
)


def test_camvid(tmp_path):
    ids = pattern([3, 4, 0, 11, 8, 9])
    write_ids(tmp_path / "trainannot" / "0001TP_008550.png", ids)
    write_photo(tmp_path / "train" / "0001TP_008550.png", 2 * H, 2 * W)
    write_ids(tmp_path / "trainannot" / "0001TP_008520.png", pattern([12, 3]))
    write_photo(tmp_path / "train" / "0001TP_008520.png")
    ds = open_dataset("camvid", tmp_path, "train")
    assert ds.names == ("0001TP_008520", "0001TP_008550")
    f = ds[1]
    assert f.image.shape == (H, W, 3) and f.levels.shape == (H, W)
    # road → 3, pavement → 2, sky/car/pedestrian → 1, unlabelled → void
    np.testing.assert_array_equal(f.levels, expected(ids, {3: 3, 4: 2, 0: 1, 11: 0, 8: 1, 9: 1}))
    np.testing.assert_array_equal(f.classes, expected(ids, {3: 3, 4: 4, 0: 0, 11: 255, 8: 8, 9: 9}))
    assert ds.num_classes == 11 and ds.class_names[3] == "road"
    assert_unknown_value(ds, 0, "[12]")


def test_camvid_missing_split_lists_available(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "trainannot").mkdir()
    with pytest.raises(FileNotFoundError, match=r"'val'.*valannot.*available splits: \['train'\]"):
        open_dataset("camvid", tmp_path, "val")


def test_idd_lite(tmp_path):
    ids = pattern([0, 1, 2, 255, 6, 3])
    write_ids(tmp_path / "gtFine" / "train" / "472" / "frame34862_label.png", ids)
    write_photo(tmp_path / "leftImg8bit" / "train" / "472" / "frame34862_image.jpg", 227, 320)
    write_ids(tmp_path / "gtFine" / "train" / "0" / "024541_label.png", pattern([7]))
    write_photo(tmp_path / "leftImg8bit" / "train" / "0" / "024541_image.jpg")
    ds = open_dataset("idd-lite", tmp_path, "train")
    assert ds.names == ("0_024541", "472_frame34862")
    f = ds[1]
    assert f.image.shape == (H, W, 3)
    np.testing.assert_array_equal(f.levels, expected(ids, {0: 3, 1: 2, 2: 1, 255: 0, 6: 1, 3: 1}))
    assert_unknown_value(ds, 0, "[7]")
    with pytest.raises(FileNotFoundError, match=r"available: \['train'\]"):
        open_dataset("idd-lite", tmp_path, "val")


def _cityscapes_frame(root, split, city, stem, ids):
    write_ids(root / "gtFine" / split / city / f"{stem}_gtFine_labelIds.png", ids)
    # other gtFine products next to the labelIds must be ignored
    write_ids(root / "gtFine" / split / city / f"{stem}_gtFine_instanceIds.png", ids)
    write_rgb(
        root / "gtFine" / split / city / f"{stem}_gtFine_color.png", colour_pattern([(1, 2, 3)])
    )
    write_photo(root / "leftImg8bit" / split / city / f"{stem}_leftImg8bit.png", 2 * H, 2 * W)


def test_cityscapes(tmp_path):
    ids = pattern([6, 7, 8, 4, 0, 33, 22, 3])
    _cityscapes_frame(tmp_path, "val", "aachen", "aachen_000000_000019", ids)
    _cityscapes_frame(tmp_path, "val", "bonn", "bonn_000001_000019", pattern([255]))
    ds = open_dataset("cityscapes", tmp_path, "val")
    assert ds.names == (
        "aachen_aachen_000000_000019_gtFine_labelIds",
        "bonn_bonn_000001_000019_gtFine_labelIds",
    )
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    # ground → 3 (the paper's token list), static → 1, terrain → 2, ids 0..3 void
    lv = {6: 3, 7: 3, 8: 2, 4: 1, 0: 0, 33: 1, 22: 2, 3: 0}
    np.testing.assert_array_equal(f.levels, expected(ids, lv))
    # "c30": labelIds 4..33 → classes 0..29
    cl = {4: 0, 6: 2, 7: 3, 8: 4, 22: 18, 33: 29, 0: 255, 3: 255}
    np.testing.assert_array_equal(f.classes, expected(ids, cl))
    assert ds.num_classes == 30
    assert_unknown_value(ds, 1, "[255]")


def test_kitti_uses_cityscapes_labelids(tmp_path):
    ids = pattern([7, 8, 26, 1])
    write_ids(tmp_path / "training" / "semantic" / "000000_10.png", ids)
    write_photo(tmp_path / "training" / "image_2" / "000000_10.png", 375, 1242)
    ds = open_dataset("kitti", tmp_path, "training")
    assert ds.names == ("000000_10",)
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    np.testing.assert_array_equal(f.levels, expected(ids, {7: 3, 8: 2, 26: 1, 1: 0}))


def test_acdc_all_conditions(tmp_path):
    for cond, seq, ids in [
        ("night", "GOPR0351", pattern([7, 0])),
        ("fog", "GOPR0475", pattern([9, 40])),
    ]:
        stem = f"{seq}_frame_000041"
        write_ids(tmp_path / "gt" / cond / "train" / seq / f"{stem}_gt_labelIds.png", ids)
        write_photo(tmp_path / "rgb_anon" / cond / "train" / seq / f"{stem}_rgb_anon.png")
        write_photo(tmp_path / "rgb_anon" / cond / "train_ref" / seq / f"{stem}_ref_rgb_anon.png")
    ds = open_dataset("acdc", tmp_path, "train")
    assert ds.names == (
        "fog_GOPR0475_GOPR0475_frame_000041_gt_labelIds",
        "night_GOPR0351_GOPR0351_frame_000041_gt_labelIds",
    )
    np.testing.assert_array_equal(ds[1].levels, expected(pattern([7, 0]), {7: 3, 0: 0}))
    assert_unknown_value(ds, 0, "[40]")
    with pytest.raises(FileNotFoundError, match=r"available: \['train'\]"):
        open_dataset("acdc", tmp_path, "val")


def test_bdd_masks_layout(tmp_path):
    ids = pattern([0, 1, 255, 13, 9])
    write_ids(tmp_path / "labels" / "sem_seg" / "masks" / "val" / "7d2f7975-e0c1c5a7.png", ids)
    write_photo(
        tmp_path / "images" / "10k" / "val" / "7d2f7975-e0c1c5a7.jpg", 720 // 40, 1280 // 40
    )
    ds = open_dataset("bdd", tmp_path, "val")
    assert ds.names == ("7d2f7975-e0c1c5a7",)
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    np.testing.assert_array_equal(f.levels, expected(ids, {0: 3, 1: 2, 255: 0, 13: 1, 9: 2}))
    with pytest.raises(FileNotFoundError, match=r"'train'|train.*available: \['val'\]"):
        open_dataset("bdd", tmp_path, "train")


def test_bdd_older_seg_layout(tmp_path):
    ids = pattern([0, 19])
    write_ids(tmp_path / "seg" / "labels" / "train" / "0a0a0b1a-7c39d841_train_id.png", ids)
    write_photo(tmp_path / "seg" / "images" / "train" / "0a0a0b1a-7c39d841.jpg")
    ds = open_dataset("bdd", tmp_path, "train")
    assert ds.names == ("0a0a0b1a-7c39d841_train_id",)
    assert_unknown_value(ds, 0, "[19]")


# Mapillary v2.0 palette ids (config_v2.0.json order): 21 road, 22 road-shoulder, 23 service-lane,
# 35 marking--continuous--dashed, 24 sidewalk, 120 void--ego-vehicle, 123 void--unlabeled.
_MVD_PALETTE = {
    21: (128, 64, 128),
    22: (110, 110, 110),
    23: (110, 110, 110),
    24: (244, 35, 232),
    35: (255, 255, 255),
    120: (120, 10, 10),
    123: (0, 0, 0),
}


def _mvd_palette():
    return [_MVD_PALETTE.get(i, (0, 0, 0)) for i in range(124)]


def test_mapillary_palette_ids(tmp_path):
    idx = pattern([21, 22, 23, 35, 24, 120, 123])
    write_palette(
        tmp_path / "validation" / "v2.0" / "labels" / "-0ZT9BgR8ZpchUtZF5tQfA.png",
        idx,
        _mvd_palette(),
    )
    write_photo(tmp_path / "validation" / "images" / "-0ZT9BgR8ZpchUtZF5tQfA.jpg", 2 * H, 2 * W)
    ds = open_dataset("mapillary", tmp_path, "validation")
    f = ds[0]
    assert f.name == "-0ZT9BgR8ZpchUtZF5tQfA" and f.image.shape == (H, W, 3)
    # palette ids keep road-shoulder (possible) apart from service-lane (preferable)
    lv = {21: 3, 22: 2, 23: 3, 35: 3, 24: 2, 120: 0, 123: 0}
    np.testing.assert_array_equal(f.levels, expected(idx, lv))
    assert ds.num_classes == 122


def test_mapillary_rgb_labels_fall_back_to_colours(tmp_path):
    labels = tmp_path / "training" / "v2.0" / "labels"
    write_rgb(labels / "a.png", colour_pattern([(128, 64, 128), (255, 255, 255), (0, 0, 0)]))
    write_rgb(labels / "b.png", colour_pattern([(128, 64, 128), (110, 110, 110)]))
    write_rgb(labels / "c.png", colour_pattern([(1, 2, 3)]))
    for stem in "abc":
        write_photo(tmp_path / "training" / "images" / f"{stem}.jpg")
    ds = open_dataset("mapillary", tmp_path, "training")
    np.testing.assert_array_equal(ds[0].levels, pattern([3, 3, 0]))
    with pytest.raises(ValueError, match=r"b\.png.*\(110, 110, 110\).*road-shoulder"):
        ds[1]
    assert_unknown_value(ds, 2, "(1, 2, 3)")


def test_idd_colour_labels(tmp_path):
    colours = [
        (128, 64, 128),
        (81, 0, 81),
        (0, 0, 0),
        (153, 153, 153),
        (220, 190, 40),
        (152, 251, 152),
    ]
    rgb = colour_pattern(colours)
    write_rgb(tmp_path / "gtFine" / "train" / "0" / "000123_gtFine_labelColors.png", rgb)
    write_photo(tmp_path / "leftImg8bit" / "train" / "0" / "000123_leftImg8bit.png", 2 * H, W)
    write_rgb(
        tmp_path / "gtFine" / "train" / "1" / "000007_gtFine_labelColors.png",
        colour_pattern([(5, 5, 5)]),
    )
    write_photo(tmp_path / "leftImg8bit" / "train" / "1" / "000007_leftImg8bit.jpg")
    ds = open_dataset("idd", tmp_path, "train")
    assert ds.names == ("0_000123_gtFine_labelColors", "1_000007_gtFine_labelColors")
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    # road 3; drivable and non-drivable fallback 2; void; pole 1; curb 1
    lv = dict(zip(colours, [3, 2, 0, 1, 1, 2], strict=True))
    np.testing.assert_array_equal(f.levels, expected(rgb, lv))
    assert_unknown_value(ds, 1, "(5, 5, 5)")


def test_wilddash_single_split_all(tmp_path):
    ids = pattern([38, 34, 6, 0, 36])
    write_ids(tmp_path / "labels" / "cn0000_100000.png", ids)
    write_photo(tmp_path / "images" / "cn0000_100000.jpg", 3 * H, 3 * W)
    ds = open_dataset("wilddash", tmp_path, "all")
    assert ds.names == ("cn0000_100000",)
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    np.testing.assert_array_equal(f.levels, expected(ids, {38: 3, 34: 1, 6: 3, 0: 0, 36: 1}))
    with pytest.raises(ValueError, match="one split, 'all'"):
        open_dataset("wilddash", tmp_path, "test")
