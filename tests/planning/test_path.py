import dataclasses
import json
import math

import numpy as np
import pytest

from sevnav.costmap import Costmap, CostModel
from sevnav.planning import NoPathFound, PlannedPath


def _path(**kw):
    base = dict(
        waypoints=[[0.0, 0.0], [1.0, 0.5]],
        headings=None,
        frame_id="base_link",
        planner="grid",
        space="r2",
        solve_time=0.01,
        cost=0.2,
        length=1.1,
        max_cost=0.5,
    )
    return PlannedPath(**{**base, **kw})


def test_waypoints_are_a_read_only_float64_copy():
    src = np.array([[0.0, 0.0], [1.0, 0.5]], dtype=np.float32)
    path = _path(waypoints=src)
    assert path.waypoints.dtype == np.float64 and not path.waypoints.flags.writeable
    src[0, 0] = 9.0
    assert path.waypoints[0, 0] == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        path.cost = 0.0


def test_bad_shapes():
    with pytest.raises(ValueError, match=r"waypoints must have shape \(N, 2\)"):
        _path(waypoints=[0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match=r"headings must have shape \(2,\)"):
        _path(headings=[0.0])


def test_to_dict_is_json_ready_and_maps_inf_to_none():
    d = _path(headings=[0.0, 0.3], min_clearance=math.inf, max_cost=math.nan).to_dict()
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text)["min_clearance_m"] is None
    assert d["max_cost"] is None
    assert d["waypoints_m"] == [[0.0, 0.0], [1.0, 0.5]]
    assert d["headings_rad"] == [0.0, 0.3]


def test_from_waypoints_measures_on_the_costmap():
    cm = Costmap(np.array([[0.0, 0.5]], np.float32), np.zeros((1, 2), bool), 1.0)
    path = PlannedPath.from_waypoints(
        cm,
        [[0.5, 0.5], [1.5, 0.5]],
        headings=None,
        planner="grid",
        space="r2",
        solve_time=0.0,
        cost_model=CostModel(length_weight=0.1, unknown_cost=1.0),
    )
    assert path.cost == pytest.approx(0.5 * 0.1 + 0.5 * 0.6)
    assert path.length == pytest.approx(1.0)
    assert path.level_shares == pytest.approx({"impossible": 0, "possible": 0.5, "preferable": 0.5})


def test_no_path_found_is_a_runtime_error_with_status():
    exc = NoPathFound("nothing", status="Timeout", planner="bitstar")
    assert isinstance(exc, RuntimeError)
    assert (exc.status, exc.planner, str(exc)) == ("Timeout", "bitstar", "nothing")
