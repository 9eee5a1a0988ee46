"""A teacher's driveability probabilities on every training frame, computed once (distillation).

Distillation trains the model on a mixture of the labels' SORD targets and the probabilities a
stronger model (the teacher) gives the same pixels (``driveability_loss(teacher=...)``). A
teacher too slow to run at every training step (the paper-width SegNet takes about 0.5 s a
frame on two CPU cores) runs here once per frame instead, unaugmented, and its probabilities
are stored as a memory-mapped ``(N, H, W, 3)`` uint8 array (``round(255·p)``); each training
sample then warps them with the same geometric augmentation as its label map
(:class:`~sevnav.perception.training.data.SegmentationSamples`).

Targets are stored at a fixed size ``(H, W)`` (the run's frame-cache size) and keyed by a
fingerprint of the split, the size, the teacher file's content and the temperature, so a
changed split, teacher or temperature builds new ones. The array is written to a temporary name
and renamed, so a killed build never leaves targets that look complete.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from sevnav.errors import InputError
from sevnav.files import open_atomic, write_atomic
from sevnav.perception.datasets import Frame
from sevnav.perception.segmenter import Segmenter
from sevnav.perception.training.frame_cache import split_fingerprint

__all__ = ["TeacherTargets", "dequantize", "file_digest", "teacher_targets"]

_log = logging.getLogger(__name__)

_VERSION = 1
_BATCH = 8


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, as 64 hex digits."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class TeacherTargets(Sequence[NDArray[np.float32]]):
    """A teacher's probabilities per frame, served from a memory-mapped array.

    Item ``i`` is the ``(H, W, 3)`` float32 probabilities [impossible, possible, preferable]
    of frame ``i`` at :attr:`size`; each pixel sums to 1.

    Attributes:
        size: Stored size ``(H, W)`` [px].
    """

    def __init__(self, folder: Path) -> None:
        self._folder = Path(folder)
        self._probs: NDArray[np.uint8] | None = None
        shape = np.load(self._folder / "probs.npy", mmap_mode="r").shape
        self._n = int(shape[0])
        self.size: tuple[int, int] = (int(shape[1]), int(shape[2]))

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_probs": None}

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i: int) -> NDArray[np.float32]:  # type: ignore[override]
        return dequantize(self.quantized(i))

    def quantized(self, i: int) -> NDArray[np.uint8]:
        """Frame ``i``'s stored ``(H, W, 3)`` uint8 probabilities (``round(255·p)``)."""
        if self._probs is None:  # mapped lazily, so a pickled copy maps the file itself
            self._probs = np.load(self._folder / "probs.npy", mmap_mode="r")
        return np.array(self._probs[range(self._n)[i]])

    def __repr__(self) -> str:
        return f"TeacherTargets({str(self._folder)!r}, frames={len(self)}, size={self.size})"


def dequantize(q: NDArray[np.uint8]) -> NDArray[np.float32]:
    """``(..., 3)`` uint8 ``round(255·p)`` back to probabilities that sum to 1 per pixel.

    A pixel stored as all zeros (outside the image after a warp) comes back all zeros.
    """
    p = q.astype(np.float32)
    total = p.sum(axis=-1, keepdims=True)
    return np.divide(p, total, out=np.zeros_like(p), where=total > 0)


def teacher_targets(
    splits: Sequence[Sequence[Frame]],
    teacher_path: str | Path,
    root: str | Path,
    *,
    size: tuple[int, int],
    temperature: float = 1.0,
    progress: bool = True,
) -> list[TeacherTargets]:
    """The teacher's probabilities on every frame of each split, built once into ``root``.

    The teacher file is read once to fingerprint it, and loaded only when some split has no
    targets yet.

    Args:
        splits: The splits as training serves them (e.g. their frame caches).
        teacher_path: A 3-level model file (``save_model``'s) of any width and input size.
        root: Folder holding teacher targets (one sub-folder per split and teacher).
        size: Stored size ``(H, W)`` [px]; frames of another size are predicted at their own
            size (the teacher resizes to its input and back) and the probabilities resized.
        temperature: The teacher's logits are divided by it before the softmax (> 1 softens);
            the file's calibrated temperature is not used.
        progress: Show a progress bar on stderr while building.

    Returns:
        One :class:`TeacherTargets` per split, each in the order of its frames.

    Raises:
        FileNotFoundError: No file at ``teacher_path``.
        ValueError: Not a 3-level model file, an empty split, or a bad size or temperature.
    """
    if any(len(frames) == 0 for frames in splits):
        raise InputError("cannot compute teacher targets of an empty frame sequence")
    if not (math.isfinite(temperature) and temperature > 0):
        raise InputError(f"teacher temperature must be a finite number > 0, got {temperature}")
    h, w = (int(v) for v in size)
    if h < 1 or w < 1:
        raise InputError(f"teacher target size must be positive (h, w), got {size}")
    teacher_path = Path(teacher_path)
    if not teacher_path.is_file():
        raise FileNotFoundError(f"teacher model file not found: {teacher_path}")
    digest = file_digest(teacher_path)
    segmenter: Segmenter | None = None
    out = []
    for frames in splits:
        key = hashlib.sha256(
            json.dumps(
                {
                    "frames": split_fingerprint(frames, (h, w)),
                    "teacher": digest,
                    "temperature": float(temperature),
                    "version": _VERSION,
                }
            ).encode()
        ).hexdigest()[:16]
        folder = Path(root) / f"teacher-{key}"
        if not (folder / "meta.json").is_file():
            if segmenter is None:
                loaded = Segmenter.load(teacher_path)
                segmenter = Segmenter.from_model(
                    loaded.model, loaded.input_size, bf16=loaded.bf16, temperature=temperature
                )
            _build(frames, segmenter, folder, (h, w), progress=progress)
            _log.info("teacher %s: targets of %d frames in %s", teacher_path, len(frames), folder)
        out.append(TeacherTargets(folder))
    return out


def _build(
    frames: Sequence[Frame],
    segmenter: Segmenter,
    folder: Path,
    size: tuple[int, int],
    *,
    progress: bool,
) -> None:
    """Write ``segmenter``'s quantized probabilities on ``frames`` at ``size`` into ``folder``."""
    h, w = size
    folder.mkdir(parents=True, exist_ok=True)
    n = len(frames)
    probs = np.empty((n, h, w, 3), np.uint8)
    bar = tqdm(
        total=n,
        desc=f"teacher targets {getattr(frames, 'name', 'frames')}",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    with bar:
        for start in range(0, n, _BATCH):
            stop = min(start + _BATCH, n)
            preds = segmenter.predict_batch([frames[i].image for i in range(start, stop)])
            for i, pred in zip(range(start, stop), preds, strict=True):
                p = pred.probs.transpose(1, 2, 0)  # (H', W', 3)
                if p.shape[:2] != (h, w):
                    p = cv2.resize(p, (w, h), interpolation=cv2.INTER_LINEAR)
                probs[i] = np.clip(np.rint(p * 255.0), 0, 255).astype(np.uint8)
            bar.update(stop - start)
    with open_atomic(folder / "probs.npy", "wb") as out:
        np.save(out, probs)
    meta = {
        "frames": n,
        "size": [h, w],
        "temperature": segmenter.temperature,
        "source": repr(frames),
    }
    write_atomic(folder / "meta.json", json.dumps(meta))  # last: marks complete targets
