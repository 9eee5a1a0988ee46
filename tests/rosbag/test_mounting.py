"""The mounting rule: /tf_static chain, then a camera's own mounting, then height/pitch."""

import logging

import numpy as np
import pytest

from sevnav.costmap import CameraModel, mounting_transform
from sevnav.rosbag.mounting import base_frame_for, choose_mounting
from sevnav.rosbag.transforms import TransformTree

LINK = np.eye(4)
LINK[:3, 3] = (0.4, -0.1, 1.1)  # asymmetric: forward, right, up
OPTICAL = mounting_transform(0.5, 7.0)  # a pitched optical frame
OPTICAL[:3, 3] = (0.05, 0.0, -0.02)  # just off the link


def _tree():
    return TransformTree([("base_link", "cam_link", LINK), ("cam_link", "cam_optical", OPTICAL)])


def _camera():
    return CameraModel.from_fov((24, 32), hfov_deg=60.0, height=0.9, pitch_deg=4.0)


def test_a_tf_static_chain_wins_and_its_edges_are_kept(caplog):
    with caplog.at_level(logging.WARNING, logger="sevnav"):
        m = choose_mounting(_tree(), "base_link", "cam_optical", camera=_camera(), height=2.0)
    np.testing.assert_allclose(m.base_from_optical, LINK @ OPTICAL, atol=1e-12)
    assert m.source == "/tf_static base_link -> cam_optical"
    assert [(p, c) for p, c, _ in m.edges] == [
        ("base_link", "cam_link"),
        ("cam_link", "cam_optical"),
    ]
    assert "ignored" in caplog.text


def test_a_camera_with_its_mounting_comes_next():
    cam = _camera()
    m = choose_mounting(TransformTree(), "base_link", "cam", camera=cam, camera_source="--camera c")
    np.testing.assert_array_equal(m.base_from_optical, cam.base_from_camera)
    assert m.source == "--camera c"
    ((parent, child, matrix),) = m.edges
    assert (parent, child) == ("base_link", "cam")
    np.testing.assert_array_equal(matrix, cam.base_from_camera)


def test_height_and_pitch_last_and_pitch_defaults_to_level():
    m = choose_mounting(TransformTree(), "base_footprint", "cam", height=1.3, pitch=6.0)
    np.testing.assert_allclose(m.base_from_optical, mounting_transform(1.3, 6.0))
    assert m.source == "--height 1.3 --pitch 6.0"
    level = choose_mounting(TransformTree(), "base_footprint", "cam", height=1.3)
    np.testing.assert_allclose(level.base_from_optical, mounting_transform(1.3, 0.0))


def test_no_mounting_is_an_input_error_naming_the_frames():
    with pytest.raises(
        ValueError, match="no /tf_static chain from base_link to the camera frame 'x'"
    ):
        choose_mounting(_tree(), "base_link", "x")


@pytest.mark.parametrize("frame", ["", "base_link"])
def test_an_image_frame_that_is_none_or_the_base_gets_no_edge(frame, caplog):
    with caplog.at_level(logging.WARNING, logger="sevnav"):
        m = choose_mounting(TransformTree(), "base_link", frame, height=1.0)
    assert m.edges == () and "no /tf_static written" in caplog.text


def test_base_frame_rule():
    assert base_frame_for(_tree(), "cam_optical", "base_footprint") == "base_footprint"
    assert base_frame_for(_tree(), "cam_optical", None) == "base_link"
    assert base_frame_for(_tree(), "elsewhere", None) == "base_link"
    tree = TransformTree([("chassis", "cam", LINK)])
    assert base_frame_for(tree, "cam", None) == "chassis"
