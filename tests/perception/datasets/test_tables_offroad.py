from __future__ import annotations

from sevnav.perception.datasets.tables_offroad import (
    FREIBURG,
    RELLIS,
    RUGD,
    RUGD_LEVELS,
    TAS500,
    YCOR,
)


def test_ycor_matches_the_data_readme():
    assert [(c.id, c.level) for c in YCOR.classes] == [
        (0, 0),
        (1, 3),
        (2, 2),
        (3, 3),
        (4, 2),
        (5, 1),
        (6, 1),
        (7, 1),
        (8, 1),
    ]
    assert YCOR.classes[4].colour == (255, 0, 128)


def test_rugd_builtin_table_covers_every_level_name():
    assert [c.name for c in RUGD.classes] == list(RUGD_LEVELS)
    assert [c.id for c in RUGD.classes] == list(range(25))
    assert len({c.colour for c in RUGD.classes}) == 25
    assert RUGD.level_of("water") == 2 and RUGD.level_of("gravel") == 3
    assert RUGD.level_of("rock-bed") == 1


def test_tas500_ids():
    assert [c.id for c in TAS500.classes] == [*range(23), 255]
    assert TAS500.level_of("high grass") == 2 and TAS500.level_of("ego vehicle") == 0


def test_freiburg_white_is_void_black_is_obstacle():
    lv = {c.colour: c.level for c in FREIBURG.classes}
    assert lv[(255, 255, 255)] == 0 and lv[(0, 0, 0)] == 1 and lv[(170, 170, 170)] == 3


def test_rellis_20_classes_official_ids():
    assert [c.id for c in RELLIS.classes] == [
        0,
        1,
        3,
        4,
        5,
        6,
        7,
        8,
        9,
        10,
        12,
        15,
        17,
        18,
        19,
        23,
        27,
        31,
        33,
        34,
    ]
    assert RELLIS.num_classes == 19
