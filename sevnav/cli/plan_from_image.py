"""``plan-from-image``: one camera frame in, a severity-aware plan out.

Stages: read the frame → ``Segmenter`` (driveability per pixel) → ``GroundProjector``
(bird's-eye costmap, 0.1 m cells, x ∈ [0, 20) m, y ∈ [-10, 10) m) → ``planning.plan`` from
the robot at (0, 0) to ``--goal`` or the default goal (``sevnav.planning.goal``) → files.

Frames larger than 2048 px on their longer side are shrunk while they are decoded
(``sevnav.perception.image_files``: JPEG at 1/2–1/8 by the decoder itself); frames that would
decode to more than 100 MP are refused (exit 2). The camera follows the frame's size.

Camera: ``--camera FILE`` is a sevnav camera YAML (intrinsics + mounting) or a ROS camera_info
YAML plus ``--height``/``--pitch``; it is rescaled to the frame's size. Without it the camera is
``CameraModel.from_fov((h, w), hfov_deg=60, height=1.2, pitch_deg=5)`` at the frame's own size
(``--height``/``--pitch`` override the mounting).

Writes ``<stem>_plan.png`` and ``<stem>_plan.json`` (atomically) into ``--out`` (default: beside
the frame), also when no path is found; ``--nav2`` adds map_server files
``<stem>_costmap.yaml`` + ``.png`` (scale mode, graded costs kept). One summary line goes to
stdout, logs to stderr. Exit 0 solved, 1 no path, 2 bad input or a failing environment (one line
on stderr), 3 an internal error (``-v`` shows the traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from sevnav.cli.errors import (
    EXIT_BAD_INPUT,
    EXIT_NO_PATH,
    EXIT_OK,
    run_guarded,
    setup_logging,
    setup_output,
)

__all__ = ["main"]

PROG = "plan-from-image"
DEFAULT_PLANNER = "bitstar"  # best median J at 0.1-0.5 s in benchmarks/bench_planning.py
GRID = {"resolution": 0.1, "x_range": (0.0, 20.0), "y_range": (-10.0, 10.0)}
START = (0.0, 0.0)
DEFAULT_CAMERA = {"hfov_deg": 60.0, "height": 1.2, "pitch_deg": 5.0}

_log = logging.getLogger(__name__)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), exit code 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("frame", type=Path, help="camera image (PNG, JPEG, ...)")
    p.add_argument("--weights", type=Path, help="model file (default: the bundled model)")
    p.add_argument("--camera", type=Path, help="sevnav camera YAML or ROS camera_info YAML")
    p.add_argument("--height", type=float, help="camera height above the ground [m]")
    p.add_argument("--pitch", type=float, help="camera pitch [deg], positive looks down")
    p.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), help="goal [m], base frame")
    p.add_argument("--planner", default=DEFAULT_PLANNER, help=f"default {DEFAULT_PLANNER}")
    p.add_argument("--space", default="r2", help="r2, se2, dubins or reeds_shepp")
    p.add_argument("--turning-radius", type=float, help="[m], for dubins and reeds_shepp")
    p.add_argument("--robot-radius", type=float, help="[m]: plan on the inflated costmap")
    p.add_argument("--time-limit", type=float, default=0.25, help="planner budget [s], at most 60")
    p.add_argument("--seed", type=int, default=0, help="OMPL random seed")
    p.add_argument("--out", type=Path, help="output folder (default: beside the frame)")
    p.add_argument("--nav2", action="store_true", help="also write Nav2 map_server files")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit code (0 solved, 1 no path, 2 bad input, 3 a bug)."""
    setup_output()
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a one-line usage error (2)
        return int(exc.code or 0)
    setup_logging(args.verbose)
    return run_guarded(PROG, lambda: run(args), verbose=args.verbose)


def _check_args(args: argparse.Namespace) -> None:
    from sevnav.errors import InputError
    from sevnav.planning import MAX_SEED, MAX_TIME_LIMIT, PLANNERS, SPACES

    if args.planner not in PLANNERS:
        raise ValueError(f"unknown planner {args.planner!r}; valid names: {', '.join(PLANNERS)}")
    if args.space not in SPACES:
        raise ValueError(f"unknown space {args.space!r}; valid spaces: {', '.join(SPACES)}")
    if not 0 < args.time_limit <= MAX_TIME_LIMIT:
        raise InputError(
            f"--time-limit must be a positive number of seconds, at most {MAX_TIME_LIMIT:g}, "
            f"got {args.time_limit}"
        )
    if not 0 <= args.seed <= MAX_SEED:
        raise InputError(f"--seed must be an integer in [0, {MAX_SEED}], got {args.seed}")
    if args.goal is not None:
        (x0, x1), (y0, y1) = GRID["x_range"], GRID["y_range"]
        x, y = args.goal
        if not (x0 <= x < x1 and y0 <= y < y1):
            raise ValueError(
                f"goal ({x:g}, {y:g}) m lies outside the map x ∈ [{x0:g}, {x1:g}), "
                f"y ∈ [{y0:g}, {y1:g}) m"
            )
    if not args.frame.is_file():
        raise FileNotFoundError(f"frame not found: {args.frame}")
    out = args.out if args.out is not None else args.frame.parent
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {out}")


def _read_frame(path: Path) -> np.ndarray:
    from sevnav.perception.image_files import read_frame

    return read_frame(path)  # longer side at most MAX_FRAME_SIDE px, shrunk while decoding


def _camera(args: argparse.Namespace, size: tuple[int, int]) -> tuple[Any, dict[str, Any]]:
    from sevnav.costmap import CameraModel

    mounting = {}
    if args.height is not None:
        mounting["height"] = args.height
    if args.pitch is not None:
        mounting["pitch_deg"] = args.pitch
    if args.camera is None:
        params = {**DEFAULT_CAMERA, **mounting}
        camera = CameraModel.from_fov(size, **params)
        source = {"source": "default from_fov", **params}
    else:
        camera = CameraModel.load(args.camera, **mounting).scaled_to(size)
        source = {"source": str(args.camera), **mounting}
    info = {
        **source,
        "image_size": list(camera.image_size),
        "K": camera.K.tolist(),
        "distortion": list(camera.distortion),
        "base_from_camera": camera.base_from_camera.tolist(),
    }
    return camera, info


def _write_atomic(path: Path, data: bytes) -> None:
    from sevnav.files import write_atomic

    write_atomic(path, data)  # a unique temporary name, removed on failure


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def run(args: argparse.Namespace) -> int:
    """The command behind :func:`main` (raises on bad input; see ``run_guarded``)."""
    t_total = time.perf_counter()
    _check_args(args)
    timings: dict[str, float] = {}

    def lap(name: str, t0: float) -> float:
        timings[name] = time.perf_counter() - t0
        return time.perf_counter()

    t = time.perf_counter()
    image = _read_frame(args.frame)
    camera, camera_info = _camera(args, image.shape[:2])
    t = lap("read_s", t)

    from sevnav.perception import Segmenter

    segmenter = Segmenter.load(args.weights)
    t = lap("load_model_s", t)
    drive = segmenter.predict(image)
    t = lap("perception_s", t)

    from sevnav.costmap import GroundProjector

    projector = GroundProjector(camera, **GRID)
    costmap = projector.costmap(drive.probs)
    t = lap("projection_s", t)

    from sevnav.planning import NoPathFound, default_goal, plan

    weights = {"length_weight": 0.1, "unknown_cost": 1.0}
    goal, path, status = None if args.goal is None else tuple(args.goal), None, "Exact solution"
    try:
        if goal is None:
            goal = default_goal(costmap, START, **weights)
        t = lap("goal_s", t)
        path = plan(
            costmap,
            START,
            goal,
            planner=args.planner,
            space=args.space,
            time_limit=args.time_limit,
            seed=args.seed,
            turning_radius=args.turning_radius,
            robot_radius=args.robot_radius,
            **weights,
        )
    except NoPathFound as exc:
        status = exc.status
        _log.info("no path: %s", exc)
    t = lap("planning_s", t)

    files = _write_outputs(args, image, drive.levels, camera, costmap, goal, path, status)
    t = lap("write_s", t)
    timings["total_s"] = time.perf_counter() - t_total
    record = {
        "frame": str(args.frame),
        "solved": path is not None,
        "status": status,
        "path": None if path is None else path.to_dict(),
        "goal_m": None if goal is None else list(goal),
        "start_m": list(START),
        "timings_s": timings,
        "parameters": {
            "planner": args.planner,
            "space": args.space,
            "time_limit_s": args.time_limit,
            "seed": args.seed,
            "turning_radius_m": args.turning_radius,
            "robot_radius_m": args.robot_radius,
            **weights,
            "goal_rule": "given" if args.goal is not None else "sevnav.planning.default_goal",
            "weights": "bundled" if args.weights is None else str(args.weights),
            "model_input_size": list(segmenter.input_size),
            "camera": camera_info,
            "grid": {k: list(v) if isinstance(v, tuple) else v for k, v in GRID.items()},
        },
        "costmap": {
            "shape": list(costmap.shape),
            "known_share": float(costmap.known.mean()),
            "lethal_share": float(costmap.lethal.mean()),
        },
        "outputs": {k: str(v) for k, v in files.items()},
    }
    text = json.dumps(_json_safe(record), indent=2, allow_nan=False)
    _write_atomic(files["json"], text.encode())
    print(_summary(args.frame, path, status, goal, files["png"]))
    return EXIT_OK if path is not None else EXIT_NO_PATH


def _write_outputs(
    args: argparse.Namespace,
    image: np.ndarray,
    levels: np.ndarray,
    camera: Any,
    costmap: Any,
    goal: tuple[float, float] | None,
    path: Any,
    status: str,
) -> dict[str, Path]:
    """Write the picture (and the Nav2 files) atomically; return every output's path."""
    import cv2

    from sevnav.cli.viz import draw_plan

    out = args.out if args.out is not None else args.frame.parent
    out.mkdir(parents=True, exist_ok=True)
    stem = args.frame.stem
    files = {"png": out / f"{stem}_plan.png", "json": out / f"{stem}_plan.json"}
    caption = (
        f"{args.planner}: J = {path.cost:.2f} m, length {path.length:.1f} m"
        if path is not None
        else f"{args.planner}: no path ({status})"
    )
    picture = draw_plan(
        image,
        levels,
        camera,
        costmap,
        start=START,
        goal=goal,
        waypoints=None if path is None else path.waypoints,
        caption=caption,
    )
    ok, png = cv2.imencode(".png", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("OpenCV could not encode the plan picture as PNG")
    _write_atomic(files["png"], png.tobytes())
    if args.nav2:
        from sevnav.costmap.map_server import save_map_server

        files["nav2_yaml"] = save_map_server(costmap, out / f"{stem}_costmap.yaml", mode="scale")
    return files


def _summary(frame: Path, path: Any, status: str, goal: Any, png: Path) -> str:
    if path is None:
        return f"{frame}: no path ({status}) -> {png}"
    return (
        f"{frame}: solved with {path.planner}, goal ({goal[0]:.1f}, {goal[1]:.1f}) m, "
        f"J {path.cost:.3f} m, length {path.length:.2f} m, "
        f"impossible {path.level_shares['impossible']:.0%}, unknown {path.unknown_share:.0%}, "
        f"plan {path.solve_time:.2f} s -> {png}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
