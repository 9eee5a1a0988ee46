import math

import numpy as np
import pytest
from ascii_maps import ascii_costmap, centre, dense, marked_cell

from sevnav.costmap import Costmap, CostModel
from sevnav.planning import PlannerOptions, path_cost, plan
from sevnav.planning.smoothing import smooth_path, smoothness

# -- the smoothness figure --------------------------------------------------------------------


def test_smoothness_golden_case():
    s = smoothness([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 2.0]])  # left 90°, right 45°
    assert s.heading_change == pytest.approx(math.radians(135))
    assert s.max_turn == pytest.approx(math.radians(90))
    assert s.per_metre == pytest.approx(math.radians(135) / (2.0 + math.sqrt(2.0)))


def test_smoothness_skips_repeated_points_and_counts_a_reversal_as_pi():
    s = smoothness([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.5, 0.0]])
    assert s.heading_change == pytest.approx(math.pi) and s.max_turn == pytest.approx(math.pi)


@pytest.mark.parametrize("pts", [[[0.0, 0.0]], [[0.0, 0.0], [3.0, 4.0]], [[0, 0], [1, 1], [2, 2]]])
def test_straight_paths_do_not_turn(pts):
    s = smoothness(pts)
    assert (s.heading_change, s.max_turn) == (pytest.approx(0.0), pytest.approx(0.0))


def test_turns_wrap_around_pi():
    # heading 170° then -170°: a 20° left turn, not 340°
    a = math.radians(170)
    pts = [[0.0, 0.0], [math.cos(a), math.sin(a)], [math.cos(a) - math.cos(0.17), 0.0]]
    pts[2][1] = pts[1][1] - math.sin(math.radians(10))
    assert smoothness(pts).max_turn == pytest.approx(math.radians(20), abs=1e-3)


# -- smoothing never makes J worse ------------------------------------------------------------


def _random_map(seed: int) -> Costmap:
    """30 × 40 cells at 0.2 m: blocky random costs, random lethal rectangles, a few unknown."""
    rng = np.random.default_rng(seed)
    ny, nx = 30, 40
    coarse = rng.random((ny // 5 + 1, nx // 5 + 1))
    cost = np.kron(coarse, np.ones((5, 5)))[:ny, :nx] * rng.uniform(0.3, 1.0)
    cost += 0.2 * rng.random((ny, nx))  # cell-level noise: many small cost steps
    cost = np.clip(cost, 0.0, 1.0).astype(np.float32)
    lethal = np.zeros((ny, nx), bool)
    for _ in range(rng.integers(2, 7)):
        y0, x0 = rng.integers(0, ny - 3), rng.integers(4, nx - 4)
        lethal[y0 : y0 + rng.integers(2, 12), x0 : x0 + rng.integers(1, 4)] = True
    cost[rng.random((ny, nx)) < 0.03] = np.nan
    lethal[:, :2] = lethal[:, -2:] = False
    return Costmap(cost, lethal, 0.2, origin=(0.0, -3.0))


@pytest.mark.parametrize("seed", range(25))
def test_smoothing_never_raises_j_on_random_maps(seed):
    cm = _random_map(seed)
    rng = np.random.default_rng(100 + seed)
    start = (0.1 + 0.2 * rng.integers(0, 2), -3.0 + 0.2 * rng.integers(0, 30) + 0.1)
    goal = (7.9 - 0.2 * rng.integers(0, 2), -3.0 + 0.2 * rng.integers(0, 30) + 0.1)
    lw = float(rng.choice([0.0, 0.1, 1.0]))
    try:
        raw = plan(
            cm,
            start,
            goal,
            options=PlannerOptions(planner="grid"),
            cost_model=CostModel(length_weight=lw),
        )
    except Exception:  # noqa: BLE001 - a random map may have no path
        pytest.skip("no path on this random map")
    pts, yaw = smooth_path(cm, raw.waypoints, cost_model=CostModel(length_weight=lw))
    assert yaw is None
    np.testing.assert_array_equal(pts[[0, -1]], raw.waypoints[[0, -1]])
    assert path_cost(cm, pts, cost_model=CostModel(length_weight=lw)) <= path_cost(
        cm, raw.waypoints, cost_model=CostModel(length_weight=lw)
    )
    assert not cm.lethal_at(dense(pts, 0.01)).any()
    assert cm.contains(dense(pts, 0.01)).all()
    # the unknown cells cost 1 here; forbidding them must keep a forbidding path clear of them
    forbid = smooth_path(
        cm, raw.waypoints, cost_model=CostModel(length_weight=lw, unknown_cost=None)
    )[0]
    if math.isfinite(
        path_cost(cm, raw.waypoints, cost_model=CostModel(length_weight=lw, unknown_cost=None))
    ):
        assert math.isfinite(
            path_cost(cm, forbid, cost_model=CostModel(length_weight=lw, unknown_cost=None))
        )


def test_smoothing_halves_the_turning_of_a_grid_path_on_open_ground():
    cm = Costmap(np.zeros((40, 60), np.float32), np.zeros((40, 60), bool), 0.1, (0.0, -2.0))
    raw = plan(
        cm, (0.05, -1.95), (5.85, 1.25), options=PlannerOptions(planner="grid")
    )  # a staircase
    pts, _ = smooth_path(cm, raw.waypoints)
    assert path_cost(cm, pts) <= raw.cost
    assert smoothness(pts).per_metre <= 0.5 * smoothness(raw.waypoints).per_metre
    assert len(pts) == 2  # open ground: one straight segment


U_MAP = """
S.........
xxxxxxxx..
xxxxxxxx..
G.........
"""


def test_shortcuts_keep_a_cheap_detour():
    cm = ascii_costmap(U_MAP, resolution=1.0)
    start, goal = centre(cm, marked_cell(U_MAP, "S")), centre(cm, marked_cell(U_MAP, "G"))
    raw = plan(
        cm,
        start,
        goal,
        options=PlannerOptions(planner="grid"),
        cost_model=CostModel(length_weight=0.01),
    )
    pts, _ = smooth_path(cm, raw.waypoints, cost_model=CostModel(length_weight=0.01))
    assert path_cost(cm, pts, cost_model=CostModel(length_weight=0.01)) <= raw.cost
    assert (
        path_cost(cm, pts, cost_model=CostModel(length_weight=0.01)) < 0.5
    )  # still around the dear block
    # hugging the cheap cells may sharpen single turns, but the path turns less in total
    assert smoothness(pts).heading_change <= smoothness(raw.waypoints).heading_change


def test_corner_cutting_lowers_the_largest_turn():
    lethal = np.zeros((20, 20), bool)
    lethal[0:10, 0:10] = True  # an obstacle inside the corner: no shortcut past it
    cm = Costmap(np.zeros((20, 20), np.float32), lethal, 0.1, (0.0, 0.0))
    corner = np.array([[1.45, 0.05], [1.45, 1.45], [0.05, 1.45]])
    pts, _ = smooth_path(cm, corner)
    assert smoothness(corner).max_turn == pytest.approx(math.pi / 2)
    assert smoothness(pts).max_turn < math.pi / 4
    assert path_cost(cm, pts) < path_cost(cm, corner)
    assert not cm.lethal_at(dense(pts, 0.005)).any()


def test_se2_headings_follow_the_kept_waypoints():
    cm = Costmap(np.zeros((10, 10), np.float32), np.zeros((10, 10), bool), 0.1, (0.0, 0.0))
    pts = np.array([[0.05, 0.05], [0.25, 0.15], [0.45, 0.05], [0.85, 0.05]])
    pts_s, yaw_s = smooth_path(cm, pts, np.array([0.0, 0.1, 0.2, 0.3]), space="se2")
    assert yaw_s is not None and yaw_s.shape == (len(pts_s),)
    assert yaw_s[0] == 0.0 and yaw_s[-1] == 0.3


def test_bad_input():
    cm = Costmap(np.zeros((4, 4), np.float32), np.zeros((4, 4), bool), 0.1, (0.0, 0.0))
    with pytest.raises(ValueError, match="needs the headings and turning_radius"):
        smooth_path(cm, [[0.05, 0.05], [0.15, 0.15], [0.35, 0.05]], space="dubins")
    with pytest.raises(ValueError, match="headings must have shape"):
        smooth_path(cm, [[0.05, 0.05], [0.15, 0.15]], [0.0])
    with pytest.raises(ValueError, match="waypoints must have shape"):
        smooth_path(cm, [0.05, 0.05])


# -- curved spaces keep the turning radius ----------------------------------------------------


def _curvature_ok(pts: np.ndarray, yaw: np.ndarray, radius: float) -> bool:
    """Heading change between samples at most chord / radius (cusps, where the chord is
    shorter than the arc that goes out and back, excepted)."""
    d = np.diff(pts, axis=0)
    chord = np.hypot(d[:, 0], d[:, 1])
    turn = np.abs(np.angle(np.exp(1j * np.diff(yaw))))
    forward = np.cos(yaw[:-1]) * d[:, 0] + np.sin(yaw[:-1]) * d[:, 1] >= 0
    cusp = np.zeros(len(d), bool)
    flip = forward[1:] != forward[:-1]
    cusp[1:] |= flip
    cusp[:-1] |= flip
    return bool((turn <= chord / radius * 1.01 + 1e-9)[~cusp].all())


def _wiggly_curve(space: str, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The space's curves through five zig-zag poses, sampled every 0.025 m (deterministic)."""
    from ompl import base as ob

    sp = (
        ob.DubinsStateSpace(radius, False) if space == "dubins" else ob.ReedsSheppStateSpace(radius)
    )
    poses = [(0.3, 0.0, 0.0), (1.5, -0.8, 0.0), (3.0, 0.8, 0.0), (4.5, -0.8, 0.0), (5.5, 0.0, 0.0)]
    a, b, tmp = sp.allocState(), sp.allocState(), sp.allocState()
    out = [poses[0]]
    for p, q in zip(poses[:-1], poses[1:], strict=True):
        a.setXY(p[0], p[1])
        a.setYaw(p[2])
        b.setXY(q[0], q[1])
        b.setYaw(q[2])
        n = max(2, math.ceil(sp.distance(a, b) / 0.025) + 1)
        for k in range(1, n):
            sp.interpolate(a, b, k / (n - 1), tmp)
            out.append((tmp.getX(), tmp.getY(), tmp.getYaw()))
    arr = np.array(out)
    return arr[:, :2], arr[:, 2]


@pytest.mark.parametrize("space", ["dubins", "reeds_shepp"])
def test_curved_smoothing_keeps_the_turning_radius_and_never_raises_j(space):
    pytest.importorskip("ompl")
    ny, nx = 40, 60
    cost = np.tile(np.linspace(0.0, 0.6, ny, dtype=np.float32)[:, None], (1, nx))
    lethal = np.zeros((ny, nx), bool)
    lethal[30:, 28:32] = True  # a wall at y >= 1 m: some curves are refused
    cm = Costmap(cost, lethal, 0.1, origin=(0.0, -2.0))
    radius = 0.5
    raw_pts, raw_yaw = _wiggly_curve(space, radius)
    assert _curvature_ok(raw_pts, raw_yaw, radius)
    raw_cost = path_cost(cm, raw_pts)
    assert math.isfinite(raw_cost)
    pts, yaw = smooth_path(cm, raw_pts, raw_yaw, space=space, turning_radius=radius)
    assert yaw is not None and yaw.shape == (len(pts),)
    np.testing.assert_array_equal(pts[[0, -1]], raw_pts[[0, -1]])
    assert _curvature_ok(pts, yaw, radius)
    assert path_cost(cm, pts) < raw_cost  # the zig-zag is shortened
    assert smoothness(pts).per_metre < smoothness(raw_pts).per_metre
    assert not cm.lethal_at(dense(pts, 0.01)).any()


@pytest.mark.parametrize("space", ["dubins", "reeds_shepp"])
def test_plan_smooths_in_curved_spaces(space):
    pytest.importorskip("ompl")
    cm = Costmap(np.zeros((40, 60), np.float32), np.zeros((40, 60), bool), 0.1, (0.0, -2.0))
    path = plan(
        cm,
        (0.3, 0.0),
        (5.5, 1.0),
        options=PlannerOptions(
            planner="rrtconnect", space=space, turning_radius=0.5, time_limit=1.0, smooth=True
        ),
    )
    assert path.headings is not None
    assert _curvature_ok(path.waypoints, path.headings, 0.5)
