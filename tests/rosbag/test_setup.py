"""resolve_setup: the topics, calibration, motion, base frame and mounting of one bag."""

import logging

import numpy as np
import pytest
from synthetic_bags import (
    BASE_FROM_LINK,
    BagSpec,
    known_camera,
    poses,
    render,
    stamp,
    stamp_ns,
    write_bag,
)

from sevnav.costmap import CameraModel
from sevnav.rosbag.reading import BagReader
from sevnav.rosbag.setup import resolve_setup

N = 2


@pytest.fixture(scope="module")
def frames():
    return render(N, known_camera())


def _bag(tmp_path, frames, **spec):
    return write_bag(tmp_path / "bag", BagSpec(n=N, **spec), frames)


def test_a_complete_recording(tmp_path, frames, caplog):
    with caplog.at_level(logging.INFO, logger="sevnav"), BagReader(_bag(tmp_path, frames)) as bag:
        setup = resolve_setup(bag)
    assert (setup.image_topic, setup.camera_frame, setup.base_frame) == (
        "/cam/image_raw",
        "cam_optical",
        "base_link",
    )
    assert setup.sources["calibration"] == "CameraInfo on /cam/camera_info"
    assert setup.sources["mounting"] == "/tf_static base_link -> cam_optical"
    assert "mounting: /tf_static base_link -> cam_optical" in caplog.text
    np.testing.assert_allclose(
        setup.mounting.base_from_optical, known_camera().base_from_camera, atol=1e-9
    )
    assert setup.mounting.edges[0][:2] == ("base_link", "cam_link")
    np.testing.assert_allclose(setup.mounting.edges[0][2], BASE_FROM_LINK)
    key, camera = setup.camera(stamp_ns(stamp(0)), (48, 80))
    assert camera.image_size == (48, 80) and setup.camera(stamp_ns(stamp(0)), (48, 80))[0] == key
    assert setup.pose(stamp_ns(stamp(1))) == pytest.approx(poses(N)[1])


def test_a_camera_file_fills_in_calibration_and_mounting(tmp_path, frames):
    cam = CameraModel.from_fov((48, 80), hfov_deg=50.0, height=0.8, pitch_deg=3.0)
    path = _bag(tmp_path, frames, camera_info=False, tf_static=False, motion=None)
    with BagReader(path) as bag:
        setup = resolve_setup(bag, camera=cam, camera_has_mounting=True, camera_source="--camera c")
    assert setup.sources["calibration"] == setup.sources["mounting"] == "--camera c"
    assert setup.motion is None and setup.pose(stamp_ns(stamp(0))) is None
    _, camera = setup.camera(stamp_ns(stamp(0)), (48, 80))
    assert (camera.fx, camera.cx) == (cam.fx, cam.cx)
    np.testing.assert_array_equal(camera.base_from_camera, cam.base_from_camera)


def test_no_intrinsics_is_an_input_error(tmp_path, frames):
    with BagReader(_bag(tmp_path, frames, camera_info=False)) as bag:
        with pytest.raises(ValueError, match="no camera: .* no sensor_msgs/CameraInfo"):
            resolve_setup(bag)
