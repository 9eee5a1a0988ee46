"""Write a new bag: a rosbag2 folder in mcap storage, or a ROS 1 bag when the name ends in .bag.

Messages are given as nested dicts with the ROS 2 field names (:mod:`sevnav.rosbag.messages`)
and converted with the message definitions of the bag's ROS version (``rosbags``' ROS 2 Humble
or ROS 1 Noetic type store, plus ``nav2_msgs/Costmap`` registered from its definition for
ROS 2 and ``tf2_msgs/TFMessage`` for ROS 1): a field the type lacks is dropped, a field the
dict lacks is zero or empty.

A **latched** topic (``/tf_static``, the grids) is recorded the way its publisher offered it,
so that a replay hands its last message to late subscribers: in a ROS 1 bag its connection has
``latching=1``; in a rosbag2 bag its ``offered_qos_profiles`` is :func:`latched_qos` (reliable,
``transient_local``, keep the last 1, as tf2's static broadcaster and Nav2's costmap
publishers offer it), which ``ros2 bag play`` takes as the topic's QoS. Every other rosbag2
topic records reliable, volatile, keep last 100.

A bag is written under a temporary sibling name and moved into place when it is complete
(:func:`sevnav.files.new_output`), so a bag at the output path is always whole: one that fails
while it is written is removed, one killed meanwhile (SIGKILL, power loss) leaves only a hidden
``.<name>.<pid>.partial`` folder, which the next run on that path removes.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from sevnav.errors import InputError
from sevnav.files import new_output
from sevnav.rosbag.messages import COSTMAP_METADATA_MSG, COSTMAP_MSG, TF_MESSAGE

if TYPE_CHECKING:
    from rosbags.interfaces import Connection, Qos
    from rosbags.typesys.store import Typestore

__all__ = ["BagWriter", "latched_qos", "ros1_typestore", "ros2_typestore"]

_log = logging.getLogger(__name__)

# rosbag2 metadata version 9: offered QoS and each type's RIHS01 hash, as Jazzy and later
# record them (``ros2 bag play`` offers each topic with its recorded QoS)
ROS2_VERSION: Final = 9
_DTYPES = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8}
TF_MESSAGE_MSG: Final = "geometry_msgs/TransformStamped[] transforms\n"
"""Definition of ``tf2_msgs/TFMessage`` (ROS 1 md5 ``94810edda583a504dfda3829e70d7eec``)."""


def latched_qos(latched: bool = True) -> Qos:
    """The rosbag2 QoS of a latched topic: reliable, transient_local, keep last 1.

    With ``latched=False``, the QoS of the other topics (``/tf``): reliable, volatile, keep
    last 100, as tf2's broadcaster offers it. Durations 0 mean "unspecified" (no deadline,
    lifespan or lease).
    """
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    never = QosTime(sec=0, nsec=0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=1 if latched else 100,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=never,
        lifespan=never,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=never,
        avoid_ros_namespace_conventions=False,
    )


def ros1_typestore() -> Typestore:
    """``rosbags``' ROS 1 Noetic type store with ``tf2_msgs/msg/TFMessage`` registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    if TF_MESSAGE not in store.fielddefs:
        store.register(get_types_from_msg(TF_MESSAGE_MSG, TF_MESSAGE))
    return store


def ros2_typestore() -> Typestore:
    """``rosbags``' ROS 2 Humble type store with ``nav2_msgs/msg/Costmap`` registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = get_types_from_msg(COSTMAP_METADATA_MSG, "nav2_msgs/msg/CostmapMetaData")
    types.update(get_types_from_msg(COSTMAP_MSG, "nav2_msgs/msg/Costmap"))
    store.register(types)
    return store


def _build(store: Typestore, msgtype: str, value: Mapping[str, Any] | None) -> Any:
    """A message object of ``msgtype`` from a dict of its fields (missing ones zero)."""
    _, fields = store.fielddefs[msgtype]
    value = value or {}
    return store.types[msgtype](
        **{name: _value(store, kind, spec, value.get(name)) for name, (kind, spec) in fields}
    )


def _value(store: Typestore, kind: int, spec: Any, value: Any) -> Any:
    from rosbags.interfaces import Nodetype

    if kind == Nodetype.NAME:
        return _build(store, spec, value)
    if kind == Nodetype.BASE:
        typ = spec[0]
        if typ == "string":
            return "" if value is None else str(value)
        if typ.startswith("float"):
            return 0.0 if value is None else float(value)
        return (False if value is None else bool(value)) if typ == "bool" else int(value or 0)
    (item_kind, item_spec), length = spec
    if item_kind == Nodetype.BASE and item_spec[0] != "string":
        dtype = _DTYPES.get(item_spec[0], item_spec[0])
        if value is None:
            return np.zeros(length if kind == Nodetype.ARRAY else 0, dtype=dtype)
        return np.asarray(value, dtype=dtype).reshape(-1)
    return [_value(store, item_kind, item_spec, v) for v in (value or [])]


class BagWriter:
    """A new bag, written message by message (use as a context manager).

    Args:
        path: A folder for a rosbag2 bag (mcap storage), or a ``.bag`` file for ROS 1.

    Raises:
        ValueError: Something already exists at ``path`` (never overwritten).
        FileExistsError: On leaving the context: another run created ``path`` meanwhile (its
            bag is kept, this one dropped).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise InputError(f"output {self.path} exists already; sevnav bag never overwrites")
        self.ros_version = 1 if self.path.suffix == ".bag" else 2
        self._output: contextlib.ExitStack | None = None
        self._writer: Any = None
        self._store: Typestore | None = None
        self._connections: dict[str, tuple[str, bool, Connection]] = {}
        self._custom: dict[str, str] = {}

    def __enter__(self) -> BagWriter:
        from rosbags.rosbag1 import Writer as Writer1
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        with contextlib.ExitStack() as stack:
            work = stack.enter_context(new_output(self.path))
            if self.ros_version == 1:
                self._store = ros1_typestore()
                writer: Any = Writer1(work)
            else:
                self._store = ros2_typestore()
                writer = Writer2(work, version=ROS2_VERSION, storage_plugin=StoragePlugin.MCAP)
            with self._naming_the_output():
                writer.open()
            self._writer, self._output = writer, stack.pop_all()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any
    ) -> None:
        writer, self._writer = self._writer, None
        output, self._output = self._output, None
        if writer is None or output is None:
            return
        try:
            if exc_type is None:
                for key, value in self._custom.items() if self.ros_version == 2 else ():
                    writer.set_custom_data(key, value)
            with self._naming_the_output():
                writer.close()
        except BaseException as failure:
            output.__exit__(type(failure), failure, failure.__traceback__)  # removes it
            if exc_type is None:
                raise
            return  # the first error is the one to report
        if exc_type is not None:
            _log.info("removing the incomplete output %s", self.path)
        output.__exit__(exc_type, exc, tb)  # moves the whole bag into place, or removes it

    def supports(self, msgtype: str) -> bool:
        """Whether this bag's ROS version knows ``msgtype`` (``nav2_msgs`` is ROS 2 only)."""
        return self._store is not None and msgtype in self._store.fielddefs

    def set_metadata(self, key: str, value: str) -> None:
        """Record ``key: value`` in the rosbag2 metadata's ``custom_data`` (ROS 2 bags only)."""
        self._custom[key] = value

    def write(
        self,
        topic: str,
        msgtype: str,
        fields: Mapping[str, Any],
        log_time_ns: int,
        *,
        latched: bool = False,
    ) -> None:
        """Write one message (its connection is added on the topic's first message).

        Args:
            topic: Topic name.
            msgtype: ROS 2 style type name (``nav_msgs/msg/OccupancyGrid``).
            fields: The message as a nested dict (ROS 2 field names).
            log_time_ns: Recording time [ns].
            latched: Record the topic as latched (module docstring); every message of a
                topic must agree.

        Raises:
            ValueError: The bag is not open, or the topic was first written with another type
                or latching.
        """
        if self._writer is None or self._store is None:
            raise InputError(f"bag {self.path} is not open for writing")
        if topic not in self._connections:
            if self.ros_version == 1:
                extra: dict[str, Any] = {"latching": 1} if latched else {}
            else:
                extra = {"offered_qos_profiles": [latched_qos(latched)]}
            connection = self._writer.add_connection(topic, msgtype, typestore=self._store, **extra)
            self._connections[topic] = (msgtype, latched, connection)
        known, was_latched, connection = self._connections[topic]
        if known != msgtype:
            raise InputError(f"topic {topic} holds {known}, not {msgtype}")
        if was_latched != latched:
            what = "latched" if was_latched else "not latched"
            raise InputError(f"topic {topic} was first written {what}")
        message = _build(self._store, msgtype, fields)
        if self.ros_version == 1:
            raw = self._store.serialize_ros1(message, msgtype)
        else:
            raw = self._store.serialize_cdr(message, msgtype)
        with self._naming_the_output():
            self._writer.write(connection, int(log_time_ns), raw)

    @contextlib.contextmanager
    def _naming_the_output(self) -> Iterator[None]:
        """A write error (full disk, permission) names the output, not its temporary file."""
        try:
            yield
        except OSError as exc:
            if exc.errno is None:
                raise
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None
