"""Camera and projector per frame size: built once, scaled from the file, default from_fov."""

import pytest

from sevnav.cli.camera_setups import CameraSetups
from sevnav.costmap import CameraModel, CostModel

GRID = (0.2, (0.0, 10.0), (-5.0, 5.0))
DEFAULT = {"hfov_deg": 60.0, "height": 1.2, "pitch_deg": 5.0}


def test_default_camera_per_size_built_once():
    model = CostModel(lethal_share=0.4)
    setups = CameraSetups(
        None, height=0.9, pitch_deg=None, default=DEFAULT, grid=GRID, cost_model=model
    )
    a, b = setups((60, 120)), setups((90, 120))
    assert setups((60, 120)) is a and b is not a
    assert a.camera.image_size == (60, 120) and a.projector.image_size == (60, 120)
    assert a.projector.cost_model is model and a.projector.spec.shape == (50, 50)
    assert a.camera_info["source"] == "default from_fov" and a.camera_info["height"] == 0.9
    assert a.camera.base_from_camera[2, 3] == pytest.approx(0.9)


def test_camera_file_is_read_once_and_scaled(tmp_path):
    cam = CameraModel.from_fov((120, 240), hfov_deg=70.0, height=1.0, pitch_deg=8.0)
    path = cam.save(tmp_path / "cam.yaml")
    setups = CameraSetups(
        path, height=None, pitch_deg=None, default=DEFAULT, grid=GRID, cost_model=CostModel()
    )
    path.unlink()  # read at construction, not per size
    half = setups((60, 120))
    assert half.camera.fx == pytest.approx(cam.fx / 2)
    assert half.camera_info["source"] == str(path) and half.camera_info["image_size"] == [60, 120]


@pytest.mark.parametrize(
    ("height", "pitch", "message"),
    [
        (None, 1e308, r"^--pitch must be in \[-90, 90\] deg, got 1e\+308$"),
        (None, float("nan"), "^--pitch must be finite"),
        (500.0, None, r"^--height must be in \[0, 100\] m"),
        (0.0, None, "^--height: camera height must be > 0 m"),
    ],
)
def test_mounting_options_are_bounded_before_any_frame(height, pitch, message):
    with pytest.raises(ValueError, match=message):
        CameraSetups(
            None, height=height, pitch_deg=pitch, default=DEFAULT, grid=GRID, cost_model=CostModel()
        )
