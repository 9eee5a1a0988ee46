import math

import numpy as np
import pytest
import yaml

from sevnav.costmap.camera import CameraModel, mounting_transform


@pytest.fixture
def cam() -> CameraModel:
    return CameraModel.from_fov((240, 480), hfov_deg=60.0, height=1.2, pitch_deg=5.0)


def test_convention_optical_axis_looks_forward_and_down():
    T = mounting_transform(1.0, pitch_deg=10.0)
    z_axis = T[:3, 2]
    assert z_axis[0] > 0.9 and z_axis[2] < 0  # forward and down
    assert np.allclose(z_axis, [math.cos(math.radians(10)), 0, -math.sin(math.radians(10))])


def test_convention_optical_x_is_base_right_and_y_is_down():
    T = mounting_transform(1.0)
    assert np.allclose(T[:3, 0], [0, -1, 0])  # optical x = base −y (right)
    assert np.allclose(T[:3, 1], [0, 0, -1])  # optical y = base −z (down)


def test_convention_positive_yaw_looks_left():
    T = mounting_transform(1.0, yaw_deg=30.0)
    assert T[1, 2] > 0  # optical axis has +y (left) component


def test_convention_left_point_projects_left_of_centre(cam):
    uv, front = cam.project([[6.0, 1.5, 0.0], [6.0, -0.5, 0.0]])
    assert front.all()
    assert uv[0, 0] < cam.cx < uv[1, 0]  # y left → smaller u; asymmetric offsets
    assert uv[0, 1] == pytest.approx(uv[1, 1])


def test_known_ground_point_lands_on_hand_computed_pixel():
    # Level camera (pitch 0), f = 400, c = (319.5, 239.5), height 1.0, point 4 m ahead, 1 m left.
    cam = CameraModel.from_intrinsics((480, 640), 400.0, 400.0, 319.5, 239.5, height=1.0)
    uv, _ = cam.project([[4.0, 1.0, 0.0]])
    # optical: x = −1 (left), y = +1 (down), z = 4 → u = 319.5 − 100, v = 239.5 + 100
    assert uv[0] == pytest.approx([219.5, 339.5])


def test_pixels_to_ground_inverts_project(cam):
    pts = np.array([[3.5, 0.2], [7.0, -2.5], [15.0, 4.0]])
    uv, _ = cam.project(np.column_stack((pts, np.zeros(3))))
    assert cam.pixels_to_ground(uv) == pytest.approx(pts, abs=1e-9)


def test_pixels_above_horizon_do_not_hit_ground(cam):
    v_h = cam.horizon_row()
    assert v_h == pytest.approx(cam.cy - cam.fy * math.tan(math.radians(5.0)))
    ground = cam.pixels_to_ground([[cam.cx, v_h - 1.0], [cam.cx, v_h + 1.0]])
    assert np.isnan(ground[0]).all() and np.isfinite(ground[1]).all()


def test_points_behind_camera_are_flagged(cam):
    uv, front = cam.project([[-3.0, 0.0, 0.0]])
    assert not front[0] and np.isnan(uv).all()


def test_distortion_round_trip():
    cam = CameraModel.from_intrinsics(
        (240, 320),
        250.0,
        250.0,
        160.0,
        120.0,
        height=1.0,
        pitch_deg=12.0,
        distortion=(-0.2, 0.05, 0.001, -0.001, 0.0),
    )
    pts = np.array([[3.0, 1.0], [5.0, -1.5]])
    uv, _ = cam.project(np.column_stack((pts, np.zeros(2))))
    assert cam.pixels_to_ground(uv) == pytest.approx(pts, abs=1e-4)
    undist = CameraModel.from_intrinsics(
        (240, 320), 250.0, 250.0, 160.0, 120.0, height=1.0, pitch_deg=12.0
    )
    uv0, _ = undist.project(np.column_stack((pts, np.zeros(2))))
    assert not np.allclose(uv, uv0, atol=0.5)  # distortion really applied


def test_scaled_to_keeps_rays(cam):
    small = cam.scaled_to((120, 240))
    assert small.fx == pytest.approx(cam.fx / 2)
    # Pixel-centre mapping: full-res (u, v) ↔ half-res ((u + 0.5)/2 − 0.5, ...)
    ray_full = cam.pixel_rays([[100.0, 200.0]])
    ray_half = small.pixel_rays([[(100.5) / 2 - 0.5, (200.5) / 2 - 0.5]])
    assert ray_half == pytest.approx(ray_full, abs=1e-12)


def test_save_load_round_trip(cam, tmp_path):
    path = cam.save(tmp_path / "cam.yaml")
    back = CameraModel.load(path)
    assert back.image_size == cam.image_size
    assert (back.fx, back.fy, back.cx, back.cy) == pytest.approx((cam.fx, cam.fy, cam.cx, cam.cy))
    assert np.allclose(back.base_from_camera, cam.base_from_camera)


def test_load_with_mounting_block(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "image_size": [360, 480],
                "intrinsics": {"fx": 400, "fy": 400, "cx": 240, "cy": 180},
                "mounting": {"height": 1.5, "pitch_deg": 8.0},
            }
        )
    )
    cam = CameraModel.load(path)
    assert cam.height == pytest.approx(1.5)
    assert cam.horizon_row() == pytest.approx(180 - 400 * math.tan(math.radians(8)))


def test_ros_camera_info(tmp_path):
    path = tmp_path / "info.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "image_width": 640,
                "image_height": 480,
                "camera_name": "front",
                "camera_matrix": {
                    "rows": 3,
                    "cols": 3,
                    "data": [500.0, 0, 320.0, 0, 510.0, 240.0, 0, 0, 1],
                },
                "distortion_model": "plumb_bob",
                "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.1, -0.05, 0, 0, 0]},
            }
        )
    )
    cam = CameraModel.load(path, height=1.1, pitch_deg=4.0)
    assert cam.image_size == (480, 640)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (500.0, 510.0, 320.0, 240.0)
    assert cam.distortion == (0.1, -0.05, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="needs the mounting"):
        CameraModel.load(path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fx": 0.0}, "focal lengths must be > 0"),
        ({"fy": -5.0}, "focal lengths must be > 0"),
        ({"cx": 900.0}, "principal point"),
        ({"cy": float("nan")}, "must be finite"),
    ],
)
def test_bad_intrinsics(kwargs, message):
    args = {"fx": 400.0, "fy": 400.0, "cx": 240.0, "cy": 120.0} | kwargs
    with pytest.raises(ValueError, match=message):
        CameraModel.from_intrinsics((240, 480), **args, height=1.0)


def test_bad_mounting():
    with pytest.raises(ValueError, match="height must be > 0"):
        mounting_transform(0.0)
    with pytest.raises(ValueError, match="pitch_deg must be finite"):
        mounting_transform(1.0, pitch_deg=float("inf"))


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="camera file not found"):
        CameraModel.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_size: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        CameraModel.load(bad)
    bad.write_text("foo: 1\n")
    with pytest.raises(ValueError, match="not a sevnav camera file"):
        CameraModel.load(bad)
