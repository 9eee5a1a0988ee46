"""The messages ``sevnav bag`` writes, as plain dicts with the ROS 2 field names.

:class:`~sevnav.rosbag.writing.BagWriter` turns them into ROS 1 or ROS 2 messages (fields a
ROS 1 type lacks are dropped there; fields a dict lacks are zero, such as ROS 1's
``header.seq``). This module is the one place that builds each message's fields: the bag
writer and a live node publish :func:`frame_messages` (per frame) and :func:`start_messages`
(once), on the topics of :data:`TOPICS`, so a frame gives the same messages on every path:

* ``/sevnav/costmap``: ``nav_msgs/OccupancyGrid`` in the base frame (Nav2 int8 values);
* ``/sevnav/costmap_raw``: ``nav2_msgs/Costmap`` (Nav2 uint8 costs; ROS 2 only);
* ``/sevnav/fused_costmap``: ``nav_msgs/OccupancyGrid`` of the frames fused in the odometry
  frame (:class:`~sevnav.costmap.RollingCostmap`), with motion;
* ``/sevnav/plan``: ``nav_msgs/Path`` in the base frame when planning (empty: no path);
* ``/sevnav/overlay``: ``sensor_msgs/Image`` (rgb8) of the frame under the driveability
  overlay (and the path), in the camera's frame;
* ``/tf``: the odometry frame -> the base frame at the frame's stamp (the planar pose the
  fused grid used), with motion, written before the grids so that a replay places them;
* once: ``/tf_static`` (latched: ROS 1 ``latching=1``, rosbag2 ``transient_local``) with the
  mounting's edges from the base frame to the camera's optical frame, and ``/sevnav/info``
  (``std_msgs/String``, latched): the settings as JSON.

Every ``/sevnav/*`` topic is latched like ``/tf_static`` (:attr:`Message.latched`): reliable,
transient_local, depth 1, the QoS of Nav2's own costmap publishers, so a replayed bag feeds
Nav2's static layer (``map_subscribe_transient_local: true``) and a late subscriber of the
live node gets the newest grid.

Convention:
    * Stamps are ``(sec, nanosec)`` pairs, copied exactly from the camera frame's header.
    * Grids: ``nav_msgs/OccupancyGrid`` with the Nav2 int8 values of
      :func:`sevnav.costmap.to_occupancy_grid`; ``nav2_msgs/Costmap`` with the Nav2 uint8 costs
      of :func:`sevnav.costmap.to_nav2_costmap` (0..252 graded, 254 lethal, 255 unknown);
      both row-major from cell (0, 0), the origin the outer corner of that cell, unrotated.
    * Paths: ``nav_msgs/Path`` of the waypoints (x, y) [m] at z = 0, each pose heading along
      the path (the planner's headings where it has them).
    * TF: ``tf2_msgs/TFMessage`` of ``geometry_msgs/TransformStamped``, each a 4×4
      ``parent_from_child`` (``header.frame_id`` the parent, ``child_frame_id`` the child) as
      a translation [m] and a unit quaternion ``(x, y, z, w)`` with ``w >= 0``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import Costmap, to_nav2_costmap, to_occupancy_grid
from sevnav.rosbag.images import encode_rgb8
from sevnav.rosbag.transforms import matrix_from_planar_pose, quaternion_from_rotation

__all__ = [
    "COSTMAP",
    "COSTMAP_METADATA_MSG",
    "COSTMAP_MSG",
    "OCCUPANCY_GRID",
    "IMAGE",
    "PATH",
    "STRING",
    "TF_MESSAGE",
    "TOPICS",
    "FrameResult",
    "Message",
    "costmap_message",
    "frame_messages",
    "header",
    "image_message",
    "nav2_costmap_message",
    "occupancy_grid_message",
    "path_message",
    "start_messages",
    "tf_message",
    "transform_stamped",
]

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
COSTMAP = "nav2_msgs/msg/Costmap"
PATH = "nav_msgs/msg/Path"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
IMAGE = "sensor_msgs/msg/Image"
STRING = "std_msgs/msg/String"

TOPICS = {
    "costmap": "/sevnav/costmap",
    "costmap_raw": "/sevnav/costmap_raw",
    "fused": "/sevnav/fused_costmap",
    "plan": "/sevnav/plan",
    "overlay": "/sevnav/overlay",
    "info": "/sevnav/info",
    "tf": "/tf",
    "tf_static": "/tf_static",
}
"""The topics ``sevnav bag`` writes and the live node publishes, by role."""

COSTMAP_METADATA_MSG = """\
builtin_interfaces/Time map_load_time
builtin_interfaces/Time update_time
string layer
float32 resolution
uint32 size_x
uint32 size_y
geometry_msgs/Pose origin
"""
"""Definition of ``nav2_msgs/msg/CostmapMetaData`` (Nav2's ``nav2_msgs/msg``)."""

COSTMAP_MSG = """\
std_msgs/Header header
nav2_msgs/CostmapMetaData metadata
uint8[] data
"""
"""Definition of ``nav2_msgs/msg/Costmap`` (Nav2's ``nav2_msgs/msg``)."""


def header(stamp: tuple[int, int], frame_id: str) -> dict[str, Any]:
    """A ``std_msgs/Header`` with an exact ``(sec, nanosec)`` stamp."""
    return {"stamp": {"sec": int(stamp[0]), "nanosec": int(stamp[1])}, "frame_id": frame_id}


def _origin(costmap: Costmap) -> dict[str, Any]:
    return {
        "position": {"x": costmap.origin[0], "y": costmap.origin[1], "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    }


def occupancy_grid_message(costmap: Costmap, stamp: tuple[int, int]) -> dict[str, Any]:
    """``nav_msgs/OccupancyGrid`` of a costmap in its own frame (``costmap.frame_id``).

    The fields are :func:`sevnav.costmap.to_occupancy_grid`'s, with the exact stamp and
    ``data`` as an int8 array.
    """
    msg = to_occupancy_grid(costmap, as_array=True)
    msg["header"] = header(stamp, costmap.frame_id)
    return msg


def nav2_costmap_message(
    costmap: Costmap, stamp: tuple[int, int], layer: str = "sevnav"
) -> dict[str, Any]:
    """``nav2_msgs/Costmap`` of a costmap: the Nav2 uint8 costs, as Nav2's costmap_raw."""
    ny, nx = costmap.shape
    return {
        "header": header(stamp, costmap.frame_id),
        "metadata": {
            "map_load_time": {"sec": 0, "nanosec": 0},
            "update_time": header(stamp, "")["stamp"],
            "layer": layer,
            "resolution": costmap.resolution,
            "size_x": nx,
            "size_y": ny,
            "origin": _origin(costmap),
        },
        "data": to_nav2_costmap(costmap).reshape(-1),
    }


def _headings(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Heading [rad] of each waypoint: along its outgoing segment (the last: its incoming)."""
    if len(xy) < 2:
        return np.zeros(len(xy))
    d = np.diff(xy, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return np.append(yaw, yaw[-1])


def path_message(
    waypoints: ArrayLike | None,
    stamp: tuple[int, int],
    frame_id: str,
    headings: ArrayLike | None = None,
) -> dict[str, Any]:
    """``nav_msgs/Path`` of ``(N, 2)`` waypoints (x, y) [m]; no waypoints → an empty path.

    Args:
        waypoints: ``(N, 2)`` [m] in ``frame_id``, or None when there is no path.
        stamp: Header stamp of the path and of each pose.
        frame_id: Frame of the waypoints.
        headings: ``(N,)`` headings [rad]; default along the path.
    """
    hdr = header(stamp, frame_id)
    if waypoints is None:
        return {"header": hdr, "poses": []}
    xy = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    yaw = _headings(xy) if headings is None else np.asarray(headings, dtype=np.float64)
    poses = []
    for (x, y), a in zip(xy, yaw, strict=True):
        orientation = {"x": 0.0, "y": 0.0, "z": math.sin(a / 2.0), "w": math.cos(a / 2.0)}
        position = {"x": float(x), "y": float(y), "z": 0.0}
        poses.append({"header": hdr, "pose": {"position": position, "orientation": orientation}})
    return {"header": hdr, "poses": poses}


def image_message(image: NDArray[np.uint8], stamp: tuple[int, int], frame_id: str) -> dict:
    """``sensor_msgs/Image`` (``rgb8``) of an ``(H, W, 3)`` uint8 RGB picture."""
    return {"header": header(stamp, frame_id), **encode_rgb8(image)}


def transform_stamped(
    parent_from_child: ArrayLike, stamp: tuple[int, int], parent: str, child: str
) -> dict[str, Any]:
    """``geometry_msgs/TransformStamped`` of a 4×4 rigid ``parent_from_child`` at ``stamp``."""
    matrix = np.asarray(parent_from_child, dtype=np.float64)
    x, y, z = (float(v) for v in matrix[:3, 3])
    qx, qy, qz, qw = quaternion_from_rotation(matrix[:3, :3])
    return {
        "header": header(stamp, parent),
        "child_frame_id": child,
        "transform": {
            "translation": {"x": x, "y": y, "z": z},
            "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
        },
    }


def tf_message(transforms: list[dict[str, Any]]) -> dict[str, Any]:
    """``tf2_msgs/TFMessage`` of :func:`transform_stamped` dicts (``/tf`` and ``/tf_static``)."""
    return {"transforms": list(transforms)}


class Message(NamedTuple):
    """One message to write or publish: topic, type, fields; latched ones once, durable."""

    topic: str
    msgtype: str
    data: dict[str, Any]
    latched: bool = False


class FrameResult(Protocol):
    """What one processed frame offers the messages (``sevnav.stream.FrameRecord`` has it)."""

    @property
    def costmap(self) -> Costmap:
        """The frame's costmap in the base frame (its ``frame_id``)."""
        ...

    @property
    def fused(self) -> Costmap | None:
        """The fused window in the odometry frame, or None without motion."""
        ...

    @property
    def pose(self) -> tuple[float, float, float] | None:
        """The base frame's planar pose ``(x, y, yaw)`` [m, m, rad] in odometry, or None."""
        ...

    @property
    def planned(self) -> bool:
        """Whether the frame was planned on (a path message, empty without a path)."""
        ...

    @property
    def waypoints(self) -> NDArray[np.float64] | None:
        """``(N, 2)`` path [m] in the base frame, or None when there is no path."""
        ...

    @property
    def headings(self) -> NDArray[np.float64] | None:
        """``(N,)`` headings [rad] of the waypoints (SE2 planners), else None."""
        ...


def costmap_message(costmap: Costmap, stamp: tuple[int, int]) -> Message:
    """The frame's ``/sevnav/costmap`` (latched), as :func:`frame_messages` lists it first.

    A live node may publish it before the planner runs, then the rest of
    :func:`frame_messages`.
    """
    return Message(TOPICS["costmap"], OCCUPANCY_GRID, occupancy_grid_message(costmap, stamp), True)


def frame_messages(
    result: FrameResult,
    stamp: tuple[int, int],
    *,
    odom_frame: str | None,
    overlay: NDArray[np.uint8] | None,
    camera_frame: str,
    raw_costmap: bool = True,
) -> list[Message]:
    """The messages of one frame, in the order they are written.

    Args:
        result: The processed frame.
        stamp: The camera frame's header stamp ``(sec, nanosec)``.
        odom_frame: The odometry frame (with motion), or None.
        overlay: ``(H, W, 3)`` uint8 RGB picture of the frame under its overlay, or None.
        camera_frame: ``frame_id`` of the overlay (the image's).
        raw_costmap: Also the ``nav2_msgs/Costmap`` (ROS 2 outputs only).

    Returns:
        ``/tf`` odometry -> base at the stamp first (with a pose: what follows is placed),
        the costmap, the raw costmap, the fused costmap (with a pose and a fused window),
        the path (when planned) and the overlay; all but ``/tf`` latched (published and
        recorded reliable, transient_local, depth 1, as Nav2 publishes its costmaps).
    """
    costmap = result.costmap
    out: list[Message] = []
    pose = result.pose
    if pose is not None and odom_frame is not None:
        edge = transform_stamped(matrix_from_planar_pose(pose), stamp, odom_frame, costmap.frame_id)
        out.append(Message(TOPICS["tf"], TF_MESSAGE, tf_message([edge])))
    out.append(costmap_message(costmap, stamp))
    if raw_costmap:
        raw = nav2_costmap_message(costmap, stamp)
        out.append(Message(TOPICS["costmap_raw"], COSTMAP, raw, True))
    if result.fused is not None and pose is not None:
        fused = occupancy_grid_message(result.fused, stamp)
        out.append(Message(TOPICS["fused"], OCCUPANCY_GRID, fused, True))
    if result.planned:
        path = path_message(result.waypoints, stamp, costmap.frame_id, result.headings)
        out.append(Message(TOPICS["plan"], PATH, path, True))
    if overlay is not None:
        picture = image_message(overlay, stamp, camera_frame)
        out.append(Message(TOPICS["overlay"], IMAGE, picture, True))
    return out


def start_messages(
    edges: Sequence[tuple[str, str, ArrayLike]], stamp: tuple[int, int], settings: str
) -> list[Message]:
    """The messages written once, at the first frame: the mounting's static TF, the settings.

    Args:
        edges: ``(parent, child, parent_from_child)`` edges of ``/tf_static`` (may be empty).
        stamp: The first frame's stamp.
        settings: The settings as JSON text (``std_msgs/String``).
    """
    out: list[Message] = []
    if edges:
        transforms = [transform_stamped(m, stamp, parent, child) for parent, child, m in edges]
        out.append(Message(TOPICS["tf_static"], TF_MESSAGE, tf_message(transforms), True))
    out.append(Message(TOPICS["info"], STRING, {"data": settings}, True))
    return out
