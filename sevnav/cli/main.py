"""``sevnav`` command: ``train``, ``evaluate``, ``predict``, ``calibrate``, ``benchmark``, ``bag``.

``ros2`` too. Each subcommand lives in its own module ``sevnav.cli.<name>_command`` that defines
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when used.
"""

from __future__ import annotations

import importlib
import os
import sys

from sevnav.cli.errors import (
    EXIT_BAD_INPUT,
    OneLineParser,
    run_guarded,
    setup_logging,
    setup_output,
)

__all__ = ["main"]

MODEL_COMMANDS = ("evaluate", "predict", "calibrate")
"""Subcommands that always run the model (``benchmark`` does with ``--perception model``)."""

SUBCOMMANDS = {
    "train": "train the driveability SegNet (stages, datasets, resume; runs under torchrun)",
    "evaluate": "evaluate a model on a labelled dataset (R, Rw, P, Pw, MS, RMSE)",
    "predict": "write per-frame level maps and expected driveability",
    "calibrate": "fit a model file's softmax temperature on held-out labelled frames",
    "benchmark": "benchmark planners on a labelled dataset with the replay environment",
    "bag": "ROS bag in (camera, CameraInfo, TF, odometry); costmaps, plans, overlays out",
    "export": "write a model file as ONNX for the onnxruntime backend (the default)",
    "ros2": "ROS 2 live: the node (run) and a bag player (play); the optional extra ros2",
}


def _load(name: str):  # noqa: ANN202 - returns a module
    try:
        return importlib.import_module(f"sevnav.cli.{name}_command")
    except ModuleNotFoundError as exc:
        if exc.name == f"sevnav.cli.{name}_command":
            return None
        raise


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run one subcommand; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    setup_output()
    parser = OneLineParser(prog="sevnav", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    common = OneLineParser(add_help=False)
    common.add_argument(
        "-v", "--verbose", action="store_true", help="debug logging, library messages, tracebacks"
    )
    name = argv[0] if argv and argv[0] in SUBCOMMANDS else None
    for cmd, help_text in SUBCOMMANDS.items():
        p = sub.add_parser(cmd, help=help_text, description=help_text, parents=[common])
        if cmd == name:
            if cmd == "train":
                # Training shares the CPU with its data-loader processes by design: spinning
                # OpenMP threads made steps 2.5× slower there (docs/training.md). Must be set
                # before torch is imported; inference commands get configure_runtime's short
                # spin instead (PASSIVE made the idle forward 3× slower there).
                os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
            module = _load(cmd)
            if module is None:
                print(f"sevnav {cmd}: not available yet", file=sys.stderr)
                return EXIT_BAD_INPUT
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a one-line error (OneLineParser: 2)
        return int(exc.code or 0) and EXIT_BAD_INPUT
    setup_logging(args.verbose)
    if args.command in MODEL_COMMANDS or getattr(args, "perception", None) == "model":
        from sevnav.perception.runtime import configure_runtime

        configure_runtime()  # the one runtime call, before the command imports torch
    return run_guarded(f"sevnav {args.command}", lambda: args._run(args), verbose=args.verbose)


if __name__ == "__main__":
    raise SystemExit(main())
