"""ROS bags in and out: camera frames, CameraInfo, TF and odometry read; costmaps written.

Reads ROS 1 ``.bag`` files, rosbag2 folders (sqlite3 or mcap storage) and bare ``.mcap`` files
and writes rosbag2 folders (mcap storage) or ROS 1 bags with ``rosbags`` (pure Python, no ROS
install). ``rosbags`` is imported when a bag is opened, not when this package is imported.

Modules: :mod:`~sevnav.rosbag.images` (image messages → RGB), :mod:`~sevnav.rosbag.transforms`
(TF trees, planar pose tracks), :mod:`~sevnav.rosbag.reading` (:class:`BagReader`),
:mod:`~sevnav.rosbag.sources` (which topics, calibration and motion a bag offers),
:mod:`~sevnav.rosbag.mounting` (the camera's mounting and the base frame),
:mod:`~sevnav.rosbag.setup` (all of it resolved for one bag), :mod:`~sevnav.rosbag.messages`
(the output messages as dicts, for the bag writer and a live node alike),
:mod:`~sevnav.rosbag.writing` (:class:`BagWriter`).
"""

from sevnav.rosbag.images import IMAGE_ENCODINGS, decode_compressed_image, decode_image
from sevnav.rosbag.reading import BagFrame, BagReader
from sevnav.rosbag.sources import (
    CameraInfoTrack,
    Intrinsics,
    Motion,
    camera_info_topic_for,
    choose_camera_info_topic,
    choose_image_topic,
    find_motion,
)
from sevnav.rosbag.transforms import PoseTrack, TransformTree
from sevnav.rosbag.writing import BagWriter

__all__ = [
    "IMAGE_ENCODINGS",
    "BagFrame",
    "BagReader",
    "BagWriter",
    "CameraInfoTrack",
    "Intrinsics",
    "Motion",
    "PoseTrack",
    "TransformTree",
    "camera_info_topic_for",
    "choose_camera_info_topic",
    "choose_image_topic",
    "decode_compressed_image",
    "decode_image",
    "find_motion",
]
