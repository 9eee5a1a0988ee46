import math

import numpy as np
import pytest
import yaml

from sevnav.costmap.camera import CameraModel, check_mounting, mounting_transform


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


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("pitch_deg", 1e308, r"pitch_deg must be in \[-90, 90\] deg, got 1e\+308"),
        ("pitch_deg", -90.5, r"pitch_deg must be in \[-90, 90\] deg"),
        ("height", 1e6, r"height must be in \[0, 100\] m"),
        ("height", -0.1, "height must be > 0 m above the ground"),
        ("yaw_deg", 400.0, r"yaw_deg must be in \[-360, 360\] deg"),
        ("x", -101.0, r"x must be in \[-100, 100\] m"),
    ],
)
def test_mounting_values_are_bounded(key, value, message):
    kwargs = {"height": 1.0} | {key: value}
    with pytest.raises(ValueError, match=message):
        mounting_transform(**kwargs)
    with pytest.raises(ValueError, match=message):
        CameraModel.from_fov((240, 480), **kwargs)


def test_mounting_bounds_are_inclusive_and_name_the_input():
    T = mounting_transform(100.0, pitch_deg=-90.0, yaw_deg=360.0)  # straight up, at the bound
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)
    assert T[2, 3] == 100.0
    with pytest.raises(ValueError, match=r"^--pitch must be in"):
        check_mounting("pitch_deg", 91.0, "--pitch")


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


# -- distortion models, camera_info, rectified frames, scaling (issue 10, bug 6) ---------------

FISHEYE_D = (0.08, -0.03, 0.01, -0.002)


def _fisheye_reference(cam, xyz_base):
    """OpenCV's fisheye (ROS ``equidistant``) projection written out by hand."""
    T = cam.camera_from_base
    c = np.asarray(xyz_base, float) @ T[:3, :3].T + T[:3, 3]
    a, b = c[:, 0] / c[:, 2], c[:, 1] / c[:, 2]
    r = np.hypot(a, b)
    theta = np.arctan(r)
    k1, k2, k3, k4 = cam.distortion
    theta_d = theta * (1 + k1 * theta**2 + k2 * theta**4 + k3 * theta**6 + k4 * theta**8)
    scale = np.where(r > 0, theta_d / np.where(r > 0, r, 1.0), 1.0)
    return np.column_stack((cam.fx * a * scale + cam.cx, cam.fy * b * scale + cam.cy))


def _camera_info(tmp_path, *, model="equidistant", dist=FISHEYE_D, size=(640, 400), **extra):
    w, h = size
    doc = {
        "image_width": w,
        "image_height": h,
        "camera_matrix": {
            "rows": 3,
            "cols": 3,
            "data": [310.0, 0, 331.5, 0, 290.0, 187.0, 0, 0, 1],
        },
        "distortion_model": model,
        "distortion_coefficients": {"rows": 1, "cols": len(dist), "data": list(dist)},
        **extra,
    }
    path = tmp_path / "info.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture
def fisheye(tmp_path):
    return CameraModel.load(_camera_info(tmp_path), height=1.1, pitch_deg=18.0, yaw_deg=4.0)


def test_equidistant_camera_info_is_read_as_the_fisheye_model(fisheye):
    assert fisheye.distortion_model == "equidistant"
    assert fisheye.distortion == FISHEYE_D
    # wide-angle ground points, left and right at asymmetric offsets
    pts = np.array([[1.2, 1.9, 0.0], [2.5, -3.1, 0.0], [6.0, 0.4, 0.0], [1.5, -0.2, 0.0]])
    uv, front = fisheye.project(pts)
    assert front.all()
    np.testing.assert_allclose(uv, _fisheye_reference(fisheye, pts), atol=1e-9)
    # read as plumb_bob (the old behaviour) the same pixels land elsewhere
    plumb = CameraModel(
        fisheye.image_size, fisheye.fx, fisheye.fy, fisheye.cx, fisheye.cy,
        fisheye.base_from_camera, fisheye.distortion, "plumb_bob",
    )  # fmt: skip
    assert np.abs(plumb.project(pts)[0] - uv).max() > 5.0


def test_fisheye_project_and_pixels_to_ground_round_trip(fisheye):
    pts = np.array([[1.3, 2.0], [2.2, -2.9], [4.0, 0.7], [9.0, -1.6]])
    uv, _ = fisheye.project(np.column_stack((pts, np.zeros(len(pts)))))
    assert fisheye.pixels_to_ground(uv) == pytest.approx(pts, abs=1e-7)
    rays = fisheye.pixel_rays(uv)
    back, _ = fisheye.project(fisheye.base_from_camera[:3, 3] + 3.0 * rays)
    np.testing.assert_allclose(back, uv, atol=1e-6)


def test_zero_coefficient_fisheye_is_equidistant_not_pinhole(tmp_path):
    cam = CameraModel.load(
        _camera_info(tmp_path, dist=(0.0, 0.0, 0.0, 0.0)), height=1.0, pitch_deg=0.0
    )
    assert cam.distortion == (0.0, 0.0, 0.0, 0.0)
    # a point 45° to the right: r = f·θ = f·π/4, not f·tan(π/4) = f
    uv, _ = cam.project([[2.0, -2.0, 1.0]])
    assert uv[0, 0] == pytest.approx(cam.cx + cam.fx * math.pi / 4)
    assert uv[0, 1] == pytest.approx(cam.cy)


@pytest.mark.parametrize("model", ["kannala_brandt_8", "fov", ""])
def test_unknown_distortion_model_is_refused_by_name(tmp_path, model):
    path = _camera_info(tmp_path, model=model, dist=(0.1, 0.01, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=f"unsupported distortion model '{model}'"):
        CameraModel.load(path, height=1.0)


def test_empty_distortion_model_without_coefficients_is_a_pinhole(tmp_path):
    cam = CameraModel.load(_camera_info(tmp_path, model="", dist=()), height=1.0)
    assert cam.distortion_model == "plumb_bob" and cam.distortion == ()


def test_fisheye_needs_four_coefficients(tmp_path):
    with pytest.raises(ValueError, match="4 coefficients"):
        CameraModel.load(_camera_info(tmp_path, dist=(0.1, 0.0, 0.0, 0.0, 0.0)), height=1.0)


def test_distortion_model_survives_save_load_and_to_json(fisheye, tmp_path):
    back = CameraModel.load(fisheye.save(tmp_path / "cam.yaml"))
    assert back.distortion_model == "equidistant" and back.distortion == FISHEYE_D
    pts = np.array([[1.4, 1.7, 0.0], [5.0, -2.0, 0.0]])
    np.testing.assert_allclose(back.project(pts)[0], fisheye.project(pts)[0], atol=1e-9)
    info = fisheye.to_json()
    assert info["distortion_model"] == "equidistant"
    assert info["distortion"] == list(FISHEYE_D)
    assert info["K"] == fisheye.K.tolist() and info["image_size"] == [400, 640]
    assert "K" not in yaml.safe_load((tmp_path / "cam.yaml").read_text())


def test_old_sevnav_files_without_a_model_are_plumb_bob(tmp_path):
    path = tmp_path / "old.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "image_size": [240, 320],
                "intrinsics": {"fx": 250.0, "fy": 240.0, "cx": 150.0, "cy": 130.0},
                "distortion": [-0.2, 0.05, 0.001, -0.001, 0.0],
                "mounting": {"height": 1.0, "pitch_deg": 10.0},
            }
        )
    )
    cam = CameraModel.load(path)
    assert cam.distortion_model == "plumb_bob" and len(cam.distortion) == 5


def test_rectified_flag_uses_the_projection_matrix_without_distortion(tmp_path):
    angle = math.radians(3.0)  # rectification turns the optical frame 3° about its y axis
    R = [[math.cos(angle), 0, -math.sin(angle)], [0, 1, 0], [math.sin(angle), 0, math.cos(angle)]]
    P = [295.0, 0, 322.0, 0.0, 0, 297.0, 201.5, 0, 0, 0, 1, 0]
    path = _camera_info(
        tmp_path,
        model="plumb_bob",
        dist=(-0.3, 0.1, 0.001, 0.002, -0.02),
        rectification_matrix={"rows": 3, "cols": 3, "data": sum(R, [])},
        projection_matrix={"rows": 3, "cols": 4, "data": P},
    )
    raw = CameraModel.load(path, height=1.2, pitch_deg=6.0)
    rect = CameraModel.load(path, rectified=True, height=1.2, pitch_deg=6.0)
    assert (raw.fx, raw.fy, raw.cx, raw.cy) == (310.0, 290.0, 331.5, 187.0)
    assert len(raw.distortion) == 5
    assert (rect.fx, rect.fy, rect.cx, rect.cy) == (295.0, 297.0, 322.0, 201.5)
    assert rect.distortion == ()
    # x_rect = R · x_camera: a point projects through P after rotating it by R
    pts = np.array([[3.0, 0.8, 0.0], [7.0, -1.5, 0.0]])
    cam_pts = pts @ raw.camera_from_base[:3, :3].T + raw.camera_from_base[:3, 3]
    rect_pts = cam_pts @ np.asarray(R).T
    expected = rect_pts[:, :2] / rect_pts[:, 2:] * [295.0, 297.0] + [322.0, 201.5]
    np.testing.assert_allclose(rect.project(pts)[0], expected, atol=1e-9)
    assert rect.pixels_to_ground(expected) == pytest.approx(pts[:, :2], abs=1e-9)


def test_rectified_flag_needs_a_camera_info_file(cam, tmp_path):
    with pytest.raises(ValueError, match="rectified=True applies to ROS camera_info"):
        CameraModel.load(cam.save(tmp_path / "cam.yaml"), rectified=True)
    with pytest.raises(ValueError, match="projection_matrix"):
        CameraModel.load(_camera_info(tmp_path), rectified=True, height=1.0)


def test_scaled_to_refuses_another_aspect_ratio_naming_both_sizes(fisheye):
    with pytest.raises(ValueError, match=r"640x400 \(w x h\) images but the frame is 480x360"):
        fisheye.scaled_to((360, 480))
    with pytest.raises(ValueError, match="aspect ratios differ"):
        fisheye.scaled_to((400, 641 + 1))


def test_scaled_to_accepts_a_rounded_uniform_resize():
    cam = CameraModel.from_intrinsics((1080, 1920), 1400.0, 1380.0, 950.0, 530.0, height=1.3)
    small = cam.scaled_to((480, 853))  # 1920 · 480/1080 = 853.3 columns, rounded
    assert small.image_size == (480, 853)
    assert small.fx == pytest.approx(1400.0 * 853 / 1920)
    assert small.fy == pytest.approx(1380.0 * 480 / 1080)


def test_scaled_fisheye_keeps_its_rays(fisheye):
    half = fisheye.scaled_to((200, 320))
    assert half.distortion_model == "equidistant" and half.distortion == FISHEYE_D
    ray_full = fisheye.pixel_rays([[101.0, 303.0]])
    ray_half = half.pixel_rays([[101.5 / 2 - 0.5, 303.5 / 2 - 0.5]])
    assert ray_half == pytest.approx(ray_full, abs=1e-9)


def test_a_file_nested_too_deeply_is_an_input_error_naming_it(tmp_path):
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "[" * 50_000 + "]" * 50_000 + "\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"camera file .*deep\.yaml is nested too deeply"):
        CameraModel.load(deep)
    with pytest.raises(ValueError, match=r"deep\.yaml"):
        CameraModel.from_camera_info(deep, height=1.0)


def test_bad_values_in_a_file_name_the_file_once(cam, tmp_path):
    path = cam.save(tmp_path / "cam.yaml")
    path.write_text(
        path.read_text(encoding="utf-8").replace(f"fx: {cam.fx!r}", "fx: -2.0"), encoding="utf-8"
    )
    with pytest.raises(ValueError, match="focal lengths must be > 0 px") as info:
        CameraModel.load(path)
    assert str(info.value).startswith(f"camera file {path}: ")
    k = {"rows": 3, "cols": 3, "data": [-310.0, 0, 331.5, 0, 290.0, 187.0, 0, 0, 1]}
    info_file = _camera_info(tmp_path, model="plumb_bob", dist=[0.0] * 5, camera_matrix=k)
    for load in (CameraModel.load, CameraModel.from_camera_info):
        with pytest.raises(ValueError, match="focal lengths") as info:
            load(info_file, height=1.0)
        assert str(info.value).count(str(info_file)) == 1
    with pytest.raises(ValueError, match="unsupported distortion model") as info:
        CameraModel.load(_camera_info(tmp_path, model="kannala_brandt"), height=1.0)
    assert str(info.value).count(str(tmp_path / "info.yaml")) == 1
