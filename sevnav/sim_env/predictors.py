"""Where the replay environment's predicted costmap comes from: oracle, model or cached files.

A predictor has one method, ``costmap(frame, projector, ground_truth) -> Costmap``
(:class:`Predictor`). Three implement it:

* :class:`OraclePredictor`: the ground-truth costmap itself, so the planner sees exactly what
  the scorer uses (a pure planner comparison; the grid planner's regret is 1 by construction);
* :class:`ModelPredictor`: a :class:`~sevnav.perception.Segmenter` predicts per-pixel
  probabilities from the image (torch is imported only when it loads one, lazily);
* :class:`CachedPredictor`: the probabilities ``sevnav predict`` wrote, one
  ``<name>_probs.npy`` per frame (``(3, H, W)`` float32, [impossible, possible, preferable],
  at the frame's size; :func:`save_probabilities`).

Model and cached predictors are both :class:`ProbabilityPredictor`: they differ only in where
the probabilities come from. Their costmaps come from the frame → plan pipeline
(:mod:`sevnav.pipeline`), not from a conversion of their own: the model predictor's costmap is
:func:`~sevnav.pipeline.costmap_from_frame` (what :func:`~sevnav.pipeline.plan_from_frame`
plans on, before inflation), the cached one's :func:`~sevnav.pipeline.costmap_from_probabilities`
(its projection step). So a frame gets the same costmap in model mode, in cached mode with the
same model's probabilities, and from ``plan_from_frame``: caution rule, camera, cost model and
lethal rule included.

``make_predictor("oracle" | "model" | "cached", ...)`` builds one from the shorthand that
``ReplayEnv(perception=...)`` and ``sevnav benchmark --perception`` take.
"""

from __future__ import annotations

import contextlib
import os
import zlib
from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.costmap import DEFAULT_SAMPLING, Costmap, GroundProjector, Sampling
from sevnav.errors import InputError
from sevnav.files import open_atomic
from sevnav.pipeline import costmap_from_frame, costmap_from_probabilities

__all__ = [
    "PERCEPTION_MODES",
    "CachedPredictor",
    "FrameLike",
    "ModelPredictor",
    "OraclePredictor",
    "Predictor",
    "ProbabilityPredictor",
    "make_predictor",
    "probabilities_path",
    "save_probabilities",
]

PERCEPTION_MODES = ("oracle", "model", "cached")


class FrameLike(Protocol):
    """What the environment needs of a frame (``sevnav.perception.Frame`` has it), read-only."""

    @property
    def image(self) -> NDArray[np.uint8]:
        """``(H, W, 3)`` uint8 RGB."""
        ...

    @property
    def levels(self) -> NDArray[np.uint8]:
        """``(H, W)`` uint8, 0 void, 1..3."""
        ...

    @property
    def name(self) -> str:
        """The frame's name."""
        ...


@runtime_checkable
class Predictor(Protocol):
    """Gives the costmap a planner sees for a frame."""

    def costmap(
        self, frame: FrameLike, projector: GroundProjector, ground_truth: Costmap
    ) -> Costmap:
        """The predicted costmap of ``frame`` on ``projector``'s grid.

        Args:
            frame: The frame (image, ground-truth levels, name).
            projector: The ground projector of the frame's image size.
            ground_truth: The ground-truth costmap of the frame on the same grid (what the
                scorer uses; the oracle returns it).
        """
        ...


class OraclePredictor:
    """The ground truth as the prediction: a check of the planners and the harness."""

    def costmap(
        self, frame: FrameLike, projector: GroundProjector, ground_truth: Costmap
    ) -> Costmap:
        """Returns ``ground_truth`` itself."""
        return ground_truth

    def __repr__(self) -> str:
        return "OraclePredictor()"


class ProbabilityPredictor(ABC):
    """A predictor of per-pixel probabilities, projected by the pipeline's projection step."""

    @abstractmethod
    def probabilities(self, frame: FrameLike) -> NDArray[np.float32]:
        """``(3, H, W)`` float32 probabilities [impossible, possible, preferable] of a frame."""

    def costmap(
        self, frame: FrameLike, projector: GroundProjector, ground_truth: Costmap
    ) -> Costmap:
        """:func:`~sevnav.pipeline.costmap_from_probabilities` of :meth:`probabilities`.

        The projector's cost model (level costs, lethal rule); the ground truth's frame.
        """
        return costmap_from_probabilities(
            self.probabilities(frame), projector, frame_id=ground_truth.frame_id
        )


class ModelPredictor(ProbabilityPredictor):
    """A segmentation model's probabilities.

    Args:
        segmenter: Anything with ``predict(image).probs`` ``(3, H, W)`` at the image's size,
            e.g. :class:`~sevnav.perception.Segmenter`.
        sampling: Forward passes and caution (:class:`~sevnav.costmap.Sampling`, the default
            of every entry point): one deterministic pass, or N Monte-Carlo dropout passes
            turned into cautious probabilities (:func:`sevnav.costmap.cautious_probs`), the
            dropout masks seeded by the frame's name so that a frame always gets the same
            costmap.
    """

    def __init__(self, segmenter: Any, sampling: Sampling = DEFAULT_SAMPLING) -> None:
        if not isinstance(sampling, Sampling):
            raise InputError(f"sampling must be a Sampling, got {type(sampling).__name__}")
        self.segmenter, self.sampling = segmenter, sampling

    @classmethod
    def load(
        cls,
        weights: str | os.PathLike[str] | None = None,
        sampling: Sampling = DEFAULT_SAMPLING,
        backend: str | None = None,
    ) -> ModelPredictor:
        """Load ``Segmenter.load(weights, backend=...)`` (None: the bundled default model).

        MC dropout (more than one sample) runs on torch: ``backend`` None then means torch.
        """
        from sevnav.perception import Segmenter  # a backend: only here

        if backend is None and sampling.samples > 1:
            backend = "torch"
        return cls(Segmenter.load(weights, backend=backend), sampling)

    def costmap(
        self, frame: FrameLike, projector: GroundProjector, ground_truth: Costmap
    ) -> Costmap:
        """:func:`~sevnav.pipeline.costmap_from_frame` of ``frame.image`` on ``projector``.

        The costmap :func:`~sevnav.pipeline.plan_from_frame` gives for the same image, camera,
        model and sampling (before its inflation by a robot radius).
        """
        with self._seeded(frame):
            return costmap_from_frame(
                frame.image,
                projector.camera,
                self.segmenter,
                sampling=self.sampling,
                projector=projector,
                frame_id=ground_truth.frame_id,
            ).costmap

    def probabilities(self, frame: FrameLike) -> NDArray[np.float32]:
        """The model's (cautious, with ``samples > 1``) probabilities of ``frame.image``."""
        n = self.sampling.samples
        with self._seeded(frame):
            if n == 1:
                d = self.segmenter.predict(frame.image)
            else:
                d = self.segmenter.predict(frame.image, samples=n)
        return self.sampling.probabilities(d)

    @contextlib.contextmanager
    def _seeded(self, frame: FrameLike) -> Iterator[None]:
        """Seed the dropout masks by the frame's name (``samples > 1``), then restore torch's."""
        if self.sampling.samples == 1:
            yield
            return
        import torch

        with torch.random.fork_rng():
            torch.manual_seed(zlib.crc32(frame.name.encode()))
            yield

    def __repr__(self) -> str:
        return f"ModelPredictor({type(self.segmenter).__name__})"


def probabilities_path(folder: str | os.PathLike[str], name: str) -> Path:
    """Where the cached probabilities of frame ``name`` live: ``folder/<name>_probs.npy``."""
    if "/" in name or "\\" in name:
        raise InputError(f"frame name {name!r} must not contain a path separator")
    return Path(folder) / f"{name}_probs.npy"


def save_probabilities(folder: str | os.PathLike[str], name: str, probs: ArrayLike) -> Path:
    """Write the probabilities of frame ``name`` for :class:`CachedPredictor`.

    Args:
        folder: The predictions folder (must exist).
        name: The frame's name (unique within its split, no path separator).
        probs: ``(3, H, W)`` probabilities [impossible, possible, preferable] at the frame's
            size; stored as float32, so a float32 prediction round-trips exactly.

    Returns:
        The path written.
    """
    path = probabilities_path(folder, name)
    array = np.asarray(probs, dtype=np.float32)
    if array.ndim != 3 or array.shape[0] != 3:
        raise InputError(f"probs must be (3, H, W), got shape {array.shape}")
    with open_atomic(path, "wb") as f:  # never a truncated file, never through a link
        np.save(f, array)
    return path


class CachedPredictor(ProbabilityPredictor):
    """Probabilities written by ``sevnav predict`` (:func:`save_probabilities`).

    Args:
        folder: The predictions folder.

    Raises:
        FileNotFoundError: ``folder`` is not a directory.
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise FileNotFoundError(f"predictions folder not found: {self.folder}")

    def probabilities(self, frame: FrameLike) -> NDArray[np.float32]:
        """The cached probabilities of ``frame``.

        Raises:
            FileNotFoundError: The frame has no ``<name>_probs.npy``.
            ValueError: The file does not hold ``(3, H, W)`` probabilities at the frame's size.
        """
        path = probabilities_path(self.folder, frame.name)
        if not path.is_file():
            raise FileNotFoundError(
                f"no cached prediction for frame {frame.name!r}: {path} is missing "
                "(write the probabilities with `sevnav predict`)"
            )
        try:
            probs = np.load(path, allow_pickle=False)
        except (EOFError, ValueError) as exc:  # empty, truncated, not a .npy
            detail = " ".join(str(exc).split()) or type(exc).__name__
            raise InputError(
                f"{path} is not a probabilities file written by `sevnav predict` ({detail})"
            ) from None
        if not isinstance(probs, np.ndarray):
            raise InputError(f"{path} holds no array (a .npz?), expected (3, H, W) float32")
        size = tuple(frame.levels.shape)
        if probs.shape != (3, *size):
            raise InputError(
                f"{path} has shape {probs.shape}, expected (3, {size[0]}, {size[1]}): "
                "probabilities at the frame's size (h, w)"
            )
        if probs.dtype != np.float32:
            raise InputError(f"{path} must hold float32 probabilities, got {probs.dtype}")
        if not np.isfinite(probs).all() or probs.min() < -1e-4 or probs.max() > 1 + 1e-4:
            raise InputError(f"{path} must hold finite probabilities in [0, 1]")
        if np.abs(probs.sum(axis=0) - 1.0).max() > 1e-3:
            raise InputError(f"{path}: the probabilities of a pixel must sum to 1")
        return probs

    def __repr__(self) -> str:
        return f"CachedPredictor({str(self.folder)!r})"


def make_predictor(
    mode: str,
    *,
    weights: str | os.PathLike[str] | None = None,
    predictions: str | os.PathLike[str] | None = None,
    sampling: Sampling = DEFAULT_SAMPLING,
    backend: str | None = None,
) -> Predictor:
    """Build the predictor of a perception mode (the ``perception=`` shorthand).

    Args:
        mode: ``"oracle"``, ``"model"`` or ``"cached"``.
        weights: Model weights file for ``model`` (None: the bundled default model).
        predictions: Folder of ``sevnav predict`` outputs for ``cached``.
        sampling: MC-dropout samples and caution for ``model`` (default one pass).
        backend: Inference backend for ``model`` (None: ``ModelPredictor.load``'s choice).

    Raises:
        ValueError: Unknown mode, ``cached`` without a predictions folder, or ``sampling`` not
            a :class:`~sevnav.costmap.Sampling` (more than one sample only with ``model``).
        FileNotFoundError: The predictions folder or the weights do not exist.
    """
    if not isinstance(sampling, Sampling):
        raise InputError(f"sampling must be a Sampling, got {type(sampling).__name__}")
    if sampling.samples > 1 and mode != "model":
        raise InputError(f"samples > 1 (MC dropout) needs perception 'model', got {mode!r}")
    if mode == "oracle":
        return OraclePredictor()
    if mode == "model":
        return ModelPredictor.load(weights, sampling, backend)
    if mode == "cached":
        if predictions is None:
            raise InputError("perception 'cached' needs the folder written by `sevnav predict`")
        return CachedPredictor(predictions)
    raise InputError(f"perception must be one of {', '.join(PERCEPTION_MODES)}, got {mode!r}")
