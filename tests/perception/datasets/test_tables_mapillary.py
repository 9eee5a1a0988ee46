from __future__ import annotations

from sevnav.perception.datasets.tables_mapillary import MAPILLARY

# The reference's grouping, written as name rules (independent of the table's rows).
PREFERABLE = {
    "construction--flat--road",
    "construction--flat--bike-lane",
    "construction--flat--service-lane",
    "construction--flat--driveway",
    "construction--flat--pedestrian-area",
    "construction--flat--crosswalk-plain",
    "construction--flat--curb-cut",
    "object--manhole",
    "object--catch-basin",
    "object--water-valve",
    "void--ground",
}
POSSIBLE = {
    "construction--flat--sidewalk",
    "construction--flat--parking",
    "construction--flat--parking-aisle",
    "construction--flat--rail-track",
    "construction--flat--road-shoulder",
    "construction--flat--traffic-island",
    "nature--sand",
    "nature--snow",
    "nature--terrain",
    "nature--water",
    "object--pothole",
}
VOID = {"void--ego-vehicle", "void--unlabeled"}


def _rule(name: str) -> int:
    if name in PREFERABLE or name.startswith(("marking--", "marking-only--")):
        return 3
    if name in POSSIBLE:
        return 2
    return 0 if name in VOID else 1


def test_124_classes_in_config_order():
    names = [c.name for c in MAPILLARY.classes]
    assert len(names) == 124 and names == sorted(names)  # config_v2.0.json is alphabetical
    assert [c.id for c in MAPILLARY.classes] == list(range(124))
    assert names[21] == "construction--flat--road" and names[123] == "void--unlabeled"


def test_levels_follow_the_reference_groups():
    for c in MAPILLARY.classes:
        assert c.level == _rule(c.name), c.name
    counts = [sum(c.level == k for c in MAPILLARY.classes) for k in range(4)]
    assert counts == [2, 76, 11, 35]


def test_the_one_colour_collision_across_levels():
    by_colour = {}
    for c in MAPILLARY.classes:
        by_colour.setdefault(c.colour, set()).add(c.level)
    assert {k: v for k, v in by_colour.items() if len(v) > 1} == {(110, 110, 110): {2, 3}}
