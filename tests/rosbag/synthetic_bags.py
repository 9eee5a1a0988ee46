"""Real input bags written with rosbags from a rendered driving sequence with known geometry.

The camera, its mounting (split into two static TF edges with an arbitrary middle frame), the
robot's poses and the stamps are known exactly, so tests can check what the reader recovers.
Messages are built here with rosbags' own type stores, independently of sevnav.rosbag.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from sevnav.costmap import CameraModel
from sevnav.sim_env.scene import demo_scene, render_scene

SIZE = (48, 80)
T0 = 1_700_000_000  # [s] first stamp
PERIOD_NS = 100_000_000  # 10 Hz camera


def known_camera(size=SIZE) -> CameraModel:
    """The camera of the sequences: 70° hfov, 1.3 m high, 8° down, slightly off-centre."""
    cam = CameraModel.from_fov(size, hfov_deg=70.0, height=1.3, pitch_deg=8.0, x=0.4, y=-0.1)
    return CameraModel(
        cam.image_size, cam.fx, cam.fy * 1.02, cam.cx + 1.5, cam.cy - 0.5, cam.base_from_camera
    )


# base_link -> cam_link: an arbitrary rigid transform; cam_link -> cam_optical: the rest.
BASE_FROM_LINK = np.eye(4)
BASE_FROM_LINK[:3, :3] = Rotation.from_euler("zyx", [12.0, -5.0, 3.0], degrees=True).as_matrix()
BASE_FROM_LINK[:3, 3] = (0.3, -0.2, 0.9)


def poses(n: int) -> list[tuple[float, float, float]]:
    """Robot poses (x, y, yaw) in odom of the n frames: forward along the road, turning left."""
    return [(0.9137 * i + 0.05, 0.0713 * i * i - 0.02, 0.0431 * i + 0.01) for i in range(n)]


def odom_from_base(pose) -> np.ndarray:
    x, y, yaw = pose
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    out[:3, 3] = (x, y, 0.0)
    return out


def render(n: int, camera: CameraModel) -> list[np.ndarray]:
    """RGB frames of the demo scene seen from each pose (the scene lives in odom)."""
    frames = []
    for i, pose in enumerate(poses(n)):
        world = CameraModel(
            camera.image_size,
            camera.fx,
            camera.fy,
            camera.cx,
            camera.cy,
            odom_from_base(pose) @ camera.base_from_camera,
        )
        frames.append(render_scene(demo_scene(), world, seed=i).image)
    return frames


def stamp(i: int) -> tuple[int, int]:
    """Header stamp (sec, nanosec) of frame i: 10 Hz with an odd offset."""
    ns = T0 * 1_000_000_000 + i * PERIOD_NS + 3_456_789
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_ns(s) -> int:
    return s[0] * 1_000_000_000 + s[1]


@dataclass
class BagSpec:
    """What to put into a bag (defaults: a complete ROS 2 mcap recording)."""

    n: int = 4
    ros: int = 2
    storage: str = "mcap"
    image_topic: str = "/cam/image_raw"
    encoding: str = "rgb8"  # rgb8, bgr8, mono8, mono16, or "jpeg"/"png" (CompressedImage)
    camera_info: bool = True
    camera_info_topic: str | None = None  # default: beside the image topic
    info_offsets_ns: tuple[int, ...] = (-20_000_000, 30_000_000)  # infos around each frame
    tf_static: bool = True
    motion: str | None = "odom"  # "odom", "tf" or None
    camera_frame: str = "cam_optical"
    extra_topics: dict = field(default_factory=dict)  # topic -> msgtype (one empty message)
    camera: CameraModel = field(default_factory=known_camera)


class _Out:
    def __init__(self, path: Path, spec: BagSpec) -> None:
        self.ros1 = spec.ros == 1
        self.store = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        if self.ros1:  # rosbags' Noetic store lacks tf2_msgs
            tf = "geometry_msgs/TransformStamped[] transforms"
            self.store.register(get_types_from_msg(tf, "tf2_msgs/msg/TFMessage"))
        if self.ros1:
            self.writer = Writer1(path)
        else:
            plugin = StoragePlugin.MCAP if spec.storage == "mcap" else StoragePlugin.SQLITE3
            self.writer = Writer2(path, version=9, storage_plugin=plugin)
        self.connections = {}
        self.T = self.store.types

    def header(self, s, frame_id):
        time = self.T["builtin_interfaces/msg/Time"](sec=s[0], nanosec=s[1])
        extra = {"seq": 0} if self.ros1 else {}
        return self.T["std_msgs/msg/Header"](**extra, stamp=time, frame_id=frame_id)

    def write(self, topic, msgtype, msg, t_ns):
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.store
            )
        ser = self.store.serialize_ros1 if self.ros1 else self.store.serialize_cdr
        self.writer.write(self.connections[topic], t_ns, ser(msg, msgtype))

    def transform(self, s, parent, child, matrix):
        T = self.T
        qx, qy, qz, qw = Rotation.from_matrix(matrix[:3, :3]).as_quat()
        x, y, z = matrix[:3, 3]
        return T["geometry_msgs/msg/TransformStamped"](
            header=self.header(s, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            ),
        )

    def pose(self, matrix):
        T = self.T
        qx, qy, qz, qw = Rotation.from_matrix(matrix[:3, :3]).as_quat()
        x, y, z = matrix[:3, 3]
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )


def _image_msg(out: _Out, image: np.ndarray, s, spec: BagSpec):
    T, hdr = out.T, out.header(s, spec.camera_frame)
    if spec.encoding in ("jpeg", "png"):
        ok, data = cv2.imencode("." + spec.encoding, cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        assert ok
        return "sensor_msgs/msg/CompressedImage", T["sensor_msgs/msg/CompressedImage"](
            header=hdr, format=f"rgb8; {spec.encoding} compressed bgr8", data=data.ravel()
        )
    pixels = {
        "rgb8": image,
        "bgr8": cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
        "mono8": cv2.cvtColor(image, cv2.COLOR_RGB2GRAY),
        "mono16": cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype("<u2") * 257,
    }.get(spec.encoding, image)
    h, w = image.shape[:2]
    data = np.ascontiguousarray(pixels).view(np.uint8).ravel()
    return "sensor_msgs/msg/Image", T["sensor_msgs/msg/Image"](
        header=hdr,
        height=h,
        width=w,
        encoding=spec.encoding,
        is_bigendian=0,
        step=data.size // h,
        data=data,
    )


def _camera_info_msg(out: _Out, s, spec: BagSpec):
    cam = spec.camera
    h, w = cam.image_size
    K = cam.K.ravel()
    P = np.hstack([cam.K, np.zeros((3, 1))]).ravel()
    mats = {"d": np.zeros(5), "k": K, "r": np.eye(3).ravel(), "p": P}
    if out.ros1:
        mats = {k.upper(): v for k, v in mats.items()}
    roi = out.T["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return out.T["sensor_msgs/msg/CameraInfo"](
        header=out.header(s, spec.camera_frame),
        height=h,
        width=w,
        distortion_model="plumb_bob",
        **mats,
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def write_bag(path: Path, spec: BagSpec | None = None, frames=None) -> Path:
    """Write the bag; returns its path. ``frames`` default: the rendered sequence."""
    spec = spec or BagSpec()
    frames = render(spec.n, spec.camera) if frames is None else frames
    out = _Out(path, spec)
    T = out.T
    first = stamp(0)
    with out.writer:
        if spec.tf_static:
            link_from_optical = np.linalg.inv(BASE_FROM_LINK) @ spec.camera.base_from_camera
            tfs = [
                out.transform(first, "base_link", "cam_link", BASE_FROM_LINK),
                out.transform(first, "cam_link", spec.camera_frame, link_from_optical),
            ]
            msg = T["tf2_msgs/msg/TFMessage"](transforms=tfs)
            out.write("/tf_static", "tf2_msgs/msg/TFMessage", msg, stamp_ns(first) - 10)
        for topic, msgtype in spec.extra_topics.items():
            if msgtype == "sensor_msgs/msg/Image":
                msg = _image_msg(out, np.zeros((2, 2, 3), np.uint8), first, spec)[1]
            else:
                msg = T[msgtype](data="")
            out.write(topic, msgtype, msg, stamp_ns(first) - 5)
        info_topic = spec.camera_info_topic or "/".join(
            spec.image_topic.removesuffix("/compressed").split("/")[:-1] + ["camera_info"]
        )
        track = poses(spec.n)
        for i, image in enumerate(frames):
            s = stamp(i)
            t = stamp_ns(s)
            if spec.camera_info:
                for offset in spec.info_offsets_ns:
                    si = divmod(t + offset, 1_000_000_000)
                    msg = _camera_info_msg(out, si, spec)
                    out.write(info_topic, "sensor_msgs/msg/CameraInfo", msg, t + offset)
            msgtype, msg = _image_msg(out, image, s, spec)
            out.write(spec.image_topic, msgtype, msg, t + 1_000_000)  # recorded 1 ms later
            # motion: 4 samples per frame, linear between the frame poses
            nxt = track[min(i + 1, spec.n - 1)]
            for k in range(4 if i + 1 < spec.n else 1):
                a = k / 4
                pose = tuple(p + a * (q - p) for p, q in zip(track[i], nxt, strict=True))
                sk = divmod(t + k * PERIOD_NS // 4, 1_000_000_000)
                _write_motion(out, spec, sk, pose)
    return path


def _write_motion(out: _Out, spec: BagSpec, s, pose) -> None:
    T = out.T
    matrix = odom_from_base(pose)
    t = stamp_ns(s)
    if spec.motion == "odom":
        cov = np.zeros(36)
        msg = T["nav_msgs/msg/Odometry"](
            header=out.header(s, "odom"),
            child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=out.pose(matrix), covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                ),
                covariance=cov,
            ),
        )
        out.write("/odom", "nav_msgs/msg/Odometry", msg, t)
    elif spec.motion == "tf":
        tfs = [
            out.transform(s, "map", "odom", odom_from_base((5.0, -3.0, 1.0))),
            out.transform(s, "odom", "base_link", matrix),
        ]
        out.write("/tf", "tf2_msgs/msg/TFMessage", T["tf2_msgs/msg/TFMessage"](transforms=tfs), t)


class LevelsOracle:
    """A segmenter that returns each rendered frame's exact levels (and counts its calls).

    Args:
        renders: The rendered frames (``image`` and ``levels`` each) it will be asked about.
    """

    def __init__(self, renders):
        self.levels = {r.image.tobytes(): r.levels for r in renders}
        self.calls = 0

    def predict(self, image):
        self.calls += 1
        return SimpleNamespace(levels=self.levels[image.tobytes()], probs=None)
