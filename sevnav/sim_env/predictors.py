"""Where the replay environment's predicted costmap comes from: oracle, model or cached files.

A predictor is a callable ``(frame, projector, ground_truth) -> Costmap``:

* ``oracle``: the ground-truth costmap itself, so the planner sees exactly what the scorer
  uses (a pure planner comparison; the grid planner's regret is 1 by construction);
* ``model``: a :class:`~sevnav.perception.Segmenter` predicts probabilities from the image and
  ``GroundProjector.costmap`` turns them into a costmap (torch is imported only here, lazily);
  with ``samples > 1``, MC dropout with that many samples and the cautious rule of
  :func:`sevnav.costmap.cautious_probs` (``caution`` standard deviations), the dropout masks
  seeded by the frame's name so that a frame always gets the same costmap;
* ``cached``: predictions written by ``sevnav predict``: per frame ``<name>_levels.png``
  (values 1..3) and ``<name>_expected.npy`` (``(H, W)`` float expected driveability in [1, 3]).
  The cost is the severity ``(3 − E) / 2`` of the projected expected driveability; a cell is
  lethal by the projector's share rule applied to the level-1 pixels of the level map.
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from sevnav.costmap import DEFAULT_CAUTION, Costmap, GroundProjector, cautious_probs

__all__ = ["PERCEPTION_MODES", "FrameLike", "Predictor", "make_predictor"]

PERCEPTION_MODES = ("oracle", "model", "cached")


class FrameLike(Protocol):
    """What the environment needs of a frame (``sevnav.perception.Frame`` has it)."""

    image: NDArray[np.uint8]  # (H, W, 3) uint8 RGB
    levels: NDArray[np.uint8]  # (H, W) uint8, 0 void, 1..3
    name: str


Predictor = Callable[[FrameLike, GroundProjector, Costmap], Costmap]


def make_predictor(
    mode: str,
    *,
    weights: str | os.PathLike[str] | None = None,
    segmenter: Any = None,
    predictions: str | os.PathLike[str] | None = None,
    samples: int = 1,
    caution: float = DEFAULT_CAUTION,
) -> Predictor:
    """Build the predictor of a perception mode.

    Args:
        mode: ``"oracle"``, ``"model"`` or ``"cached"``.
        weights: Model weights file for ``model`` (None: the bundled default model).
        segmenter: A ready ``Segmenter`` for ``model`` (takes precedence over ``weights``).
        predictions: Folder of ``sevnav predict`` outputs for ``cached``.
        samples: MC-dropout samples for ``model``; 1 = one deterministic pass.
        caution: ``k`` of the cautious rule with ``samples > 1``.

    Raises:
        ValueError: Unknown mode, ``cached`` without a predictions folder, or ``samples`` not
            an int >= 1 (> 1 only with ``model``).
        FileNotFoundError: The predictions folder or the weights do not exist.
    """
    if not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an int >= 1, got {samples!r}")
    if samples > 1 and mode != "model":
        raise ValueError(f"samples > 1 (MC dropout) needs perception 'model', got {mode!r}")
    if mode == "oracle":
        return _oracle
    if mode == "model":
        if segmenter is None:
            from sevnav.perception import Segmenter  # torch: only in model mode

            segmenter = Segmenter.load(weights)
        return _ModelPredictor(segmenter, samples, caution)
    if mode == "cached":
        if predictions is None:
            raise ValueError("perception 'cached' needs the folder written by `sevnav predict`")
        folder = Path(predictions)
        if not folder.is_dir():
            raise FileNotFoundError(f"predictions folder not found: {folder}")
        return _CachedPredictor(folder)
    raise ValueError(f"perception must be one of {', '.join(PERCEPTION_MODES)}, got {mode!r}")


def _oracle(frame: FrameLike, projector: GroundProjector, ground_truth: Costmap) -> Costmap:
    return ground_truth


class _ModelPredictor:
    """Segmenter probabilities (cautious ones from MC samples) → projected costmap."""

    def __init__(self, segmenter: Any, samples: int = 1, caution: float = DEFAULT_CAUTION) -> None:
        self.segmenter, self.samples, self.caution = segmenter, samples, caution

    def __call__(
        self, frame: FrameLike, projector: GroundProjector, ground_truth: Costmap
    ) -> Costmap:
        if self.samples == 1:
            probs = self.segmenter.predict(frame.image).probs
        else:
            import torch

            with torch.random.fork_rng():  # the process's generator is left as it was
                torch.manual_seed(zlib.crc32(frame.name.encode()))
                d = self.segmenter.predict(frame.image, samples=self.samples)
            probs = cautious_probs(d.probs, d.std, self.caution)
        return projector.costmap(probs, frame_id=ground_truth.frame_id)


class _CachedPredictor:
    """``<name>_levels.png`` and ``<name>_expected.npy`` → projected costmap."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def __call__(
        self, frame: FrameLike, projector: GroundProjector, ground_truth: Costmap
    ) -> Costmap:
        levels_path = self.folder / f"{frame.name}_levels.png"
        expected_path = self.folder / f"{frame.name}_expected.npy"
        for path in (levels_path, expected_path):
            if not path.is_file():
                raise FileNotFoundError(
                    f"no cached prediction for frame {frame.name!r}: {path} is missing "
                    "(write them with `sevnav predict`)"
                )
        levels = np.asarray(Image.open(levels_path))
        expected = np.load(expected_path, allow_pickle=False)
        size = frame.levels.shape
        if levels.shape != size or expected.shape != size:
            raise ValueError(
                f"cached prediction of {frame.name!r} has sizes {levels.shape} and "
                f"{expected.shape}, expected the frame's {size} (h, w)"
            )
        if levels.dtype != np.uint8 or not np.isin(levels, (1, 2, 3)).all():
            raise ValueError(f"{levels_path} must hold uint8 levels 1..3")
        finite = np.isfinite(expected).all()
        if not (finite and expected.min() >= 1 - 1e-4 and expected.max() <= 3 + 1e-4):
            raise ValueError(f"{expected_path} must hold expected driveability in [1, 3]")
        onehot = np.stack([levels == k for k in (1, 2, 3)]).astype(np.float32)
        lethal = projector.costmap(onehot).lethal
        cost = (3.0 - projector.project(expected.astype(np.float32))) / 2.0
        return Costmap(
            np.clip(cost, 0.0, 1.0),
            lethal,
            projector.spec.resolution,
            projector.spec.origin,
            ground_truth.frame_id,
        )
