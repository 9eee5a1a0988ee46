"""Decoded-frame cache: a split's frames decoded once at a fixed size, memory-mapped.

Training reads every frame many times; decoding PNG/JPEG files and resizing them each time
costs as much as a training step at small input sizes. :func:`cache_frames` decodes a split
once into three ``.npy`` arrays beside the run (images ``(N, H, W, 3)`` uint8 RGB, levels and
classes ``(N, H, W)`` uint8) and returns a :class:`CachedFrames` sequence that serves
:class:`~sevnav.perception.datasets.Frame` objects from the memory-mapped arrays, so loader
workers share the pages.

The cache size is fixed for the run (by default the model input divided by the smallest crop
ratio of the augmentation, so a crop is never upsampled). Images are resized with area
interpolation, label maps with nearest neighbour. A cache is keyed by a fingerprint of the
split (dataset, split, every frame's name, its files' sizes and modification times) and the
size: when the data change, the cache is rebuilt. Arrays are written to temporary names and
renamed, so a killed build never leaves a cache that looks complete.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import overload

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from sevnav.errors import InputError
from sevnav.files import open_atomic, write_atomic
from sevnav.perception.datasets import Frame

__all__ = ["CachedFrames", "cache_frames", "cache_size_for", "split_fingerprint"]

_log = logging.getLogger(__name__)

_NO_CLASSES = 254  # classes array filler for frames without a class map (255 is void)


def cache_size_for(input_size: tuple[int, int], min_crop: float = 0.8) -> tuple[int, int]:
    """Cache frame size ``(h, w)`` [px] so that a crop of ``min_crop`` is not upsampled."""
    return (int(np.ceil(input_size[0] / min_crop)), int(np.ceil(input_size[1] / min_crop)))


def split_fingerprint(frames: Sequence[Frame], size: tuple[int, int]) -> str:
    """16 hex digits that change when the split's frames (or ``size``) change.

    File-backed datasets are fingerprinted by their files' names, sizes and modification
    times; other sequences by their frames' names and level maps.
    """
    h = hashlib.sha256()
    h.update(json.dumps({"size": list(size), "version": 1}).encode())
    h.update(repr(frames).encode())
    image_path = getattr(frames, "image_path", None)
    label_path = getattr(frames, "label_path", None)
    names = getattr(frames, "names", None)
    if names is None or image_path is None or label_path is None:
        # not a file-backed dataset: fingerprint the content itself
        for f in frames:
            h.update(f.name.encode())
            h.update(np.ascontiguousarray(f.levels).tobytes())
        return h.hexdigest()[:16]
    for i, name in enumerate(names):
        h.update(name.encode())
        for getter in (image_path, label_path):
            st = os.stat(getter(i))
            h.update(f"{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


class CachedFrames(Sequence[Frame]):
    """Frames served from memory-mapped arrays written by :func:`cache_frames`.

    Attributes:
        names: Frame names in order (as the source sequence's).
        size: Cached frame size ``(h, w)`` [px].
    """

    def __init__(self, folder: Path, names: Sequence[str], has_classes: bool) -> None:
        self._folder = Path(folder)
        self.names = tuple(names)
        self._has_classes = has_classes
        self._images: NDArray[np.uint8] | None = None
        self._levels: NDArray[np.uint8] | None = None
        self._classes: NDArray[np.uint8] | None = None
        self.size: tuple[int, int] = tuple(
            np.load(self._folder / "levels.npy", mmap_mode="r").shape[1:3]
        )

    def _open(self) -> None:
        # opened lazily, so a pickled copy in a loader worker maps the files itself
        self._images = np.load(self._folder / "images.npy", mmap_mode="r")
        self._levels = np.load(self._folder / "levels.npy", mmap_mode="r")
        self._classes = np.load(self._folder / "classes.npy", mmap_mode="r")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.update(_images=None, _levels=None, _classes=None)
        return state

    def __len__(self) -> int:
        return len(self.names)

    @overload
    def __getitem__(self, i: int) -> Frame: ...
    @overload
    def __getitem__(self, i: slice) -> list[Frame]: ...
    def __getitem__(self, i: int | slice) -> Frame | list[Frame]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if self._images is None:
            self._open()
        assert self._images is not None and self._levels is not None
        assert self._classes is not None
        j = range(len(self))[i]
        classes = np.array(self._classes[j]) if self._has_classes else None
        return Frame(
            image=np.array(self._images[j]),
            levels=np.array(self._levels[j]),
            name=self.names[j],
            classes=classes,
        )

    def __repr__(self) -> str:
        return f"CachedFrames({str(self._folder)!r}, frames={len(self)}, size={self.size})"


def cache_frames(
    frames: Sequence[Frame],
    cache_root: str | Path,
    *,
    size: tuple[int, int],
    progress: bool = True,
) -> CachedFrames:
    """Decode a split once at ``size`` into ``cache_root`` (or reuse a matching cache).

    Args:
        frames: The split (any frame sequence; file-backed datasets are fingerprinted by their
            files' names, sizes and modification times, others by their label content).
        cache_root: Folder holding caches (one sub-folder per fingerprint).
        size: Cached frame size ``(h, w)`` [px].
        progress: Show a progress bar on stderr while building.

    Returns:
        The cached frames, in the order of ``frames``.

    Raises:
        ValueError: ``frames`` is empty or ``size`` is not positive.
    """
    if len(frames) == 0:
        raise InputError("cannot cache an empty frame sequence")
    h, w = (int(v) for v in size)
    if h < 1 or w < 1:
        raise InputError(f"cache size must be positive (h, w), got {size}")
    key = split_fingerprint(frames, (h, w))
    folder = Path(cache_root) / key
    meta_path = folder / "meta.json"
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        return CachedFrames(folder, meta["names"], meta["has_classes"])
    folder.mkdir(parents=True, exist_ok=True)
    n = len(frames)
    images = np.empty((n, h, w, 3), np.uint8)
    levels = np.empty((n, h, w), np.uint8)
    classes = np.full((n, h, w), _NO_CLASSES, np.uint8)
    names: list[str] = []
    has_classes = True
    bar = tqdm(
        range(n),
        desc=f"caching {getattr(frames, 'name', 'frames')}",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    for i in bar:
        f = frames[i]
        names.append(f.name)
        images[i] = cv2.resize(f.image, (w, h), interpolation=cv2.INTER_AREA)
        levels[i] = cv2.resize(f.levels, (w, h), interpolation=cv2.INTER_NEAREST)
        if f.classes is None:
            has_classes = False
        else:
            classes[i] = cv2.resize(f.classes, (w, h), interpolation=cv2.INTER_NEAREST)
    for name, array in (("images", images), ("levels", levels), ("classes", classes)):
        with open_atomic(folder / f"{name}.npy", "wb") as out:
            np.save(out, array)
    meta = {"names": names, "has_classes": has_classes, "size": [h, w], "source": repr(frames)}
    write_atomic(meta_path, json.dumps(meta))  # last: its presence marks a complete cache
    _log.info("cached %d frames of %r at %dx%d in %s", n, frames, h, w, folder)
    return CachedFrames(folder, names, has_classes)
