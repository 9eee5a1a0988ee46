"""``plan-from-image``'s command line: the options and how each is read.

:func:`build_parser` is the whole parser; :mod:`sevnav.cli.plan_from_image` runs it and
:mod:`sevnav.cli.plan_settings` turns the parsed options into the library's values.
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

from sevnav.cli.backend_option import add_backend_argument
from sevnav.cli.cost_model_option import add_cost_model_arguments
from sevnav.cli.errors import OneLineParser
from sevnav.cli.sampling import add_sampling_arguments

__all__ = ["DEMO_CAMERA", "DEMO_FRAME", "build_parser", "resolve_inputs"]

_DEMO = resources.files("sevnav.cli").joinpath("demo")
DEMO_FRAME = Path(str(_DEMO.joinpath("demo_frame.png")))
"""The demo frame shipped in the package (a copy of ``examples/demo_frame.png``)."""
DEMO_CAMERA = Path(str(_DEMO.joinpath("demo_camera.yaml")))
"""Its camera (a copy of ``examples/demo_camera.yaml``)."""


def build_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The parser of ``plan-from-image``: one-line errors, exit code 2."""
    from sevnav.planning import DEFAULT_PLANNER, DEFAULT_TIME_LIMIT

    p = OneLineParser(prog=prog, description=description)
    p.add_argument(
        "inputs", type=Path, nargs="*", metavar="INPUT", help="image files, folders, videos"
    )
    p.add_argument(
        "--demo",
        action="store_true",
        help="plan on the bundled demo frame and camera; outputs into --out (default: .)",
    )
    p.add_argument("--weights", type=Path, help="model file (default: the bundled model)")
    add_backend_argument(p)
    p.add_argument("--camera", type=Path, help="sevnav camera YAML or ROS camera_info YAML")
    p.add_argument("--height", type=float, help="camera height above the ground [m]")
    p.add_argument(
        "--pitch",
        type=_pitch,
        help="camera pitch [deg], positive looks down, or 'auto': estimated from the frames "
        "(the default without --camera)",
    )
    p.add_argument(
        "--rectified",
        action="store_true",
        help="frames are rectified: use the camera_info's projection_matrix, no distortion",
    )
    p.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), help="goal [m], base frame")
    p.add_argument("--planner", default=DEFAULT_PLANNER, help=f"default {DEFAULT_PLANNER}")
    p.add_argument("--space", default="r2", help="r2, se2, dubins or reeds_shepp")
    p.add_argument("--turning-radius", type=float, help="[m], for dubins and reeds_shepp")
    p.add_argument("--robot-radius", type=float, help="[m]: plan on the inflated costmap")
    add_sampling_arguments(p)
    p.add_argument("--no-smooth", action="store_true", help="keep the planner's raw path")
    add_cost_model_arguments(p)
    p.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT,
        help=f"planner budget [s], at most 60 (default {DEFAULT_TIME_LIMIT:g})",
    )
    p.add_argument("--seed", type=int, default=0, help="OMPL random seed")
    p.add_argument("--every", type=int, default=1, help="frames 0, N, 2N, ... of videos/folders")
    p.add_argument("--out", type=Path, help="output folder (default: beside each input)")
    p.add_argument("--nav2", action="store_true", help="also write Nav2 map_server files")
    p.add_argument(
        "--video-out", type=Path, help="also write the panels as a .mp4 (H.264) or .webm (VP9)"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def resolve_inputs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Check INPUT against ``--demo`` and fill in the demo's frame, camera and output folder.

    ``--demo`` plans on the package's own frame and camera (what the README's first command
    does from a source checkout) and writes into ``--out`` or the current folder, never into
    the installed package.

    Raises:
        SystemExit: Exit code 2 with one line: no INPUT without ``--demo``, or ``--demo`` with
            INPUT or ``--camera``.
    """
    if not args.demo:
        if not args.inputs:
            parser.error("the following arguments are required: INPUT (or --demo)")
        return
    if args.inputs or args.camera is not None:
        parser.error("--demo plans on the bundled frame and camera: give no INPUT or --camera")
    args.inputs, args.camera = [DEMO_FRAME], DEMO_CAMERA
    if args.out is None:
        args.out = Path.cwd()


def _pitch(text: str) -> float | str:
    """``--pitch``: a number [deg] or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a pitch in degrees or 'auto', got {text!r}"
        ) from None
