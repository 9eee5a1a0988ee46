import numpy as np
import pytest

from sevnav.costmap import Costmap, CostModel, GridSpec
from sevnav.planning.cost import path_cost
from sevnav.sim_env.encoding import (
    decode_path,
    encode_observation,
    encode_path,
    make_spaces,
    no_path_action,
)

GRID = GridSpec((4, 6), 0.5, (1.0, -1.0))  # x ∈ [1, 4), y ∈ [−1, 1)


def test_spaces_are_bounded_by_the_grid_extent():
    obs_space, act_space = make_spaces(GRID, 5, CostModel(unknown_cost=1.5))
    assert obs_space["cost"].shape == (4, 6) and obs_space["cost"].high.max() == 1.5
    assert obs_space["start"].low.tolist() == [1.0, -1.0]
    assert obs_space["start"].high.tolist() == [4.0, 1.0]
    assert act_space["waypoints"].shape == (5, 2) and act_space["count"].n == 6


def test_encode_decode_round_trip_keeps_the_points_exactly():
    pts = np.array([[1.0, 0.0], [2.25, 0.5], [3.75, -0.75]])
    action = encode_path(pts, 8)
    assert int(action["count"]) == 3
    assert np.array_equal(decode_path(action), pts)
    assert (action["waypoints"][3:] == pts[-1]).all()  # padding repeats the last point
    _, act_space = make_spaces(GRID, 8, CostModel())
    assert act_space.contains(action)


def test_long_path_drops_straight_runs_without_changing_its_cost():
    cm = Costmap(
        np.linspace(0, 1, 24, dtype=np.float32).reshape(4, 6),
        np.zeros((4, 6), bool),
        0.5,
        (1.0, -1.0),
    )
    pts = np.array([[1.1, -0.9], [1.6, -0.9], [2.1, -0.9], [2.1, -0.4], [2.6, 0.1], [3.1, 0.6]])
    action = encode_path(pts, 4)
    got = decode_path(action)
    assert got.tolist() == [[1.1, -0.9], [2.1, -0.9], [2.1, -0.4], [3.1, 0.6]]
    assert path_cost(cm, got) == pytest.approx(path_cost(cm, pts), rel=1e-12)
    with pytest.raises(ValueError, match="max_waypoints=3"):
        encode_path(pts, 3)


def test_a_path_that_turns_back_keeps_its_turning_point():
    pts = np.array([[1.0, 0.0], [3.0, 0.0], [2.0, 0.0]])
    assert decode_path(encode_path(np.vstack([pts, pts[-1:]]), 3)).tolist() == pts.tolist()


def test_no_path_action_decodes_to_fewer_than_two_points():
    assert len(decode_path(no_path_action(4))) == 0


def test_decode_rejects_malformed_actions():
    with pytest.raises(ValueError, match="count"):
        decode_path({"waypoints": np.zeros((3, 2)), "count": 4})
    with pytest.raises(ValueError, match="waypoints"):
        decode_path({"count": 1})


def test_observation_fills_unknown_with_unknown_cost_and_copies():
    cost = np.array([[0.5, np.nan]], np.float32)
    cm = Costmap(cost, np.array([[False, True]]), 1.0)
    obs = encode_observation(cm, (0.0, 0.0), (1.5, 0.5), CostModel(unknown_cost=0.8))
    assert obs["cost"].tolist() == [[0.5, pytest.approx(0.8)]]
    assert obs["known"].tolist() == [[1, 0]] and obs["lethal"].tolist() == [[0, 1]]
    again = encode_observation(cm, (0.0, 0.0), (1.5, 0.5), CostModel(unknown_cost=0.8))
    assert not np.shares_memory(obs["cost"], again["cost"])
    with pytest.raises(ValueError, match="finite unknown_cost"):
        encode_observation(cm, (0.0, 0.0), (1.5, 0.5), CostModel(unknown_cost=None))
