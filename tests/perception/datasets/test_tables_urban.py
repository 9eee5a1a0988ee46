from __future__ import annotations

import pytest

from sevnav.perception.datasets.tables_urban import BDD, CAMVID, CITYSCAPES, IDD, IDD_LITE, WILDDASH


def _levels(table):
    return {c.name: c.level for c in table.classes}


def test_camvid_matches_the_data_readme():
    lv = _levels(CAMVID)
    assert lv["road"] == 3 and lv["pavement"] == 2 and lv["unlabelled"] == 0
    for name in [
        "sky",
        "building",
        "pole",
        "tree",
        "sign/symbol",
        "fence",
        "car",
        "pedestrian",
        "bicyclist",
    ]:
        assert lv[name] == 1, name
    assert [c.id for c in CAMVID.classes] == list(range(12))


def test_idd_lite_matches_the_data_readme():
    assert [(c.id, c.level) for c in IDD_LITE.classes] == [
        (0, 3),
        (1, 2),
        (2, 1),
        (3, 1),
        (4, 1),
        (5, 1),
        (6, 1),
        (255, 0),
    ]


@pytest.mark.parametrize(
    ("name", "level"),
    [
        ("ground", 3),
        ("road", 3),
        ("static", 1),
        ("dynamic", 1),
        ("sidewalk", 2),
        ("parking", 2),
        ("rail track", 2),
        ("terrain", 2),
        ("bridge", 1),
        ("tunnel", 1),
        ("unlabeled", 0),
        ("ego vehicle", 0),
        ("rectification border", 0),
        ("out of roi", 0),
    ],
)
def test_cityscapes_paper_decisions(name, level):
    assert CITYSCAPES.level_of(name) == level


def test_cityscapes_ids_are_0_to_33_and_30_classes():
    assert [c.id for c in CITYSCAPES.classes] == list(range(34))
    assert CITYSCAPES.num_classes == 30
    counts = [sum(c.level == k for c in CITYSCAPES.classes) for k in range(4)]
    assert counts == [4, 24, 4, 2]  # void, impossible, possible, preferable


def test_wilddash_extends_cityscapes():
    assert WILDDASH.classes[:34] == CITYSCAPES.classes
    assert [(c.id, c.name, c.level) for c in WILDDASH.classes[34:]] == [
        (34, "pickup", 1),
        (35, "van", 1),
        (36, "billboard", 1),
        (37, "street-light", 1),
        (38, "road-marking", 3),
    ]


def test_bdd_train_ids():
    assert [c.id for c in BDD.classes] == [*range(19), 255]
    lv = _levels(BDD)
    assert (lv["road"], lv["sidewalk"], lv["terrain"], lv["unknown"]) == (3, 2, 2, 0)
    assert sum(v == 1 for v in lv.values()) == 16


def test_idd_shared_colours_have_equal_levels():
    by_colour = {}
    for c in IDD.classes:
        by_colour.setdefault(c.colour, set()).add(c.level)
    assert all(len(v) == 1 for v in by_colour.values())
    assert len(IDD.classes) == 40
    lv = _levels(IDD)
    assert lv["non-drivable fallback"] == 2 and lv["curb"] == 1 and lv["drivable fallback"] == 2
