"""The live node's state between messages: the newest waiting frame, odometry, counters, spans.

Nothing here imports rclpy: these are the parts of the node that tests can drive directly.

Convention:
    Stamps are integer nanoseconds; poses ``(x, y, yaw)`` [m, m, rad] of the base frame in the
    odometry frame.
"""

from __future__ import annotations

import math
import statistics
import threading
from collections import deque
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Generic, TypeVar

from sevnav.rosbag.transforms import PoseTrack

__all__ = ["Counters", "LatestSlot", "OdometryBuffer", "Spans", "goal_in_base"]

T = TypeVar("T")


@dataclass
class Counters:
    """What happened to the frames the node received.

    Attributes:
        received: Image messages received.
        processed: Frames whose messages were published.
        dropped: Frames replaced by a newer one before the pipeline took them.
        bad: Frames skipped as unreadable (encoding, size, corrupt payload) or failing.
        waiting: Frames skipped while no CameraInfo (and no ``--camera``) was known.
        no_path: Processed frames without a path (with planning).
    """

    received: int = 0
    processed: int = 0
    dropped: int = 0
    bad: int = 0
    waiting: int = 0
    no_path: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name (JSON-ready)."""
        return asdict(self)


class Spans:
    """Where the recent frames spent their time: per stage, the median of the last ``keep``.

    The node records, per processed frame, the seconds of each stage (its receipt to the
    pipeline taking it, decoding, the model, the costmap, ...); :meth:`medians_ms` is what the
    status log and ``/sevnav/info`` report. Thread-safe.

    Args:
        keep: Frames remembered per stage.
    """

    def __init__(self, keep: int = 100) -> None:
        self._spans: dict[str, deque[float]] = {}
        self._keep = keep
        self._lock = threading.Lock()

    def add(self, seconds: Mapping[str, float]) -> None:
        """Record one frame's stages ``{stage: seconds}`` (in the order they ran)."""
        with self._lock:
            for stage, value in seconds.items():
                self._spans.setdefault(stage, deque(maxlen=self._keep)).append(value)

    def medians_ms(self) -> dict[str, float]:
        """``{stage: median [ms]}`` over the remembered frames, rounded to 0.1 ms."""
        with self._lock:
            spans = {k: list(v) for k, v in self._spans.items()}
        return {k: round(statistics.median(v) * 1e3, 1) for k, v in spans.items() if v}


class LatestSlot(Generic[T]):
    """One waiting item: a new one replaces the one waiting (latest wins), never queues.

    Thread-safe: the subscription callback puts, the pipeline's thread takes.
    """

    def __init__(self) -> None:
        self._item: T | None = None
        self._ready = threading.Condition()

    def put(self, item: T) -> bool:
        """Make ``item`` the waiting one; returns whether it replaced a waiting item."""
        with self._ready:
            replaced = self._item is not None
            self._item = item
            self._ready.notify()
        return replaced

    def take(self, timeout: float) -> T | None:
        """The waiting item (the slot is then empty), or None after ``timeout`` [s]."""
        with self._ready:
            if self._item is None:
                self._ready.wait(timeout)
            item, self._item = self._item, None
        return item


class OdometryBuffer:
    """The recent odometry poses, looked up at an image's stamp.

    Args:
        keep_ns: How far back poses are kept [ns].
        tolerance_ns: How far outside the kept span a stamp may lie and still take the
            nearest pose [ns]; beyond that there is no pose.
        max_samples: The most poses kept, whatever their stamps (4,096: 5 s at 800 Hz), so
            memory and each lookup stay bounded.
    """

    def __init__(
        self,
        keep_ns: int = 5_000_000_000,
        tolerance_ns: int = 500_000_000,
        max_samples: int = 4096,
    ) -> None:
        self.keep_ns, self.tolerance_ns = keep_ns, tolerance_ns
        self._samples: deque[tuple[int, tuple[float, float, float]]] = deque(maxlen=max_samples)
        self._lock = threading.Lock()
        self.frames: tuple[str, str] | None = None  # (odom frame, base frame) of the messages

    def add(self, stamp_ns: int, pose: tuple[float, float, float], frames: tuple[str, str]) -> None:
        """Keep one pose; poses older than ``keep_ns`` before the newest are forgotten.

        A pose with the newest one's stamp replaces it.

        Raises:
            ValueError: A pose that is not finite (it is not kept).
        """
        if not all(math.isfinite(v) for v in pose):
            raise ValueError(f"odometry pose (x, y, yaw) = {pose} is not finite")
        with self._lock:
            if self._samples and stamp_ns < self._samples[-1][0]:
                self._samples.clear()  # time went back (a replay looped): start over
            if self._samples and stamp_ns == self._samples[-1][0]:
                self._samples.pop()
            self._samples.append((stamp_ns, pose))
            while self._samples[-1][0] - self._samples[0][0] > self.keep_ns:
                self._samples.popleft()
            self.frames = frames

    def at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The pose at ``stamp_ns`` (interpolated), or None without a pose near it."""
        with self._lock:
            samples = list(self._samples)
        if not samples:
            return None
        first, last = samples[0][0], samples[-1][0]
        if not first - self.tolerance_ns <= stamp_ns <= last + self.tolerance_ns:
            return None
        track = PoseTrack([t for t, _ in samples], [p for _, p in samples])
        return track.at(stamp_ns)


def goal_in_base(
    xy: tuple[float, float],
    pose: tuple[float, float, float] | None,
) -> tuple[float, float] | None:
    """A goal given in the odometry frame, in the base frame of ``pose``.

    Args:
        xy: The goal ``(x, y)`` [m] in the odometry frame.
        pose: The base frame's pose ``(x, y, yaw)`` [m, m, rad] in the odometry frame, or None.

    Returns:
        ``(x, y)`` [m] in the base frame, or None without a pose.

    Example:
        >>> tuple(round(v, 6) for v in goal_in_base((1.0, 3.0), (1.0, 1.0, math.pi / 2)))
        (2.0, 0.0)
    """
    if pose is None:
        return None
    x, y, yaw = pose
    dx, dy = xy[0] - x, xy[1] - y
    c, s = math.cos(yaw), math.sin(yaw)
    return c * dx + s * dy, -s * dx + c * dy
