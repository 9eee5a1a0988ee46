"""Camera and projector per frame size: built once, scaled from the file, default from_fov."""

import numpy as np
import pytest

from sevnav.cli.camera_setups import CameraSetups
from sevnav.costmap import CameraModel, CostModel
from sevnav.errors import InputError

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


def _levels(row, size=(60, 120)):
    levels = np.ones(size, np.uint8)
    levels[row:] = 2
    return levels


def test_estimated_pitch_is_used_and_recorded_after_observe():
    setups = CameraSetups(
        None,
        height=None,
        pitch_deg=None,
        default=DEFAULT,
        grid=GRID,
        cost_model=CostModel(),
        estimate=True,
    )
    before = setups((60, 120))
    assert before.camera_info["source"] == "default from_fov, default pitch (no horizon evidence)"
    assert before.camera_info["pitch_deg"] == 5.0
    setups.prepare((60, 120))  # nothing built ahead while estimating
    setups.observe(np.ones((60, 120), np.uint8))  # no ground: no evidence, still the default
    assert setups((60, 120)) is before
    setups.observe(_levels(20))
    after = setups((60, 120))
    info = after.camera_info
    assert "estimated" in info["source"] and info["pitch_confidence"] == 1.0
    assert info["pitch_deg"] > 5.0 and "pitch_deg" in info and info["height"] == 1.2
    assert after.camera.horizon_row() == pytest.approx(
        20 - 0.5 - after.camera.fy * 0.02619, abs=0.01
    )
    assert after.projector.camera is after.camera


def test_estimate_refuses_a_given_pitch_and_a_sevnav_camera_file(tmp_path):
    kwargs = {"default": DEFAULT, "grid": GRID, "cost_model": CostModel(), "estimate": True}
    with pytest.raises(InputError, match="given or estimated"):
        CameraSetups(None, height=None, pitch_deg=3.0, **kwargs)
    path = CameraModel.from_fov((60, 120)).save(tmp_path / "cam.yaml")
    with pytest.raises(InputError, match="--pitch auto"):
        CameraSetups(path, height=None, pitch_deg=None, **kwargs)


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


def test_one_frame_uses_a_weak_estimate_with_its_confidence_margin_a_sequence_does_not():
    from sevnav.costmap.horizon import estimate_pitch

    weak = np.ones((60, 120), np.uint8)
    weak[40:, :20] = 2  # ground in a sixth of the columns: confidence 1/3 · 0.77 ≈ 0.26
    kwargs = {"height": None, "pitch_deg": None, "default": DEFAULT, "grid": GRID}
    single = CameraSetups(None, **kwargs, cost_model=CostModel(), estimate=True, sequence=False)
    several = CameraSetups(None, **kwargs, cost_model=CostModel(), estimate=True)
    level = CameraModel.from_fov((60, 120), hfov_deg=60.0, height=1.2, pitch_deg=0.0)
    alone = estimate_pitch(weak, level)
    assert alone is not None and 0.2 <= alone.confidence < 0.5
    for setups in (single, several):
        setups.observe(weak)
    one = single((60, 120)).camera_info
    assert one["source"] == "default from_fov, pitch estimated from the frame"
    assert one["pitch_deg"] == pytest.approx(alone.pitch_deg, abs=1e-3) and one["pitch_held"]
    # a sequence waits for confident frames (>= 0.5): the default until then
    assert several((60, 120)).camera_info["source"].endswith("default pitch (no horizon evidence)")
