from __future__ import annotations

import json

import numpy as np
import pytest

from sevnav.perception.datasets import open_dataset
from sevnav.perception.datasets.folder import load_mapping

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

ID_MAPPING = """classes:
  - {value: 5, level: 3, name: path}
  - {value: 0, level: 1, name: rock}
  - {value: 9, level: 2}
  - {value: 255, level: 0, name: ignore}
"""


def test_folder_id_labels_with_splits_and_nested_paths(tmp_path):
    (tmp_path / "mapping.yaml").write_text(ID_MAPPING)
    ids = pattern([5, 0, 9, 255])
    write_ids(tmp_path / "labels" / "train" / "run1" / "000.png", ids)
    write_photo(tmp_path / "images" / "train" / "run1" / "000.jpg", 2 * H, 2 * W)
    write_ids(tmp_path / "labels" / "train" / "run0" / "007.png", pattern([5, 7]))
    write_photo(tmp_path / "images" / "train" / "run0" / "007.png")
    ds = open_dataset("folder", tmp_path, "train")
    assert ds.names == ("run0_007", "run1_000")
    f = ds[1]
    assert f.image.shape == (H, W, 3)
    np.testing.assert_array_equal(f.levels, expected(ids, {5: 3, 0: 1, 9: 2, 255: 0}))
    np.testing.assert_array_equal(f.classes, expected(ids, {5: 0, 0: 1, 9: 2, 255: 255}))
    assert ds.class_names == ("path", "rock", "9")
    assert_unknown_value(ds, 0, "[7]")


def test_folder_palette_labels_read_by_index(tmp_path):
    (tmp_path / "mapping.yaml").write_text(ID_MAPPING)
    idx = pattern([0, 5, 9])
    write_palette(tmp_path / "labels" / "a.png", idx, [(200, 10, 10)] * 10)
    write_photo(tmp_path / "images" / "a.png")
    ds = open_dataset("folder", tmp_path, "all")  # flat images/ + labels/
    np.testing.assert_array_equal(ds[0].levels, expected(idx, {0: 1, 5: 3, 9: 2}))


def test_folder_colour_labels_json_mapping_passed_explicitly(tmp_path):
    mapping = tmp_path / "elsewhere.json"
    mapping.write_text(
        json.dumps(
            {
                "classes": [
                    {"value": [128, 64, 128], "level": 3, "name": "road"},
                    {"value": [0, 0, 0], "level": 0},
                    {"value": [255, 0, 0], "level": 1, "name": "obstacle"},
                ]
            }
        )
    )
    colours = [(255, 0, 0), (128, 64, 128), (0, 0, 0)]
    rgb = colour_pattern(colours)
    write_rgb(tmp_path / "labels" / "val" / "x.png", rgb)
    write_photo(tmp_path / "images" / "val" / "x.jpeg")
    write_rgb(tmp_path / "labels" / "val" / "y.png", colour_pattern([(1, 1, 1)]))
    write_photo(tmp_path / "images" / "val" / "y.png")
    ds = open_dataset("folder", tmp_path, "val", mapping=mapping)
    np.testing.assert_array_equal(
        ds[0].levels, expected(rgb, dict(zip(colours, [1, 3, 0], strict=True)))
    )
    assert ds.coding == "colour"
    assert_unknown_value(ds, 1, "(1, 1, 1)")


def test_folder_layout_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="mapping.yaml or mapping.yml or mapping.json"):
        open_dataset("folder", tmp_path, "train")
    (tmp_path / "mapping.yml").write_text(ID_MAPPING)
    with pytest.raises(FileNotFoundError, match="image folder"):
        open_dataset("folder", tmp_path, "train")
    write_ids(tmp_path / "labels" / "train" / "a.png", pattern([5]))
    (tmp_path / "images" / "train").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match=r"available splits: \['train', 'all'\]"):
        open_dataset("folder", tmp_path, "val")
    with pytest.raises(FileNotFoundError, match=r"no image for label .*a\.png"):
        open_dataset("folder", tmp_path, "train")
    write_photo(tmp_path / "images" / "train" / "a.png")
    write_photo(tmp_path / "images" / "train" / "a.jpg")
    with pytest.raises(ValueError, match="two images"):
        open_dataset("folder", tmp_path, "train")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("classes: []", "top-level 'classes' list"),
        ("[1, 2]", "top-level 'classes' list"),
        ("classes: [{value: 1, level: 3}]\nextra: 1", "unknown top-level keys"),
        ("classes: [{value: 1}]", r"classes\[0\]: expected a mapping with keys value, level"),
        ("classes: [{value: 1, level: 3, colour: red}]", r"classes\[0\]"),
        ("classes: [{value: 1, level: 4}]", "level must be 0"),
        ("classes: [{value: 1, level: true}]", "level must be 0"),
        ("classes: [{value: 256, level: 1}]", "value must be an id 0..255"),
        ("classes: [{value: [1, 2], level: 1}]", r"\[R, G, B\]"),
        ("classes: [{value: 1, level: 1}, {value: [1, 2, 3], level: 2}]", "not both"),
        ("classes: [{value: 1, level: 1}, {value: 1, level: 2}]", r"ids \[1\]"),
        ("classes: [{value: 1, level: 1", "not a valid yaml"),
    ],
)
def test_load_mapping_rejects_bad_schema(tmp_path, text, match):
    path = tmp_path / "mapping.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        load_mapping(path)
    assert str(path) in str(err.value)


def test_load_mapping_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        load_mapping(tmp_path / "nope.yaml")
