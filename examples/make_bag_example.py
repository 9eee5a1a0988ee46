"""Render the shipped example recording ``examples/demo_drive.mcap``: a short synthetic drive.

The robot drives 5.6 m along the right lane of :func:`sevnav.sim_env.scene.demo_scene` (the
scene of ``demo_frame.png``) at 4 m/s, towards the low box on its lane. The recording is a
ROS 2 mcap file with what a real one holds:

* ``/camera/image_raw/compressed`` — ``sensor_msgs/CompressedImage`` (JPEG), 8 frames at 5 Hz,
  rendered with the camera of ``demo_camera.yaml`` (640×360, 70° hfov, 1.3 m high, 6° down);
* ``/camera/camera_info`` — ``sensor_msgs/CameraInfo`` of that camera, one per frame;
* ``/tf_static`` — ``base_footprint → camera_link → camera_optical_frame`` (the mounting);
* ``/odom`` — ``nav_msgs/Odometry`` at 20 Hz, and ``/tf`` ``odom → base_footprint``: the exact
  poses the frames were rendered from.

Nothing is cut from a real dataset, so the project may ship the file. Usage::

    python examples/make_bag_example.py              # writes examples/demo_drive.mcap
    sevnav bag examples/demo_drive.mcap --out demo_costmaps --plan
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
from make_examples import DEMO_CAMERA as CAMERA  # the camera of demo_camera.yaml

from sevnav.costmap import CameraModel
from sevnav.rosbag import BagWriter
from sevnav.rosbag.messages import header
from sevnav.rosbag.transforms import matrix_from_planar_pose
from sevnav.sim_env.scene import demo_scene, render_scene

HERE = Path(__file__).resolve().parent
FRAMES, FRAME_PERIOD_NS, ODOM_PER_FRAME = 8, 200_000_000, 4  # 5 Hz camera, 20 Hz odometry
SPEED = 4.0  # [m/s]
T0_NS = 1_700_000_000 * 1_000_000_000
# camera_link: 1.3 m above base_footprint, pitched 6° down; optical frame: z forward, x right
LINK_PITCH = math.radians(CAMERA["pitch_deg"])
OPTICAL_IN_LINK = (-0.5, 0.5, -0.5, 0.5)  # quaternion (x, y, z, w) of the REP 103 optical turn


def road_pose(x: float) -> tuple[float, float, float]:
    """Pose (x, y, yaw) [m, m, rad] on the right lane of the demo scene's road at ``x``."""
    slope = math.tan(0.04) + 0.012 * x  # the road of demo_scene(): y0 0.4, heading 0.04 rad
    lane = -1.3  # [m] the right lane's centre, half the road's half width right of its centre
    return x, 0.4 + math.tan(0.04) * x + 0.006 * x * x + lane, math.atan(slope)


def _transform(stamp, parent, child, xyz, quat) -> dict:
    x, y, z = xyz
    qx, qy, qz, qw = quat
    return {
        "header": header(stamp, parent),
        "child_frame_id": child,
        "transform": {
            "translation": {"x": x, "y": y, "z": z},
            "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
        },
    }


def _stamp(t_ns: int) -> tuple[int, int]:
    return divmod(t_ns, 1_000_000_000)


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def write_example(path: Path) -> Path:
    """Render the frames and write the recording as a bare mcap file at ``path``."""
    camera = CameraModel.from_fov(**CAMERA)
    scene = demo_scene()
    h, w = camera.image_size
    info = {
        "height": h,
        "width": w,
        "distortion_model": "plumb_bob",
        "d": [0.0] * 5,
        "k": camera.K.ravel(),
        "r": np.eye(3).ravel(),
        "p": np.hstack([camera.K, np.zeros((3, 1))]).ravel(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / path.stem
        with BagWriter(folder) as out:
            stamp0 = _stamp(T0_NS)
            pitch = (0.0, math.sin(LINK_PITCH / 2), 0.0, math.cos(LINK_PITCH / 2))
            tfs = [
                _transform(
                    stamp0, "base_footprint", "camera_link", (0, 0, CAMERA["height"]), pitch
                ),
                _transform(
                    stamp0, "camera_link", "camera_optical_frame", (0, 0, 0), OPTICAL_IN_LINK
                ),
            ]
            out.write("/tf_static", "tf2_msgs/msg/TFMessage", {"transforms": tfs}, T0_NS)
            odom_period = FRAME_PERIOD_NS // ODOM_PER_FRAME
            for k in range(FRAMES * ODOM_PER_FRAME - ODOM_PER_FRAME + 1):
                t = T0_NS + k * odom_period
                x, y, yaw = road_pose(SPEED * k * odom_period * 1e-9)
                stamp = _stamp(t)
                pose = {"position": {"x": x, "y": y, "z": 0.0}}
                pose["orientation"] = dict(zip("xyzw", _yaw_quat(yaw), strict=True))
                odom = {
                    "header": header(stamp, "odom"),
                    "child_frame_id": "base_footprint",
                    "pose": {"pose": pose},
                }
                out.write("/odom", "nav_msgs/msg/Odometry", odom, t)
                tf = _transform(stamp, "odom", "base_footprint", (x, y, 0.0), _yaw_quat(yaw))
                out.write("/tf", "tf2_msgs/msg/TFMessage", {"transforms": [tf]}, t)
                if k % ODOM_PER_FRAME:
                    continue
                odom_from_base = matrix_from_planar_pose((x, y, yaw))
                world = CameraModel(
                    camera.image_size,
                    camera.fx,
                    camera.fy,
                    camera.cx,
                    camera.cy,
                    odom_from_base @ camera.base_from_camera,
                )
                rgb = render_scene(scene, world, seed=k).image
                ok, jpeg = cv2.imencode(
                    ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90]
                )
                if not ok:
                    raise RuntimeError("OpenCV could not encode a frame as JPEG")
                frame_header = header(stamp, "camera_optical_frame")
                out.write(
                    "/camera/camera_info",
                    "sensor_msgs/msg/CameraInfo",
                    {"header": frame_header, **info},
                    t,
                )
                image = {"header": frame_header, "format": "jpeg", "data": jpeg.ravel()}
                out.write(
                    "/camera/image_raw/compressed",
                    "sensor_msgs/msg/CompressedImage",
                    image,
                    t + 5_000_000,
                )
        tmp_file = path.with_name(path.name + ".tmp")
        shutil.move(folder / f"{folder.name}.mcap", tmp_file)
        tmp_file.replace(path)
    return path


def main() -> None:
    """Parse the command line and write the recording."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "demo_drive.mcap")
    args = parser.parse_args()
    path = write_example(args.out)
    print(f"{path}: {path.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
