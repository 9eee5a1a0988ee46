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
``--height``/``--pitch``.

Per used frame (0, N, 2N, … with ``--every N``), stamped with the frame's header stamp:

* ``/sevnav/costmap`` — ``nav_msgs/OccupancyGrid`` in the base frame (Nav2 int8 values),
* ``/sevnav/costmap_raw`` — ``nav2_msgs/Costmap`` (Nav2 uint8 costs; ROS 2 output only),
* ``/sevnav/fused_costmap`` — ``nav_msgs/OccupancyGrid`` of the frames fused in the odometry
  frame (:class:`~sevnav.costmap.RollingCostmap`), when the bag has motion,
* ``/sevnav/plan`` — ``nav_msgs/Path`` in the base frame with ``--plan`` (empty: no path),
* ``/sevnav/overlay`` — ``sensor_msgs/Image`` (rgb8) of the frame under the driveability
  overlay (and the path), in the camera's frame;
* ``/tf`` — ``tf2_msgs/TFMessage``: the odometry frame → the base frame at the frame's stamp
  (the planar pose the fused grid used), when the bag has motion;

and once, at the first used frame: ``/tf_static`` (``tf2_msgs/TFMessage``, latched: ROS 1
``latching=1``, rosbag2 QoS ``transient_local``) with the mounting as used — the input's
``/tf_static`` edges from the base frame to the camera's optical frame, unchanged, or one edge
base → optical frame from ``--camera`` or ``--height``/``--pitch`` — and ``/sevnav/info``
(``std_msgs/String``): the settings as JSON (smoothing, samples, planner, weights, sources),
also in the rosbag2 metadata's ``custom_data["sevnav"]``. The frames of the TF edges are the
grids', the path's and the overlay's ``header.frame_id``, so a replay into RViz places them all.

Perception runs one frame ahead on a thread with one torch thread while this thread plans and
writes the frame before (as ``plan-from-image`` does for sequences).
Exit 0 done, 1 with ``--plan`` when some frame has no path (the bag is still written), 2 bad
input (one line on stderr).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sevnav.cli.errors import EXIT_NO_PATH, EXIT_OK, setup_logging
from sevnav.cli.planner_options import check_planner_options
from sevnav.cli.sampling import add_sampling_arguments, caution_from_args
from sevnav.errors import InputError

if TYPE_CHECKING:
    from sevnav.costmap import CameraModel, Costmap, GroundProjector
    from sevnav.perception import Segmenter
    from sevnav.perception.segmenter import Driveability
    from sevnav.planning import PlannedPath
    from sevnav.rosbag import BagFrame, BagReader, BagWriter, CameraInfoTrack, Intrinsics, Motion
    from sevnav.rosbag.transforms import TransformTree

__all__ = ["FUSED", "GRID", "PLANNER", "TOPICS", "add_arguments", "run"]

GRID: dict[str, Any] = {"resolution": 0.1, "x_range": (0.0, 20.0), "y_range": (-10.0, 10.0)}
FUSED: dict[str, Any] = {"size_m": (40.0, 40.0), "resolution": 0.1, "decay": 0.9}
PLANNER: dict[str, Any] = {"planner": "bitstar", "time_limit": 0.25, "seed": 0}
START = (0.0, 0.0)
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
    parser.add_argument("--pitch", type=float, help="camera pitch [deg], positive looks down")
    parser.add_argument("--plan", action="store_true", help="also plan a path per frame")
    parser.add_argument("--every", type=int, default=1, metavar="N", help="use frames 0, N, 2N…")
    parser.add_argument("--weights", type=Path, help="model file (default: the bundled model)")
    parser.add_argument("--no-smooth", action="store_true", help="keep the planner's raw path")
    parser.add_argument(
        "--planner", default=PLANNER["planner"], help=f"with --plan (default {PLANNER['planner']})"
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=PLANNER["time_limit"],
        help=f"planner budget [s] per frame, at most 60 (default {PLANNER['time_limit']:g})",
    )
    parser.add_argument("--seed", type=int, default=PLANNER["seed"], help="OMPL random seed")
    add_sampling_arguments(parser)


@dataclass(frozen=True, eq=False)
class _Setup:
    """What the bag offers and what the command uses, resolved once before the frames."""

    image_topic: str
    camera_frame: str
    base_frame: str
    infos: CameraInfoTrack | None
    intrinsics: Intrinsics | None  # of --camera, used without CameraInfo
    mounting: np.ndarray  # base_from_optical, 4×4
    mounting_edges: list[tuple[str, str, np.ndarray]]  # (parent, child, parent_from_child)
    motion: Motion | None
    sources: dict[str, Any]


def _check_args(args: argparse.Namespace) -> None:
    check_planner_options(args)
    if args.every < 1:
        raise InputError(f"--every must be a positive number of frames, got {args.every}")
    caution_from_args(args)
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
    return CameraModel.load(args.camera, pitch_deg=args.pitch or 0.0, **mounting), False


def _mounting(
    args: argparse.Namespace,
    tree: TransformTree,
    base: str,
    camera_frame: str,
    file_camera: CameraModel | None,
    own: bool,
) -> tuple[np.ndarray, str, list[tuple[str, str, np.ndarray]]]:
    """``(base_from_optical, source, TF edges)`` by the rules of :mod:`sevnav.rosbag.sources`.

    The edges are what the output's ``/tf_static`` holds: the input's own edges from the base
    to the camera frame, or one edge ``base -> camera_frame`` of the mounting from the options.
    """
    from sevnav.costmap import mounting_transform

    chain = tree.chain(base, camera_frame) if camera_frame in tree.frames else None
    if chain is not None:
        if args.height is not None or args.pitch is not None or own:
            _log.warning("the mounting comes from /tf_static; --camera/--height/--pitch ignored")
        matrix = tree.lookup(base, camera_frame)
        assert matrix is not None  # linked: the chain exists
        return matrix, f"/tf_static {base} -> {camera_frame}", chain
    if own:
        assert file_camera is not None  # only a --camera file holds its own mounting
        matrix = file_camera.base_from_camera
        return matrix, f"--camera {args.camera}", [(base, camera_frame, matrix)]
    if args.height is not None:
        pitch = 0.0 if args.pitch is None else args.pitch
        matrix = mounting_transform(args.height, pitch)
        source = f"--height {args.height} --pitch {pitch}"
        return matrix, source, [(base, camera_frame, matrix)]
    raise InputError(
        f"no camera mounting: the bag has no /tf_static chain from {base} to the camera frame "
        f"{camera_frame!r}; give --height H --pitch P or --camera CAM.yaml (a sevnav camera)"
    )


def _setup(bag: BagReader, args: argparse.Namespace) -> _Setup:
    from sevnav.rosbag import (
        CameraInfoTrack,
        Intrinsics,
        camera_info_topic_for,
        choose_camera_info_topic,
        choose_image_topic,
        find_motion,
    )

    topic = choose_image_topic(bag, args.image_topic)
    camera_frame = bag.first_frame_id(topic)
    tree = bag.static_transforms()
    motion = find_motion(bag, tree, camera_frame, args.odom_topic)
    if motion is not None:
        base = motion.base_frame
    else:
        base = tree.root(camera_frame) if camera_frame in tree.frames else "base_link"
    file_camera, own_mounting = _file_camera(args)
    info_topic = choose_camera_info_topic(bag, topic, args.camera_info_topic)
    infos = None
    if info_topic is not None:
        try:
            infos = CameraInfoTrack.read(bag, info_topic, topic)
        except ValueError as exc:
            if file_camera is None:
                raise InputError(f"{exc}; give the intrinsics with --camera") from exc
            _log.warning("%s: using the intrinsics of --camera %s", exc, args.camera)
    if infos is None and file_camera is None:
        raise InputError(
            f"no camera: {bag.path} has no sensor_msgs/CameraInfo on "
            f"{args.camera_info_topic or camera_info_topic_for(topic)} (pick one with "
            "--camera-info-topic) and no --camera was given"
        )
    mounting, mounting_source, edges = _mounting(
        args, tree, base, camera_frame, file_camera, own_mounting
    )
    if not camera_frame or camera_frame == base:
        _log.warning(
            "the images' frame_id is %s: no /tf_static written",
            repr(camera_frame) if camera_frame else "empty",
        )
        edges = []
    sources = {
        "image_topic": topic,
        "calibration": f"CameraInfo on {infos.topic}" if infos else f"--camera {args.camera}",
        "mounting": mounting_source,
        "motion": motion.source if motion else None,
        "base_frame": base,
        "odom_frame": motion.odom_frame if motion else None,
        "camera_frame": camera_frame,
    }
    for key, value in sources.items():
        _log.info("%s: %s", key.replace("_", " "), value or "none (no fused costmap)")
    intrinsics = None if file_camera is None else Intrinsics.of_camera(file_camera)
    return _Setup(topic, camera_frame, base, infos, intrinsics, mounting, edges, motion, sources)


def _plan_frame(
    image: np.ndarray,
    camera: CameraModel,
    segmenter: Segmenter,
    args: argparse.Namespace,
    *,
    projector: GroundProjector,
    prediction: Driveability,
) -> tuple[Driveability, Costmap, PlannedPath | None]:
    """Costmap and (with ``--plan``) path of one predicted frame; path None when none found.

    With ``--plan`` this is :func:`sevnav.pipeline.plan_from_frame` (predicted probabilities →
    ground-projected costmap → default goal → plan, smoothed unless ``--no-smooth``); without
    it, :func:`sevnav.pipeline.costmap_from_frame`: the same prediction and projection, stopped
    before planning. With ``--samples N > 1`` both use the cautious costmap (``--caution``).
    """
    from sevnav.pipeline import costmap_from_frame, plan_from_frame

    common: dict[str, Any] = {  # the keywords both take
        "projector": projector,
        "samples": args.samples,
        "caution": caution_from_args(args),
        "prediction": prediction,
    }
    if not args.plan:
        out = costmap_from_frame(image, camera, segmenter, **common)
        return out.prediction, out.costmap, None

    result = plan_from_frame(
        image,
        camera,
        segmenter,
        smooth=not args.no_smooth,
        start=START,
        **common,
        **_planner(args),
    )
    if result.path is None:
        _log.info("no path: %s", result.failure)
    return result.prediction, result.costmap, result.path


def _planner(args: argparse.Namespace) -> dict[str, Any]:
    """The planner settings of ``--plan``: :data:`PLANNER`'s keys, from the options."""
    return {"planner": args.planner, "time_limit": args.time_limit, "seed": args.seed}


def _settings(args: argparse.Namespace, setup: _Setup, segmenter: Segmenter) -> dict[str, Any]:
    return {
        "input": str(args.input),
        "every": args.every,
        "samples": args.samples,
        "caution": caution_from_args(args),
        "plan": args.plan,
        "smooth": not args.no_smooth,
        **({"planner": _planner(args)} if args.plan else {}),
        "weights": "bundled" if args.weights is None else str(args.weights),
        "model_input_size": list(segmenter.input_size),
        "grid": {k: list(v) if isinstance(v, tuple) else v for k, v in GRID.items()},
        "fused": {k: list(v) if isinstance(v, tuple) else v for k, v in FUSED.items()},
        "sources": setup.sources,
        "topics": TOPICS,
    }


class _FrameWriter:
    """Writes the messages of each processed frame; keeps the cameras and the fused window."""

    def __init__(self, out: BagWriter, setup: _Setup) -> None:
        from sevnav.costmap import RollingCostmap

        self.out, self.setup = out, setup
        self._cameras: dict[tuple, tuple[CameraModel, GroundProjector]] = {}
        self.rolling = None
        if setup.motion is not None:
            size, res, decay = FUSED["size_m"], FUSED["resolution"], FUSED["decay"]
            frame_id = setup.motion.odom_frame
            self.rolling = RollingCostmap(size, res, decay=decay, frame_id=frame_id)
        self.frames = self.unsolved = self.outside_motion = 0

    def start(self, frame: BagFrame, settings: dict[str, Any]) -> None:
        """The messages written once, at the first frame: the static TF and the settings."""
        from sevnav.rosbag import messages

        s, t = self.setup, frame.log_time_ns
        if s.mounting_edges:
            edges = [
                messages.transform_stamped(matrix, frame.stamp, parent, child)
                for parent, child, matrix in s.mounting_edges
            ]
            tf = messages.tf_message(edges)
            self.out.write(TOPICS["tf_static"], messages.TF_MESSAGE, tf, t, latched=True)
        info = {"data": json.dumps(settings)}
        self.out.write(TOPICS["info"], "std_msgs/msg/String", info, t)

    def camera(self, frame: BagFrame) -> tuple[CameraModel, GroundProjector]:
        """``(camera, projector)`` of a frame (its nearest CameraInfo), built once each."""
        from sevnav.costmap import GroundProjector

        s = self.setup
        intrinsics = s.infos.nearest(frame.stamp_ns) if s.infos is not None else s.intrinsics
        key = (intrinsics, frame.image.shape[:2])
        if key not in self._cameras:
            assert intrinsics is not None  # without CameraInfo, --camera is required
            camera = intrinsics.camera(s.mounting, frame.image.shape[:2])
            self._cameras[key] = (camera, GroundProjector(camera, **GRID))
        return self._cameras[key]

    def write(
        self,
        frame: BagFrame,
        camera: CameraModel,
        projector: GroundProjector,
        result: tuple[Driveability, Costmap, PlannedPath | None],
        plan: bool,
    ) -> None:
        """Write the messages of one frame (its costmaps, path and overlay)."""
        from sevnav.cli.viz import draw_plan
        from sevnav.rosbag import messages
        from sevnav.rosbag.transforms import matrix_from_planar_pose

        prediction, costmap, path = result
        s, t = self.setup, frame.log_time_ns
        pose = None
        if s.motion is not None:  # the odometry → base edge first: RViz places what follows
            pose = s.motion.track.at(frame.stamp_ns)
            self.outside_motion += not s.motion.track.covers(frame.stamp_ns)
            edge = messages.transform_stamped(
                matrix_from_planar_pose(pose), frame.stamp, s.motion.odom_frame, s.base_frame
            )
            self.out.write(TOPICS["tf"], messages.TF_MESSAGE, messages.tf_message([edge]), t)
        if costmap.frame_id != s.base_frame:
            costmap = dataclasses.replace(costmap, frame_id=s.base_frame)
        grid = messages.occupancy_grid_message(costmap, frame.stamp)
        self.out.write(TOPICS["costmap"], messages.OCCUPANCY_GRID, grid, t)
        if self.out.supports(messages.COSTMAP):
            raw = messages.nav2_costmap_message(costmap, frame.stamp)
            self.out.write(TOPICS["costmap_raw"], messages.COSTMAP, raw, t)
        if self.rolling is not None and pose is not None:
            self._fuse(pose, projector, prediction.probs)
            fused = messages.occupancy_grid_message(self.rolling.window(), frame.stamp)
            self.out.write(TOPICS["fused"], messages.OCCUPANCY_GRID, fused, t)
        waypoints = None if path is None else path.waypoints
        if plan:
            headings = None if path is None else path.headings
            msg = messages.path_message(waypoints, frame.stamp, s.base_frame, headings)
            self.out.write(TOPICS["plan"], messages.PATH, msg, t)
            self.unsolved += path is None
        h, w = camera.image_size
        picture = draw_plan(
            frame.image,
            prediction.levels,
            camera,
            costmap,
            start=START,
            goal=None,
            waypoints=waypoints,
        )
        overlay = np.ascontiguousarray(picture[:h, :w])  # the left panel: the frame itself
        msg = messages.image_message(overlay, frame.stamp, frame.frame_id)
        self.out.write(TOPICS["overlay"], "sensor_msgs/msg/Image", msg, t)
        self.frames += 1

    def _fuse(
        self, pose: tuple[float, float, float], projector: GroundProjector, probs: np.ndarray
    ) -> None:
        assert self.rolling is not None  # fused only with motion
        self.rolling.update(
            projector.project(probs),
            projector.spec,
            pose,
            weight=np.maximum(projector.pixel_counts, 1),
            # the mean of ones may round above 1 in float32: clip to valid shares (NaN stays)
            lethal=np.clip(projector.project((probs[0] >= 0.5).astype(np.float32)), 0.0, 1.0),
        )


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav bag`` with parsed arguments; returns the exit code."""
    from tqdm import tqdm

    from sevnav.cli.frame_sources import predict_ahead
    from sevnav.perception.runtime import configure_runtime
    from sevnav.rosbag import BagReader, BagWriter

    setup_logging(args.verbose)
    _check_args(args)
    with BagReader(args.input) as bag:
        setup = _setup(bag, args)
        # The one runtime call, before torch is imported. One torch thread: perception runs
        # ahead on its own thread while this one plans and writes (measured faster than
        # running them in turn; docs/benchmarks.md, "sevnav bag").
        configure_runtime(threads=1)
        from sevnav.perception import Segmenter

        segmenter = Segmenter.load(args.weights)
        settings = _settings(args, setup, segmenter)
        if args.plan:
            _log.info("smoothing %s", "on" if settings["smooth"] else "off (--no-smooth)")
        total = math.ceil(bag.count(setup.image_topic) / args.every)
        with BagWriter(args.out) as out:
            writer = _FrameWriter(out, setup)
            out.set_metadata("sevnav", json.dumps(settings))
            frames = bag.frames(setup.image_topic, args.every)
            # each frame's camera and projector are built as it is queued, while its
            # prediction runs (the first pass, the slowest, overlaps the projector's set-up)
            predicted = predict_ahead(frames, segmenter, args.samples, writer.camera)
            for frame, prediction, _, _ in tqdm(
                predicted, total=total, desc="sevnav bag", unit="frame", file=sys.stderr
            ):
                if writer.frames == 0:
                    writer.start(frame, settings)
                camera, projector = writer.camera(frame)
                result = _plan_frame(
                    frame.image,
                    camera,
                    segmenter,
                    args,
                    projector=projector,
                    prediction=prediction,
                )
                writer.write(frame, camera, projector, result, args.plan)
    if writer.outside_motion:
        _log.warning(
            "%d frames lie outside the motion's time span: they took its nearest pose",
            writer.outside_motion,
        )
    solved = f", {writer.frames - writer.unsolved} with a path" if args.plan else ""
    print(f"{args.input}: {writer.frames} frames of {setup.image_topic}{solved} -> {args.out}")
    return EXIT_NO_PATH if writer.unsolved else EXIT_OK
