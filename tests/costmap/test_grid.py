import numpy as np
import pytest

from sevnav.costmap.grid import Costmap, GridSpec


@pytest.fixture
def cm() -> Costmap:
    cost = np.arange(12, dtype=np.float32).reshape(3, 4) / 12  # ny=3, nx=4: asymmetric
    cost[2, 3] = np.nan
    lethal = np.zeros((3, 4), bool)
    lethal[0, 1] = True
    return Costmap(cost, lethal, 0.5, origin=(1.0, -1.0), frame_id="base_link")


def test_convention_row_is_y_column_is_x(cm):
    # cell (ix=3, iy=0) has centre x = 1 + 3.5*0.5 = 2.75, y = −1 + 0.25 = −0.75
    assert cm.cost_at([[2.75, -0.75]])[0] == pytest.approx(cm.cost[0, 3])
    assert cm.cost_at([[1.25, 0.25]])[0] == pytest.approx(cm.cost[2, 0])


def test_convention_origin_is_outer_corner_and_centres_offset_half_cell(cm):
    assert cm.map_to_world([[0, 0]]).tolist() == [[1.25, -0.75]]
    assert cm.map_to_world([[3, 2]]).tolist() == [[2.75, 0.25]]


def test_convention_world_to_map_uses_floor(cm):
    # 0.99 cells → 0, −0.01 cells → −1 (round would give 1 and 0)
    pts = [[1.0 + 0.99 * 0.5, -1.0 + 1.99 * 0.5], [1.0 - 0.005, -1.0]]
    assert cm.world_to_map(pts).tolist() == [[0, 1], [-1, 0]]


def test_round_trip_within_half_cell(cm):
    rng = np.random.default_rng(0)
    xy = rng.uniform([1.0, -1.0], [3.0, 0.5], size=(50, 2))
    back = cm.map_to_world(cm.world_to_map(xy))
    assert np.all(np.abs(back - xy) <= 0.25 + 1e-12)
    ixy = np.array([[0, 0], [3, 2], [1, 1]])
    assert (cm.world_to_map(cm.map_to_world(ixy)) == ixy).all()


def test_cost_at_outside_and_unknown_is_nan(cm):
    out = cm.cost_at([[0.0, 0.0], [2.75, 0.25], [1.75, -0.75]])
    assert np.isnan(out[0]) and np.isnan(out[1]) and out[2] == pytest.approx(cm.cost[0, 1])
    assert cm.lethal_at([[1.75, -0.75], [0.0, 0.0]]).tolist() == [True, False]


def test_known_and_extent(cm):
    assert cm.known.sum() == 11
    assert cm.extent == (1.0, 3.0, -1.0, 0.5)
    assert cm.shape == (3, 4)


def test_arrays_are_read_only(cm):
    with pytest.raises(ValueError):
        cm.cost[0, 0] = 1.0


def test_callers_arrays_stay_writable():
    cost = np.zeros((2, 2), np.float32)
    lethal = np.zeros((2, 2), bool)
    cm = Costmap(cost, lethal, 0.1)
    cost[0, 0] = 0.5
    lethal[0, 0] = True
    assert cm.cost[0, 0] == 0.0 and not cm.lethal[0, 0]


def test_save_load_round_trip(cm, tmp_path):
    path = cm.save(tmp_path / "map")
    assert path.suffix == ".npz"
    back = Costmap.load(path)
    assert np.array_equal(back.cost, cm.cost, equal_nan=True)
    assert np.array_equal(back.lethal, cm.lethal)
    assert (back.resolution, back.origin, back.frame_id) == (0.5, (1.0, -1.0), "base_link")


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        Costmap.load(tmp_path / "none.npz")
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(2))
    with pytest.raises(ValueError, match="not a sevnav costmap"):
        Costmap.load(other)


@pytest.mark.parametrize(
    ("cost", "lethal", "res", "message"),
    [
        (np.zeros(4), np.zeros(4, bool), 0.1, "2-D"),
        (np.zeros((2, 2)), np.zeros((2, 3), bool), 0.1, "does not match"),
        (np.zeros((2, 2)), np.zeros((2, 2), bool), 0.0, "resolution"),
        (-np.ones((2, 2)), np.zeros((2, 2), bool), 0.1, ">= 0"),
        (np.full((2, 2), np.inf), np.zeros((2, 2), bool), 0.1, "infinite"),
    ],
)
def test_bad_costmaps(cost, lethal, res, message):
    with pytest.raises(ValueError, match=message):
        Costmap(cost, lethal, res)


def test_grid_spec_defaults():
    spec = GridSpec.from_ranges()
    assert spec.shape == (200, 200) and spec.origin == (0.0, -10.0)
    x, y = spec.cell_centres()
    assert x[0, 0] == pytest.approx(0.05) and y[0, 0] == pytest.approx(-9.95)
    assert x[0, 1] > x[0, 0] and y[1, 0] > y[0, 0]
    with pytest.raises(ValueError, match="high > low"):
        GridSpec.from_ranges(0.1, (1.0, 1.0))


def test_ranges_are_the_outer_cell_edges_and_round_trip():
    spec = GridSpec.from_ranges(0.5, (1.0, 3.0), (-2.0, 1.5))  # nx=4, ny=7: asymmetric
    assert spec.shape == (7, 4)
    assert (spec.x_range, spec.y_range) == ((1.0, 3.0), (-2.0, 1.5))
    assert GridSpec.from_ranges(spec.resolution, spec.x_range, spec.y_range) == spec


def test_default_grid_is_the_one_every_part_defaults_to():
    from sevnav.costmap import DEFAULT_GRID, CameraModel, GroundProjector

    assert DEFAULT_GRID.shape == (200, 200) and DEFAULT_GRID.resolution == 0.1
    assert (DEFAULT_GRID.x_range, DEFAULT_GRID.y_range) == ((0.0, 20.0), (-10.0, 10.0))
    assert GridSpec.from_ranges() == DEFAULT_GRID
    cam = CameraModel.from_fov((24, 48), hfov_deg=60.0, height=1.2, pitch_deg=10.0)
    assert GroundProjector(cam).spec == DEFAULT_GRID
