from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from nav2_costmaps import asym_costmap, random_costmap

from sevnav.costmap.grid import Costmap
from sevnav.costmap.nav2_io import (
    OCCUPANCY_FROM_COST,
    cost_from_occupancy,
    occupancy_grid_to_costmap,
    to_nav2_costmap,
    to_occupancy_grid,
)

NAN = np.nan


def _publisher_value(n):
    """Nav2 Costmap2DPublisher translation, written out from its rule."""
    if n == 0:
        return 0
    if n <= 252:
        return 1 + (97 * (n - 1)) // 251
    return {253: 99, 254: 100, 255: -1}[n]


# -- Nav2 uint8 costs --------------------------------------------------------------------------


def test_to_nav2_costmap_values_and_layout():
    cm = asym_costmap()
    got = to_nav2_costmap(cm)
    assert got.dtype == np.uint8 and got.shape == (3, 4)
    expected = [[0, 63, 126, 189], [252, 255, 25, 227], [76, 151, 255, 254]]
    assert got.tolist() == expected


def test_to_nav2_costmap_rounds_every_level():
    levels = np.arange(253)
    cm = Costmap((levels / 252.0).reshape(1, -1), np.zeros((1, 253), bool), 0.1)
    np.testing.assert_array_equal(to_nav2_costmap(cm)[0], levels)


def test_to_nav2_costmap_inscribed_mask_precedence():
    cost = np.array([[0.2, NAN, 1.0, 0.4]], np.float32)
    lethal = np.array([[False, False, True, True]])
    cm = Costmap(cost, lethal, 0.1)
    inscribed = np.array([[True, True, True, False]])
    assert to_nav2_costmap(cm, inscribed=inscribed).tolist() == [[253, 253, 253, 254]]
    assert to_nav2_costmap(cm).tolist() == [[50, 255, 254, 254]]


def test_to_nav2_costmap_rejects_cost_above_one_and_bad_mask():
    cm = Costmap(np.array([[0.5, 1.5]]), np.zeros((1, 2), bool), 0.1)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        to_nav2_costmap(cm)
    ok = asym_costmap()
    with pytest.raises(ValueError, match="shape"):
        to_nav2_costmap(ok, inscribed=np.zeros((4, 3), bool))


# -- OccupancyGrid -------------------------------------------------------------------------------


def test_occupancy_translation_table_is_nav2_publisher():
    assert OCCUPANCY_FROM_COST.dtype == np.int8
    assert OCCUPANCY_FROM_COST.tolist() == [_publisher_value(n) for n in range(256)]
    assert OCCUPANCY_FROM_COST[252] == 98 and OCCUPANCY_FROM_COST[1] == 1


def test_to_occupancy_grid_field_layout_row_major_from_cell_00():
    cm = asym_costmap(frame_id="odom")
    msg = to_occupancy_grid(cm, stamp=12.25)
    assert msg["header"] == {"stamp": {"sec": 12, "nanosec": 250_000_000}, "frame_id": "odom"}
    info = msg["info"]
    assert info["width"] == 4 and info["height"] == 3
    assert info["resolution"] == pytest.approx(0.2)
    assert info["origin"]["position"] == {"x": -1.5, "y": 4.0, "z": 0.0}
    assert info["origin"]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    assert info["map_load_time"] == {"sec": 0, "nanosec": 0}
    data = msg["data"]
    assert len(data) == 12 and all(type(v) is int for v in data)
    nav2 = to_nav2_costmap(cm)
    for iy in range(3):
        for ix in range(4):
            assert data[iy * 4 + ix] == _publisher_value(int(nav2[iy, ix]))
    assert data[1] == _publisher_value(63)  # cell (ix=1, iy=0) comes second
    assert data[2 * 4 + 3] == 100 and data[4 + 1] == -1
    array = to_occupancy_grid(cm, stamp=12.25, as_array=True)
    assert array["data"].dtype == np.int8 and array["data"].shape == (12,)
    assert array["data"].tolist() == data
    assert {k: v for k, v in array.items() if k != "data"} == {
        k: v for k, v in msg.items() if k != "data"
    }


def test_to_occupancy_grid_rejects_bad_stamp():
    with pytest.raises(ValueError, match="stamp"):
        to_occupancy_grid(asym_costmap(), stamp=-1.0)


def test_cost_from_occupancy_is_static_layer_non_trinary():
    v = np.arange(-1, 101)
    got = cost_from_occupancy(v)
    expected = [255] + [math.floor(x / 100 * 254) for x in range(99)] + [253, 254]
    assert got.tolist() == expected


def test_cost_from_occupancy_rejects_out_of_range():
    with pytest.raises(ValueError, match="-1..100"):
        cost_from_occupancy([0, 101])
    with pytest.raises(ValueError, match="-1..100"):
        cost_from_occupancy([-2])
    with pytest.raises(ValueError, match="integers"):
        cost_from_occupancy([0.5])


def test_occupancy_grid_round_trip_keeps_geometry_lethal_unknown():
    cm = random_costmap(np.random.default_rng(3))
    back = occupancy_grid_to_costmap(to_occupancy_grid(cm))
    assert back.shape == cm.shape
    assert back.origin == cm.origin and back.resolution == cm.resolution
    assert back.frame_id == "odom"
    np.testing.assert_array_equal(back.lethal, cm.lethal)
    np.testing.assert_array_equal(np.isnan(back.cost), np.isnan(cm.cost) & ~cm.lethal)
    graded = np.isfinite(cm.cost) & ~cm.lethal
    assert np.abs(back.cost[graded] - cm.cost[graded]).max() <= 6.5 / 252


def test_occupancy_grid_round_trip_every_level_within_quantisation():
    n = np.arange(253)
    cm = Costmap((n / 252.0).reshape(1, -1), np.zeros((1, 253), bool), 0.1)
    back = occupancy_grid_to_costmap(to_occupancy_grid(cm))
    published = np.array([_publisher_value(int(k)) for k in n])
    expected = np.floor(published / 100 * 254) / 252
    np.testing.assert_allclose(back.cost[0], expected, atol=1e-6)
    assert np.abs(back.cost[0] - n / 252).max() <= 6.5 / 252
    assert not back.lethal.any()


def test_occupancy_grid_inscribed_reads_back_lethal():
    cm = Costmap(np.zeros((1, 3)), np.array([[True, False, False]]), 0.1)
    msg = to_occupancy_grid(cm, inscribed=np.array([[False, True, False]]))
    assert msg["data"] == [100, 99, 0]
    assert occupancy_grid_to_costmap(msg).lethal.tolist() == [[True, True, False]]


def test_occupancy_grid_to_costmap_rejects_bad_messages():
    msg = to_occupancy_grid(asym_costmap())
    short = {**msg, "data": msg["data"][:-1]}
    with pytest.raises(ValueError, match="width"):
        occupancy_grid_to_costmap(short)
    with pytest.raises(ValueError, match="info.resolution"):
        occupancy_grid_to_costmap({"info": {"width": 1, "height": 1}, "data": [0]})
    rotated = yaml.safe_load(yaml.safe_dump(msg))
    rotated["info"]["origin"]["orientation"] = {"x": 0.0, "y": 0.0, "z": 0.7071, "w": 0.7071}
    with pytest.raises(ValueError, match="unrotated"):
        occupancy_grid_to_costmap(rotated)
