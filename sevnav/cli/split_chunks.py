"""``evaluate`` and ``predict`` as chunks of frames on an executor (:mod:`sevnav.executors`).

A chunk is a list of frame indices into the split. Each worker builds its
:class:`SplitContext` once (the model, loaded from weights that reached it through the
executor, and the split, whose frames it reads from their paths); the chunk functions return
what the driver needs: :func:`evaluate_chunk` the chunk's metric sums (merged on the driver
exactly: integer counts, float sums up to rounding), :func:`predict_chunk` the chunk's
encoded outputs (written by the driver alone).
"""

from __future__ import annotations

import errno
import functools
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from sevnav.errors import InputError

if TYPE_CHECKING:
    from sevnav.executors import Executor, ShippedFile
    from sevnav.perception import Frame
    from sevnav.perception.metrics import DriveabilityMetrics
    from sevnav.perception.segmenter import Segmenter
    from sevnav.sim_env.grid_metrics import ProjectedGridMetrics

__all__ = [
    "PredictedFrame",
    "SplitContext",
    "SplitSetup",
    "evaluate_chunk",
    "predict_chunk",
    "run_chunks",
    "split_setup",
]


@dataclass
class SplitContext:
    """What a worker keeps for a run: the model, the frames, the dataset's name."""

    segmenter: Segmenter
    frames: Sequence[Frame]
    dataset: str
    per_class: bool
    grid: ProjectedGridMetrics | None = None  # evaluate: holds the projectors, built once


class SplitSetup:
    """Builds a worker's :class:`SplitContext` (picklable; see :mod:`sevnav.executors`).

    Args:
        frames: The split (or its hold-out), as the driver opened it; pickled, it holds paths.
        weights: The model file as the executor ships it, or None for the bundled model.
        backend: ``Segmenter.load``'s backend.
        device: Torch device.
        batch_size: Frames per forward pass.
        threads: Runtime threads of each worker (None: leave the runtime as it is).
        dataset: Dataset name (its default camera, for the grid metrics).
        per_class: Count the grid metrics per dataset class too.
        segmenter: The driver's loaded model, used in the driver's process (dropped when the
            setup is pickled for a worker).
    """

    def __init__(
        self,
        frames: Sequence[Frame],
        weights: ShippedFile | None,
        *,
        backend: str | None,
        device: str,
        batch_size: int,
        threads: int | None,
        dataset: str,
        per_class: bool = False,
        segmenter: Segmenter | None = None,
    ) -> None:
        self.frames, self.weights, self.backend, self.device = frames, weights, backend, device
        self.batch_size, self.threads, self.dataset = batch_size, threads, dataset
        self.per_class, self.segmenter = per_class, segmenter

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "segmenter": None}

    def __call__(self) -> SplitContext:
        """The context: the driver's model, or one loaded here (with the runtime's threads)."""
        from sevnav.perception import Segmenter
        from sevnav.perception.runtime import configure_runtime

        segmenter = self.segmenter
        if segmenter is None:
            if self.threads is not None:
                configure_runtime(self.threads)
            path = None if self.weights is None else self.weights.local_path()
            segmenter = Segmenter.load(path, backend=self.backend, device=self.device)
            segmenter.batch_size = self.batch_size
        return SplitContext(segmenter, self.frames, self.dataset, self.per_class)


def split_setup(
    args: Any,
    frames: Sequence[Frame],
    segmenter: Segmenter,
    executor: Executor,
    *,
    per_class: bool = False,
) -> SplitSetup:
    """The :class:`SplitSetup` of ``evaluate`` / ``predict``'s parsed options.

    The weights file is shipped by the executor (Ray: once per worker, through the object
    store); each worker process runs with its share of this machine's threads (Ray: one, as
    each task holds one CPU); the driver's own process reuses ``segmenter``.
    """
    import os

    from sevnav.cli.backend_option import backend_from_args

    weights = None if args.weights is None else executor.ship_file(args.weights)
    threads = 1 if executor.name == "ray" else max(1, len(os.sched_getaffinity(0)) // args.workers)
    return SplitSetup(
        frames,
        weights,
        backend=backend_from_args(args),
        device=args.device,
        batch_size=args.batch_size,
        threads=threads,
        dataset=args.dataset,
        per_class=per_class,
        segmenter=segmenter,
    )


def _predictions(ctx: SplitContext, indices: Sequence[int]) -> Iterator[tuple[Frame, Any]]:
    batch = max(1, int(getattr(ctx.segmenter, "batch_size", 8)))
    for start in range(0, len(indices), batch):
        frames = [ctx.frames[i] for i in indices[start : start + batch]]
        yield from zip(frames, ctx.segmenter.predict_batch([f.image for f in frames]), strict=True)


def evaluate_chunk(
    ctx: SplitContext, indices: list[int]
) -> tuple[DriveabilityMetrics, ProjectedGridMetrics]:
    """The pixel and grid metric sums of the frames ``indices`` (to merge on the driver)."""
    from sevnav.perception.loss_weights import EVAL_RANGE, loss_weight_map
    from sevnav.perception.metrics import DriveabilityMetrics
    from sevnav.sim_env.cameras import default_camera
    from sevnav.sim_env.grid_metrics import ProjectedGridMetrics

    if ctx.grid is None:
        ctx.grid = ProjectedGridMetrics(functools.partial(default_camera, ctx.dataset))
    pixel, grid = DriveabilityMetrics(), ctx.grid.empty_like()
    for frame, pred in _predictions(ctx, indices):
        pixel.update(pred.levels, frame.levels, weights=loss_weight_map(frame.levels, EVAL_RANGE))
        grid.update(frame.levels, pred.probs, frame.classes if ctx.per_class else None)
    return pixel, grid


@dataclass
class PredictedFrame:
    """One frame's ``predict`` outputs, encoded by the worker, written by the driver."""

    name: str
    levels_png: bytes  # (H, W) uint8 levels 1..3, PNG
    expected: np.ndarray  # (H, W) float32 expected driveability
    probs: np.ndarray  # (3, H, W) float32 probabilities


def predict_chunk(ctx: SplitContext, indices: list[int]) -> list[PredictedFrame]:
    """The outputs of the frames ``indices``, in order."""
    import cv2

    out = []
    for frame, pred in _predictions(ctx, indices):
        if "/" in frame.name or "\\" in frame.name:
            raise InputError(f"frame name {frame.name!r} must not contain a path separator")
        ok, png = cv2.imencode(".png", pred.levels)  # in memory: no name reaches OpenCV
        if not ok:
            raise OSError(errno.EIO, "OpenCV could not encode the level map", frame.name)
        expected = np.asarray(pred.expected, np.float32)
        out.append(PredictedFrame(frame.name, png.tobytes(), expected, pred.probs))
    return out


def run_chunks(
    executor: Executor,
    setup: SplitSetup,
    fn: Callable[[SplitContext, list[int]], Any],
    n_frames: int,
    chunk_size: int,
    *,
    progress: bool,
    desc: str,
) -> Iterator[Any]:
    """``fn``'s result of every chunk of ``range(n_frames)``, as they complete, with a bar."""
    from sevnav.executors import chunked

    chunks = chunked(list(range(n_frames)), chunk_size)
    with tqdm(
        total=n_frames, desc=desc, unit="frame", file=sys.stderr, disable=not progress
    ) as bar:
        for i, result in executor.map_chunks(setup, fn, chunks):
            yield result
            bar.update(len(chunks[i]))
