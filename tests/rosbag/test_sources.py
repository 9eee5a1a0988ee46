from types import SimpleNamespace

import numpy as np
import pytest
from synthetic_bags import BagSpec, known_camera, poses, write_bag

from sevnav.costmap import CameraModel
from sevnav.rosbag.reading import BagReader
from sevnav.rosbag.sources import (
    CameraInfoTrack,
    Intrinsics,
    camera_info_topic_for,
    choose_camera_info_topic,
    choose_image_topic,
    find_motion,
)
from sevnav.rosbag.transforms import TransformTree

N = 2


@pytest.fixture(scope="module")
def frames():
    from synthetic_bags import render

    return render(N, known_camera())


def _bag(tmp_path, frames, **spec):
    return write_bag(tmp_path / "bag", BagSpec(n=N, **spec), frames)


@pytest.mark.parametrize(
    ("image", "info"),
    [
        ("/ns/image_raw", "/ns/camera_info"),
        ("/ns/image_raw/compressed", "/ns/camera_info"),
        ("/cam/front/image_rect_color/theora", "/cam/front/camera_info"),
        ("/image_raw", "/camera_info"),
        ("/compressed", "/camera_info"),
    ],
)
def test_camera_info_topic_follows_image_transport(image, info):
    assert camera_info_topic_for(image) == info


def _info(*, ros1=False, model="plumb_bob", d=(0.1, -0.02, 0.0, 0.0, 0.0), k=None):
    k = [400.0, 0.0, 319.5, 0.0, 410.0, 239.0, 0.0, 0.0, 1.0] if k is None else k
    p = [390.0, 0.0, 321.0, 0.0, 0.0, 395.0, 241.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    mats = {"d": list(d), "k": k, "p": p}
    if ros1:
        mats = {key.upper(): v for key, v in mats.items()}
    return SimpleNamespace(height=480, width=640, distortion_model=model, **mats)


@pytest.mark.parametrize("ros1", [False, True])
def test_intrinsics_of_raw_and_rectified_images(ros1):
    raw = Intrinsics.from_camera_info(_info(ros1=ros1))
    assert raw == Intrinsics((480, 640), 400.0, 410.0, 319.5, 239.0, (0.1, -0.02, 0.0, 0.0, 0.0))
    rect = Intrinsics.from_camera_info(_info(ros1=ros1), rectified=True)
    assert rect == Intrinsics((480, 640), 390.0, 395.0, 321.0, 241.0, ())


def test_intrinsics_refusals():
    with pytest.raises(ValueError, match="uncalibrated"):
        Intrinsics.from_camera_info(_info(k=[0.0] * 9))
    with pytest.raises(ValueError, match="unsupported distortion model 'kannala'"):
        Intrinsics.from_camera_info(_info(model="kannala"), source="/cam/camera_info")
    with pytest.raises(ValueError, match="equidistant .* takes 4 coefficients"):
        Intrinsics.from_camera_info(_info(model="equidistant"))


@pytest.mark.parametrize("ros1", [False, True])
def test_a_fisheye_camera_info_is_read_as_a_camera_info_file_is(ros1, tmp_path):
    d = (0.02, -0.01, 0.003, 0.0)
    fisheye = Intrinsics.from_camera_info(_info(ros1=ros1, model="equidistant", d=d))
    assert fisheye.distortion_model == "equidistant" and fisheye.distortion == d
    file = tmp_path / "info.yaml"
    file.write_text(
        "image_width: 640\nimage_height: 480\ndistortion_model: equidistant\n"
        "camera_matrix: {rows: 3, cols: 3, data: [400, 0, 319.5, 0, 410, 239, 0, 0, 1]}\n"
        f"distortion_coefficients: {{rows: 1, cols: 4, data: {list(d)}}}\n"
    )
    from_file = CameraModel.load(file, height=1.0)
    camera = fisheye.camera(from_file.base_from_camera, (480, 640))
    assert camera.distortion_model == from_file.distortion_model == "equidistant"
    assert camera.distortion == from_file.distortion
    uv = np.array([[10.0, 20.0], [600.0, 400.0]])
    assert np.allclose(camera.pixel_rays(uv), from_file.pixel_rays(uv))


def test_intrinsics_camera_scales_to_the_frame_size():
    intr = Intrinsics.from_camera_info(_info(d=()))
    mount = known_camera().base_from_camera
    camera = intr.camera(mount, (240, 320))
    assert camera.image_size == (240, 320)
    assert camera.fx == pytest.approx(200.0) and camera.cx == pytest.approx(159.5)
    assert np.array_equal(camera.base_from_camera, mount)


def test_nearest_camera_info_before_or_after():
    a, b, c = (Intrinsics((4, 4), f, f, 1.5, 1.5) for f in (1.0, 2.0, 3.0))
    track = CameraInfoTrack("/ci", [(200, b), (100, a), (400, c)])
    assert track.nearest(0) is a and track.nearest(140) is a and track.nearest(160) is b
    assert track.nearest(150) is a  # a tie goes to the earlier one
    assert track.nearest(310) is c and track.nearest(10**12) is c
    with pytest.raises(ValueError, match="holds no message"):
        CameraInfoTrack("/ci", [])


def test_image_topic_choice(tmp_path, frames):
    bag = _bag(tmp_path, frames, extra_topics={"/note": "std_msgs/msg/String"})
    with BagReader(bag) as reader:
        assert choose_image_topic(reader, None) == "/cam/image_raw"
        assert choose_image_topic(reader, "/cam/image_raw") == "/cam/image_raw"
        with pytest.raises(ValueError, match="no topic /nope; image topics: /cam/image_raw"):
            choose_image_topic(reader, "/nope")
        with pytest.raises(ValueError, match="holds std_msgs/msg/String, not sensor_msgs/Image"):
            choose_image_topic(reader, "/note")
        assert choose_camera_info_topic(reader, "/cam/image_raw", None) == "/cam/camera_info"
        assert choose_camera_info_topic(reader, "/other/image_raw", None) is None
        with pytest.raises(ValueError, match="no CameraInfo topic /note"):
            choose_camera_info_topic(reader, "/cam/image_raw", "/note")


def test_a_bag_without_images(tmp_path):
    spec = BagSpec(n=0, extra_topics={"/note": "std_msgs/msg/String"})
    with BagReader(write_bag(tmp_path / "empty", spec, [])) as reader:
        with pytest.raises(ValueError, match="holds no images"):
            choose_image_topic(reader, None)


def test_several_image_topics_need_a_choice(tmp_path, frames):
    bag = _bag(tmp_path, frames, extra_topics={"/b/image_raw": "sensor_msgs/msg/Image"})
    with BagReader(bag) as reader:
        with pytest.raises(ValueError, match="several image topics .*--image-topic"):
            choose_image_topic(reader, None)


def test_motion_from_odometry(tmp_path, frames):
    with BagReader(_bag(tmp_path, frames)) as reader:
        tree = reader.static_transforms()
        motion = find_motion(reader, tree, "cam_optical", None)
        assert (motion.source, motion.odom_frame, motion.base_frame) == (
            "nav_msgs/Odometry on /odom",
            "odom",
            "base_link",
        )
        with pytest.raises(ValueError, match="no topic /odom2; Odometry topics: /odom"):
            find_motion(reader, tree, "cam_optical", "/odom2")


def test_motion_from_tf_takes_the_edge_into_the_camera_tree(tmp_path, frames):
    with BagReader(_bag(tmp_path, frames, motion="tf")) as reader:
        motion = find_motion(reader, reader.static_transforms(), "cam_optical", None)
        assert motion.source == "/tf odom -> base_link"
        assert len(motion.track) == 4 * (N - 1) + 1
        # without a static tree, the edge whose parent is odom
        motion = find_motion(reader, TransformTree(), "cam_optical", None)
        assert (motion.odom_frame, motion.base_frame) == ("odom", "base_link")
        t0 = int(motion.track.times_ns[0])
        assert motion.track.at(t0) == pytest.approx(poses(N)[0], abs=1e-12)


def test_no_motion(tmp_path, frames):
    with BagReader(_bag(tmp_path, frames, motion=None)) as reader:
        assert find_motion(reader, reader.static_transforms(), "cam_optical", None) is None
