"""sevnav.ros2.camera's LiveCamera: a given mounting at once; without a pitch, estimated.

Named after the class: tests/costmap/test_camera.py already takes the module name.
"""

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import CameraModel, mounting_transform
from sevnav.costmap.horizon import camera_with_pitch
from sevnav.ros2.camera import LiveCamera
from sevnav.sim_env.scene import GroundScene, render_scene

_HELPER = Path(__file__).resolve().parents[1] / "rosbag" / "synthetic_bags.py"
_spec = importlib.util.spec_from_file_location("synthetic_bags", _HELPER)
sb = sys.modules.get("synthetic_bags") or importlib.util.module_from_spec(_spec)
if "synthetic_bags" not in sys.modules:
    sys.modules["synthetic_bags"] = sb
    _spec.loader.exec_module(sb)

SIZE = (60, 120)


def _renders(pitches):
    levels = np.full((600, 300), 2, np.uint8)
    levels[295:305, :] = 3
    scene = GroundScene(levels, 1.0, (0.0, -300.0), ())
    level = CameraModel.from_fov(SIZE, hfov_deg=70.0, height=1.2, pitch_deg=0.0)
    return [render_scene(scene, camera_with_pitch(level, p), seed=i) for i, p in enumerate(pitches)]


def _live(renders, **mounting):
    oracle = sb.LevelsOracle(renders)
    stream = SimpleNamespace(base_frame="base_link", segmenter=oracle, projector=lambda c: None)
    intrinsics_only = CameraModel.from_fov(SIZE, hfov_deg=70.0)  # a ROS camera_info's part
    config = SimpleNamespace(
        camera=intrinsics_only,
        camera_has_mounting=False,
        camera_source="--camera info.yaml",
        camera_info_topic="/cam/camera_info",
        rectified=False,
        **{"height": None, "pitch": None, **mounting},
    )
    return LiveCamera(stream, config), oracle


def test_without_a_pitch_the_first_frames_estimate_it_then_it_is_held():
    # five frames at 6 deg, then frames 9 deg higher: the held camera must not follow
    renders = _renders([6.0] * 5 + [-3.0] * 3)
    live, oracle = _live(renders)
    cameras = []
    for r in renders:
        live.estimate_from(r.image)
        live.mount("cam_optical")
        chosen = live.camera(SIZE)
        cameras.append(None if chosen is None else chosen[0])
    assert cameras[:4] == [None] * 4  # estimating: not published yet (counted as waiting)
    assert all(c is not None for c in cameras[4:]) and oracle.calls == 5
    record = live.pitch_record()["camera"]
    assert "estimated" in record["source"] and record["pitch_held"] and record["height"] == 1.2
    assert 6.0 <= record["pitch_deg"] <= 6.0 + 2.5  # the horizon is put above the ground
    expected = mounting_transform(1.2, live.tracker.pitch_deg)
    for camera in cameras[4:]:
        np.testing.assert_allclose(camera.base_from_camera, expected, atol=1e-12)
    assert [e[:2] for e in live.mounting.edges] == [("base_link", "cam_optical")]
    assert "estimated" in live.mounting.source


def test_a_given_pitch_is_used_from_the_first_frame_and_not_estimated():
    renders = _renders([6.0])
    live, oracle = _live(renders, height=1.3, pitch=8.0)
    live.estimate_from(renders[0].image)
    live.mount("cam_optical")
    camera, _ = live.camera(SIZE)
    np.testing.assert_allclose(camera.base_from_camera, mounting_transform(1.3, 8.0), atol=1e-12)
    assert oracle.calls == 0 and live.pitch_record() == {}
    assert live.mounting.source == "--height 1.3 --pitch 8.0"


def test_no_horizon_evidence_publishes_with_the_default_pitch_after_the_first_frames(
    monkeypatch,
):
    monkeypatch.setattr("sevnav.ros2.camera.ESTIMATE_FRAMES", 3)
    renders = _renders([6.0] * 4)
    live, oracle = _live(renders, height=0.9)
    sky = {r.image.tobytes(): np.ones(SIZE, np.uint8) for r in renders}
    oracle.levels = sky
    chosen = []
    for r in renders:
        live.estimate_from(r.image)
        live.mount("cam_optical")
        chosen.append(live.camera(SIZE))
    # the third frame ends the estimate: published from it on, at the default pitch
    assert [c is None for c in chosen] == [True, True, False, False]
    record = live.pitch_record()["camera"]
    assert record["source"] == "default pitch (no horizon evidence)"
    assert record["pitch_deg"] == pytest.approx(5.0) and record["pitch_frames"] == 3
    np.testing.assert_allclose(
        chosen[-1][0].base_from_camera, mounting_transform(0.9, 5.0), atol=1e-12
    )


def test_a_shrunk_frame_gets_the_scaled_calibration_another_aspect_ratio_an_error():
    live, _ = _live(_renders([6.0]), pitch=6.0, height=1.2)
    live.mount("camera_optical")
    full, _ = live.camera(SIZE)
    half, _ = live.camera((SIZE[0] // 2, SIZE[1] // 2))  # as decoding shrinks a 4K frame
    assert half.image_size == (30, 60) and half.fx == pytest.approx(full.fx / 2)
    with pytest.raises(ValueError, match="does not fit the camera's calibration"):
        live.camera((SIZE[0], SIZE[1] // 2))


def test_another_aspect_ratio_is_named_while_the_pitch_is_still_estimated():
    live, _ = _live(_renders([6.0]))
    assert live.camera(SIZE) is None  # waiting for the estimate: no mounting yet
    with pytest.raises(ValueError, match="aspect ratios differ"):
        live.camera((SIZE[0], SIZE[1] // 2))


def test_a_pitch_without_a_height_mounts_at_the_assumed_height_and_says_so():
    live, _ = _live(_renders([6.0]), pitch=4.0)
    live.mount("camera_optical")
    assert live.mounting is not None and "(assumed), --pitch 4" in live.mounting.source
    camera, _ = live.camera(SIZE)
    assert camera.base_from_camera[2, 3] == pytest.approx(1.2)  # the assumed height
