"""Evaluating a Segmenter on a labelled dataset: the paper's metrics at each frame's own size.

Every frame is segmented at the model's input size and the prediction resized back to the frame
(``Segmenter.predict``); the metrics compare it with the ground-truth levels at the frame's
size, void pixels excluded, summed per pixel over the whole dataset, as
the paper did. Rw and Pw weigh pixels with the LW map of the ground truth normalised
to (0.1, 1), as the paper's evaluation did.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

from tqdm import tqdm

from sevnav.errors import InputError
from sevnav.perception.datasets import Frame
from sevnav.perception.loss_weights import EVAL_RANGE, loss_weight_map
from sevnav.perception.metrics import DriveabilityMetrics

if TYPE_CHECKING:
    from sevnav.perception.segmenter import Driveability, Segmenter

__all__ = ["METRIC_KEYS", "evaluate", "iter_predictions"]

METRIC_KEYS = ("R", "Rw", "P", "Pw", "MS", "RMSE", "n_images", "n_pixels")
"""Keys of :func:`evaluate`'s result, in the order they are reported."""


def iter_predictions(
    segmenter: Segmenter,
    frames: Sequence[Frame],
    *,
    limit: int | None = None,
    batch_size: int = 8,
    progress: bool = True,
    desc: str = "predict",
) -> Iterator[tuple[Frame, Driveability]]:
    """Segment frames in batches, in order, with a progress bar on stderr.

    Args:
        segmenter: The model wrapped for inference (anything with ``predict_batch``).
        frames: Labelled frames (``open_dataset``'s result or a list).
        limit: Use only the first ``limit`` frames (None: all).
        batch_size: Frames read and segmented together.
        progress: Show a tqdm bar on stderr.
        desc: Label of the bar.

    Yields:
        ``(frame, driveability)`` with the prediction at the frame's size.

    Raises:
        ValueError: ``limit`` or ``batch_size`` below 1.
    """
    if limit is not None and limit < 1:
        raise InputError(f"limit must be >= 1 or None, got {limit}")
    if batch_size < 1:
        raise InputError(f"batch_size must be >= 1, got {batch_size}")
    n = len(frames) if limit is None else min(limit, len(frames))
    with tqdm(total=n, desc=desc, unit="frame", file=sys.stderr, disable=not progress) as bar:
        for start in range(0, n, batch_size):
            chunk = [frames[i] for i in range(start, min(start + batch_size, n))]
            yield from zip(chunk, segmenter.predict_batch([f.image for f in chunk]), strict=True)
            bar.update(len(chunk))


def evaluate(
    segmenter: Segmenter,
    frames: Sequence[Frame],
    *,
    limit: int | None = None,
    batch_size: int = 8,
    progress: bool = True,
    desc: str = "evaluate",
    on_prediction: Callable[[Frame, Driveability], None] | None = None,
) -> dict[str, float | int]:
    """The paper's driveability metrics of ``segmenter`` over ``frames``.

    Args:
        segmenter: The model wrapped for inference.
        frames: Labelled frames; ``levels`` 0 (void) are excluded.
        limit: Evaluate only the first ``limit`` frames (None: all).
        batch_size: Frames segmented together.
        progress: Show a tqdm bar on stderr.
        desc: Label of the bar.
        on_prediction: Called with ``(frame, prediction)`` for every frame, in order (e.g. to
            accumulate metrics that need more than pixels, such as the grid metrics composed
            above perception).

    Returns:
        ``{"R", "Rw", "P", "Pw", "MS", "RMSE", "n_images", "n_pixels"}``: R, Rw, P, Pw, MS as
        fractions in [0, 1], RMSE in rank units, NaN where a ratio has no pixel to count
        (e.g. P when nothing is predicted preferable), the counts as ints.

    Raises:
        ValueError: Bad ``limit`` / ``batch_size``, or frames the segmenter rejects.
    """
    metrics = DriveabilityMetrics()
    for frame, pred in iter_predictions(
        segmenter, frames, limit=limit, batch_size=batch_size, progress=progress, desc=desc
    ):
        weights = loss_weight_map(frame.levels, EVAL_RANGE)
        metrics.update(pred.levels, frame.levels, weights=weights)
        if on_prediction is not None:
            on_prediction(frame, pred)
    result = metrics.compute()
    return {key: result[key] for key in METRIC_KEYS}
