from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from sevnav.perception.datasets.frame import Frame, LabelledDataset, Sample
from sevnav.perception.datasets.table import id_table

from .fixtures import H, W, expected, pattern, write_ids, write_photo

TABLE = id_table("toy", [(0, "void", 0), (1, "road", 3), (2, "wall", 1), (3, "grass", 2)])


def _dataset(tmp_path: Path, n: int = 3, image_size: tuple[int, int] = (H, W)) -> LabelledDataset:
    samples = []
    for i in range(n):
        label = write_ids(tmp_path / f"l{i}.png", pattern([i % 4, 1, 2, 3]))
        image = write_photo(tmp_path / f"i{i}.png", *image_size)
        samples.append(Sample(image, label, f"f{i}"))
    return LabelledDataset(
        name="toy", split="train", root=tmp_path, samples=samples, table=TABLE, coding="id"
    )


def test_frame_accepts_matching_arrays_and_optional_classes():
    f = Frame(np.zeros((2, 3, 3), np.uint8), np.ones((2, 3), np.uint8), "a")
    assert f.classes is None
    g = Frame(f.image, f.levels, "b", classes=np.zeros((2, 3), np.uint8))
    assert g.classes is not None and g.classes.shape == (2, 3)


@pytest.mark.parametrize(
    ("image", "levels", "classes", "match"),
    [
        (np.zeros((2, 3), np.uint8), np.zeros((2, 3), np.uint8), None, "image"),
        (np.zeros((2, 3, 3), np.float32), np.zeros((2, 3), np.uint8), None, "image"),
        (np.zeros((2, 3, 3), np.uint8), np.zeros((3, 2), np.uint8), None, "levels"),
        (np.zeros((2, 3, 3), np.uint8), np.zeros((2, 3), np.int64), None, "levels"),
        (
            np.zeros((2, 3, 3), np.uint8),
            np.zeros((2, 3), np.uint8),
            np.zeros((2, 2), np.uint8),
            "classes",
        ),
    ],
)
def test_frame_rejects_bad_arrays(image, levels, classes, match):
    with pytest.raises(ValueError, match=match):
        Frame(image, levels, "x", classes=classes)


def test_dataset_sequence_protocol(tmp_path):
    ds = _dataset(tmp_path)
    assert len(ds) == 3
    assert ds.names == ("f0", "f1", "f2")
    assert [f.name for f in ds] == ["f0", "f1", "f2"]
    assert ds[-1].name == "f2"
    assert [f.name for f in ds[1:]] == ["f1", "f2"]
    with pytest.raises(IndexError, match="out of range"):
        ds[3]
    assert ds.image_path(1) == tmp_path / "i1.png"
    assert ds.label_path(-3) == tmp_path / "l0.png"
    assert ds.num_classes == 3 and ds.class_names == ("road", "wall", "grass")
    assert "frames=3" in repr(ds)


def test_dataset_frame_contents(tmp_path):
    ds = _dataset(tmp_path)
    f = ds[2]
    label = pattern([2, 1, 2, 3])
    np.testing.assert_array_equal(f.levels, expected(label, {1: 3, 2: 1, 3: 2}))
    np.testing.assert_array_equal(f.classes, expected(label, {1: 0, 2: 1, 3: 2}))
    assert f.image.shape == (H, W, 3) and f.image.dtype == np.uint8
    levels, classes = ds.read_labels(2)
    np.testing.assert_array_equal(levels, f.levels)
    np.testing.assert_array_equal(classes, f.classes)


def test_dataset_resizes_image_to_label_size(tmp_path):
    f = _dataset(tmp_path, image_size=(2 * H, 3 * W))[0]
    assert f.image.shape == (H, W, 3)
    assert f.image[0, -1, 0] > f.image[0, 0, 0]  # red still grows to the right


def test_dataset_rejects_empty_and_duplicate_names(tmp_path):
    with pytest.raises(ValueError, match="no labelled frames"):
        LabelledDataset(
            name="toy", split="val", root=tmp_path, samples=[], table=TABLE, coding="id"
        )
    s = Sample(tmp_path / "i.png", tmp_path / "l.png", "same")
    with pytest.raises(ValueError, match="unique.*'same'"):
        LabelledDataset(
            name="toy", split="val", root=tmp_path, samples=[s, s], table=TABLE, coding="id"
        )


def test_frame_names_of_non_utf8_file_names_are_utf8(tmp_path):
    import os

    from sevnav.perception.datasets import open_dataset
    from sevnav.perception.datasets.frame import utf8_name

    assert utf8_name(os.fsdecode(b"a\xff\xfeb")) == "a%FF%FEb"
    assert utf8_name("straße_01") == "straße_01"  # UTF-8 names are kept as they are
    for folder in ("val", "valannot"):
        (tmp_path / folder).mkdir()
        cv2.imwrite(str(tmp_path / folder / "plain.png"), np.full((4, 6), 3, np.uint8))
        os.link(tmp_path / folder / "plain.png", tmp_path / folder / os.fsdecode(b"x\xff.png"))
    frames = open_dataset("camvid", tmp_path, split="val")
    assert sorted(frames.names) == ["plain", "x%FF"]
    assert all(name.encode("utf-8") for name in frames.names)
    assert frames[frames.names.index("x%FF")].image.shape == (4, 6, 3)
