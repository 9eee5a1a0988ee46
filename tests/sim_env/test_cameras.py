import pytest

from sevnav.costmap import GroundProjector
from sevnav.perception.datasets import DATASETS
from sevnav.sim_env.cameras import DATASET_CAMERAS, default_camera


def test_every_readable_dataset_has_a_camera_assumption():
    assert set(DATASETS) <= set(DATASET_CAMERAS)


@pytest.mark.parametrize(
    ("name", "size"), [("camvid", (360, 480)), ("idd-lite", (227, 320)), ("ycor", (272, 512))]
)
def test_shared_data_cameras_see_the_default_grid(name, size):
    cam = default_camera(name, size)
    a = DATASET_CAMERAS[name]
    assert cam.image_size == size and cam.height == pytest.approx(a.height)
    assert 0 < cam.horizon_row() < size[0]  # the horizon is in view, ground below it
    proj = GroundProjector(cam)  # the ReplayEnv default grid, 0..20 m ahead
    assert proj.known.mean() > 0.2


def test_resizing_keeps_the_field_of_view():
    small, large = default_camera("camvid", (180, 240)), default_camera("camvid", (360, 480))
    assert large.fx == pytest.approx(2 * small.fx)


def test_unknown_dataset_lists_the_known_ones():
    with pytest.raises(KeyError, match="camvid"):
        default_camera("moon", (10, 10))
