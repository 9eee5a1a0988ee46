"""TF in a bag: the static transform tree (camera mounting) and the robot's planar motion.

Convention:
    * Transforms are 4×4 float64 ``parent_from_child`` matrices (a TF message's
      ``header.frame_id`` is the parent, ``child_frame_id`` the child), named ``a_from_b`` so
      that ``a_from_c = a_from_b @ b_from_c``. Quaternions are ``(x, y, z, w)``.
    * Frame names are compared without a leading ``/`` (ROS 1's tf_prefix legacy).
    * Planar poses are ``(x, y, yaw)`` [m, m, rad] of the base in the odometry frame, REP 103
      axes (x forward, y left, z up); yaw is the rotation about z of the base's x axis.
    * Times are integer nanoseconds (``sec · 10⁹ + nanosec`` of the header stamp).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

__all__ = [
    "PoseTrack",
    "TransformTree",
    "frame_name",
    "matrix_from_planar_pose",
    "matrix_from_transform",
    "planar_pose",
    "quaternion_from_rotation",
    "rotation_from_quaternion",
    "stamp_ns",
]


def frame_name(name: str) -> str:
    """A TF frame name without its leading ``/``."""
    return str(name).lstrip("/")


def stamp_ns(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time`` (``sec``, ``nanosec``)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> NDArray[np.float64]:
    """3×3 rotation of a quaternion ``(x, y, z, w)`` (normalised first).

    Raises:
        ValueError: A zero or non-finite quaternion.

    Example:
        >>> R = rotation_from_quaternion(0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))
        >>> np.round(R @ [1.0, 0.0, 0.0], 6).tolist()   # 90° about z: x onto y
        [0.0, 1.0, 0.0]
    """
    q = np.array([x, y, z, w], dtype=np.float64)
    n = float(np.linalg.norm(q))
    if not (math.isfinite(n) and n > 1e-12):
        raise InputError(f"quaternion (x, y, z, w) = {tuple(q)} is not a rotation")
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_rotation(rotation: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a 3×3 rotation, with ``w >= 0``.

    The inverse of :func:`rotation_from_quaternion` (Shepperd's method: the largest of the four
    diagonal combinations is taken as the pivot, so it stays accurate near 180° turns).

    Raises:
        ValueError: Not a 3×3 rotation (non-finite, or far from orthonormal).

    Example:
        >>> R = rotation_from_quaternion(0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))
        >>> np.round(quaternion_from_rotation(R), 6).tolist()
        [0.0, 0.0, 0.707107, 0.707107]
    """
    m = np.asarray(rotation, dtype=np.float64)
    if (
        m.shape != (3, 3)
        or not np.isfinite(m).all()
        or not np.allclose(m @ m.T, np.eye(3), atol=1e-6)
    ):
        raise InputError(f"expected a 3x3 rotation matrix, got {m.tolist()}")
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    pivots = (trace, m[0, 0], m[1, 1], m[2, 2])
    k = int(np.argmax(pivots))
    if k == 0:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 0.0))
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 0.0))
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    arr = np.asarray(q, dtype=np.float64)
    arr /= np.linalg.norm(arr)
    if arr[3] < 0:
        arr = -arr
    x, y, z, w = (float(v) for v in arr)
    return x, y, z, w


def matrix_from_planar_pose(pose: Sequence[float]) -> NDArray[np.float64]:
    """4×4 ``odom_from_base`` of a planar pose ``(x, y, yaw)`` [m, m, rad] (z = 0, level)."""
    x, y, yaw = (float(v) for v in pose)
    out = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    out[:2, :2] = ((c, -s), (s, c))
    out[:2, 3] = (x, y)
    return out


def matrix_from_transform(translation: Any, rotation: Any) -> NDArray[np.float64]:
    """4×4 matrix of a ``geometry_msgs/Transform`` or ``Pose`` (``x, y, z`` and quaternion)."""
    out = np.eye(4)
    out[:3, :3] = rotation_from_quaternion(rotation.x, rotation.y, rotation.z, rotation.w)
    out[:3, 3] = (translation.x, translation.y, translation.z)
    return out


def planar_pose(matrix: NDArray[np.float64]) -> tuple[float, float, float]:
    """``(x, y, yaw)`` [m, m, rad] of a 4×4 ``odom_from_base``: its translation and heading."""
    return (
        float(matrix[0, 3]),
        float(matrix[1, 3]),
        math.atan2(float(matrix[1, 0]), float(matrix[0, 0])),
    )


def _inverse(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.eye(4)
    out[:3, :3] = matrix[:3, :3].T
    out[:3, 3] = -matrix[:3, :3].T @ matrix[:3, 3]
    return out


class TransformTree:
    """The static transforms of a bag (``/tf_static``) as a tree of frames.

    Args:
        edges: ``(parent, child, parent_from_child)`` triples; a later edge for the same child
            replaces an earlier one (as ``tf2`` keeps the latest static transform).
    """

    def __init__(self, edges: Iterable[tuple[str, str, NDArray[np.float64]]] = ()) -> None:
        self._parent: dict[str, tuple[str, NDArray[np.float64]]] = {}
        for parent, child, matrix in edges:
            self.add(parent, child, matrix)

    def add(self, parent: str, child: str, matrix: NDArray[np.float64]) -> None:
        """Add (or replace) the transform ``parent_from_child``."""
        parent, child = frame_name(parent), frame_name(child)
        if parent == child:
            raise InputError(f"a transform from frame {parent!r} to itself is not a TF edge")
        self._parent[child] = (parent, np.asarray(matrix, dtype=np.float64))

    @property
    def frames(self) -> set[str]:
        """Every frame named by an edge."""
        return set(self._parent) | {p for p, _ in self._parent.values()}

    def root(self, frame: str) -> str:
        """The topmost ancestor of ``frame`` (itself when it has no parent)."""
        frame, seen = frame_name(frame), set()
        while frame in self._parent and frame not in seen:
            seen.add(frame)
            frame = self._parent[frame][0]
        return frame

    def connected(self, frame: str) -> set[str]:
        """Frames linked to ``frame`` by static edges, in either direction (itself included)."""
        return {f for f in self.frames | {frame_name(frame)} if self.lookup(frame, f) is not None}

    def lookup(self, target: str, source: str) -> NDArray[np.float64] | None:
        """``target_from_source`` (4×4) composed along the tree, or None when not linked.

        Edges are followed in either direction (inverting child → parent steps), so any two
        frames of one tree are linked.
        """
        edges = self.chain(target, source)
        if edges is None:
            return None
        out = np.eye(4)
        frame = frame_name(target)
        for parent, child, parent_from_child in edges:
            if parent == frame:  # down the tree
                out, frame = out @ parent_from_child, child
            else:  # up: the edge inverted
                out, frame = out @ _inverse(parent_from_child), parent
        return out

    def chain(self, target: str, source: str) -> list[tuple[str, str, NDArray[np.float64]]] | None:
        """The edges linking ``target`` to ``source``, in order from ``target``; None if none.

        Each edge is ``(parent, child, parent_from_child)`` as it was added (not inverted),
        so writing them out again keeps every frame's parent; an empty list when
        ``target == source``.
        """
        target, source = frame_name(target), frame_name(source)
        if target == source:
            return []
        neighbours: dict[str, list[tuple[str, str]]] = {}  # frame -> [(other, child of edge)]
        for child, (parent, _) in self._parent.items():
            neighbours.setdefault(parent, []).append((child, child))
            neighbours.setdefault(child, []).append((parent, child))
        # breadth-first from the target: came[f] = (previous frame, the edge's child)
        came: dict[str, tuple[str, str]] = {}
        seen, queue = {target}, deque([target])
        while queue and source not in seen:
            frame = queue.popleft()
            for other, child in neighbours.get(frame, ()):
                if other not in seen:
                    seen.add(other)
                    came[other] = (frame, child)
                    queue.append(other)
        if source not in seen:
            return None
        edges = []
        frame = source
        while frame != target:
            frame, child = came[frame]
            parent, matrix = self._parent[child]
            edges.append((parent, child, matrix))
        return edges[::-1]


class PoseTrack:
    """Time-stamped planar poses of the base in the odometry frame, interpolated in time.

    Args:
        times_ns: ``(N,)`` stamps [ns], N ≥ 1 (sorted here; equal stamps keep the last pose).
        poses: ``(N, 3)`` ``(x, y, yaw)`` [m, m, rad].

    Between two samples, ``x`` and ``y`` are interpolated linearly and ``yaw`` along the shorter
    arc; before the first or after the last sample the nearest pose is held.
    """

    def __init__(self, times_ns: Sequence[int], poses: Sequence[Sequence[float]]) -> None:
        t = np.asarray(times_ns, dtype=np.int64)
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        if t.ndim != 1 or len(t) == 0 or len(t) != len(p) or not np.isfinite(p).all():
            raise InputError(
                f"a pose track needs N >= 1 stamps and N finite (x, y, yaw) poses, "
                f"got {t.shape} stamps and {p.shape} poses"
            )
        order = np.argsort(t, kind="stable")
        t, p = t[order], p[order]
        last = np.append(t[1:] != t[:-1], True)  # keep the last of equal stamps
        self.times_ns = t[last]
        kept = p[last]
        kept[:, 2] = np.unwrap(kept[:, 2])
        self._poses = kept

    def __len__(self) -> int:
        return len(self.times_ns)

    def covers(self, time_ns: int) -> bool:
        """Whether ``time_ns`` lies within the track's first and last stamps."""
        return bool(self.times_ns[0] <= time_ns <= self.times_ns[-1])

    def at(self, time_ns: int) -> tuple[float, float, float]:
        """The pose ``(x, y, yaw)`` [m, m, rad] at ``time_ns`` [ns], yaw wrapped to (−π, π]."""
        t = (self.times_ns - self.times_ns[0]).astype(np.float64)
        query = float(time_ns - self.times_ns[0])
        x, y, yaw = (float(np.interp(query, t, self._poses[:, k])) for k in range(3))
        return x, y, math.atan2(math.sin(yaw), math.cos(yaw))
