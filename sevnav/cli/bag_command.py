r"""``sevnav bag``: the camera frames of a ROS bag in; costmaps, plans and overlays out, as a bag.

Example::

    sevnav bag drive.bag --out drive_costmaps --plan            # ROS 1 in, rosbag2 (mcap) out
    sevnav bag rosbag2_folder/ --out costmaps.bag --every 5     # rosbag2 in, ROS 1 out

IN is a ROS 1 ``.bag``, a rosbag2 folder (sqlite3 or mcap storage) or a bare ``.mcap`` file;
OUT a new rosbag2 folder in mcap storage, or a ROS 1 bag when it ends in ``.bag`` (an existing
OUT is refused). The image topic, its CameraInfo, the mounting (``/tf_static``) and the motion
(``nav_msgs/Odometry`` or ``/tf``) are found by the rules of :mod:`sevnav.rosbag.sources`; the
command logs which it used. Without a CameraInfo the intrinsics come from ``--camera``; without
a ``/tf_static`` chain the mounting comes from ``--camera`` (a sevnav camera file) or
``--height``/``--pitch``; without a pitch (or with ``--pitch auto``) the pitch is estimated from
the first frames and held (:func:`sevnav.rosbag.setup.estimate_setup_pitch`).

Per used frame (0, N, 2N, ... with ``--every N``), stamped with the frame's header stamp, the
messages of :func:`sevnav.rosbag.messages.frame_messages` (``/sevnav/costmap``,
``/sevnav/costmap_raw`` for ROS 2 outputs, ``/sevnav/fused_costmap`` and ``/tf`` when the bag
has motion, ``/sevnav/plan`` with ``--plan``, ``/sevnav/overlay``), and once, at the first
used frame, those of :func:`sevnav.rosbag.messages.start_messages` (the latched
``/tf_static`` of the mounting as used, ``/sevnav/info``: the settings as JSON, also in the
rosbag2 metadata's ``custom_data["sevnav"]``).

The cost model is ``CostModel()`` or ``--cost-model FILE`` (with ``--length-weight`` /
``--unknown-cost``); its level costs and lethal rule make both the per-frame and the fused
grids, from the same probabilities (the cautious ones with ``--samples N > 1``).

The per-frame work is :class:`sevnav.stream.FrameStream` (perception one frame ahead on a thread
with one torch thread, :func:`sevnav.stream.predict_ahead`, while this thread plans and writes
the frame before), the mounting rule :func:`sevnav.rosbag.mounting.choose_mounting`, the
messages :mod:`sevnav.rosbag.messages`: a live node reuses all three.

Exit 0 done, 1 with ``--plan`` when some frame has no path (the bag is still written), 2 bad
input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sevnav.cli.backend_option import add_backend_argument, backend_from_args
from sevnav.cli.cost_model_option import add_cost_model_arguments, cost_model_from_args
from sevnav.cli.errors import EXIT_NO_PATH, EXIT_OK, setup_logging
from sevnav.cli.plan_arguments import pitch_value
from sevnav.cli.planner_options import check_planner_options, planner_options_from_args
from sevnav.cli.sampling import add_sampling_arguments, caution_from_args, sampling_from_args
from sevnav.errors import InputError
from sevnav.planning import PlannerOptions
from sevnav.rosbag.messages import TOPICS
from sevnav.stream import FusedWindow

if TYPE_CHECKING:
    from sevnav.costmap import CameraModel, GroundProjector
    from sevnav.perception import Segmenter
    from sevnav.rosbag import BagFrame, BagReader, BagWriter
    from sevnav.rosbag.setup import BagSetup
    from sevnav.stream import FrameRecord, FrameStream

__all__ = ["FUSED", "PLANNER", "TOPICS", "add_arguments", "run"]

FUSED = FusedWindow(size_m=(40.0, 40.0), resolution=0.1, decay=0.9)
PLANNER = PlannerOptions(smooth=True)  # BIT*, 0.25 s, seed 0: the commands' defaults

_log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``bag`` options to ``parser``."""
    parser.add_argument("input", type=Path, metavar="IN", help=".bag, rosbag2 folder or .mcap")
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="OUT",
        help="new rosbag2 folder (mcap), or a ROS 1 bag ending in .bag",
    )
    parser.add_argument("--image-topic", help="default: the bag's only image topic")
    parser.add_argument("--camera-info-topic", help="default: camera_info beside the image topic")
    parser.add_argument("--odom-topic", help="nav_msgs/Odometry topic (default: the only one)")
    parser.add_argument("--camera", type=Path, help="sevnav camera YAML or ROS camera_info YAML")
    parser.add_argument("--height", type=float, help="camera height above the ground [m]")
    parser.add_argument("--pitch", type=pitch_value, help="camera pitch [deg] or 'auto'")
    parser.add_argument("--plan", action="store_true", help="also plan a path per frame")
    parser.add_argument("--every", type=int, default=1, metavar="N", help="use frames 0, N, 2N...")
    parser.add_argument("--weights", type=Path, help="model file (default: the bundled model)")
    add_backend_argument(parser)
    parser.add_argument("--no-smooth", action="store_true", help="keep the planner's raw path")
    parser.add_argument(
        "--planner", default=PLANNER.planner, help=f"with --plan (default {PLANNER.planner})"
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=PLANNER.time_limit,
        help=f"planner budget [s] per frame, at most 60 (default {PLANNER.time_limit:g})",
    )
    parser.add_argument("--seed", type=int, default=PLANNER.seed, help="OMPL random seed")
    add_sampling_arguments(parser)
    add_cost_model_arguments(parser)


def _check_args(args: argparse.Namespace) -> None:
    check_planner_options(args)
    if args.every < 1:
        raise InputError(f"--every must be a positive number of frames, got {args.every}")
    caution_from_args(args)
    cost_model_from_args(args)
    if not args.input.exists():
        raise FileNotFoundError(f"bag not found: {args.input}")
    if args.out.exists() or args.out.is_symlink():
        raise InputError(f"output {args.out} exists already; sevnav bag never overwrites")


def _file_camera(args: argparse.Namespace) -> tuple[CameraModel | None, bool]:
    """``(camera of --camera or None, whether it holds its own mounting)``."""
    if args.camera is None:
        return None, False
    import yaml

    from sevnav.costmap import CameraModel

    if not args.camera.is_file():
        raise FileNotFoundError(f"camera file not found: {args.camera}")
    try:
        is_ros = "camera_matrix" in (yaml.safe_load(args.camera.read_text()) or {})
    except (yaml.YAMLError, TypeError, UnicodeDecodeError, RecursionError):
        is_ros = False  # CameraModel.load names the problem
    if not is_ros:
        return CameraModel.load(args.camera), True
    # a ROS camera_info file holds intrinsics only; its mounting comes from elsewhere
    mounting: dict[str, Any] = {"height": args.height if args.height is not None else 1.0}
    pitch = args.pitch if isinstance(args.pitch, float) else 0.0
    return CameraModel.load(args.camera, pitch_deg=pitch, **mounting), False


def _setup(bag: BagReader, args: argparse.Namespace) -> BagSetup:
    from sevnav.rosbag.setup import resolve_setup

    file_camera, own_mounting = _file_camera(args)
    return resolve_setup(
        bag,
        image_topic=args.image_topic,
        camera_info_topic=args.camera_info_topic,
        odom_topic=args.odom_topic,
        camera=file_camera,
        camera_has_mounting=own_mounting,
        camera_source=f"--camera {args.camera}",
        height=args.height,
        pitch=args.pitch if isinstance(args.pitch, float) else None,
        estimate=args.pitch == "auto",
    )


def _settings(
    args: argparse.Namespace, setup: BagSetup, segmenter: Segmenter, stream: FrameStream
) -> dict[str, Any]:
    grid, plan = stream.grid, stream.plan
    planner = (
        None if plan is None else {k: getattr(plan, k) for k in ("planner", "time_limit", "seed")}
    )
    return {
        "input": str(args.input),
        "every": args.every,
        "samples": args.samples,
        "caution": caution_from_args(args),
        "plan": args.plan,
        "smooth": not args.no_smooth,
        **({"planner": planner} if planner is not None else {}),
        "weights": "bundled" if args.weights is None else str(args.weights),
        "model_input_size": list(segmenter.input_size),
        "grid": {"resolution": grid.resolution, "x_range": grid.x_range, "y_range": grid.y_range},
        "fused": asdict(FUSED),
        "cost_model": stream.cost_model.to_json(),
        "sources": setup.sources,
        "topics": TOPICS,
    }


class _FrameWriter:
    """Writes the messages of each processed frame; keeps each camera's projector."""

    def __init__(self, out: BagWriter, setup: BagSetup, stream: FrameStream) -> None:
        self.out, self.setup, self.stream = out, setup, stream
        self._cameras: dict[tuple, tuple[CameraModel, GroundProjector]] = {}
        self.frames = self.unsolved = self.outside_motion = 0

    def camera(self, frame: BagFrame) -> tuple[CameraModel, GroundProjector]:
        """``(camera, projector)`` of a frame (its nearest CameraInfo), built once each."""
        key, camera = self.setup.camera(frame.stamp_ns, frame.image.shape[:2])
        if key not in self._cameras:
            self._cameras[key] = (camera, self.stream.projector(camera))
        return self._cameras[key]

    def pose(self, frame: BagFrame) -> tuple[float, float, float] | None:
        """The base frame's pose in odometry at the frame's stamp (None without motion)."""
        motion = self.setup.motion
        self.outside_motion += motion is not None and not motion.track.covers(frame.stamp_ns)
        return self.setup.pose(frame.stamp_ns)

    def write(self, frame: BagFrame, camera: CameraModel, record: FrameRecord) -> None:
        """Write the messages of one frame (its costmaps, path and overlay)."""
        from sevnav.cli.viz import frame_overlay
        from sevnav.rosbag import messages

        s = self.setup
        levels, costmap = record.prediction.levels, record.costmap
        overlay = frame_overlay(frame.image, levels, camera, costmap, waypoints=record.waypoints)
        for message in messages.frame_messages(
            record,
            frame.stamp,
            odom_frame=s.motion.odom_frame if s.motion is not None else None,
            overlay=overlay,
            camera_frame=frame.frame_id,
            raw_costmap=self.out.supports(messages.COSTMAP),
        ):
            self.out.write(
                message.topic,
                message.msgtype,
                message.data,
                frame.log_time_ns,
                latched=message.latched,
            )
        self.unsolved += record.planned and record.path is None
        self.frames += 1


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav bag`` with parsed arguments; returns the exit code."""
    from tqdm import tqdm

    from sevnav.perception.runtime import configure_runtime
    from sevnav.rosbag import BagReader, BagWriter
    from sevnav.rosbag.messages import start_messages
    from sevnav.rosbag.setup import estimate_setup_pitch
    from sevnav.stream import FrameStream, predict_ahead

    setup_logging(args.verbose)
    _check_args(args)
    with BagReader(args.input) as bag:
        setup = _setup(bag, args)
        # The one runtime call, before torch is imported. One torch thread: perception runs
        # ahead on its own thread while this one plans and writes (measured faster than
        # running them in turn; docs/benchmarks.md, "sevnav bag").
        configure_runtime(threads=1)
        from sevnav.perception import Segmenter

        segmenter = Segmenter.load(args.weights, backend=backend_from_args(args))
        setup = estimate_setup_pitch(setup, bag.frames(setup.image_topic, args.every), segmenter)
        planner = planner_options_from_args(args, smooth=not args.no_smooth)
        stream = FrameStream(
            segmenter,
            cost_model=cost_model_from_args(args),
            sampling=sampling_from_args(args),
            plan=planner if args.plan else None,
            fused=FUSED if setup.motion is not None else None,
            base_frame=setup.base_frame,
            odom_frame=setup.motion.odom_frame if setup.motion is not None else "odom",
        )
        settings = _settings(args, setup, segmenter, stream)
        if args.plan:
            _log.info("smoothing %s", "off (--no-smooth)" if args.no_smooth else "on")
        total = math.ceil(bag.count(setup.image_topic) / args.every)
        with BagWriter(args.out) as out:
            writer = _FrameWriter(out, setup, stream)
            out.set_metadata("sevnav", json.dumps(settings))
            frames = bag.frames(setup.image_topic, args.every)
            # each frame's camera and projector are built as it is queued, while its
            # prediction runs (the first pass, the slowest, overlaps the projector's set-up)
            predicted = predict_ahead(frames, segmenter, args.samples, writer.camera)
            # progress on a terminal only (None), so a piped stderr holds just the error line
            bar = tqdm(predicted, total=total, desc="sevnav bag", unit="frame", disable=None)
            for frame, prediction, _, _ in bar:
                if writer.frames == 0:
                    edges = setup.mounting.edges
                    for m in start_messages(edges, frame.stamp, json.dumps(settings)):
                        out.write(m.topic, m.msgtype, m.data, frame.log_time_ns, latched=m.latched)
                camera, projector = writer.camera(frame)
                record = stream.process(
                    frame.image,
                    camera,
                    projector,
                    prediction=prediction,
                    pose=writer.pose(frame),
                )
                writer.write(frame, camera, record)
    if writer.outside_motion:
        _log.warning(
            "%d frames lie outside the motion's time span: they took its nearest pose",
            writer.outside_motion,
        )
    solved = f", {writer.frames - writer.unsolved} with a path" if args.plan else ""
    print(f"{args.input}: {writer.frames} frames of {setup.image_topic}{solved} -> {args.out}")
    return EXIT_NO_PATH if writer.unsolved else EXIT_OK
