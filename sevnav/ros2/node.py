"""The live node: camera frames in, the topics of ``sevnav bag`` out, never behind the camera.

:class:`LiveNode` subscribes to the image (``sensor_msgs/Image``, or ``CompressedImage`` on a
topic ending in ``/compressed``), its ``CameraInfo`` (the image_transport convention of
:func:`sevnav.rosbag.sources.camera_info_topic_for`), optionally ``nav_msgs/Odometry`` (the
fused grid) and, when planning, a goal (``geometry_msgs/PoseStamped``). Each frame goes through
:meth:`sevnav.stream.FrameStream.process` on one pipeline thread, and the messages of
:func:`sevnav.rosbag.messages.frame_messages` are published with :func:`.convert.to_message`:
the same function and the same fields as the bag writer's, stamped with the image's stamp.

Drop policy: the subscription callback only puts the frame into a one-place slot
(:class:`~.frames.LatestSlot`); a new frame replaces a waiting one (counted as dropped), so a
frame never queues behind a busy pipeline. The counters, and the median time of each stage
of a frame (:class:`~.frames.Spans`: waiting, decoding, the model, the costmap, the rest), are
logged and republished on the latched ``/sevnav/info`` every ``status_period`` seconds. The
costmap is published as soon as it exists, before fusion, planning and the overlay.

Convention:
    Stamps ``(sec, nanosec)`` as in the image header; frames as in :mod:`sevnav.rosbag.messages`.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap import CameraModel, Costmap, GroundProjector
from sevnav.ros2.camera import LiveCamera
from sevnav.ros2.convert import message_class, sensor_qos
from sevnav.ros2.frames import Counters, LatestSlot, OdometryBuffer, Spans, goal_in_base
from sevnav.ros2.outputs import Outputs
from sevnav.rosbag.images import decode_compressed_image, decode_image
from sevnav.rosbag.messages import TOPICS, costmap_message, frame_messages, start_messages
from sevnav.rosbag.transforms import (
    frame_name,
    matrix_from_transform,
    planar_pose,
    stamp_ns,
)
from sevnav.stream import FrameRecord, FrameStream

__all__ = ["LiveConfig", "LiveNode", "Overlay"]

_log = logging.getLogger(__name__)

Overlay = Callable[[NDArray[np.uint8], CameraModel, FrameRecord], NDArray[np.uint8]]
"""``(image, camera, record) -> (H, W, 3)`` uint8 RGB picture of the frame under its overlay."""


@dataclass(frozen=True)
class LiveConfig:
    """What the node listens to and how it places the camera.

    Attributes:
        image_topic: The camera topic (``.../compressed``: ``CompressedImage``; with
            ``image_qos`` ``"auto"``, a raw topic's ``/compressed`` when only that one has a
            publisher).
        camera_info_topic: Its CameraInfo topic.
        odom_topic: ``nav_msgs/Odometry`` topic, or None (no fused grid).
        goal_topic: ``geometry_msgs/PoseStamped`` goal topic when planning, else None.
        camera: A camera given as a file: its intrinsics serve until a CameraInfo arrives
            (and its mounting with ``camera_has_mounting``), or None.
        camera_has_mounting: Whether ``camera`` holds the mounting (a sevnav camera file).
        camera_source: How ``camera`` was given, for logs and the settings.
        height: Camera height [m] for the mounting, or None.
        pitch: Camera pitch [deg], positive looks down, or None.
        image_qos: ``"auto"`` (as the image publishers offer: reliable when all of them do),
            ``"sensor_data"`` (best effort) or ``"reliable"``; keep last 1 in every case.
        rectified: Whether the images are rectified (the CameraInfo's ``P`` applies).
        status_period: Seconds between status logs and ``/sevnav/info`` updates.
        settings: The run's settings (JSON-ready), published on ``/sevnav/info``.
    """

    image_topic: str
    camera_info_topic: str
    odom_topic: str | None = None
    goal_topic: str | None = None
    camera: CameraModel | None = None
    camera_has_mounting: bool = False
    camera_source: str = "--camera"
    height: float | None = None
    pitch: float | None = None
    image_qos: str = "auto"
    rectified: bool = False
    status_period: float = 5.0
    settings: dict[str, Any] = field(default_factory=dict)


class LiveNode:
    """sevnav on an rclpy node (made by the caller, its parameters already read).

    Args:
        node: The rclpy node.
        stream: The per-frame work (its base and odometry frames name the outputs).
        config: Topics and camera.
        overlay: Draws ``/sevnav/overlay`` (built only while someone subscribes), or None.
    """

    def __init__(
        self, node: Any, stream: FrameStream, config: LiveConfig, overlay: Overlay | None = None
    ) -> None:
        self.node, self.stream, self.config, self.overlay = node, stream, config, overlay
        self.counters = Counters()
        self.spans = Spans()
        self.odometry = OdometryBuffer()
        self._slot: LatestSlot[Any] = LatestSlot()
        self._stop = threading.Event()
        self.camera = LiveCamera(stream, config)
        self._goal: tuple[str, tuple[float, float]] | None = None
        self.outputs = Outputs(node)
        self._started = False
        self._last_bad_log = 0.0
        self._last_message_log: dict[str, float] = {}
        self._odometry_frames_told: tuple[str, str] | None = None
        self._goal_lock = threading.Lock()
        self._subscribe()
        self._publish_info()
        self._timer = node.create_timer(config.status_period, self._status)
        self._thread = threading.Thread(target=self._work, name="sevnav-pipeline", daemon=True)
        self._thread.start()

    # -- subscriptions ----------------------------------------------------------------------

    def _subscribe(self) -> None:
        c, node = self.config, self.node
        self._use_image_topic(c.image_topic)
        self._image_subscription: Any = None
        self._image_retry: Any = None
        if not self._subscribe_image():
            self._image_retry = node.create_timer(0.5, self._subscribe_image)
        node.create_subscription(
            message_class("sensor_msgs/msg/CameraInfo"),
            c.camera_info_topic,
            self._guarded(self.camera.on_camera_info, c.camera_info_topic),
            sensor_qos(),
        )
        if c.odom_topic:
            node.create_subscription(
                message_class("nav_msgs/msg/Odometry"),
                c.odom_topic,
                self._guarded(self._on_odometry, c.odom_topic),
                50,
            )
        if c.goal_topic:
            node.create_subscription(
                message_class("geometry_msgs/msg/PoseStamped"), c.goal_topic, self._on_goal, 1
            )

    def _use_image_topic(self, topic: str) -> None:
        """Take images from ``topic`` (``.../compressed``: ``sensor_msgs/CompressedImage``)."""
        self._image_topic = topic
        self._compressed = topic.rstrip("/").endswith("/compressed")
        kind = "CompressedImage" if self._compressed else "Image"
        self._image_type = message_class(f"sensor_msgs/msg/{kind}")

    def _subscribe_image(self) -> bool:
        """Subscribe to the images once the QoS is known; returns whether subscribed.

        ``image_qos`` ``"auto"`` waits for a publisher: reliable when every publisher offers
        reliable (a large image over best effort loses most fragments: measured 3 of 100
        960x540 rgb8 frames through Fast DDS on localhost), else the sensor-data profile.
        Both keep only the newest frame (depth 1). Without a publisher on a raw image topic
        but with one on its ``/compressed`` beside it (image_transport's name), ``"auto"``
        takes the compressed images.
        """
        if self._image_subscription is not None:
            return True
        c, node = self.config, self.node
        mode = c.image_qos
        if mode == "auto":
            from rclpy.qos import ReliabilityPolicy

            offered = node.get_publishers_info_by_topic(c.image_topic)
            beside = c.image_topic.rstrip("/") + "/compressed"
            if not offered and not self._compressed:
                offered = node.get_publishers_info_by_topic(beside)
                if offered:
                    self._use_image_topic(beside)
            if not offered:
                return False
            reliable = ReliabilityPolicy.RELIABLE
            mode = (
                "reliable"
                if all(i.qos_profile.reliability == reliable for i in offered)
                else "sensor_data"
            )
        qos = sensor_qos(reliable=mode == "reliable")
        self._image_subscription = node.create_subscription(
            self._image_type, self._image_topic, self._on_image, qos
        )
        _log.info("images on %s: %s, keep last 1", self._image_topic, mode.replace("_", " "))
        if self._image_retry is not None:
            self._image_retry.cancel()
        return True

    def _on_image(self, msg: Any) -> None:
        self.counters.received += 1
        if self._slot.put((msg, time.perf_counter(), time.time_ns())):
            self.counters.dropped += 1

    def _guarded(self, callback: Callable[[Any], None], topic: str) -> Callable[[Any], None]:
        """``callback`` that logs (every 2 s at most) and skips a message it cannot take.

        An exception out of a subscription callback would end the executor's spin, and the
        node with it.
        """

        def guarded(msg: Any) -> None:
            try:
                callback(msg)
            except (ValueError, ArithmeticError) as exc:
                now = time.monotonic()
                if now - self._last_message_log.get(topic, -math.inf) >= 2.0:
                    _log.warning("message on %s skipped: %s", topic, exc)
                    self._last_message_log[topic] = now

        return guarded

    def _on_odometry(self, msg: Any) -> None:
        pose = msg.pose.pose
        matrix = matrix_from_transform(pose.position, pose.orientation)
        frames = (frame_name(msg.header.frame_id), frame_name(msg.child_frame_id))
        self.odometry.add(stamp_ns(msg.header.stamp), planar_pose(matrix), frames)
        expected = (self.stream.odom_frame, self.stream.base_frame)
        if frames != expected and frames != self._odometry_frames_told:
            self._odometry_frames_told = frames  # once per pair of frames, not per message
            _log.warning(
                "odometry on %s is %s -> %s, but the node's frames are %s -> %s "
                "(--odom-frame, --base-frame): the fused grid takes it as theirs",
                self.config.odom_topic,
                *frames,
                *expected,
            )

    def _on_goal(self, msg: Any) -> None:
        frame = frame_name(msg.header.frame_id) or self.stream.base_frame
        xy = (float(msg.pose.position.x), float(msg.pose.position.y))
        _log.info("goal (%.2f, %.2f) in %s", *xy, frame)
        with self._goal_lock:
            self._goal = (frame, xy)

    def _drop_goal(self, used: tuple[str, tuple[float, float]] | None) -> None:
        """Forget the goal ``used``, unless a newer one came in meanwhile."""
        with self._goal_lock:
            if self._goal is used:
                self._goal = None

    # -- the pipeline thread ------------------------------------------------------------------

    def _work(self) -> None:
        while not self._stop.is_set():
            item = self._slot.take(timeout=0.1)
            if item is None:
                self.camera.prepare()
                continue
            try:
                self._handle(*item)
            except Exception as exc:
                if self._stop.is_set() or not self.node.context.ok():
                    return  # publishing after shutdown: the node is going
                self.counters.bad += 1
                if isinstance(exc, ValueError):  # a bad frame: skipped, counted, logged
                    self._log_bad(str(exc))
                else:  # a bug: logged with its traceback, the node lives
                    _log.exception("frame failed")

    def _log_bad(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_bad_log >= 2.0:
            _log.warning("frame skipped: %s (%d skipped so far)", text, self.counters.bad)
            self._last_bad_log = now

    def _goal_in_base(
        self, goal: tuple[str, tuple[float, float]] | None, pose: tuple[float, float, float] | None
    ) -> tuple[float, float] | None:
        """``goal`` (its frame, ``(x, y)`` [m]) in the base frame, or None."""
        if goal is None:
            return None
        frame, (gx, gy) = goal
        if frame == self.stream.base_frame:
            return gx, gy
        if frame == self.stream.odom_frame:  # without a pose: the default rule, this frame
            return goal_in_base((gx, gy), pose)
        _log.warning("goal in frame %r cannot be placed: the default goal rule applies", frame)
        self._drop_goal(goal)
        return None

    def _handle(self, msg: Any, received: float, received_ns: int) -> None:
        """One frame: ``received`` its receipt [s] (``perf_counter``), ``received_ns`` wall [ns]."""
        marks = {"taken": time.perf_counter()}
        header = msg.header
        stamp = (int(header.stamp.sec), int(header.stamp.nanosec))
        camera_frame = frame_name(header.frame_id)
        try:
            image = decode_compressed_image(msg) if self._compressed else decode_image(msg)
        except ValueError as exc:
            raise ValueError(f"{self._image_topic}: {exc}") from None
        self.camera.estimate_from(image)  # without a pitch: over the first frames, then held
        self.camera.mount(camera_frame)
        chosen = self.camera.camera(image.shape[:2])
        if chosen is None:
            self.counters.waiting += 1
            return
        camera, projector = chosen
        marks["decoded"] = time.perf_counter()
        early: list[str] = []

        def publish_costmap(costmap: Costmap) -> None:  # before fusion, planning, the overlay
            if early:  # once (a dropped goal plans again on the same costmap)
                return
            self._start(stamp)
            self.outputs.publish(costmap_message(costmap, stamp))
            early.append(TOPICS["costmap"])
            marks["costmap"] = time.perf_counter()

        record = self._process(
            image, camera, projector, stamp_ns(header.stamp), publish_costmap, marks
        )
        self._start(stamp)
        overlay = None
        if self.overlay is not None and self.outputs.subscribers(TOPICS["overlay"]):
            overlay = np.ascontiguousarray(self.overlay(image, camera, record))
        for message in frame_messages(
            record,
            stamp,
            odom_frame=self.stream.odom_frame if record.pose is not None else None,
            overlay=overlay,
            camera_frame=camera_frame,
            raw_costmap=False,
        ):
            if message.topic not in early:
                self.outputs.publish(message)
        self.spans.add(_stages(received, received_ns, stamp, marks, time.perf_counter()))
        self.counters.processed += 1
        self.counters.no_path += record.planned and record.path is None

    def _start(self, stamp: tuple[int, int]) -> None:
        """At the first frame: ``/tf_static`` of the mounting and ``/sevnav/info``."""
        if self._started:
            return
        self._started = True
        edges = self.camera.mounting.edges if self.camera.mounting is not None else ()
        for message in start_messages(edges, stamp, json.dumps(self._settings())):
            self.outputs.publish(message)

    def _process(
        self,
        image: NDArray[np.uint8],
        camera: CameraModel,
        projector: GroundProjector,
        stamp: int,
        on_costmap: Callable[[Costmap], None] | None = None,
        marks: dict[str, float] | None = None,
    ) -> FrameRecord:
        """The record of the frame stamped ``stamp`` [ns].

        A goal that cannot be planned to is dropped (the default goal rule applies).
        Perception runs once here, as in ``sevnav bag`` (:func:`sevnav.stream.predict_ahead`),
        and the record is built from that prediction. ``marks["model"]`` gets the time
        (``perf_counter``) the prediction was made.
        """
        stream = self.stream
        samples = stream.sampling.samples
        segmenter = stream.segmenter
        prediction = segmenter.predict(image) if samples == 1 else segmenter.predict(image, samples)
        if marks is not None:
            marks["model"] = time.perf_counter()
        # the pose at the frame's stamp, looked up after the model: odometry stamped with the
        # frame but delivered just after it (another topic) is in by then
        pose = self.odometry.at(stamp) if self.config.odom_topic else None
        given = self._goal
        goal = self._goal_in_base(given, pose) if stream.plan is not None else None
        try:
            return stream.process(
                image,
                camera,
                projector,
                prediction=prediction,
                pose=pose,
                goal=goal,
                on_costmap=on_costmap,
            )
        except ValueError as exc:
            if goal is None:
                raise
            _log.warning(
                "goal (%.2f, %.2f) m in the base frame dropped (%s): the default goal rule "
                "applies until the next goal",
                *goal,
                exc,
            )
            self._drop_goal(given)
            return stream.process(
                image, camera, projector, prediction=prediction, pose=pose, on_costmap=on_costmap
            )

    # -- publishing ---------------------------------------------------------------------------

    def _settings(self) -> dict[str, Any]:
        mounting = self.camera.mounting
        source = mounting.source if mounting is not None else None
        frames = self.counters.as_dict()
        info = {**self.config.settings, "mounting": source, **self.camera.pitch_record()}
        return {**info, "frames": frames, "median_ms": self.spans.medians_ms()}

    def _publish_info(self) -> None:
        now = self.node.get_clock().now().seconds_nanoseconds()
        for message in start_messages([], now, json.dumps(self._settings())):
            self.outputs.publish(message)

    def _status(self) -> None:
        c = self.counters
        if c.received == 0:
            _log.info("waiting for images on %s", self.config.image_topic)
        elif self.camera.known() is None:
            why = f" ({self.camera.info_error})" if self.camera.info_error else ""
            _log.info(
                "waiting for sensor_msgs/CameraInfo on %s%s: %d frames skipped",
                self.config.camera_info_topic,
                why,
                c.waiting,
            )
        else:
            _log.info(
                "frames: %d received, %d processed, %d dropped (replaced by a newer one), "
                "%d bad, %d waiting for CameraInfo%s",
                c.received,
                c.processed,
                c.dropped,
                c.bad,
                c.waiting,
                f", {c.no_path} without a path" if self.stream.plan is not None else "",
            )
            _log.info("median ms per frame: %s", self.spans.medians_ms())
        self._publish_info()

    def stop(self, timeout: float = 1.0) -> None:
        """Stop the pipeline thread (waits up to ``timeout`` [s] for the frame in hand)."""
        self._stop.set()
        try:
            self._timer.cancel()
        except Exception:  # noqa: BLE001 - destroyed with its context already
            _log.debug("timer gone with its context")
        self._thread.join(timeout)


def _stages(
    received: float,
    received_ns: int,
    stamp: tuple[int, int],
    marks: dict[str, float],
    done: float,
) -> dict[str, float]:
    """Seconds of each stage of one frame, from its ``perf_counter`` marks.

    ``stamp_to_receipt`` (the image's stamp to its receipt, on the wall clock) only where it
    lies in [0, 5) s: a live camera on this machine's clock, not a replay's old stamps.
    """
    out: dict[str, float] = {}
    age = (received_ns - (stamp[0] * 1_000_000_000 + stamp[1])) / 1e9
    if 0.0 <= age < 5.0:
        out["stamp_to_receipt"] = age
    out["wait"] = marks["taken"] - received
    out["decode"] = marks["decoded"] - marks["taken"]
    out["model"] = marks["model"] - marks["decoded"]
    out["costmap"] = marks["costmap"] - marks["model"]
    out["rest"] = done - marks["costmap"]
    out["receipt_to_costmap"] = marks["costmap"] - received
    return out
