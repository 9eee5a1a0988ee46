import numpy as np
import pytest

from sevnav.cli.viz import LEVEL_COLOURS, bev_image, draw_plan, frame_overlay, world_to_bev
from sevnav.costmap import CameraModel, Costmap


def _costmap():
    cost = np.zeros((4, 6), np.float32)  # ny = 4 (y ∈ [-2, 2)), nx = 6 (x ∈ [0, 6))
    lethal = np.zeros((4, 6), bool)
    lethal[0, 5] = True  # far ahead (ix = 5) on the right (iy = 0, y ∈ [-2, -1))
    cost[3, 0] = np.nan  # near (ix = 0) on the left (iy = 3)
    cost[1, 2] = 1.0
    return Costmap(cost, lethal, 1.0, origin=(0.0, -2.0))


def test_convention_bev_has_x_up_and_y_left():
    img = bev_image(_costmap(), height=6)  # 1 px per cell
    assert img.shape == (6, 4, 3)
    np.testing.assert_array_equal(img[0, 3], (20, 20, 20))  # lethal: top row, right column
    np.testing.assert_array_equal(img[5, 0], (128, 128, 128))  # unknown: bottom row, left
    np.testing.assert_array_equal(img[3, 2], LEVEL_COLOURS[1])  # cost 1: (ix 2, iy 1)
    np.testing.assert_array_equal(img[5, 3], LEVEL_COLOURS[3])  # cost 0


def test_world_to_bev_hits_the_cell_drawn_for_a_point():
    cm = _costmap()
    img = bev_image(cm, height=60)
    u, v = world_to_bev(cm, [[5.5, -1.5]], height=60)[0]  # centre of the lethal cell
    np.testing.assert_array_equal(img[round(v), round(u)], (20, 20, 20))


def test_draw_plan_draws_the_path_into_the_frame_and_the_map():
    cam = CameraModel.from_fov((96, 160), hfov_deg=60.0, height=1.2, pitch_deg=10.0)
    cm = Costmap(np.zeros((40, 40), np.float32), np.zeros((40, 40), bool), 0.5, (0.0, -10.0))
    image = np.full((96, 160, 3), 100, np.uint8)
    levels = np.full((96, 160), 3, np.uint8)
    plain = draw_plan(image, levels, cam, cm, start=(0.0, 0.0), goal=(15.0, 0.0))
    drawn = draw_plan(
        image,
        levels,
        cam,
        cm,
        start=(0.0, 0.0),
        goal=(15.0, 0.0),
        waypoints=[[0.0, 0.0], [15.0, 0.0]],
        caption="test",
    )
    assert drawn.shape == plain.shape and drawn.shape[1] == 160 + 96
    # straight ahead on the ground projects onto the centre column below the horizon
    uv, _ = cam.project([[6.0, 0.0, 0.0]])
    u, v = np.round(uv[0]).astype(int)
    assert not np.array_equal(drawn[v, u], plain[v, u])
    assert np.abs(drawn[v, u].astype(int) - (30, 110, 255)).max() < 60
    # the overlay tints known pixels green; the untouched top rows differ from the input
    assert drawn[2, 2, 1] > drawn[2, 2, 0]


def test_draw_plan_rejects_mismatched_sizes():
    cam = CameraModel.from_fov((96, 160))
    cm = _costmap()
    with pytest.raises(ValueError, match=r"camera's image size"):
        draw_plan(
            np.zeros((10, 10, 3), np.uint8),
            np.zeros((10, 10), np.uint8),
            cam,
            cm,
            start=(0.0, 0.0),
            goal=None,
        )


def test_overlay_blends_known_levels_and_keeps_void_pixels():
    from sevnav.cli.viz import LEVEL_COLOURS, _overlay

    rng = np.random.default_rng(4)
    image = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    levels = rng.integers(0, 4, (37, 53), dtype=np.uint8)
    out = _overlay(image, levels, 0.4)
    colours = np.zeros((4, 3), np.float32)
    for level, rgb in LEVEL_COLOURS.items():
        colours[level] = rgb
    expected = (0.6 * image + 0.4 * colours[levels]).round()
    known = levels > 0
    assert np.abs(out[known].astype(int) - expected[known]).max() <= 1  # rounding of ties
    np.testing.assert_array_equal(out[~known], image[~known])
    assert out.dtype == np.uint8 and out.shape == image.shape


def test_frame_overlay_is_the_left_panel_of_draw_plan():
    cam = CameraModel.from_fov((96, 160), hfov_deg=60.0, height=1.2, pitch_deg=10.0)
    cm = Costmap(np.zeros((40, 40), np.float32), np.zeros((40, 40), bool), 0.5, (0.0, -10.0))
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, (96, 160, 3), dtype=np.uint8)
    levels = rng.integers(0, 4, (96, 160), dtype=np.uint8)  # void pixels keep the image
    path = [[0.0, 0.0], [8.0, 2.0], [15.0, -1.0]]
    for waypoints in (None, path):
        panel = draw_plan(image, levels, cam, cm, start=(0, 0), goal=None, waypoints=waypoints)
        overlay = frame_overlay(image, levels, cam, cm, waypoints=waypoints)
        assert overlay.shape == (96, 160, 3) and overlay.flags.c_contiguous
        np.testing.assert_array_equal(overlay, panel[:96, :160])
    void = levels == 0
    np.testing.assert_array_equal(frame_overlay(image, levels, cam, cm)[void], image[void])
    with pytest.raises(ValueError, match="camera's image size"):
        frame_overlay(image[:-1], levels[:-1], cam, cm)


def test_camera_line_says_whether_the_pitch_was_estimated_given_or_assumed():
    from sevnav.cli.viz import camera_line

    est = {"source": "x.yaml, pitch estimated from the frame", "pitch_deg": -1.26}
    assert camera_line({**est, "pitch_confidence": 0.5}) == (
        "camera: pitch -1.3 deg estimated (confidence 0.50)"
    )
    fallback = {"source": "default from_fov, default pitch (no horizon evidence)", "pitch_deg": 5}
    assert camera_line(fallback) == "camera: pitch 5.0 deg default (no horizon evidence)"
    assert camera_line({"source": "default from_fov", "pitch_deg": 2.0}).endswith("2.0 deg default")
    given = CameraModel.from_fov((96, 160), pitch_deg=7.0).to_json()  # a file: no pitch key
    assert camera_line({"source": "cam.yaml", **given}) == "camera: pitch 7.0 deg given"
