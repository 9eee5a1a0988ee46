"""sevnav's message fields as rclpy messages, and the QoS profiles of the node's topics.

:mod:`sevnav.rosbag.messages` builds every message's fields once, as plain dicts with the ROS 2
field names; :func:`to_message` fills an rclpy message of the same type from them, so the
bag writer and the live node publish the same values. The same function copies the messages
that ``rosbags`` deserialises (objects with the same field names) into rclpy messages for the
player.

Convention:
    * Types are named as in rosbag2 (``"nav_msgs/msg/OccupancyGrid"``).
    * Numeric sequences (``uint8[]`` image data, ``int8[]`` grid cells) are copied as one
      buffer, never element by element; a field missing from the source is left at its
      default (zero), a source field the type lacks (ROS 1's ``header.seq``) is dropped.
"""

from __future__ import annotations

import array
import importlib
from collections.abc import Mapping
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "grid_qos",
    "message_class",
    "sensor_qos",
    "to_message",
]

# rosidl basic type -> (numpy dtype, array.array typecode)
_BASIC = {
    "boolean": (np.bool_, "B"),
    "octet": (np.uint8, "B"),
    "char": (np.uint8, "B"),
    "uint8": (np.uint8, "B"),
    "int8": (np.int8, "b"),
    "uint16": (np.uint16, "H"),
    "int16": (np.int16, "h"),
    "uint32": (np.uint32, "I"),
    "int32": (np.int32, "i"),
    "uint64": (np.uint64, "Q"),
    "int64": (np.int64, "q"),
    "float": (np.float32, "f"),
    "double": (np.float64, "d"),
}


@cache
def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``"pkg/msg/Name"``.

    Raises:
        ImportError: The message package is not installed (such as ``tf2_msgs``, which has
            no wheel).
    """
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _get(source: Any, name: str) -> Any:
    """A field by its ROS 2 name, else its ROS 1 upper-case name (CameraInfo's ``K``, ``D``...)."""
    if isinstance(source, Mapping):
        return source.get(name)
    value = getattr(source, name, None)
    return getattr(source, name.upper(), None) if value is None else value


def _sequence(value: Any, typename: str) -> Any:
    dtype, code = _BASIC[typename]
    out = array.array(code)
    values: NDArray[Any] = np.ascontiguousarray(value, dtype=dtype)
    out.frombytes(values.data.cast("B"))  # one copy, into the array
    return out


def _value(slot: Any, value: Any) -> Any:
    kind = type(slot).__name__
    if kind == "NamespacedType":
        return to_message(message_class("/".join([*slot.namespaces, slot.name])), value)
    if kind in ("UnboundedSequence", "BoundedSequence", "Array"):
        inner = slot.value_type
        if type(inner).__name__ == "BasicType":
            if inner.typename == "boolean":
                return [bool(v) for v in value]
            if kind == "Array":  # rclpy keeps fixed arrays as numpy arrays
                return np.asarray(value, dtype=_BASIC[inner.typename][0])
            return _sequence(value, inner.typename)
        return [_value(inner, v) for v in value]
    if kind == "BasicType":
        if slot.typename == "boolean":
            return bool(value)
        if slot.typename in ("float", "double"):
            return float(value)
        return int(value)
    return str(value)  # strings


def to_message(cls: Any, source: Any) -> Any:
    """An rclpy message of ``cls`` with the fields of ``source``.

    Args:
        cls: The rclpy message class (:func:`message_class`).
        source: A dict of field values (nested dicts for nested messages, numpy arrays or
            sequences for sequences), or an object with the fields as attributes (a
            ``rosbags`` message, or another rclpy message).

    Returns:
        The message; fields ``source`` lacks keep their defaults.
    """
    msg = cls()
    names = cls.get_fields_and_field_types()
    for name, slot in zip(names, cls.SLOT_TYPES, strict=True):
        value = _get(source, name)
        if value is None:
            continue
        setattr(msg, name, _value(slot, value))
    return msg


def grid_qos() -> Any:
    """QoS of the grids, the path and ``/sevnav/info``: as Nav2's costmap publishers.

    Reliable, transient_local, keep last 1: a late subscriber (Nav2's static layer with
    ``map_subscribe_transient_local``) still gets the newest message.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def sensor_qos(reliable: bool = False) -> Any:
    """QoS of the camera and CameraInfo subscriptions: the sensor-data profile, depth 1.

    Best effort, volatile, keep last 1: matches best-effort and reliable publishers alike, and
    a frame that waits is replaced by the next one rather than queued. ``reliable`` asks for
    reliable delivery instead (matches reliable publishers only), still keeping the last 1.
    """
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE if reliable else qos_profile_sensor_data.reliability,
        durability=qos_profile_sensor_data.durability,
    )
