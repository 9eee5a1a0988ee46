import math

import numpy as np
import pytest
from ascii_maps import ascii_costmap, cells_of, centre, marked_cell

from sevnav.costmap import Costmap, CostModel
from sevnav.planning.cost import path_cost
from sevnav.planning.grid_planner import cell_costs, cost_field, plan_grid, shortcut_indices
from sevnav.planning.path import NoPathFound

# Golden cases. Each expected path was checked to be the *only* optimum: the cells with
# field_from_start + field_from_goal == optimum are exactly these (test_golden_paths_are_unique).
MAZE = """
S#...
.#.#.
.#.#.
...#G
"""
MAZE_PATH = [
    (0, 0),
    (0, 1),
    (0, 2),
    (0, 3),
    (1, 3),
    (2, 3),
    (2, 2),
    (2, 1),
    (2, 0),
    (3, 0),
    (4, 0),
    (4, 1),
    (4, 2),
    (4, 3),
]

DETOUR = """
.......
SoxxxoG
ooooooo
"""
DETOUR_PATH = [(0, 1), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0), (6, 1)]

# asymmetric in x and y: a swap of the axes would give another path
TRANSPOSE = """
S.o.
.x#.
o..G
"""
TRANSPOSE_PATH = [(0, 0), (0, 1), (1, 2), (2, 2), (3, 2)]

UNKNOWN = """
S???G
x...x
"""
UNKNOWN_PATHS = {
    1.0: [(0, 0), (1, 1), (2, 1), (3, 1), (4, 0)],  # unknown costs as much as 'x'
    0.0: [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)],  # free unknown: straight through
    # forbidden: no diagonal beside an unknown cell either
    None: [(0, 0), (0, 1), (1, 1), (2, 1), (3, 1), (4, 1), (4, 0)],
}

GOLDEN = [
    (MAZE, 1.0, MAZE_PATH),
    (DETOUR, 1.0, DETOUR_PATH),
    (TRANSPOSE, 1.0, TRANSPOSE_PATH),
    *[(UNKNOWN, uc, path) for uc, path in UNKNOWN_PATHS.items()],
]


def _ends(text, cm):
    return centre(cm, marked_cell(text, "S")), centre(cm, marked_cell(text, "G"))


@pytest.mark.parametrize(("text", "unknown_cost", "expected"), GOLDEN)
def test_golden_paths(text, unknown_cost, expected):
    cm = ascii_costmap(text)
    s, g = _ends(text, cm)
    waypoints = plan_grid(cm, s, g, cost_model=CostModel(unknown_cost=unknown_cost))
    assert cells_of(cm, waypoints) == expected
    np.testing.assert_array_equal(waypoints, cm.map_to_world(expected))


@pytest.mark.parametrize(("text", "unknown_cost", "expected"), GOLDEN)
def test_golden_paths_are_unique(text, unknown_cost, expected):
    cm = ascii_costmap(text)
    s, g = _ends(text, cm)
    from_s = cost_field(cm, s, cost_model=CostModel(unknown_cost=unknown_cost))
    from_g = cost_field(cm, g, cost_model=CostModel(unknown_cost=unknown_cost))
    optimum = from_s[expected[-1][1], expected[-1][0]]
    on_optimum = np.isclose(from_s + from_g, optimum, rtol=0.0, atol=1e-9)
    iy, ix = np.nonzero(on_optimum)
    assert set(zip(ix.tolist(), iy.tolist(), strict=True)) == set(expected)


def test_reported_cost_equals_path_cost_and_field():
    rng = np.random.default_rng(0)
    cost = rng.random((30, 40)).astype(np.float32)
    lethal = rng.random((30, 40)) > 0.85
    lethal[0, 0] = lethal[29, 39] = False
    cm = Costmap(cost, lethal, 0.1, origin=(0.0, -1.5))
    s, g = cm.map_to_world([[0, 0], [39, 29]])
    waypoints = plan_grid(cm, tuple(s), tuple(g))
    field = cost_field(cm, tuple(s))
    assert path_cost(cm, waypoints) == pytest.approx(field[29, 39], rel=1e-12)


def test_exact_start_and_goal_points_are_the_ends():
    cm = ascii_costmap(DETOUR, resolution=0.5, origin=(1.0, -2.0))
    s, g = (1.1, -1.4), (4.4, -1.1)  # inside the S and G cells, off their centres
    waypoints = plan_grid(cm, s, g)
    np.testing.assert_array_equal(waypoints[0], s)
    np.testing.assert_array_equal(waypoints[-1], g)
    assert cells_of(cm, waypoints[1:-1]) == DETOUR_PATH


def test_same_cell_is_a_straight_segment():
    cm = ascii_costmap(DETOUR)
    np.testing.assert_array_equal(plan_grid(cm, (0.2, 1.2), (0.8, 1.9)), [[0.2, 1.2], [0.8, 1.9]])


def test_never_squeezes_between_obstacles_touching_at_a_corner():
    cm = ascii_costmap("""
    S#
    #G
    """)
    with pytest.raises(NoPathFound) as info:
        plan_grid(cm, (0.5, 0.5), (1.5, 1.5))
    assert info.value.status == "Unreachable"
    assert math.isinf(cost_field(cm, (0.5, 0.5))[1, 1])


def test_walled_off_goal_is_unreachable():
    cm = ascii_costmap("""
    S.#..
    ..#.G
    ..#..
    """)
    with pytest.raises(NoPathFound, match="cannot be reached"):
        plan_grid(cm, (0.5, 0.5), (4.5, 1.5))


def test_cell_costs():
    cm = ascii_costmap("""
    .o#?
    """)
    np.testing.assert_allclose(
        cell_costs(cm, cost_model=CostModel(length_weight=0.2)), [[0.2, 0.7, np.inf, 1.2]]
    )
    np.testing.assert_allclose(
        cell_costs(cm, cost_model=CostModel(unknown_cost=None)), [[0.1, 0.6, np.inf, np.inf]]
    )


def test_shortcut_never_raises_cost_and_keeps_ends():
    rng = np.random.default_rng(1)
    for trial in range(5):
        cost = rng.random((25, 25)).astype(np.float32)
        lethal = rng.random((25, 25)) > 0.9
        lethal[0, 0] = lethal[24, 24] = False
        cm = Costmap(cost, lethal, 0.2)
        try:
            waypoints = plan_grid(cm, (0.1, 0.1), (4.9, 4.9))
        except NoPathFound:
            continue
        kept = shortcut_indices(cm, waypoints)
        assert kept[0] == 0 and kept[-1] == len(waypoints) - 1
        assert np.all(np.diff(kept) > 0)
        assert path_cost(cm, waypoints[kept]) <= path_cost(cm, waypoints) + 1e-9, trial


def test_shortcut_straightens_a_free_staircase():
    cm = Costmap(np.zeros((10, 10), np.float32), np.zeros((10, 10), bool), 1.0)
    waypoints = plan_grid(cm, (0.5, 0.5), (9.5, 3.5))
    kept = shortcut_indices(cm, waypoints)
    assert len(waypoints) > 2
    np.testing.assert_array_equal(kept, [0, len(waypoints) - 1])
    assert path_cost(cm, waypoints[kept]) == pytest.approx(0.1 * math.hypot(9, 3))
