"""``plan-from-image``: camera frames in (images, folders, videos), severity-aware plans out.

Per frame: :func:`sevnav.pipeline.plan_from_frame` (``Segmenter`` → ``GroundProjector``:
bird's-eye costmap, 0.1 m cells, x ∈ [0, 20) m, y ∈ [-10, 10) m → inflation by
``--robot-radius`` → ``--goal`` or the default goal chosen on the inflated costmap → the
planner from the robot at (0, 0), all composed by :func:`sevnav.planning.plan_attempt`) →
files. The options become the library's values first (:mod:`sevnav.cli.plan_settings`:
``PlannerOptions``, ``Sampling``, ``CostModel``), checked before the model loads. The model
loads once per run, the ground projector once per frame size. The path is smoothed
(``PlannerOptions(smooth=True)``, never raising J) unless ``--no-smooth`` or in a curved
space. The cost model is the default ``CostModel()``, or ``--cost-model FILE`` (JSON as
recorded in a plan's JSON), with ``--length-weight`` / ``--unknown-cost`` on top; the JSON
records it.

Inputs (``INPUT...``): image files, folders of images and video files (what OpenCV's
``VideoCapture`` reads: mp4, avi, ...); ``--every N`` keeps frames 0, N, 2N, … of each video and
each folder (see ``sevnav.cli.frame_sources``). ``--demo`` instead plans on the demo frame and
camera shipped in the package, writing into ``--out`` or the current folder.

Frames larger than 2048 px on their longer side are shrunk while they are decoded
(``sevnav.perception.image_files``: JPEG at 1/2–1/8 by the decoder itself); frames that would
decode to more than 100 MP are refused (exit 2). The camera follows the frame's size.

Camera: ``--camera FILE`` is a sevnav camera YAML (intrinsics + mounting) or a ROS camera_info
YAML plus ``--height``/``--pitch``; it is rescaled to the frame's size. Without it the camera is
``CameraModel.from_fov((h, w), hfov_deg=60, height=1.2)`` at the frame's own size
(``--height``/``--pitch`` override the mounting), and without ``--pitch`` (or with ``--pitch
auto``, also beside a camera_info) the pitch is estimated from the frames' predicted ground
(:mod:`sevnav.costmap.horizon`; on a sequence, the median of the first 5 confident frames, then
held); with no evidence the default 5° is used. The JSON's ``parameters.camera.source`` and the
panel say which.

Writes into ``--out`` (default: beside each input) ``<name>_plan.png`` and ``<name>_plan.json``
per frame, also when no path is found, where ``<name>`` is an image's stem or
``<video stem>_<index:06d>``; ``--nav2`` adds map_server files ``<name>_costmap.yaml`` + ``.png``
(scale mode, graded costs kept). More than one frame adds ``summary.csv`` (one row per processed
frame, in ``--out`` or the first frame's folder); ``--video-out FILE.mp4`` (H.264; or
``.webm``, VP9) writes the panels as a video a browser plays. One summary line per frame goes
to stdout, logs and progress to stderr.
Exit 0 every frame solved, 1 some frame without a path (all files still written), 2 bad input or
a failing environment (one line on stderr), 3 an internal error (``-v`` shows the traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sevnav.cli.backend_option import backend_from_args
from sevnav.cli.errors import (
    EXIT_NO_PATH,
    EXIT_OK,
    run_guarded,
    setup_logging,
    setup_output,
)
from sevnav.cli.plan_arguments import build_parser, resolve_inputs
from sevnav.cli.plan_settings import PlanSettings, parameters, settings_from_args
from sevnav.costmap.grid import DEFAULT_GRID

__all__ = ["main"]

PROG = "plan-from-image"
RESOLUTION, X_RANGE, Y_RANGE = DEFAULT_GRID.resolution, DEFAULT_GRID.x_range, DEFAULT_GRID.y_range
GRID = {"resolution": RESOLUTION, "x_range": X_RANGE, "y_range": Y_RANGE}
START = (0.0, 0.0)
DEFAULT_CAMERA = {"hfov_deg": 60.0, "height": 1.2, "pitch_deg": 5.0}

LONG_RUN_S = 60.0
"""A sequence whose planning alone takes at least this long [s] is announced up front."""

_log = logging.getLogger(__name__)


def _parser() -> argparse.ArgumentParser:
    return build_parser(PROG, __doc__.splitlines()[0])


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit code (0 solved, 1 a frame unsolved, 2 bad input, 3 bug)."""
    setup_output()
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        resolve_inputs(parser, args)  # --demo: the bundled frame and camera, outputs into .
    except SystemExit as exc:  # --help (0) or a one-line usage error (2)
        return int(exc.code or 0)
    setup_logging(args.verbose)
    return run_guarded(PROG, lambda: _run_locked(args), verbose=args.verbose)


def _run_locked(args: argparse.Namespace) -> int:
    """:func:`run` holding ``--out``'s lock: a second run there exits 2 naming the first."""
    from sevnav.cli.plan_outputs import lock_outputs

    with contextlib.ExitStack() as held:  # taken once the options are checked
        return run(args, checked=lambda: held.enter_context(lock_outputs(args.out)))


def run(args: argparse.Namespace, *, checked: Callable[[], object] | None = None) -> int:
    """The command behind :func:`main` (raises on bad input; see ``run_guarded``).

    ``checked`` is called once the options, inputs and model are checked, before anything is
    written.
    """
    t_start = time.perf_counter()
    settings = settings_from_args(args, grid=(X_RANGE, Y_RANGE))

    from sevnav.cli.camera_setups import CameraSetups
    from sevnav.cli.frame_sources import check_output_names, expand_inputs
    from sevnav.cli.panel_video import PanelVideo, panel_fps

    sources = expand_inputs(args.inputs, args.every)
    check_output_names(sources, args.out)
    estimate = args.pitch == "auto" or (args.pitch is None and args.camera is None)
    setups = CameraSetups(
        args.camera,
        height=args.height,
        pitch_deg=None if estimate else args.pitch,
        default=DEFAULT_CAMERA,
        grid=(RESOLUTION, X_RANGE, Y_RANGE),
        cost_model=settings.cost_model,
        rectified=args.rectified,
        estimate=estimate,
        sequence=len(sources) > 1 or sources[0].video,
    )
    video = None
    if args.video_out is not None:
        video = PanelVideo(args.video_out, panel_fps(sources, args.every))

    from sevnav.perception import Segmenter
    from sevnav.perception.runtime import configure_runtime

    if len(sources) > 1 or sources[0].video:
        # One torch thread: the other core renders and writes the previous frame (measured
        # faster than two torch threads competing with the writer; benchmarks/bench_sequence.py).
        configure_runtime(threads=1)
    else:
        configure_runtime()  # the one documented runtime setup
    t = time.perf_counter()
    segmenter = Segmenter.load(args.weights, backend=backend_from_args(args))
    load_s = time.perf_counter() - t
    if checked is not None:
        checked()
    startup_s = time.perf_counter() - t_start
    try:
        rows, unsolved = _plan_frames(
            args, settings, sources, setups, segmenter, video, (load_s, startup_s)
        )
    except BaseException:
        if video is not None:
            video.discard()
        raise
    try:  # the summary first: a video that cannot be finished (a full disk) loses nothing else
        if len(rows) > 1:
            from sevnav.cli.plan_outputs import write_summary

            folder = args.out if args.out is not None else sources[0].path.parent
            write_summary(folder / "summary.csv", rows)
            print(f"{len(rows)} frames, {len(rows) - unsolved} solved -> {folder / 'summary.csv'}")
    finally:
        if video is not None and video.close() is not None:
            print(f"{video.frames} panels -> {video.path}")
    return EXIT_OK if unsolved == 0 else EXIT_NO_PATH


def _plan_frames(
    args: argparse.Namespace,
    settings: PlanSettings,
    sources: list[Any],
    setups: Any,
    segmenter: Any,
    video: Any,
    startup: tuple[float, float],
) -> tuple[list[dict[str, Any]], int]:
    """Plan every frame and write its files; returns the summary rows and the unsolved count.

    Frames are planned here and rendered and written on the writer's thread, in order. The
    first frame's timings also hold ``load_model_s``, and its ``total_s`` the start-up
    (option checks, camera, model load) before it.
    """
    from tqdm import tqdm

    from sevnav.cli.frame_sources import FrameReader
    from sevnav.cli.plan_outputs import FrameWriter, WriteJob
    from sevnav.errors import InputError
    from sevnav.pipeline import plan_from_frame
    from sevnav.stream import predict_ahead

    load_s, startup_s = startup
    counts = [source.expected_count() for source in sources]
    total = None if None in counts else sum(c for c in counts if c is not None)
    bar = tqdm(total=total, desc=PROG, unit="frame", file=sys.stderr, disable=total == 1 or None)
    options = settings.options
    if total is not None and options.planner != "grid" and total * options.time_limit >= LONG_RUN_S:
        # an OMPL planner plans for its whole budget: that, not reading, bounds the frame rate
        _log.info(
            "%d frames: at least %.0f min with %s's %g s budget per frame; --planner grid or a "
            "lower --time-limit is faster",
            total,
            total * options.time_limit / 60,
            options.planner,
            options.time_limit,
        )

    def report(job: WriteJob, record: dict[str, Any]) -> None:
        png = Path(record["outputs"]["png"])
        print(_summary(job.frame.source, job.frame.name, job.result, png), flush=True)
        bar.update(1)

    writer = FrameWriter(
        out=args.out,
        planner=settings.options.planner,
        nav2=args.nav2,
        parameters=parameters(args, settings, segmenter, grid=GRID),
        start=START,
        video=video,
        report=report,
    )
    reader = FrameReader(sources)  # in a sequence, a damaged frame is skipped and counted
    frames = iter(reader)
    first = True
    try:
        for frame, prediction, read_s, perception_s in predict_ahead(
            frames,
            segmenter,
            settings.sampling.samples,
            lambda read: setups.prepare(read.image.shape[:2]),
        ):
            timings = {"read_s": read_s}
            if first:
                timings.update(load_model_s=load_s, startup_s=startup_s)
                first = False
            setups.observe(prediction.levels, prediction.probs)  # the pitch, when estimated
            setup = setups(frame.image.shape[:2])
            result = plan_from_frame(
                frame.image,
                setup.camera,
                segmenter,
                goal=None if args.goal is None else tuple(args.goal),
                options=settings.options,
                robot_radius=settings.robot_radius,
                cost_model=settings.cost_model,
                sampling=settings.sampling,
                projector=setup.projector,
                start=START,
                prediction=prediction,
            )
            if result.failure is not None:
                _log.info("%s: no path: %s", frame.name, result.failure)
            timings.update(result.timings, perception_s=perception_s)
            writer.submit(WriteJob(frame, setup.camera, setup.camera_info, result, timings))
    finally:
        writer.close()  # the frames before an error keep their files
        bar.close()
    skipped = reader.report()
    if skipped is not None:
        if not writer.rows:
            raise InputError(f"no input could be read: {skipped}")
        _log.warning("%s", skipped)
    return writer.rows, writer.unsolved


def _summary(source: Path, name: str, result: Any, png: Path) -> str:
    label = str(source) if name == source.stem else f"{source} [{name}]"
    path, goal = result.path, result.goal
    if path is None:
        return f"{label}: no path ({result.status}) -> {png}"
    return (
        f"{label}: solved with {path.planner}, goal ({goal[0]:.1f}, {goal[1]:.1f}) m, "
        f"J {path.cost:.3f} m, length {path.length:.2f} m, "
        f"impossible {path.level_shares['impossible']:.0%}, unknown {path.unknown_share:.0%}, "
        f"plan {path.solve_time:.2f} s -> {png}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
