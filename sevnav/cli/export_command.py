r"""``sevnav export``: write a model file as ONNX for the onnxruntime backend.

Example::

    sevnav export --weights runs/lw/best.pt --out best.onnx
    plan-from-image frame.png --weights best.onnx

The file (opset 17) carries the model's input size, input channels, calibrated temperature and
sevnav's version in its metadata; :mod:`sevnav.perception.onnx_export` describes the graph.
Needs the ``onnx`` package (``pip install 'sevnav[export]'``); running the file needs only
``onnxruntime``. Prints the path written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sevnav.cli.errors import EXIT_OK
from sevnav.errors import InputError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``export`` options to ``parser``."""
    parser.add_argument(
        "--weights", type=Path, default=None, metavar="FILE",
        help="sevnav .pt model file (default: the bundled model)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, required=True, metavar="FILE", help="ONNX file")


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav export`` with parsed arguments; returns the exit code."""
    if args.out.suffix.lower() != ".onnx":
        raise InputError(f"--out must name a .onnx file, got {args.out}")
    if args.weights is not None and args.weights.resolve() == args.out.resolve():
        raise InputError(f"--out {args.out} would overwrite --weights")
    try:
        import onnx  # noqa: F401 - checked here for a one-line message
    except ModuleNotFoundError:
        raise InputError(
            "sevnav export needs the onnx package: pip install 'sevnav[export]'"
        ) from None
    from sevnav.perception.onnx_export import export_model_file

    print(export_model_file(args.weights, args.out))
    return EXIT_OK
