from __future__ import annotations

import numpy as np
import pytest

from sevnav.perception.datasets import open_dataset
from sevnav.perception.datasets.layouts_offroad import RUGD_SPLITS

from .fixtures import (
    YCOR_PALETTE,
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


def test_ycor_palette_labels(tmp_path):
    idx = pattern([0, 1, 2, 3, 4, 5, 6, 7, 8])
    write_palette(tmp_path / "train" / "iid000839" / "labels.png", idx, YCOR_PALETTE)
    write_photo(tmp_path / "train" / "iid000839" / "rgb.jpg", 2 * H, 2 * W)
    write_palette(tmp_path / "train" / "iid000001" / "labels.png", pattern([1, 9]), YCOR_PALETTE)
    write_photo(tmp_path / "train" / "iid000001" / "rgb.jpg")
    ds = open_dataset("ycor", tmp_path, "train")
    assert ds.names == ("iid000001", "iid000839")
    f = ds[1]
    assert f.image.shape == (H, W, 3)
    # smooth/rough trail 3; grass, puddle 2; obstacle, low/high vegetation, sky 1; void 0
    lv = {0: 0, 1: 3, 2: 2, 3: 3, 4: 2, 5: 1, 6: 1, 7: 1, 8: 1}
    np.testing.assert_array_equal(f.levels, expected(idx, lv))
    np.testing.assert_array_equal(
        f.classes, expected(idx, {0: 255, **{i: i - 1 for i in range(1, 9)}})
    )
    assert ds.num_classes == 8
    assert_unknown_value(ds, 0, "[9]")
    with pytest.raises(FileNotFoundError, match=r"'valid'.*available: \['train'\]"):
        open_dataset("ycor", tmp_path, "valid")


def test_ycor_rgb_saved_labels_decode_by_colour(tmp_path):
    rgb = colour_pattern([YCOR_PALETTE[1], YCOR_PALETTE[8], YCOR_PALETTE[0]])
    write_rgb(tmp_path / "valid" / "iid000002" / "labels.png", rgb)
    write_photo(tmp_path / "valid" / "iid000002" / "rgb.jpg")
    np.testing.assert_array_equal(
        open_dataset("ycor", tmp_path, "valid")[0].levels, pattern([3, 1, 0])
    )


RUGD_COLORMAP = """0 void 0 0 0
1 dirt 108 64 20
2 sand 255 229 204
3 grass 0 102 0
4 tree 0 255 0
5 pole 0 153 153
6 water 0 128 255
7 sky 0 0 255
8 vehicle 255 255 0
9 container/generic-object 255 0 127
10 asphalt 64 64 64
11 gravel 255 128 0
12 building 255 0 0
13 mulch 153 76 0
14 rock-bed 102 102 0
15 log 102 0 0
16 bicycle 0 255 128
17 person 204 153 255
18 fence 102 0 204
19 bush 255 153 204
20 sign 0 102 102
21 rock 153 204 255
22 bridge 102 255 255
23 concrete 101 101 11
24 picnic-table 114 85 47
"""
RUGD_COLOURS = [(108, 64, 20), (64, 64, 64), (0, 0, 0), (0, 255, 0), (101, 101, 11), (0, 128, 255)]
RUGD_LEVELS = [2, 3, 0, 1, 3, 2]  # dirt, asphalt, void, tree, concrete, water


def _rugd(root, sequences, colormap=True):
    if colormap:
        (root / "RUGD_annotation-colormap.txt").write_text(RUGD_COLORMAP)
    for seq in sequences:
        stem = f"{seq}_00001"
        write_rgb(root / "RUGD_annotations" / seq / f"{stem}.png", colour_pattern(RUGD_COLOURS))
        write_photo(root / "RUGD_frames-with-annotations" / seq / f"{stem}.png", 2 * H, 2 * W)


@pytest.mark.parametrize("colormap", [True, False])
def test_rugd_sequence_split(tmp_path, colormap):
    _rugd(tmp_path, [*RUGD_SPLITS["test"], "trail-5"], colormap=colormap)
    ds = open_dataset("rugd", tmp_path, "test")
    # sorted by label path: sequence folder, then file
    assert ds.names == ("creek_00001", "park-1_00001", "trail-13_00001", "trail-7_00001")
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    lv = dict(zip(RUGD_COLOURS, RUGD_LEVELS, strict=True))
    np.testing.assert_array_equal(f.levels, expected(colour_pattern(RUGD_COLOURS), lv))
    assert ds.num_classes == 24
    assert len(open_dataset("rugd", tmp_path, "all")) == 5
    with pytest.raises(FileNotFoundError, match=r"'val'.*\['park-8'\]"):
        open_dataset("rugd", tmp_path, "val")
    with pytest.raises(ValueError, match="split must be one of"):
        open_dataset("rugd", tmp_path, "training")


def test_rugd_split_lists_are_disjoint_and_cover_the_18_sequences():
    seqs = [s for split in RUGD_SPLITS.values() for s in split]
    assert len(seqs) == len(set(seqs)) == 18


def test_rugd_unknown_colour_and_bad_colormap(tmp_path):
    _rugd(tmp_path, ["creek"])
    write_rgb(
        tmp_path / "RUGD_annotations" / "creek" / "creek_00002.png",
        colour_pattern([(108, 64, 20), (7, 7, 7)]),
    )
    write_photo(tmp_path / "RUGD_frames-with-annotations" / "creek" / "creek_00002.png")
    ds = open_dataset("rugd", tmp_path, "all")
    assert_unknown_value(ds, 1, "(7, 7, 7)")
    (tmp_path / "RUGD_annotation-colormap.txt").write_text(RUGD_COLORMAP + "25 lava 1 1 1\n")
    with pytest.raises(ValueError, match=r"\['lava'\] have no driveability level"):
        open_dataset("rugd", tmp_path, "all")
    (tmp_path / "RUGD_annotation-colormap.txt").write_text("0 void 0 0\n")
    with pytest.raises(ValueError, match=r"colormap.txt:1: expected 'id name R G B'"):
        open_dataset("rugd", tmp_path, "all")


def test_tas500(tmp_path):
    ids = pattern([0, 7, 22, 255, 16, 2])
    write_ids(tmp_path / "train_labels_ids" / "1537962190852671077.png", ids)
    write_photo(tmp_path / "train" / "1537962190852671077.png", 2 * H, 2 * W)
    write_ids(tmp_path / "train_labels_ids" / "1537962190852671078.png", pattern([23]))
    write_photo(tmp_path / "train" / "1537962190852671078.png")
    ds = open_dataset("tas500", tmp_path, "train")
    assert ds.names == ("1537962190852671077", "1537962190852671078")
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    np.testing.assert_array_equal(f.levels, expected(ids, {0: 3, 7: 2, 22: 0, 255: 0, 16: 1, 2: 2}))
    assert_unknown_value(ds, 1, "[23]")
    with pytest.raises(FileNotFoundError, match=r"val_labels_ids.*available splits: \['train'\]"):
        open_dataset("tas500", tmp_path, "val")


def test_freiburg_mask_pairs_with_clipped_image(tmp_path):
    colours = [(170, 170, 170), (0, 255, 0), (255, 255, 255), (0, 0, 0), (102, 102, 51)]
    rgb = colour_pattern(colours)
    write_rgb(tmp_path / "train" / "GT_color" / "b1-09517_mask.png", rgb)
    write_photo(tmp_path / "train" / "rgb" / "b1-09517_Clipped.jpg", 2 * H, 2 * W)
    write_rgb(tmp_path / "train" / "GT_color" / "b2-00001_Clipped.png", colour_pattern([(9, 9, 9)]))
    write_photo(tmp_path / "train" / "rgb" / "b2-00001_Clipped.jpg")
    ds = open_dataset("freiburg", tmp_path, "train")
    assert ds.names == ("b1-09517_mask", "b2-00001_Clipped")
    assert ds.image_path(0).name == "b1-09517_Clipped.jpg"
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    lv = dict(zip(colours, [3, 2, 0, 1, 1], strict=True))
    np.testing.assert_array_equal(f.levels, expected(rgb, lv))
    assert_unknown_value(ds, 1, "(9, 9, 9)")


def _rellis(root):
    rows = []
    for seq, stem, ids in [
        ("00000", "frame000000-1581624652_750", pattern([0, 1, 3, 10, 23, 31, 33, 34])),
        ("00001", "frame000002-1581797151_950", pattern([2, 4])),
    ]:
        write_ids(root / seq / "pylon_camera_node_label_id" / f"{stem}.png", ids)
        write_photo(root / seq / "pylon_camera_node" / f"{stem}.jpg", 2 * H, 2 * W)
        rows.append(
            f"{seq}/pylon_camera_node/{stem}.jpg {seq}/pylon_camera_node_label_id/{stem}.png"
        )
    return rows


def test_rellis_split_lists_and_all(tmp_path):
    rows = _rellis(tmp_path)
    (tmp_path / "train.lst").write_text(rows[0] + "\n\n")
    (tmp_path / "val.lst").write_text(rows[1] + "\n")
    ds = open_dataset("rellis", tmp_path, "train")
    assert ds.names == ("00000_pylon_camera_node_label_id_frame000000-1581624652_750",)
    f = ds[0]
    assert f.image.shape == (H, W, 3)
    ids = pattern([0, 1, 3, 10, 23, 31, 33, 34])
    lv = {0: 0, 1: 2, 3: 2, 10: 3, 23: 3, 31: 2, 33: 2, 34: 1}
    np.testing.assert_array_equal(f.levels, expected(ids, lv))
    assert_unknown_value(open_dataset("rellis", tmp_path, "val"), 0, "[2]")
    assert len(open_dataset("rellis", tmp_path, "all")) == 2
    with pytest.raises(FileNotFoundError, match=r"test.lst.*available lists: \['train', 'val'\]"):
        open_dataset("rellis", tmp_path, "test")


def test_rellis_bad_list_lines(tmp_path):
    rows = _rellis(tmp_path)
    (tmp_path / "train.lst").write_text(rows[0].split()[0] + "\n")
    with pytest.raises(ValueError, match=r"train.lst:1: expected 'IMAGE LABEL'"):
        open_dataset("rellis", tmp_path, "train")
    (tmp_path / "train.lst").write_text("a.jpg b.png\n")
    with pytest.raises(FileNotFoundError, match=r"train.lst:1: expected a file"):
        open_dataset("rellis", tmp_path, "train")
