"""Perception: driveability segmentation (SORD + loss-weighted SegNet) and dataset readers.

The only subpackage that imports torch — and only when torch runs a model: ``open_dataset`` and
``Frame`` are torch-free, ``Segmenter`` and ``Driveability`` are loaded lazily on first access,
and the default inference backend, ONNX Runtime (``onnx_backend``), imports no torch at all.

Inference: ``segmenter`` on one of two backends, ``onnx_backend`` (the default; files written by
``onnx_export``, ``sevnav export``) and ``torch_backend`` (``model``, ``checkpoint``, with
``runtime`` and ``mc_dropout``; MC dropout, calibration and training run on torch);
evaluation: ``metrics``, ``loss_weights``, ``evaluation``, ``calibration``; training, which
nothing of the inference path imports: the :mod:`sevnav.perception.training` subpackage.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sevnav.perception.datasets import Frame, open_dataset

if TYPE_CHECKING:
    from sevnav.perception.segmenter import Driveability, Segmenter

__all__ = ["Driveability", "Frame", "Segmenter", "open_dataset"]

_LAZY = {"Segmenter", "Driveability"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from sevnav.perception import segmenter

        return getattr(segmenter, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
