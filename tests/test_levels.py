"""The levels' one home: names, ranks, costs, expected value, severity and bins."""

import math

import numpy as np
import pytest

from sevnav import levels
from sevnav.levels import (
    DEFAULT_LEVEL_COSTS,
    LEVEL_BINS,
    LEVEL_NAMES,
    LEVEL_RANKS,
    cost_from_levels,
    expected_driveability,
    level_bins,
    severity_cost,
    severity_from_expected,
)


def test_names_ranks_and_costs_agree():
    assert LEVEL_NAMES == ("impossible", "possible", "preferable")
    assert LEVEL_RANKS == (levels.IMPOSSIBLE, levels.POSSIBLE, levels.PREFERABLE) == (1, 2, 3)
    # the default cost of a level is its severity (3 − r) / 2
    assert DEFAULT_LEVEL_COSTS == tuple((3 - r) / 2 for r in LEVEL_RANKS)


def test_expected_and_severity_of_asymmetric_probabilities():
    probs = np.array([[0.7, 0.0, 0.1], [0.2, 0.0, 0.3], [0.1, 1.0, 0.6]], np.float32)
    e = expected_driveability(probs)
    np.testing.assert_allclose(e, [1.4, 3.0, 2.5], atol=1e-6)
    c = severity_cost(probs)
    np.testing.assert_allclose(c, (3 - e) / 2, atol=1e-6)
    np.testing.assert_allclose(c, severity_from_expected(e), atol=1e-7)
    # Σ p·cost with the default costs is the same number
    np.testing.assert_allclose(c, probs[0] + 0.5 * probs[1], atol=1e-6)
    assert e.dtype == np.float32 and c.dtype == np.float32


def test_severity_with_other_level_costs_is_the_weighted_sum():
    probs = np.array([[0.5, 0.0], [0.5, 0.2], [0.0, 0.8]], np.float32)
    c = severity_cost(probs, (1.0, 0.8, 0.1))
    np.testing.assert_allclose(c, [0.9, 0.8 * 0.2 + 0.1 * 0.8], atol=1e-6)


def test_nan_stays_nan_and_rounding_is_clipped():
    probs = np.array([[np.nan, 0.0], [np.nan, 0.0], [np.nan, 1.0000001]], np.float32)
    c = severity_cost(probs)
    assert math.isnan(c[0]) and c[1] == 0.0


def test_probabilities_need_three_channels_first():
    with pytest.raises(ValueError, match="3 channels"):
        severity_cost(np.zeros((2, 4)))


def test_cost_from_levels_table_and_bad_value():
    lv = np.array([[3, 2, 1, 0]], np.uint8)
    np.testing.assert_array_equal(cost_from_levels(lv)[0, :3], [0.0, 0.5, 1.0])
    assert math.isnan(cost_from_levels(lv)[0, 3])
    np.testing.assert_allclose(
        cost_from_levels(lv, (0.9, 0.4, 0.2))[0, :3], [0.2, 0.4, 0.9], rtol=1e-6
    )
    with pytest.raises(ValueError, match="got value 4"):
        cost_from_levels(np.array([1, 4], np.uint8))


def test_bins_put_each_level_cost_in_its_own_bin():
    assert LEVEL_BINS == level_bins(DEFAULT_LEVEL_COSTS)
    assert [b[1:] for b in LEVEL_BINS] == [(0.75, math.inf), (0.25, 0.75), (-1.0, 0.25)]
    costs = (1.0, 0.8, 0.1)
    bins = level_bins(costs)
    for (name, low, high), c in zip(bins, costs, strict=True):
        assert low < c <= high, name
    assert bins[0][1] == pytest.approx(0.9) and bins[2][2] == pytest.approx(0.45)


def test_the_costmap_names_are_the_same_functions():
    from sevnav.costmap import cost_from_levels as c1
    from sevnav.costmap import expected_driveability as e1
    from sevnav.costmap import severity_cost as s1
    from sevnav.planning.cost import LEVEL_BINS as bins

    assert (c1, s1, e1, bins) == (
        cost_from_levels,
        severity_cost,
        expected_driveability,
        LEVEL_BINS,
    )
