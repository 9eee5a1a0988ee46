"""Start-up and shutdown of a sevnav ROS 2 process, and its options as declared ROS parameters.

:func:`start` initialises rclpy on its own context with the process's ``--ros-args`` (the
process ends on SIGINT and SIGTERM through :func:`stop_on_signals`), :func:`declare_parameters`
declares every command-line option as a ROS parameter whose default is the option's value, so
``--ros-args -p name:=value`` and ``--params-file`` override the command line, and
:func:`spin` serves the node until the context shuts down.

The process's ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` are left as the user set
them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sevnav.errors import InputError

__all__ = [
    "check_topic_name",
    "declare_parameters",
    "spin",
    "start",
    "stop",
    "stop_on_signals",
]

_log = logging.getLogger(__name__)

_KIND_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def start(ros_args: list[str], name: str) -> tuple[Any, Any]:
    """``(context, node)``: rclpy initialised with ``ros_args`` and a node named ``name``.

    rclpy installs no signal handlers here: the caller ends the context on SIGINT and SIGTERM
    (:func:`stop_on_signals`).

    Args:
        ros_args: The arguments from ``--ros-args`` on (``["--ros-args", "-p", "a:=1"]``), or
            empty.
        name: The node's name.

    Raises:
        InputError: Malformed ``--ros-args`` (also a ``--params-file`` rcl cannot read).
        FileNotFoundError: A ``--params-file`` that does not exist.
    """
    _check_ros_args(ros_args)
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    try:
        rclpy.init(
            args=[name, *ros_args],
            context=context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        node = rclpy.create_node(name, context=context)
    except Exception as exc:  # rclpy's RCLError and its kin: the arguments are at fault
        if context.ok():
            context.try_shutdown()
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"bad --ros-args {' '.join(ros_args[1:])!r}: {first}") from None
    return context, node


def _check_ros_args(ros_args: list[str]) -> None:
    """The mistakes rcl would report with a log line of its own: said here in one line."""
    for i, flag in enumerate(ros_args):
        value = ros_args[i + 1] if i + 1 < len(ros_args) else None
        if flag in ("-p", "--param") and (value is None or ":=" not in value):
            raise InputError(f"--ros-args {flag} needs NAME:=VALUE, got {value!r}")
        if flag == "--params-file":
            if value is None:
                raise InputError("--ros-args --params-file needs a file")
            if not Path(value).is_file():
                raise FileNotFoundError(f"--params-file not found: {value}")


def check_topic_name(option: str, name: str | None) -> None:
    """Check a topic option's value by rclpy's rules ('' and None: not given).

    Raises:
        InputError: Not a valid topic name (the message names ``option`` and rclpy's reason).
    """
    if not name:
        return
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_topic_name import validate_topic_name

    try:
        validate_topic_name(name)
    except InvalidTopicNameException as exc:
        why = str(exc).splitlines()[0].split(":", 1)[-1].strip()
        raise InputError(f"{option}: {name!r} is not a valid ROS topic name ({why})") from None


def _coerce(name: str, value: Any, kind: type) -> Any:
    if value is None:
        return None
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind is str and isinstance(value, int | float) and not isinstance(value, bool):
        return str(value)  # unknown_cost:=2 (a YAML number) for a text option
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise InputError(
            f"ROS parameter {name} must be {_KIND_NAMES.get(kind, kind.__name__)}, got {value!r}"
        )
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"ROS parameter {name} must be finite, got {value!r}")
    return value


def declare_parameters(
    node: Any,
    defaults: Mapping[str, Any],
    kinds: Mapping[str, type],
    descriptions: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Declare the parameters and read their values (overrides applied).

    Args:
        node: The rclpy node.
        defaults: Parameter name -> default value (None = unset).
        kinds: Parameter name -> ``bool``, ``int``, ``float`` or ``str`` (an integer is
            accepted for a float: ``pitch_deg:=3``, a number for a string).
        descriptions: Parameter name -> description (shown by ``ros2 param describe``).

    Returns:
        Parameter name -> value (None where unset). The parameters are read once, at
        start-up: they are declared read-only, so ``ros2 param set`` is refused rather than
        taken and ignored.

    Raises:
        InputError: An override of the wrong type, or of a parameter the node lacks.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    overrides = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(set(overrides) - set(defaults) - {"use_sim_time"})
    if unknown:
        raise InputError(
            f"unknown ROS parameter {unknown[0]}; the parameters are {', '.join(defaults)}"
        )
    out = {}
    for name, default in defaults.items():
        text = (descriptions or {}).get(name, "")
        descriptor = ParameterDescriptor(description=text, dynamic_typing=True, read_only=True)
        parameter = node.declare_parameter(name, default, descriptor)
        out[name] = _coerce(name, parameter.value, kinds[name])
    return out


def stop_on_signals(context: Any) -> None:
    """Shut ``context`` down on SIGINT and SIGTERM (the command line's process-wide choice)."""
    import signal

    def handler(signum: int, frame: Any) -> None:
        _log.info("%s: shutting down", signal.Signals(signum).name)
        context.try_shutdown()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


def spin(node: Any, context: Any) -> None:
    """Serve ``node``'s callbacks until the context shuts down (SIGINT, SIGTERM)."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    if not context.ok():
        return
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        while context.ok():
            executor.spin_once(timeout_sec=0.1)
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    finally:
        executor.shutdown(timeout_sec=0.2)


def stop(node: Any, context: Any) -> None:
    """Destroy the node and shut the context down (either may be down already)."""
    try:
        node.destroy_node()
    except Exception:  # noqa: BLE001 - destroyed with its context already
        _log.debug("node destroyed with its context")
    if context.ok():
        context.try_shutdown()
