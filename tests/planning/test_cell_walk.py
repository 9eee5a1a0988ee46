import math
from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import Costmap, CostModel
from sevnav.planning.cell_walk import CellGrid, segment_cost_fn
from sevnav.planning.cost import path_cost


def test_segment_walk_equals_path_cost():
    rng = np.random.default_rng(7)
    cost = rng.random((17, 23)).astype(np.float32)
    cm = Costmap(cost, np.zeros((17, 23), bool), 0.25, origin=(-2.0, 1.0))
    rows = (0.1 + cost.astype(np.float64)).tolist()
    segment_cost = segment_cost_fn(rows, cm.origin, cm.resolution)
    x0, x1, y0, y1 = cm.extent
    for _ in range(200):
        a = rng.uniform((x0, y0), (x1, y1))
        b = rng.uniform((x0, y0), (x1, y1))
        assert segment_cost(*a, *b) == pytest.approx(path_cost(cm, [a, b]), rel=1e-9)
    # axis-aligned, on cell edges, and exact diagonals through corners
    for a, b in [
        ((-1.875, 1.125), (1.125, 1.125)),
        ((-1.5, 1.0), (-1.5, 4.0)),
        ((-1.875, 1.125), (-0.125, 2.875)),
        ((1.625, 3.875), (-1.875, 1.125)),
    ]:
        assert segment_cost(*a, *b) == pytest.approx(path_cost(cm, [a, b]), rel=1e-12)


def test_segment_walk_rejects_corner_touch_of_a_forbidden_cell():
    rows = [[0.1, math.inf], [0.1, 0.1]]
    segment_cost = segment_cost_fn(rows, (0.0, 0.0), 1.0)
    assert segment_cost(0.5, 0.5, 1.5, 1.5) == math.inf  # touches (ix=1, iy=0) at (1, 1)
    assert segment_cost(1.5, 1.5, 0.5, 0.5) == math.inf
    assert segment_cost(0.5, 0.5, 0.5, 1.5) == pytest.approx(0.1)
    assert segment_cost(0.5, 0.5, 1.2, 0.5) == math.inf  # enters it
    assert segment_cost(0.2, 0.7, 0.8, 0.3) == pytest.approx(0.1 * math.hypot(0.6, 0.4))


def test_cell_grid_lookups():
    cost = np.array([[0.0, 0.5], [np.nan, 0.2]], np.float32)
    lethal = np.array([[False, False], [False, True]])
    grid = CellGrid(Costmap(cost, lethal, 0.5, origin=(1.0, 2.0)), CostModel(0.1, None))
    assert grid.cost_at(1.2, 2.2) == pytest.approx(0.1)
    assert grid.cost_at(1.7, 2.2) == pytest.approx(0.6)  # ix = 1, iy = 0
    assert grid.cost_at(1.2, 2.7) == math.inf  # unknown, forbidden
    assert grid.cost_at(1.7, 2.7) == math.inf  # lethal
    assert grid.cost_at(0.9, 2.2) == math.inf  # off the grid
    assert grid.min_cost == pytest.approx(0.1)


def test_clearance_for_curved_motions_is_a_quarter_cell():
    cost = np.zeros((3, 3), np.float32)
    lethal = np.zeros((3, 3), bool)
    lethal[1, 1] = True  # the square [1, 2] × [1, 2]
    grid = CellGrid(Costmap(cost, lethal, 1.0), CostModel(0.1, 1.0))

    def ok(x, y):
        return grid.clear_of_forbidden(SimpleNamespace(getX=lambda: x, getY=lambda: y))

    assert ok(0.5, 0.5) and ok(2.6, 1.5) and ok(1.5, 0.74)
    assert not ok(1.5, 1.5)  # inside
    assert not ok(1.5, 0.8)  # within a quarter cell below it
    assert not ok(2.2, 1.5)  # within a quarter cell to the right
    assert not ok(-0.1, 0.5)  # off the grid
