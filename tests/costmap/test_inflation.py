from __future__ import annotations

import math

import numpy as np
import pytest

from sevnav.costmap.grid import Costmap
from sevnav.costmap.inflation import inflate, inflation_cost, inscribed_mask, lethal_distance
from sevnav.costmap.nav2_io import to_nav2_costmap

RES = 0.1


def _costmap(cost, lethal_cells=(), *, origin=(1.0, -2.0), frame_id="base_link"):
    cost = np.asarray(cost, dtype=np.float32)
    lethal = np.zeros(cost.shape, dtype=bool)
    for ix, iy in lethal_cells:
        lethal[iy, ix] = True
    cost = np.where(lethal, np.float32(1.0), cost)
    return Costmap(cost, lethal, RES, origin, frame_id)


def _brute_distance(shape, cells, res=RES):
    """Distance [m] from each cell centre to the nearest of ``cells`` ((ix, iy) pairs)."""
    iy, ix = np.mgrid[: shape[0], : shape[1]]
    d = np.full(shape, np.inf)
    for cx, cy in cells:
        d = np.minimum(d, np.hypot(ix - cx, iy - cy) * res)
    return d


def _nav2_compute_cost(d_cells, res, r, k):
    """Nav2's ``InflationLayer::computeCost`` for a distance in cells, written out."""
    if d_cells == 0:
        return 254
    if d_cells * res <= r:
        return 253
    return int(252 * math.exp(-k * (d_cells * res - r)))


def _nav2_master_grid(static, lethal_cells, res, r, rmax, k):
    """Nav2's master grid: a static layer ``static`` (uint8) then the inflation layer.

    Cached distances ``hypot(dx, dy)`` [cells] out to ``ceil(rmax / res)`` cells, each cell
    taking its nearest lethal cell; unknown (255) is overwritten only by >= 253.
    """
    out = np.array(static, dtype=np.uint8)
    reach = math.ceil(rmax / res)
    for iy in range(out.shape[0]):
        for ix in range(out.shape[1]):
            d = min(math.hypot(ix - cx, iy - cy) for cx, cy in lethal_cells)
            if d > reach:
                continue
            cost = _nav2_compute_cost(d, res, r, k)
            old = int(out[iy, ix])
            out[iy, ix] = cost if old == 255 and cost >= 253 else max(old, cost)
    return out


# -- inflation_cost: Nav2 computeCost -------------------------------------------------------------


def test_inflation_cost_matches_nav2_formula():
    r, k, rmax = 0.3, 10.0, 0.55
    d = np.array([0.0, 0.05, 0.3, 0.31, 0.4, 0.5, 0.55, 0.56, 3.0, np.inf])
    got = inflation_cost(d, inscribed_radius=r, inflation_radius=rmax, cost_scaling_factor=k)
    expected = [254, 253, 253]
    expected += [math.floor(252 * math.exp(-k * (x - r))) for x in (0.31, 0.4, 0.5, 0.55)]
    expected += [0, 0, 0]
    assert got.dtype == np.uint8
    assert got.tolist() == expected


def test_inflation_cost_keeps_shape_and_decreases_with_distance():
    d = np.linspace(0.0, 1.0, 24).reshape(4, 6)
    got = inflation_cost(d, inscribed_radius=0.1, inflation_radius=0.8, cost_scaling_factor=3.0)
    assert got.shape == (4, 6)
    assert np.all(np.diff(got.ravel().astype(int)) <= 0)


def test_inflation_cost_zero_inscribed_radius_marks_only_the_obstacle():
    got = inflation_cost([0.0, 1e-3, 0.1], inscribed_radius=0.0, cost_scaling_factor=10.0)
    assert got[0] == 254
    assert got[1] == math.floor(252 * math.exp(-10.0 * 1e-3))
    assert got[2] == math.floor(252 * math.exp(-1.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"inscribed_radius": -0.1}, "inscribed_radius"),
        ({"inscribed_radius": 0.6, "inflation_radius": 0.5}, "inflation_radius"),
        ({"inscribed_radius": float("nan")}, "inscribed_radius"),
        ({"inscribed_radius": 0.1, "cost_scaling_factor": -1.0}, "cost_scaling_factor"),
    ],
)
def test_inflation_cost_rejects_bad_radii(kwargs, match):
    with pytest.raises(ValueError, match=match):
        inflation_cost([0.1], **kwargs)


def test_inflation_cost_rejects_negative_or_nan_distance():
    with pytest.raises(ValueError, match="distance"):
        inflation_cost([-0.1], inscribed_radius=0.1)
    with pytest.raises(ValueError, match="distance"):
        inflation_cost([np.nan], inscribed_radius=0.1)


# -- lethal_distance ---------------------------------------------------------------------------


def test_lethal_distance_is_exact_euclidean_between_centres():
    shape, cells = (7, 11), [(2, 1), (9, 5)]
    lethal = np.zeros(shape, bool)
    for ix, iy in cells:
        lethal[iy, ix] = True
    got = lethal_distance(lethal, 0.25)
    np.testing.assert_allclose(got, _brute_distance(shape, cells, 0.25), rtol=1e-6, atol=1e-9)


def test_lethal_distance_without_lethal_is_infinite():
    assert np.isinf(lethal_distance(np.zeros((3, 4), bool), RES)).all()


def test_lethal_distance_rejects_bad_input():
    with pytest.raises(ValueError, match="2-D"):
        lethal_distance(np.zeros(5, bool), RES)
    with pytest.raises(ValueError, match="resolution"):
        lethal_distance(np.zeros((2, 2), bool), 0.0)


# -- inflate -------------------------------------------------------------------------------------


def test_inflate_golden_disc_and_ring_around_asymmetric_obstacle():
    shape, cells = (9, 13), [(3, 2)]
    r, rmax, k = 0.2, 0.45, 10.0
    cm = _costmap(np.zeros(shape), cells)
    out = inflate(cm, inscribed_radius=r, inflation_radius=rmax, cost_scaling_factor=k)
    d = _brute_distance(shape, cells)
    inside = d <= r
    ring = ~inside & (d <= 5 * RES + 1e-9)  # Nav2: ceil(0.45 / 0.1) = 5 cells
    np.testing.assert_array_equal(out.lethal, inside)
    np.testing.assert_array_equal(out.cost[inside], 1.0)
    levels = np.floor(252 * np.exp(-k * (d[ring] - r)))
    np.testing.assert_allclose(out.cost[ring], levels / 252, rtol=1e-6)
    np.testing.assert_array_equal(out.cost[~inside & ~ring], 0.0)
    assert (d[ring] > rmax).any()  # the ring reaches past 0.45 m to whole cells
    # the disc is centred on cell (ix=3, iy=2), not on its transpose
    assert out.lethal[2, 5] and not out.lethal[5, 2]


def test_a_cell_exactly_at_the_inscribed_radius_gets_251_as_in_nav2():
    # 0.1 m cells, radius 0.3 m: 3 cells away, 3 · 0.1 = 0.30000000000000004 > 0.3 in Nav2's
    # double arithmetic, so the cell is outside the inscribed disc: ⌊252 · exp(−4e−16)⌋ = 251
    cm = _costmap(np.zeros((7, 11)), [(4, 3)])
    r, rmax, k = 0.3, 0.55, 10.0
    out = inflate(cm, inscribed_radius=r, inflation_radius=rmax, cost_scaling_factor=k)
    nav2 = to_nav2_costmap(out, inscribed=inscribed_mask(cm, r))
    assert nav2[3, 7] == 251 and nav2[3, 1] == 251 and nav2[0, 4] == 251 and nav2[6, 4] == 251
    assert nav2[5, 6] == 253  # hypot(2, 2) · 0.1 = 0.283 <= 0.3
    assert not out.lethal[3, 7] and out.lethal[3, 6]
    assert not inscribed_mask(cm, r)[3, 7]
    assert inflation_cost([3 * 0.1], inscribed_radius=r).tolist() == [251]
    assert lethal_distance(cm.lethal, RES)[3, 7] == 3 * 0.1


def test_inflate_export_equals_nav2_master_grid():
    rng = np.random.default_rng(3)
    shape, cells = (15, 17), [(4, 6), (12, 9), (13, 9)]
    cost = rng.uniform(0.0, 0.8, shape).astype(np.float32)
    cost[rng.uniform(size=shape) < 0.15] = np.nan
    r, rmax, k = 0.3, 0.55, 10.0
    cm = _costmap(cost, cells)
    out = inflate(cm, inscribed_radius=r, inflation_radius=rmax, cost_scaling_factor=k)
    got = to_nav2_costmap(out, inscribed=inscribed_mask(cm, r))
    expected = _nav2_master_grid(to_nav2_costmap(cm), cells, RES, r, rmax, k)
    np.testing.assert_array_equal(got, expected)
    assert {251, 253, 254, 255} <= set(np.unique(got).tolist())


def test_inflation_cost_with_resolution_reaches_whole_cells():
    d = np.arange(8) * RES
    got = inflation_cost(d, inscribed_radius=0.2, inflation_radius=0.55, resolution=RES)
    expected = [_nav2_compute_cost(i, RES, 0.2, 10.0) for i in range(7)] + [0]
    assert got.tolist() == expected
    plain = inflation_cost(d, inscribed_radius=0.2, inflation_radius=0.55)
    assert plain[6] == 0 and got[6] > 0


def test_inflate_combines_with_severity_by_max():
    shape = (5, 9)
    base = np.full(shape, 0.6, np.float32)
    cm = _costmap(base, [(0, 2)])
    out = inflate(cm, inscribed_radius=0.1, inflation_radius=0.5, cost_scaling_factor=5.0)
    d = _brute_distance(shape, [(0, 2)])
    ring = (d > 0.1 + 1e-9) & (d <= 0.5 + 1e-9)
    expected = np.maximum(0.6, np.floor(252 * np.exp(-5.0 * (d[ring] - 0.1))) / 252)
    np.testing.assert_allclose(out.cost[ring], expected, rtol=1e-6)
    assert (out.cost[ring] > 0.6).any() and (out.cost[ring] == np.float32(0.6)).any()
    np.testing.assert_array_equal(out.cost[d > 0.5 + 1e-9], np.float32(0.6))


def test_inflate_is_seeded_by_lethal_only():
    cost = np.zeros((6, 6), np.float32)
    cost[2, 3] = 1.0  # high graded cost, not lethal
    cost[4, 1] = np.nan  # unknown
    cm = _costmap(cost)
    out = inflate(cm, inscribed_radius=0.2, inflation_radius=0.5)
    assert not out.lethal.any()
    np.testing.assert_array_equal(out.cost, cm.cost)


def test_inflate_unknown_becomes_lethal_only_within_inscribed_radius():
    cost = np.full((5, 12), np.nan, np.float32)
    cm = _costmap(cost, [(1, 2)])
    out = inflate(cm, inscribed_radius=0.2, inflation_radius=0.6, cost_scaling_factor=10.0)
    d = _brute_distance(cost.shape, [(1, 2)])
    inside = d <= 0.2
    np.testing.assert_array_equal(out.lethal, inside)
    np.testing.assert_array_equal(out.cost[inside], 1.0)
    assert np.isnan(out.cost[~inside]).all()


def test_inflate_keeps_geometry_and_frame():
    cm = _costmap(np.zeros((4, 7)), [(6, 3)], origin=(-3.5, 2.25), frame_id="odom")
    out = inflate(cm, inscribed_radius=0.15, inflation_radius=0.3)
    assert out.shape == cm.shape
    assert out.origin == (-3.5, 2.25)
    assert out.resolution == RES
    assert out.frame_id == "odom"
    assert not cm.lethal[2, 5] and out.lethal[2, 5]  # input untouched, output inflated


def test_inflate_zero_inscribed_radius_keeps_lethal_set():
    cm = _costmap(np.zeros((5, 5)), [(2, 2)])
    out = inflate(cm, inscribed_radius=0.0, inflation_radius=0.3, cost_scaling_factor=1.0)
    np.testing.assert_array_equal(out.lethal, cm.lethal)
    assert out.cost[2, 3] == pytest.approx(math.floor(252 * math.exp(-0.1)) / 252, rel=1e-6)


def test_inflate_rejects_bad_radii():
    cm = _costmap(np.zeros((3, 3)), [(1, 1)])
    with pytest.raises(ValueError, match="inflation_radius"):
        inflate(cm, inscribed_radius=0.5, inflation_radius=0.4)
    with pytest.raises(ValueError, match="inscribed_radius"):
        inflate(cm, inscribed_radius=-0.1)


def test_default_ring_reaches_at_least_the_inscribed_radius():
    """A robot wider than Nav2's default 0.55 m inflation radius inflates with the defaults."""
    cm = _costmap(np.zeros((5, 40)), [(0, 2)])
    out = inflate(cm, inscribed_radius=0.8)  # failed: "inflation_radius must be >= ..."
    d = _brute_distance(cm.shape, [(0, 2)])
    np.testing.assert_array_equal(out.lethal, d <= 0.8 + 1e-9)
    np.testing.assert_array_equal(out.cost[d > 0.8 + 1e-9], 0.0)  # no ring beyond the radius
    narrow = inflate(cm, inscribed_radius=0.2)  # Nav2's 0.55 m ring beyond a small robot
    reach = 0.6  # Nav2 rounds the 0.55 m ring up to whole cells: ceil(0.55 / 0.1) = 6 cells
    ring = (d > 0.2 + 1e-9) & (d <= reach + 1e-9)
    expected = np.floor(252 * np.exp(-10.0 * (d[ring] - 0.2))) / 252  # Nav2's uint8 ring cost
    np.testing.assert_allclose(narrow.cost[ring], expected, rtol=1e-5)
    assert (narrow.cost[d > reach + 1e-9] == 0).all()
    codes = inflation_cost([0.0, 0.7, 0.8, 0.9], inscribed_radius=0.8)
    assert codes.tolist() == [254, 253, 253, 0]


def test_inscribed_mask_excludes_lethal_cells():
    cm = _costmap(np.zeros((5, 6)), [(2, 2)])
    mask = inscribed_mask(cm, 0.15)
    expected = (_brute_distance((5, 6), [(2, 2)]) <= 0.15) & ~cm.lethal
    np.testing.assert_array_equal(mask, expected)
    assert mask.sum() == 8


def _kilted():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).with_name("nav2_inflation_layer.py")
    spec = importlib.util.spec_from_file_location("nav2_inflation_layer", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.nav2_inflate


def test_export_against_nav2_kilted_brushfire_differs_only_where_it_takes_a_farther_source():
    """Nav2's brushfire gives each cell the cost of the lethal cell whose chain reached it
    first; sevnav takes the exact nearest. They agree cell for cell except at the few cells
    where the first chain came from a farther lethal cell: there sevnav's cost is higher
    (a ring cost, or 253 where Nav2 has a lower ring cost or keeps an unknown cell 255)."""
    nav2_inflate = _kilted()
    rng = np.random.default_rng(3)
    shape = (60, 80)
    differing = total = 0
    for _ in range(3):
        cost = rng.random(shape).astype(np.float32)
        cost[rng.random(shape) < 0.15] = np.nan
        lethal = rng.random(shape) < 0.02
        lethal[20:24, 30:50] = True
        cost[lethal] = 1.0
        cm = Costmap(cost, lethal, RES, (0.0, -3.0), "base_link")
        for r, rmax, k in [(0.0, 0.55, 10.0), (0.3, 0.55, 10.0), (0.25, 1.0, 3.0)]:
            ours = to_nav2_costmap(
                inflate(cm, inscribed_radius=r, inflation_radius=rmax, cost_scaling_factor=k),
                inscribed=inscribed_mask(cm, r),
            )
            theirs = nav2_inflate(to_nav2_costmap(cm), RES, r, rmax, k)
            d = ours != theirs
            differing += int(d.sum())
            total += d.size
            assert (ours[d] > np.where(theirs[d] == 255, 0, theirs[d])).all()
            exact = inflation_cost(
                lethal_distance(lethal, RES),
                inscribed_radius=r,
                inflation_radius=rmax,
                cost_scaling_factor=k,
                resolution=RES,
            )
            assert (ours[d] == exact[d]).all()  # sevnav: the exact nearest lethal cell
    assert 0 < differing < 1e-3 * total
