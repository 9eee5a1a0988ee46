"""CostModel: validation, JSON round trip, and that every stage uses the one value."""

import dataclasses
import json
import math

import numpy as np
import pytest

from sevnav.costmap import DEFAULT_COST_MODEL, CameraModel, Costmap, CostModel, GroundProjector
from sevnav.costmap.cost_model import resolve_cost_model
from sevnav.planning import PlannerOptions


def test_defaults_are_the_documented_numbers():
    m = CostModel()
    assert (m.length_weight, m.unknown_cost) == (0.1, 1.0)
    assert m.level_costs == (1.0, 0.5, 0.0)
    assert (m.lethal_share, m.lethal_probability) == (0.25, 0.5)
    assert m == DEFAULT_COST_MODEL


def test_frozen_and_hashable():
    m = CostModel(length_weight=0.3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.length_weight = 0.2  # type: ignore[misc]
    assert hash(m) == hash(CostModel(length_weight=0.3))


def test_numbers_are_normalised_to_floats():
    m = CostModel(length_weight=np.float32(0.25), unknown_cost=2, level_costs=[1, 0.5, 0])
    assert type(m.length_weight) is float and type(m.unknown_cost) is float
    assert m.level_costs == (1.0, 0.5, 0.0) and isinstance(m.level_costs, tuple)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"length_weight": -0.1}, "length_weight"),
        ({"length_weight": math.inf}, "length_weight must be finite"),
        ({"length_weight": "0.1"}, "length_weight must be a number"),
        ({"length_weight": True}, "length_weight must be a number"),
        ({"unknown_cost": math.nan}, "unknown_cost"),
        ({"unknown_cost": -1.0}, "unknown_cost"),
        ({"level_costs": (1.0, 0.5)}, "level_costs"),
        ({"level_costs": (1.0, 0.5, 1.5)}, "in \\[0, 1\\]"),
        ({"level_costs": (0.2, 0.5, 0.0)}, "must not increase"),
        ({"level_costs": "abc"}, "level_costs"),
        ({"lethal_share": 0.0}, "lethal_share"),
        ({"lethal_share": 1.5}, "lethal_share"),
        ({"lethal_probability": math.nan}, "lethal_probability"),
    ],
)
def test_invalid_values_are_refused_on_construction(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        CostModel(**kwargs)


def test_json_round_trip_also_through_text():
    m = CostModel(0.2, None, (0.9, 0.6, 0.05), 0.4, 0.7)
    data = m.to_json()
    assert data["unknown_cost"] is None
    assert data["level_costs"] == {"impossible": 0.9, "possible": 0.6, "preferable": 0.05}
    text = json.dumps(data, allow_nan=False)
    assert CostModel.from_json(text) == m
    assert CostModel.from_json(json.loads(text)) == m
    assert CostModel.from_json({}) == CostModel()  # missing keys default
    assert CostModel.from_json({"level_costs": [1, 0.4, 0]}).level_costs == (1.0, 0.4, 0.0)


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ('{"length_wieght": 0.1}', "unknown cost model key.*'length_wieght'"),
        ("[1, 2]", "JSON object"),
        ("{", "not valid JSON"),
        ({"level_costs": {"impossible": 1, "possible": 0.5}}, "name the levels"),
        ({"lethal_share": 2}, "lethal_share"),
    ],
)
def test_bad_json_is_refused(data, needle):
    with pytest.raises(ValueError, match=needle):
        CostModel.from_json(data)


def test_resolve_gives_the_default_or_the_given_model():
    base = CostModel(length_weight=0.3, unknown_cost=2.0)
    assert resolve_cost_model() is DEFAULT_COST_MODEL
    assert resolve_cost_model(base) is base
    with pytest.raises(ValueError, match="must be a CostModel"):
        resolve_cost_model({"length_weight": 0.1})  # type: ignore[arg-type]


def test_severity_and_level_cost_map_use_the_level_costs():
    m = CostModel(level_costs=(1.0, 0.8, 0.2))
    probs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0], [0.0, 0.0, 0.5]], np.float32)
    np.testing.assert_allclose(m.severity(probs), [1.0, 0.8, 0.6], atol=1e-6)
    lv = np.array([1, 2, 3, 0], np.uint8)
    cost = m.level_cost_map(lv)
    np.testing.assert_allclose(cost[:3], [1.0, 0.8, 0.2], atol=1e-6)
    assert math.isnan(cost[3])
    assert m.level_bins[1][1] == pytest.approx(0.5)  # possible/preferable edge halfway


@pytest.fixture(scope="module")
def cam():
    return CameraModel.from_fov((60, 120), hfov_deg=70.0, height=1.2, pitch_deg=10.0)


def _probs(p_imp, p_pos, shape=(60, 120)):
    p = np.zeros((3, *shape), np.float32)
    p[0], p[1] = p_imp, p_pos
    p[2] = 1.0 - p[0] - p[1]
    return p


def test_projector_costmap_uses_the_model_lethal_rule_and_level_costs(cam):
    rng = np.random.default_rng(3)
    p_imp = rng.uniform(0.0, 0.8, (60, 120)).astype(np.float32)
    probs = _probs(p_imp, 0.1)
    proj = GroundProjector(cam, 0.2, (0.0, 12.0), (-6.0, 6.0))
    default = proj.costmap(probs)
    loose = CostModel(lethal_probability=0.3, lethal_share=0.1, level_costs=(1.0, 0.9, 0.0))
    cm = proj.costmap(probs, cost_model=loose)
    assert cm.lethal.sum() > default.lethal.sum() > 0
    grid = proj.project(probs)
    np.testing.assert_allclose(cm.cost, loose.severity(grid), equal_nan=True)
    # the same model given to the projector gives the same costmap
    via_init = GroundProjector(cam, 0.2, (0.0, 12.0), (-6.0, 6.0), cost_model=loose)
    np.testing.assert_array_equal(via_init.costmap(probs).lethal, cm.lethal)
    assert via_init.lethal_share == 0.1 and via_init.lethal_prob == 0.3


def test_the_plan_cost_model_sets_its_weights():
    from sevnav.planning import path_cost, plan

    cost = np.zeros((6, 10), np.float32)
    cost[1:, 2:8] = 1.0  # a costly (not lethal) band between start and goal
    cost[0, :] = np.nan  # an unknown row around it
    cm = Costmap(cost, np.zeros_like(cost, bool), 0.5, (0.0, -1.5))
    model = CostModel(length_weight=0.4, unknown_cost=0.2)
    a = plan(cm, (0.25, 0.25), (4.75, 0.25), options=PlannerOptions("grid"), cost_model=model)
    assert a.cost == pytest.approx(path_cost(cm, a.waypoints, cost_model=model))
    d = plan(
        cm, (0.25, 0.25), (4.75, 0.25), options=PlannerOptions(planner="grid")
    )  # defaults: unknown row costs 1
    assert d.cost == pytest.approx(path_cost(cm, d.waypoints))
    assert a.waypoints[:, 1].min() == -1.25 and a.unknown_share > 0  # the cheap unknown row
    assert d.waypoints[:, 1].min() == 0.25 and d.unknown_share == 0  # straight through


def test_json_nested_too_deeply_is_an_input_error():
    deep = '{"level_costs": ' + "[" * 100_000 + "]" * 100_000 + "}"
    with pytest.raises(ValueError, match="nested too deeply"):
        CostModel.from_json(deep)
