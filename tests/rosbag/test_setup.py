"""resolve_setup: the topics, calibration, motion, base frame and mounting of one bag."""

import logging
from types import SimpleNamespace

import numpy as np
import pytest
from synthetic_bags import (
    BASE_FROM_LINK,
    BagSpec,
    LevelsOracle,
    known_camera,
    poses,
    render,
    stamp,
    stamp_ns,
    write_bag,
)

from sevnav.costmap import CameraModel, mounting_transform
from sevnav.costmap.horizon import camera_with_pitch
from sevnav.rosbag.reading import BagReader
from sevnav.rosbag.setup import estimate_setup_pitch, resolve_setup
from sevnav.sim_env.scene import GroundScene, render_scene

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


def _open_ground():
    """Grass to 300 m with a road: ground reaching near the horizon across the frame."""
    levels = np.full((600, 300), 2, np.uint8)
    levels[295:305, :] = 3
    return GroundScene(levels, 1.0, (0.0, -300.0), ())


def test_without_a_pitch_it_is_estimated_from_the_first_frames_and_held(tmp_path, frames):
    path = _bag(tmp_path, frames, tf_static=False, motion=None)
    with BagReader(path) as bag:
        setup = resolve_setup(bag)  # no /tf_static, no camera file, no --pitch
    assert setup.estimate_height == 1.2
    t0 = stamp_ns(stamp(0))
    _, level = setup.camera(t0, frames[0].shape[:2])
    scene = _open_ground()
    renders = [render_scene(scene, camera_with_pitch(level, 6.0), seed=i) for i in range(5)]
    # frames after the hold, rendered 9 degrees higher: they must not move the estimate
    renders += [render_scene(scene, camera_with_pitch(level, -3.0), seed=i) for i in range(3)]
    oracle = LevelsOracle(renders)
    seq = (SimpleNamespace(image=r.image, stamp_ns=t0) for r in renders)
    estimated = estimate_setup_pitch(setup, seq, oracle)
    assert oracle.calls == 5  # held after the 5th confident frame; the rest are not read
    record = estimated.sources["camera"]
    assert "estimated" in record["source"] and record["pitch_held"] and record["height"] == 1.2
    # the horizon is put 1.5 deg above the ground's top: never below the true pitch
    assert 6.0 <= record["pitch_deg"] <= 6.0 + 2.5
    matrix = mounting_transform(1.2, record["pitch_deg"])
    np.testing.assert_allclose(estimated.mounting.base_from_optical, matrix, atol=1e-3)
    assert [e[:2] for e in estimated.mounting.edges] == [("base_link", "cam_optical")]
    np.testing.assert_allclose(estimated.mounting.edges[0][2], matrix, atol=1e-3)
    assert "estimated" in estimated.sources["mounting"] and estimated.estimate_height is None


def test_no_horizon_evidence_keeps_the_default_pitch_and_says_so(tmp_path, frames):
    with BagReader(_bag(tmp_path, frames, tf_static=False, motion=None)) as bag:
        setup = resolve_setup(bag, height=0.9)
    sky = SimpleNamespace(image=np.zeros((*frames[0].shape[:2], 3), np.uint8), stamp_ns=0)

    class _NoGround:
        def predict(self, image):
            return SimpleNamespace(levels=np.ones(image.shape[:2], np.uint8), probs=None)

    estimated = estimate_setup_pitch(setup, iter([sky] * 3), _NoGround())
    record = estimated.sources["camera"]
    assert record == {
        "source": "default pitch (no horizon evidence)",
        "pitch_deg": 5.0,
        "pitch_frames": 3,
        "height": 0.9,
    }
    np.testing.assert_allclose(
        estimated.mounting.base_from_optical, mounting_transform(0.9, 5.0), atol=1e-12
    )


def test_a_given_pitch_or_tf_static_is_not_estimated(tmp_path, frames, caplog):
    untouched = SimpleNamespace(predict=lambda image: pytest.fail("estimated"))
    with BagReader(_bag(tmp_path / "a", frames, tf_static=False, motion=None)) as bag:
        given = resolve_setup(bag, height=1.3, pitch=8.0)
    with BagReader(_bag(tmp_path / "b", frames)) as bag, caplog.at_level(logging.WARNING):
        chained = resolve_setup(bag, estimate=True)  # --pitch auto, but /tf_static has it
    assert "--pitch auto ignored" in caplog.text
    for setup in (given, chained):
        assert setup.estimate_height is None and "camera" not in setup.sources
        assert estimate_setup_pitch(setup, iter([]), untouched) is setup
    cam = CameraModel.from_fov((48, 80), height=0.8, pitch_deg=3.0)
    with BagReader(_bag(tmp_path / "c", frames, tf_static=False)) as bag:
        with pytest.raises(ValueError, match="--pitch auto estimates the pitch"):
            resolve_setup(bag, camera=cam, camera_has_mounting=True, estimate=True)
