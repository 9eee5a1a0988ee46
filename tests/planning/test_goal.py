import pytest
from ascii_maps import ascii_costmap

from sevnav.costmap import CostModel
from sevnav.planning import NoPathFound, default_goal

# the first text row is iy = 0 (y = -2 .. -1 with this origin); the start is in row iy = 2
ORIGIN = (0.0, -2.0)
START = (0.5, 0.5)


def test_most_driveable_then_straightest_in_the_far_band():
    cm = ascii_costmap(
        """
        ......x.
        ......xo
        ......x#
        ......x.
        """,
        origin=ORIGIN,
    )
    # far band: columns 6 and 7 ('x' is impossible-ish, 'o' possible, '.' preferable);
    # preferable cells at (7, 0) (bearing -15.9°) and (7, 3) (+8.1°): the straighter wins
    assert default_goal(cm, START) == (7.5, 1.5)


def test_straight_ahead_wins_within_the_best_level():
    cm = ascii_costmap(
        """
        ........
        ........
        ........
        ........
        """,
        origin=ORIGIN,
    )
    assert default_goal(cm, START) == (7.5, 0.5)


def test_unknown_and_unreachable_cells_are_not_goals():
    cm = ascii_costmap(
        """
        .....#??
        .....#..
        .....###
        ......?o
        """,
        origin=ORIGIN,
    )
    # (6, 1), (7, 1) are preferable but walled off; (6, 3) unknown; (7, 3) possible and reachable
    assert default_goal(cm, START) == (7.5, 1.5)
    # with unknown cells forbidden, (7, 3) is cut off behind (6, 3): the far band is then
    # columns 4-5, all preferable, and (5, 3) has the smallest bearing (11.3°)
    assert default_goal(cm, START, cost_model=CostModel(unknown_cost=None)) == (5.5, 1.5)


def test_far_fraction_widens_the_band():
    cm = ascii_costmap(
        """
        ...o
        S..o
        ...o
        """,
    )
    start = (0.5, 1.5)
    assert default_goal(cm, start) == (3.5, 1.5)  # only the far column: possible
    assert default_goal(cm, start, far_fraction=0.3) == (2.5, 1.5)  # preferable nearer


def test_no_reachable_known_cell():
    cm = ascii_costmap(
        """
        ?#.
        ##.
        """
    )
    with pytest.raises(NoPathFound, match="no default goal"):
        default_goal(cm, (0.5, 0.5))


def test_bad_far_fraction():
    cm = ascii_costmap("...")
    with pytest.raises(ValueError, match="far_fraction"):
        default_goal(cm, (0.5, 0.5), far_fraction=0.0)


def test_goal_needs_room_away_from_lethal_cells():
    # 0.25 m cells; straight ahead the free area narrows to a 1-cell tip between lethal
    # cells (no 0.5 m of room); off to the side at the same depth there is open ground
    cm = ascii_costmap(
        """
        ........
        ........
        .......#
        ......#.
        S.......
        ......#.
        .......#
        """,
        resolution=0.25,
    )
    start = (0.125, 1.125)
    tip = default_goal(cm, start, clearance=0.0)
    assert tip == (1.875, 1.125)  # straight ahead, in the tip
    # with 0.5 m (2 cells) of room required, the tip is out; of the roomy cells (7, 0) is
    # in the far band (2.02 m away) with the smallest bearing (-29.7°, vs -33.7° for (6, 0))
    assert default_goal(cm, start) == (1.875, 0.125)
    with pytest.raises(ValueError, match="clearance"):
        default_goal(cm, start, clearance=-1.0)
