"""camera_info files and CameraInfo messages: one set of rules (sevnav.costmap.camera_info)."""

from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from sevnav.costmap.camera_info import camera_info_from_message, read_camera_info

K = [410.0, 0.0, 321.5, 0.0, 405.0, 239.0, 0.0, 0.0, 1.0]
P = [400.0, 0.0, 318.0, 0.0, 0.0, 398.0, 241.0, 0.0, 0.0, 0.0, 1.0, 0.0]


def _message(*, ros1=False, model="equidistant", d=(0.02, -0.01, 0.003, 0.001)):
    fields = {"k": K, "d": list(d), "p": P}
    if ros1:
        fields = {name.upper(): value for name, value in fields.items()}
    return SimpleNamespace(height=480, width=640, distortion_model=model, **fields)


def _file_dict(model="equidistant", d=(0.02, -0.01, 0.003, 0.001)):
    text = yaml.safe_dump(
        {
            "image_width": 640,
            "image_height": 480,
            "camera_matrix": {"rows": 3, "cols": 3, "data": K},
            "distortion_model": model,
            "distortion_coefficients": {"rows": 1, "cols": len(d), "data": list(d)},
            "projection_matrix": {"rows": 3, "cols": 4, "data": P},
        }
    )
    return yaml.safe_load(text)


@pytest.mark.parametrize("ros1", [False, True])
@pytest.mark.parametrize("model", ["equidistant", "plumb_bob", "rational_polynomial"])
def test_a_message_reads_as_the_file_with_the_same_fields(ros1, model):
    d = (0.02, -0.01, 0.003, 0.001) if model == "equidistant" else (0.1, -0.02, 0.001, 0.0, 0.0)
    msg = camera_info_from_message(_message(ros1=ros1, model=model, d=d), "/cam/camera_info")
    file = read_camera_info(_file_dict(model, d), "info.yaml")
    assert msg.image_size == file.image_size == (480, 640)
    assert np.array_equal(msg.K, file.K) and msg.K[0, 2] == 321.5 and msg.K[1, 1] == 405.0
    assert msg.distortion == file.distortion == d
    assert msg.distortion_model == file.distortion_model == model


def test_a_rectified_message_uses_the_projection_matrix_without_distortion():
    info = camera_info_from_message(_message(), "/cam/camera_info", rectified=True)
    assert info.distortion == () and info.K[0, 0] == 400.0 and info.K[1, 2] == 241.0
    assert np.array_equal(info.camera_from_optical, np.eye(3))


@pytest.mark.parametrize(
    ("msg", "needle"),
    [
        (_message(model="kannala_brandt"), "unsupported distortion model 'kannala_brandt'"),
        (_message(d=(0.1, 0.0, 0.0, 0.0, 0.0)), "takes 4 coefficients"),
        (_message(d=(float("nan"), 0.0, 0.0, 0.0)), "finite"),
        (SimpleNamespace(**{**vars(_message()), "k": [-1.0, *K[1:]]}), "focal lengths"),
        (SimpleNamespace(height=480, width=640, k=K), "is not a sensor_msgs/CameraInfo"),
    ],
)
def test_a_bad_message_is_refused_naming_its_source(msg, needle):
    with pytest.raises(ValueError, match=needle) as info:
        camera_info_from_message(msg, "/cam/camera_info of in.bag")
    assert "/cam/camera_info of in.bag" in str(info.value)
