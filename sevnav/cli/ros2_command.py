r"""``sevnav ros2``: the live node (``run``) and a bag player (``play``), on real rclpy.

Example::

    sevnav ros2 play examples/demo_drive.mcap --loop &
    sevnav ros2 run --plan --camera examples/demo_camera.yaml \
        --image-topic /camera/image_raw/compressed
    sevnav ros2 run --height 1.2 --ros-args -p pitch_deg:=3 --params-file sevnav.yaml

``run`` publishes, per camera frame and stamped with its stamp, the topics ``sevnav bag``
writes with the same content (:class:`sevnav.ros2.node.LiveNode`): ``/sevnav/costmap``,
``/sevnav/fused_costmap`` (with odometry), ``/sevnav/plan`` (with ``--plan``; the goal from
``--goal-topic``, else the default goal rule), ``/sevnav/overlay`` (while subscribed) and the
latched ``/sevnav/info`` (settings and frame counters); with ``--plan`` the costmap goes out
before the planner runs. Images as ``--image-qos`` says; a waiting frame is replaced by the
next. Every option is also a ROS parameter of the same name with ``_`` for ``-`` (``--pitch``
and ``--height`` are ``pitch_deg`` and ``height_m``); ``--ros-args -p`` and ``--params-file``
override the command line (read-only once the node runs).

The intrinsics come from the CameraInfo beside the image topic (else ``--camera``), the mounting
from ``--camera`` (a sevnav camera file) or ``--height``/``--pitch``; no TF (no tf2_msgs wheel).
Without a pitch it is estimated from the first frames and held (:mod:`sevnav.ros2.camera`).

``play`` publishes the image, CameraInfo and odometry topics of a ROS 1 bag, rosbag2 folder or
``.mcap`` at the recorded pace (``--rate``), again and again with ``--loop``, stamped with the
time of sending with ``--restamp``.

Both need the optional extra (``pip install -e ".[ros2]"``); without it they exit 2 naming the
pip command. SIGINT and SIGTERM end both with exit 0.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sevnav.cli.cost_model_option import add_cost_model_arguments, cost_model_from_args
from sevnav.cli.errors import EXIT_OK
from sevnav.cli.planner_options import check_planner_options, planner_options_from_args
from sevnav.cli.sampling import add_sampling_arguments, sampling_from_args
from sevnav.costmap.camera import check_mounting
from sevnav.errors import InputError
from sevnav.planning import PlannerOptions
from sevnav.stream import FusedWindow

if TYPE_CHECKING:
    from sevnav.ros2.node import LiveConfig

__all__ = ["PARAMETER_NAMES", "add_arguments", "run"]

_log = logging.getLogger(__name__)

FUSED = FusedWindow(size_m=(40.0, 40.0), resolution=0.1, decay=0.9)
PLANNER = PlannerOptions(smooth=True)  # BIT*, 0.25 s, seed 0: the commands' defaults

PARAMETER_NAMES = {"pitch": "pitch_deg", "height": "height_m"}
"""ROS parameter names that differ from the option's (``--pitch`` -> ``pitch_deg``)."""

_NOT_PARAMETERS = {"help", "verbose", "ros_args", "ros2_command", "command", "_run"}


def _run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--camera", type=Path, help="sevnav camera YAML or ROS camera_info YAML")
    p.add_argument("--height", type=float, help="camera height above the ground [m]")
    p.add_argument("--pitch", type=float, help="camera pitch [deg], positive looks down")
    p.add_argument("--image-topic", default="/camera/image_raw", help="Image or its /compressed")
    p.add_argument("--camera-info-topic", help="default: camera_info beside the image topic")
    p.add_argument("--odom-topic", default="/odom", help="nav_msgs/Odometry ('' = none)")
    p.add_argument("--goal-topic", default="/goal_pose", help="PoseStamped goal, with --plan")
    p.add_argument("--base-frame", default="base_link", help="the robot's base frame")
    p.add_argument("--odom-frame", default="odom", help="the fused grid's frame")
    p.add_argument("--plan", action="store_true", help="also plan a path per frame")
    p.add_argument("--planner", default=PLANNER.planner, help="with --plan")
    p.add_argument("--time-limit", type=float, default=PLANNER.time_limit, help="[s] per frame")
    p.add_argument("--seed", type=int, default=PLANNER.seed, help="OMPL random seed")
    p.add_argument("--no-smooth", action="store_true", help="keep the planner's raw path")
    p.add_argument(
        "--robot-radius",
        type=float,
        default=0.0,
        help="[m] plan on the costmap inflated by it (the grids published stay the frame's)",
    )
    p.add_argument(
        "--image-qos",
        default="auto",
        choices=("auto", "sensor_data", "reliable"),
        help="image subscription: as the publishers offer (default), best effort, or reliable",
    )
    p.add_argument("--no-overlay", action="store_true", help="never draw /sevnav/overlay")
    p.add_argument("--weights", type=Path, help="model file (default: the bundled model)")
    p.add_argument("--threads", type=int, help="model threads (default: one per CPU)")
    p.add_argument("--status-period", type=float, default=5.0, help="[s] between status logs")
    add_sampling_arguments(p)
    add_cost_model_arguments(p)
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, help="ROS arguments (-p, --params-file)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``ros2 run`` and ``ros2 play`` subcommands to ``parser``."""
    sub = parser.add_subparsers(dest="ros2_command", metavar="{run,play}", required=True)
    epilog = (
        "Every option is also a ROS parameter (--ros-args -p NAME:=VALUE, --params-file): its "
        "name with _ for -, except --pitch -> pitch_deg and --height -> height_m."
    )
    run_p = sub.add_parser(
        "run", help="the live node", description="the live sevnav node", epilog=epilog
    )
    _run_arguments(run_p)
    play_p = sub.add_parser("play", help="publish a bag's camera topics live")
    for p in (run_p, play_p):  # -v after the subcommand too; default: the one before it
        p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS)
    play_p.add_argument("input", type=Path, metavar="IN", help=".bag, rosbag2 folder or .mcap")
    play_p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    play_p.add_argument("--loop", action="store_true", help="start over at the end")
    play_p.add_argument("--restamp", action="store_true", help="stamp with the time of sending")
    play_p.add_argument("--ros-args", nargs=argparse.REMAINDER, help="ROS arguments")
    parser.set_defaults(_parsers={"run": run_p})


def _parameters(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> tuple[dict, dict, dict]:
    """``(defaults, kinds, descriptions)`` of the ROS parameters: one per option of ``run``."""
    defaults, kinds, descriptions = {}, {}, {}
    for action in parser._actions:  # noqa: SLF001 - argparse offers no public listing
        if action.dest in _NOT_PARAMETERS:
            continue
        name = PARAMETER_NAMES.get(action.dest, action.dest)
        value = getattr(args, action.dest)
        if isinstance(action, argparse._StoreTrueAction):  # noqa: SLF001
            kind: type = bool
        elif action.type in (int, float):
            kind = int if action.type is int else float
        else:
            kind = str
        defaults[name] = str(value) if isinstance(value, Path) else value
        kinds[name], descriptions[name] = kind, action.help or ""
    return defaults, kinds, descriptions


def _apply(args: argparse.Namespace, values: dict[str, Any]) -> None:
    """Write the parameters' values back into ``args`` (paths as paths, '' as unset)."""
    by_name = {PARAMETER_NAMES.get(k, k): k for k in vars(args)}
    for name, value in values.items():
        dest = by_name[name]
        if isinstance(getattr(args, dest), Path) or dest in ("camera", "weights", "cost_model"):
            value = Path(value) if value else None
        setattr(args, dest, value)


def _check(args: argparse.Namespace) -> None:
    from sevnav.ros2.context import check_topic_name

    check_planner_options(args)
    sampling_from_args(args)
    cost_model_from_args(args)
    if args.camera is not None and not args.camera.is_file():
        raise FileNotFoundError(f"camera file not found: {args.camera}")
    if not args.image_topic or not args.image_topic.startswith("/"):
        raise InputError(f"--image-topic must be an absolute topic name, got {args.image_topic!r}")
    for option in ("image_topic", "camera_info_topic", "odom_topic", "goal_topic"):  # rclpy's rules
        check_topic_name("--" + option.replace("_", "-"), getattr(args, option))
    for name, option in (("height", "height"), ("pitch_deg", "pitch")):
        if getattr(args, option) is not None:
            check_mounting(name, getattr(args, option), f"--{option}")
    if args.image_qos not in ("auto", "sensor_data", "reliable"):
        raise InputError(f"image_qos must be auto, sensor_data or reliable, got {args.image_qos!r}")
    if not (math.isfinite(args.robot_radius) and args.robot_radius >= 0):
        raise InputError(f"--robot-radius must be >= 0 m, got {args.robot_radius}")
    if args.threads is not None and args.threads < 1:
        raise InputError(f"--threads must be >= 1, got {args.threads}")
    if not args.status_period > 0:
        raise InputError(f"--status-period must be > 0 s, got {args.status_period}")


def _config(args: argparse.Namespace) -> LiveConfig:
    from sevnav.cli.bag_command import _file_camera
    from sevnav.ros2.node import LiveConfig
    from sevnav.rosbag.sources import camera_info_topic_for

    camera, own_mounting = _file_camera(args)  # no pitch: estimated from the first frames
    info_topic = args.camera_info_topic or camera_info_topic_for(args.image_topic)
    name = args.image_topic.rstrip("/").removesuffix("/compressed").rsplit("/", 1)[-1]
    return LiveConfig(
        image_topic=args.image_topic,
        camera_info_topic=info_topic,
        odom_topic=args.odom_topic or None,
        goal_topic=args.goal_topic or None if args.plan else None,
        camera=camera,
        camera_has_mounting=own_mounting,
        camera_source=f"--camera {args.camera}",
        height=args.height,
        pitch=args.pitch,
        image_qos=args.image_qos,
        rectified="rect" in name,
        status_period=args.status_period,
    )


def _run_node(args: argparse.Namespace, context: Any, node: Any) -> int:
    from dataclasses import asdict, replace

    from sevnav.cli.viz import frame_overlay
    from sevnav.perception.runtime import configure_runtime
    from sevnav.ros2 import context as ros_context
    from sevnav.ros2.node import LiveNode
    from sevnav.rosbag.messages import TOPICS
    from sevnav.stream import FrameStream

    parser = args._parsers["run"]
    defaults, kinds, descriptions = _parameters(parser, args)
    values = ros_context.declare_parameters(node, defaults, kinds, descriptions)
    _apply(args, values)
    _check(args)
    config = _config(args)
    configure_runtime(threads=args.threads)
    from sevnav.perception import Segmenter

    segmenter = Segmenter.load(args.weights)
    planner = planner_options_from_args(args, smooth=not args.no_smooth)
    stream = FrameStream(
        segmenter,
        cost_model=cost_model_from_args(args),
        sampling=sampling_from_args(args),
        plan=planner if args.plan else None,
        fused=FUSED if config.odom_topic else None,
        base_frame=args.base_frame,
        odom_frame=args.odom_frame,
        robot_radius=args.robot_radius,
    )
    grid = stream.grid
    settings = {
        "parameters": values,
        "model_input_size": list(segmenter.input_size),
        "grid": {"resolution": grid.resolution, "x_range": grid.x_range, "y_range": grid.y_range},
        "fused": asdict(FUSED) if config.odom_topic else None,
        "cost_model": stream.cost_model.to_json(),
        "topics": {k: v for k, v in TOPICS.items() if k != "costmap_raw"},
        "camera_info_topic": config.camera_info_topic,
    }
    config = replace(config, settings=settings)

    def overlay(image: Any, camera: Any, record: Any) -> Any:
        levels, costmap = record.prediction.levels, record.costmap
        return frame_overlay(image, levels, camera, costmap, waypoints=record.waypoints)

    live = LiveNode(node, stream, config, None if args.no_overlay else overlay)
    up = f"{config.image_topic} (CameraInfo {config.camera_info_topic})"
    _log.info("sevnav node up: %s -> /sevnav/*", up)
    try:
        ros_context.spin(node, context)
    finally:
        live.stop()
    _log.info("frames: %s", live.counters.as_dict())
    return EXIT_OK


def _play(args: argparse.Namespace, context: Any, node: Any) -> int:
    from sevnav.ros2.player import play
    from sevnav.rosbag import BagReader

    with BagReader(args.input) as bag:
        sent = play(
            node, bag, rate=args.rate, loop=args.loop, restamp=args.restamp, running=context.ok
        )
    _log.info("%d messages published", sent)
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav ros2 run`` or ``sevnav ros2 play``; returns the exit code."""
    from sevnav.ros2 import require_rclpy

    require_rclpy()
    from sevnav.ros2 import context as ros_context

    if args.ros2_command == "play":  # checked before rclpy starts
        if not args.rate > 0:
            raise InputError(f"--rate must be > 0, got {args.rate}")
        if not args.input.exists():
            raise FileNotFoundError(f"bag not found: {args.input}")

    ros_args = ["--ros-args", *args.ros_args] if args.ros_args else []
    name = "sevnav" if args.ros2_command == "run" else "sevnav_player"
    context, node = ros_context.start(ros_args, name)
    ros_context.stop_on_signals(context)
    try:
        if args.ros2_command == "run":
            return _run_node(args, context, node)
        return _play(args, context, node)
    except Exception:
        if not context.ok():  # a signal ended the context while starting or publishing
            _log.info("interrupted")
            return EXIT_OK
        raise
    finally:
        ros_context.stop(node, context)
