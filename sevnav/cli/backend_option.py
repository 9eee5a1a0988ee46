"""``--backend onnxruntime|torch``: which runtime runs the model, for every model command.

The default (no ``--backend``) is ONNX Runtime for the bundled model and ``.onnx`` files, and
torch for a sevnav ``.pt`` model file (``--weights``), a CUDA ``--device``, and MC dropout
(``--samples N > 1``), which only torch runs. ``--backend onnxruntime`` with ``--samples N > 1``
is refused (exit 2, one line) rather than silently run on torch. ``sevnav train`` and
``sevnav calibrate`` always use torch and have no ``--backend``.
"""

from __future__ import annotations

import argparse

from sevnav.errors import InputError

__all__ = ["BACKEND_CHOICES", "add_backend_argument", "backend_from_args"]

BACKEND_CHOICES = ("onnxruntime", "torch")
"""As ``sevnav.perception.segmenter.BACKENDS`` (spelled here so parsing imports no model code)."""


def add_backend_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--backend`` (default unset: see the module docstring) to ``parser``."""
    parser.add_argument(
        "--backend",
        choices=BACKEND_CHOICES,
        default=None,
        help="inference runtime (default: onnxruntime; torch for a .pt --weights file, "
        "a CUDA device or --samples N > 1)",
    )


def backend_from_args(args: argparse.Namespace) -> str | None:
    """The backend to pass to ``Segmenter.load``: ``--backend``, or torch for MC dropout.

    Returns:
        ``"onnxruntime"``, ``"torch"``, or None (``Segmenter.load`` picks by the file).

    Raises:
        InputError: ``--backend onnxruntime`` with ``--samples N > 1``.
    """
    backend = getattr(args, "backend", None)
    samples = getattr(args, "samples", 1) or 1
    if samples > 1:
        if backend == "onnxruntime":
            raise InputError(
                f"--samples {samples} (MC dropout) runs on torch only: "
                "use --backend torch or leave --backend out"
            )
        return "torch"
    return backend
