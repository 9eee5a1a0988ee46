from __future__ import annotations

import re

import numpy as np
import pytest

from sevnav.perception.datasets.table import (
    VOID_CLASS,
    ClassDef,
    ClassTable,
    colour_table,
    id_table,
)

from .fixtures import colour_pattern, expected, pattern

# Asymmetric on purpose: ids are not 0..n-1, void sits in the middle and at 255.
IDS = id_table(
    "toy",
    [(7, "road", 3), (2, "grass", 2), (11, "unlabelled", 0), (4, "wall", 1), (255, "ignore", 0)],
)
COLOURS = colour_table(
    "toyc",
    [
        ("road", (128, 64, 128), 3),
        ("void", (0, 0, 0), 0),
        ("grass", (0, 255, 0), 2),
        ("pole", (153, 153, 153), 1),
        ("polegroup", (153, 153, 153), 1),
    ],
)


def test_id_decode_levels_and_classes_per_pixel():
    label = pattern([7, 2, 11, 4, 255, 4, 7])
    levels, classes = IDS.decode(label, "x.png")
    assert levels.dtype == classes.dtype == np.uint8
    np.testing.assert_array_equal(levels, expected(label, {7: 3, 2: 2, 11: 0, 4: 1, 255: 0}))
    # class index counts the non-void classes in table order: road 0, grass 1, wall 2
    np.testing.assert_array_equal(
        classes, expected(label, {7: 0, 2: 1, 11: VOID_CLASS, 4: 2, 255: VOID_CLASS})
    )
    assert IDS.class_names == ("road", "grass", "wall")
    assert IDS.num_classes == 3


def test_regression_lut_not_sequential_in_place_remap():
    # id 1 → class 0 and id 0 → class 1: replacing values one class after another in place
    # (the original code's bug) would turn both into the same class.
    table = id_table("swap", [(1, "a", 3), (0, "b", 1)])
    _, classes = table.decode(np.array([[0, 1], [1, 0]], np.uint8), "x.png")
    np.testing.assert_array_equal(classes, [[1, 0], [0, 1]])


def test_unknown_id_names_value_dataset_and_file():
    label = pattern([7, 2, 9])
    with pytest.raises(ValueError) as err:
        IDS.decode(label, "some/dir/frame_label.png")
    msg = str(err.value)
    assert "some/dir/frame_label.png" in msg and "'toy'" in msg and "[9]" in msg
    assert "2, 4, 7, 11, 255" in msg  # what the table knows


def test_unknown_ids_are_listed_sorted():
    with pytest.raises(ValueError, match=re.escape("values [3, 9]")):
        IDS.decode(pattern([9, 7, 3]), "f.png")


def test_colour_decode_and_shared_colour_takes_first_class():
    rgb = colour_pattern([(153, 153, 153), (128, 64, 128), (0, 0, 0), (0, 255, 0)])
    levels, classes = COLOURS.decode(rgb, "c.png")
    lv = {(128, 64, 128): 3, (0, 0, 0): 0, (0, 255, 0): 2, (153, 153, 153): 1}
    cl = {(128, 64, 128): 0, (0, 0, 0): VOID_CLASS, (0, 255, 0): 1, (153, 153, 153): 2}
    np.testing.assert_array_equal(levels, expected(rgb, lv))
    np.testing.assert_array_equal(classes, expected(rgb, cl))
    assert COLOURS.class_names == ("road", "grass", "pole", "polegroup")


def test_unknown_colour_names_colour_dataset_and_file():
    rgb = colour_pattern([(128, 64, 128), (1, 2, 3)])
    with pytest.raises(ValueError) as err:
        COLOURS.decode(rgb, "lab/c.png")
    msg = str(err.value)
    assert "lab/c.png" in msg and "'toyc'" in msg and "(1, 2, 3)" in msg


def test_colour_shared_across_levels_errors_only_when_present():
    table = colour_table(
        "amb",
        [("shoulder", (110, 110, 110), 2), ("lane", (110, 110, 110), 3), ("road", (1, 1, 1), 3)],
    )
    levels, _ = table.decode(colour_pattern([(1, 1, 1)]), "ok.png")
    assert (levels == 3).all()
    with pytest.raises(ValueError, match=r"\(110, 110, 110\).*'shoulder', 'lane'"):
        table.decode(colour_pattern([(1, 1, 1), (110, 110, 110)]), "amb.png")


def test_table_with_ids_and_colours_decodes_both_codings():
    table = ClassTable(
        "both", (ClassDef("void", 0, 0, (255, 255, 255)), ClassDef("trail", 3, 1, (10, 20, 30)))
    )
    lv_ids, _ = table.decode(pattern([0, 1]), "a.png")
    lv_rgb, _ = table.decode(colour_pattern([(255, 255, 255), (10, 20, 30)]), "b.png")
    np.testing.assert_array_equal(lv_ids, lv_rgb)
    assert table.has_ids and table.has_colours


@pytest.mark.parametrize(
    ("label", "match"),
    [
        (np.zeros((4, 4), np.uint16), "uint8"),
        (np.zeros((4, 4, 4), np.uint8), "shape"),
        (np.zeros((4,), np.uint8), "shape"),
    ],
)
def test_decode_rejects_bad_arrays(label, match):
    with pytest.raises(ValueError, match=match):
        IDS.decode(label, "x.png")


def test_decode_rejects_coding_the_table_lacks():
    with pytest.raises(ValueError, match="id-coded"):
        IDS.decode(np.zeros((2, 2, 3), np.uint8), "x.png")
    with pytest.raises(ValueError, match="colour-coded"):
        COLOURS.decode(np.zeros((2, 2), np.uint8), "x.png")


@pytest.mark.parametrize(
    ("classes", "match"),
    [
        ((), "empty"),
        ((ClassDef("a", 4, 0),), "level 4"),
        ((ClassDef("a", 1, 0), ClassDef("b", 2, 0)), r"ids \[0\]"),
        ((ClassDef("a", 1, 0), ClassDef("b", 2)), "every class has an id"),
        ((ClassDef("a", 1, 256),), "0..255"),
        ((ClassDef("a", 1, colour=(0, 0, 300)),), r"\(R, G, B\)"),
    ],
)
def test_invalid_tables_are_rejected(classes, match):
    with pytest.raises(ValueError, match=match):
        ClassTable("bad", classes)


def test_level_of():
    assert IDS.level_of("grass") == 2
    with pytest.raises(KeyError, match="no class 'sky'"):
        IDS.level_of("sky")
