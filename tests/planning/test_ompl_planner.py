import math

import numpy as np
import pytest
from ascii_maps import dense

from sevnav.costmap import Costmap, CostModel
from sevnav.planning import PLANNERS, NoPathFound, PlannerOptions, path_cost, plan

pytest.importorskip("ompl")

OMPL_PLANNERS = [name for name, spec in PLANNERS.items() if spec.make_ompl is not None]
RES = 0.1


def _walls() -> Costmap:
    """6 m × 4 m at 0.1 m; a wall with a gap at the top, a block, a cost gradient in y."""
    ny, nx = 40, 60
    _, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    cost = (iy / (ny - 1) * 0.6).astype(np.float32)  # cheaper towards -y
    lethal = np.zeros((ny, nx), bool)
    lethal[:30, 20:23] = True  # x ∈ [2.0, 2.3), y ∈ [-2, 1): pass above y = 1
    lethal[15:, 40:45] = True  # x ∈ [4.0, 4.5), y ∈ [-0.5, 2): pass below
    return Costmap(cost, lethal, RES, origin=(0.0, -2.0))


def _assert_valid(cm, path, start, goal, tol):
    pts = path.waypoints
    np.testing.assert_allclose(pts[0], start, atol=1e-12)
    assert np.hypot(*(pts[-1] - np.asarray(goal))) <= tol
    samples = dense(pts, RES / 20)
    assert not cm.lethal_at(samples).any()
    assert cm.contains(samples).all()
    assert path.cost == path_cost(cm, pts)
    assert math.isfinite(path.cost)


@pytest.mark.parametrize("name", OMPL_PLANNERS)
def test_every_planner_gives_a_valid_path_whose_cost_is_path_cost(name):
    cm = _walls()
    start, goal = (0.5, -1.5), (5.5, -1.0)
    path = plan(cm, start, goal, options=PlannerOptions(planner=name, time_limit=0.2, seed=1))
    _assert_valid(cm, path, start, goal, tol=0.0)  # r2: the exact goal is appended
    assert path.planner == name and path.space == "r2" and path.headings is None
    assert path.status == "Exact solution"
    assert 0.0 < path.solve_time < 1.0
    assert path.min_clearance > 0.0


@pytest.mark.parametrize("name", ["bitstar", "rrtstar"])
def test_avoids_a_high_cost_patch_when_a_cheap_detour_exists(name):
    cost = np.zeros((30, 60), np.float32)
    cost[5:25, 20:40] = 1.0  # x ∈ [2, 4), y ∈ [-1, 1): expensive but allowed
    cm = Costmap(cost, np.zeros_like(cost, bool), RES, origin=(0.0, -1.5))
    start, goal = (0.5, 0.0), (5.5, 0.0)
    straight = path_cost(cm, [start, goal])  # 5 m · 0.1 + 2 m · 1.0 = 2.5
    path = plan(cm, start, goal, options=PlannerOptions(planner=name, time_limit=0.3, seed=2))
    assert path.level_shares["impossible"] == 0.0  # never on the patch
    assert path.cost < 0.4 * straight


@pytest.mark.parametrize("space", ["dubins", "reeds_shepp"])
def test_curved_spaces_respect_the_turning_radius(space):
    cm = Costmap(np.zeros((30, 40), np.float32), np.zeros((30, 40), bool), RES, (0.0, -1.5))
    radius = 0.6
    start, goal = (0.5, 0.0), (3.0, 0.8)
    path = plan(
        cm,
        start,
        goal,
        options=PlannerOptions(
            planner="bitstar",
            space=space,
            turning_radius=radius,
            time_limit=0.3,
            seed=3,
            goal_tolerance=0.05,
        ),
        goal_yaw=math.pi / 2,
    )
    pts, yaw = path.waypoints, path.headings
    assert yaw is not None and yaw.shape == (len(pts),)
    assert yaw[0] == pytest.approx(0.0)
    assert np.hypot(*(pts[-1] - goal)) < 0.05
    # Menger curvature of consecutive triples, and heading change per arc length
    a, b, c = pts[:-2], pts[1:-1], pts[2:]
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    sides = (
        np.linalg.norm(b - a, axis=1)
        * np.linalg.norm(c - b, axis=1)
        * np.linalg.norm(c - a, axis=1)
    )
    moving = sides > 1e-12
    kappa = 2.0 * cross[moving] / sides[moving]
    assert kappa.max() <= 1.02 / radius
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    turn = np.abs(np.angle(np.exp(1j * np.diff(yaw))))
    assert np.all(turn[step > 1e-9] <= 1.02 * step[step > 1e-9] / radius + 1e-9)
    assert kappa.max() > 0.5 / radius  # it did have to turn
    assert path.cost == path_cost(cm, pts)


def test_se2_has_headings_and_a_valid_path():
    cm = _walls()
    start, goal = (0.5, -1.5), (5.5, -1.0)
    path = plan(
        cm,
        start,
        goal,
        options=PlannerOptions(planner="rrtstar", space="se2", time_limit=0.2, seed=4),
        start_yaw=0.3,
    )
    _assert_valid(cm, path, start, goal, tol=0.0)
    assert path.headings[0] == pytest.approx(0.3)
    assert path.headings[-1] == pytest.approx(math.atan2(0.5, 5.0))  # default goal yaw


def test_forbidden_unknown_is_never_entered():
    cost = np.zeros((30, 50), np.float32)
    cost[:22, 15:35] = np.nan  # unknown block; free band at the top
    cm = Costmap(cost, np.zeros_like(cost, bool), RES, (0.0, -1.5))
    start, goal = (0.5, -1.0), (4.5, -1.0)
    path = plan(
        cm,
        start,
        goal,
        options=PlannerOptions(planner="bitstar", time_limit=0.2, seed=5),
        cost_model=CostModel(unknown_cost=None),
    )
    assert not np.isnan(cm.cost_at(dense(path.waypoints, RES / 20))).any()
    assert path.unknown_share == 0.0


def test_enclosed_goal_raises_no_path_found_with_the_status():
    cost = np.zeros((30, 30), np.float32)
    lethal = np.zeros((30, 30), bool)
    lethal[10:20, 10:20] = True
    lethal[12:18, 12:18] = False  # a hollow box around the goal
    cm = Costmap(cost, lethal, RES)
    with pytest.raises(NoPathFound) as info:
        plan(
            cm, (0.5, 0.5), (1.5, 1.5), options=PlannerOptions(planner="rrtconnect", time_limit=0.1)
        )
    assert info.value.status in str(info.value)
    assert info.value.status in ("Timeout", "Approximate solution")
    assert info.value.planner == "rrtconnect"


def test_never_passes_between_obstacles_touching_at_a_corner():
    cost = np.zeros((20, 20), np.float32)
    lethal = np.zeros((20, 20), bool)
    lethal[10, :10] = True
    lethal[9, 10:] = True  # two walls meeting only at the corner point (1.0, 1.0)
    cm = Costmap(cost, lethal, RES)
    with pytest.raises(NoPathFound):
        plan(
            cm, (0.5, 0.5), (0.5, 1.5), options=PlannerOptions(planner="rrtconnect", time_limit=0.1)
        )


def _motion_parts(space, radius, deadline_at):
    from sevnav.planning import ompl_planner as op
    from sevnav.planning.cell_walk import CellGrid

    cm = _walls()
    grid = CellGrid(cm, CostModel(0.1, 1.0))
    sp = op._make_space(cm, space, radius)
    deadline = op._Deadline()
    deadline.at = deadline_at
    si, objective, validator = op._space_information(cm, grid, sp, space, deadline)
    return cm, grid, sp, si, objective, validator


def test_a_curve_too_long_to_stay_on_the_map_is_invalid_without_a_state_check(monkeypatch):
    from sevnav.planning import ompl_planner as op
    from sevnav.planning.cell_walk import CellGrid

    cm, grid, sp, si, objective, validator = _motion_parts("dubins", 1e9, math.inf)
    a = op._make_state(sp, "dubins", (0.5, -1.5), 0.0)
    b = op._make_state(sp, "dubins", (1.5, -1.5), math.pi / 2)  # a quarter turn at r = 1e9 m
    assert sp.distance(a, b) > op._max_curve_length(cm) > 0
    calls = []
    real = CellGrid.clear_of_forbidden
    monkeypatch.setattr(CellGrid, "clear_of_forbidden", lambda g, s: calls.append(1) or real(g, s))
    assert validator.checkMotion(a, b) is False
    assert objective.motionCost(a, b).value() == math.inf
    assert calls == []


def test_a_curve_integral_stops_at_the_first_sample_off_the_map(monkeypatch):
    from sevnav.planning import ompl_planner as op
    from sevnav.planning.cell_walk import CellGrid

    cm, grid, sp, si, objective, validator = _motion_parts("dubins", 1.0, math.inf)
    a = op._make_state(sp, "dubins", (5.5, 1.5), 0.0)  # heading out of the map at x = 6 m
    b = op._make_state(sp, "dubins", (5.5, 1.0), math.pi)
    calls = []
    real = CellGrid.cost_at
    monkeypatch.setattr(CellGrid, "cost_at", lambda g, x, y: calls.append(1) or real(g, x, y))
    assert objective.motionCost(a, b).value() == math.inf
    samples = math.ceil(sp.distance(a, b) / RES)
    assert 0 < len(calls) < samples


@pytest.mark.parametrize("space", ["r2", "dubins"])
def test_after_the_deadline_motions_are_invalid_and_cost_the_upper_bound(space):
    from sevnav.planning import ompl_planner as op

    radius = 1.0 if space == "dubins" else None
    for at, expect_valid in ((math.inf, True), (-math.inf, False)):
        cm, grid, sp, si, objective, validator = _motion_parts(space, radius, at)
        a = op._make_state(sp, space, (0.5, -1.5), 0.0)
        b = op._make_state(sp, space, (1.5, -1.5), 0.0)
        assert validator.checkMotion(a, b) is expect_valid
        cost = objective.motionCost(a, b).value()
        if expect_valid:  # the exact integral: length weight 0.1 + the cell cost gradient
            assert cost == pytest.approx(path_cost(cm, [(0.5, -1.5), (1.5, -1.5)]), rel=0.05)
        else:
            assert cost == pytest.approx(grid.max_cost * 1.0)
            assert cost > path_cost(cm, [(0.5, -1.5), (1.5, -1.5)])


@pytest.mark.parametrize("space", ["dubins", "reeds_shepp"])
def test_a_huge_turning_radius_ends_the_solve_with_bounded_work(space, monkeypatch):
    from sevnav.planning.cell_walk import CellGrid

    # Before the time bound, one motion's cost integral took ~1e10 cell lookups (minutes).
    calls = [0]
    real = CellGrid.cost_at

    def counted(grid, x, y):
        calls[0] += 1
        if calls[0] > 2_000_000:
            raise RuntimeError("unbounded cost integral")
        return real(grid, x, y)

    monkeypatch.setattr(CellGrid, "cost_at", counted)
    for name in ("bitstar", "fmtstar", "rrtstar"):
        try:
            plan(
                _walls(),
                (0.5, -1.5),
                (5.5, -1.0),
                options=PlannerOptions(
                    planner=name, space=space, turning_radius=1e9, time_limit=0.05, seed=1
                ),
            )
        except NoPathFound:
            pass
    assert calls[0] < 2_000_000


def test_ompl_messages_go_to_our_log_at_debug_and_never_to_stdout(capfd, caplog):
    import logging

    from ompl import util as ou

    cm = _walls()
    level = ou.getLogLevel()
    capfd.readouterr()
    caplog.set_level(logging.INFO, logger="sevnav.planning.ompl_planner")
    plan(
        cm,
        (0.5, -1.5),
        (5.5, -1.0),
        options=PlannerOptions(planner="rrtstar", time_limit=0.05, seed=1),
    )
    assert capfd.readouterr() == ("", "")  # OMPL's "Info: RRTstar: ..." lines are silenced
    assert not [r for r in caplog.records if "OMPL" in r.getMessage()]
    caplog.set_level(logging.DEBUG, logger="sevnav.planning.ompl_planner")
    plan(
        cm,
        (0.5, -1.5),
        (5.5, -1.0),
        options=PlannerOptions(planner="rrtstar", time_limit=0.05, seed=1),
    )
    assert capfd.readouterr() == ("", "")  # -v: still nothing on stdout or stderr directly
    messages = [r.getMessage() for r in caplog.records if r.levelno == logging.DEBUG]
    assert any(m.startswith("OMPL Info: RRTstar: Started planning") for m in messages)
    assert ou.getLogLevel() == level  # the process's OMPL settings are left as they were


_PLAN_UNDER_C_LOCALE = """
import logging, sys
import numpy as np
logging.basicConfig(level=logging.DEBUG, stream=sys.stdout, format="%(name)s: %(message)s")
from sevnav.costmap import Costmap
from sevnav.errors import InputError
from sevnav.planning import NoPathFound, PlannerOptions, plan
cost = np.tile(np.linspace(0.0, 0.6, 40, dtype=np.float32)[:, None], (1, 60))
lethal = np.zeros((40, 60), bool)
lethal[:30, 20:23] = True
cm = Costmap(cost, lethal, 0.1, origin=(0.0, -2.0))
for planner in ("rrtstar", "grid"):
    path = plan(cm, (0.5, 0.0), (5.5, 1.0), options=PlannerOptions(planner, 0.2, 3))
    print(planner, path.status, round(path.cost, 3))
walled = cm.with_cost(cm.cost, lethal | (np.arange(60) == 40)[None, :])
try:
    plan(walled, (0.5, 0.0), (5.5, 1.0), options=PlannerOptions("rrtstar", 0.1))
except NoPathFound as exc:
    print("no path:", exc.status, exc)
try:
    plan(cm, (-3.0, 0.0), (5.5, 1.0), options=PlannerOptions("grid"))
except InputError as exc:
    print("bad input:", exc)
"""


def test_a_plan_logs_and_reports_in_ascii_under_the_c_locale():
    """OMPL's messages, the plan's status and its errors print under ``LC_ALL=C``."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "LC_ALL": "C", "PYTHONUTF8": "0"}
    env.pop("PYTHONIOENCODING", None)
    run = subprocess.run(
        [sys.executable, "-c", _PLAN_UNDER_C_LOCALE], capture_output=True, env=env, timeout=120
    )
    err = run.stderr.decode("utf-8", "replace")
    assert run.returncode == 0, err
    assert "Logging error" not in err and "UnicodeEncodeError" not in err, err
    out = run.stdout.decode("ascii")  # an ASCII stream: nothing escaped, nothing lost
    assert "OMPL Info: RRTstar" in out  # the DEBUG records of OMPL's own messages
    assert "rrtstar Exact solution" in out and "grid Exact solution" in out
    assert "no path: " in out and "lies outside the map x in [0, 6)" in out
