import numpy as np
import pytest

from sevnav.cli.panel_scales import AXIS_WIDTH, BAR_WIDTH, SCALE_ROW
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
    assert drawn.shape == plain.shape and drawn.shape[1] == 160 + AXIS_WIDTH + 96 + BAR_WIDTH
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


def _drawn_texts(monkeypatch, **kwargs):
    """Every ``cv2.putText`` of one ``draw_plan``: ``(text, (u, v), canvas shape)``."""
    import cv2

    calls = []
    real = cv2.putText

    def spy(img, text, org, *args, **kw):
        calls.append((text, tuple(org), img.shape))
        return real(img, text, org, *args, **kw)

    monkeypatch.setattr(cv2, "putText", spy)
    cam = CameraModel.from_fov((96, 160), hfov_deg=60.0, height=1.2, pitch_deg=10.0)
    # 40 × 40 cells of 0.5 m: x ∈ [0, 20) forward, y ∈ [−10, 10) left
    cm = Costmap(np.zeros((40, 40), np.float32), np.zeros((40, 40), bool), 0.5, (0.0, -10.0))
    image = np.full((96, 160, 3), 100, np.uint8)
    levels = np.full((96, 160), 3, np.uint8)
    panel = draw_plan(image, levels, cam, cm, start=(0.0, 0.0), goal=(15.0, 0.0), **kwargs)
    monkeypatch.undo()
    return panel, calls


def test_the_map_has_metric_axes_labelled_x_forward_up_and_y_left_to_the_left(monkeypatch):
    panel, calls = _drawn_texts(monkeypatch)
    h = 96
    texts = [t for t, _, _ in calls]
    assert "x forward [m]" in texts and "y left [m]" in texts
    x_labels = {t: org for t, org, shape in calls if shape == (h, AXIS_WIDTH, 3)}
    y_labels = {t: org for t, org, shape in calls if shape == (SCALE_ROW, 96, 3)}
    assert {"0", "10", "20"} <= set(x_labels) and {"-10", "0", "10"} <= set(y_labels)
    # x grows upwards: 0 m at the bottom row, 20 m at the top; 10 m half-way
    assert x_labels["20"][1] < x_labels["10"][1] < x_labels["0"][1]
    assert abs(x_labels["10"][1] - h / 2) < 8
    # y grows to the left: +10 m at the left edge, −10 m at the right, 0 in the middle
    assert y_labels["10"][0] < y_labels["0"][0] < y_labels["-10"][0]
    assert abs(y_labels["0"][0] + 2 - 48) < 6  # "0" is centred on the map's middle column
    assert panel.shape[0] > h + SCALE_ROW  # the axes' row sits between the panels and legend


def test_the_colour_bar_is_the_maps_cost_gradient(monkeypatch):
    from sevnav.cli.viz import _cost_colours

    panel, calls = _drawn_texts(monkeypatch)
    h, left = 96, 160 + AXIS_WIDTH + 96
    bar = panel[:h, left : left + BAR_WIDTH]
    pad = min(8, h // 8)
    column = bar[pad : h - pad, 10].astype(int)
    expected = _cost_colours(np.linspace(1.0, 0.0, h - 2 * pad, dtype=np.float32)).astype(int)
    assert np.abs(column - expected).max() <= 1
    np.testing.assert_array_equal(bar[h - 1 - pad, 10], LEVEL_COLOURS[3])  # cost 0: green
    np.testing.assert_array_equal(bar[pad, 10], LEVEL_COLOURS[1])  # cost 1: red
    assert (np.diff(column[:, 1]) != 0).sum() > 20  # a gradient, not two flat blocks
    assert "severity cost" in [t for t, _, _ in calls]
    assert {"0", "0.5", "1"} <= {t for t, _, shape in calls if shape == (h, BAR_WIDTH, 3)}


def test_the_frame_line_and_the_camera_line_are_drawn(monkeypatch):
    from sevnav.cli.viz import camera_line, frame_line

    cam = CameraModel.from_fov((96, 160), hfov_deg=60.0, height=1.2, pitch_deg=10.0)
    info = {"source": "default from_fov, pitch estimated from the frame", "pitch_deg": 10.0,
            "pitch_confidence": 0.9}  # fmt: skip
    lines = ["grid: J = 1.00 m", camera_line(info, cam)]
    panel, calls = _drawn_texts(monkeypatch, caption=lines, frame_text=frame_line(12, 0.48))
    texts = [t for t, _, _ in calls]
    assert "frame 12, t = 0.480 s" in texts and lines[0] in texts
    assert (
        "camera: pitch 10.0 deg estimated (confidence 0.90), height 1.20 m assumed, "
        "hfov 60.0 deg assumed"
    ) in texts
    ((org, shape),) = [(o, sh) for t, o, sh in calls if t == "frame 12, t = 0.480 s"]
    assert shape == (SCALE_ROW, panel.shape[1], 3) and org[0] < 160  # under the frame
    _, single = _drawn_texts(monkeypatch)
    assert not any(t.startswith("frame ") for t, _, _ in single)  # a single image: none


def test_camera_line_says_where_height_and_field_of_view_came_from():
    from sevnav.cli.viz import camera_line

    default = {"source": "default from_fov", "pitch_deg": 5.0}
    cam = CameraModel.from_fov((120, 160), hfov_deg=60.0, height=1.2, pitch_deg=5.0)
    assert camera_line(default, cam).endswith("height 1.20 m assumed, hfov 60.0 deg assumed")
    taller = CameraModel.from_fov((120, 160), hfov_deg=60.0, height=1.5, pitch_deg=5.0)
    assert camera_line(default, taller).endswith("height 1.50 m given, hfov 60.0 deg assumed")
    filed = CameraModel.from_intrinsics((120, 160), 100.0, 100.0, 79.5, 59.5, height=0.8)
    line = camera_line({"source": "cam.yaml", **filed.to_json()}, filed)
    hfov = np.degrees(2 * np.arctan(80 / 100))
    assert line.endswith(f"height 0.80 m given, hfov {hfov:.1f} deg given")


def test_text_and_strips_grow_with_tall_frames(monkeypatch):
    """A 1080-row frame gets twice the text and strips of a 540-row one, so it reads alike."""
    import cv2

    sizes = []
    real = cv2.putText

    def spy(img, text, org, font, scale, *args, **kw):
        sizes.append((text, scale))
        return real(img, text, org, font, scale, *args, **kw)

    monkeypatch.setattr(cv2, "putText", spy)
    cm = Costmap(np.zeros((40, 40), np.float32), np.zeros((40, 40), bool), 0.5, (0.0, -10.0))
    widths = {}
    for h in (540, 1080):
        cam = CameraModel.from_fov((h, 200), hfov_deg=60.0, height=1.2, pitch_deg=10.0)
        image, levels = np.zeros((h, 200, 3), np.uint8), np.full((h, 200), 3, np.uint8)
        sizes.clear()
        panel = draw_plan(image, levels, cam, cm, start=(0.0, 0.0), goal=None, caption="c")
        widths[h] = panel.shape[1] - 200 - h  # the x axis and the colour bar
        font = dict(sizes)
        assert font["y left [m]"] == pytest.approx(0.35 * h / 540) and font["c"] > 0.37 * h / 540
    assert widths == {540: AXIS_WIDTH + BAR_WIDTH, 1080: 2 * (AXIS_WIDTH + BAR_WIDTH)}
