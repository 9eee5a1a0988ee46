r"""A labelled frame and a lazily read sequence of them.

Convention:
    * ``Frame.image`` is ``(H, W, 3)`` uint8 RGB at the label's size (the image is resized to
      the label when they differ); pixels ``(u, v) = (column, row)``, origin top-left.
    * ``Frame.levels`` is ``(H, W)`` uint8: 0 void, 1 impossible, 2 possible, 3 preferable.
    * ``Frame.classes`` is ``(H, W)`` uint8: the dataset's own class index
      ``0..num_classes-1``, 255 void.
    * ``Frame.name`` is unique within a split, and always valid UTF-8: a file name that is not
      (bytes Python keeps as surrogate escapes) is named with those bytes written ``%XX``
      (``b"f\xff0.png"`` → ``"f%FF0"``), so CSV, JSON and output file names can hold it.
"""

from __future__ import annotations

import operator
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, overload

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

from .reading import LabelCoding, read_image, read_label
from .table import ClassTable

__all__ = ["Frame", "LabelledDataset", "Sample", "utf8_name"]


def utf8_name(name: str) -> str:
    r"""``name`` with each byte of a non-UTF-8 file name (a surrogate escape) written ``%XX``.

    Example:
        >>> utf8_name("f\udcff0"), utf8_name("0001TP_008550")
        ('f%FF0', '0001TP_008550')
    """
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return "".join(
            f"%{ord(c) - 0xDC00:02X}"
            if 0xDC80 <= ord(c) <= 0xDCFF  # the byte os.fsdecode kept
            else "?"
            if 0xD800 <= ord(c) <= 0xDFFF  # any other lone surrogate
            else c
            for c in name
        )
    return name


@dataclass(frozen=True, eq=False)
class Frame:
    """One labelled image.

    Attributes:
        image: ``(H, W, 3)`` uint8 RGB.
        levels: ``(H, W)`` uint8, 0 void, 1 impossible, 2 possible, 3 preferable.
        name: Name unique within the split (see ``open_dataset`` for each dataset's rule).
        classes: ``(H, W)`` uint8 dataset class index, 255 void; None for frames built
            without a dataset table (synthetic frames).
    """

    image: NDArray[np.uint8]
    levels: NDArray[np.uint8]
    name: str
    classes: NDArray[np.uint8] | None = None

    def __post_init__(self) -> None:
        img, lv = self.image, self.levels
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise InputError(
                f"Frame {self.name!r}: image must be (H, W, 3) uint8 RGB, "
                f"got shape {img.shape} dtype {img.dtype}"
            )
        if lv.shape != img.shape[:2] or lv.dtype != np.uint8:
            raise InputError(
                f"Frame {self.name!r}: levels must be {img.shape[:2]} uint8 (the image's size), "
                f"got shape {lv.shape} dtype {lv.dtype}"
            )
        cls = self.classes
        if cls is not None and (cls.shape != lv.shape or cls.dtype != np.uint8):
            raise InputError(
                f"Frame {self.name!r}: classes must be {lv.shape} uint8, "
                f"got shape {cls.shape} dtype {cls.dtype}"
            )


class Sample(NamedTuple):
    """Files of one frame: image, label and the frame's name."""

    image: Path
    label: Path
    name: str


class LabelledDataset(Sequence[Frame]):
    """A split of a labelled dataset; frames are read from disk on access.

    Build it with ``open_dataset``. Frames are in a deterministic order (sorted label paths).

    Attributes:
        name: Dataset name (``"camvid"``, ...).
        split: Split name.
        root: Dataset root folder.
        table: The dataset's class table.
        coding: How label files are read (``"id"``, ``"palette"`` or ``"colour"``).
    """

    def __init__(
        self,
        *,
        name: str,
        split: str,
        root: Path,
        samples: Sequence[Sample],
        table: ClassTable,
        coding: LabelCoding,
    ) -> None:
        if not samples:
            raise InputError(f"{name}: split {split!r} under {root} holds no labelled frames")
        dup = [n for n, k in Counter(utf8_name(s.name) for s in samples).items() if k > 1]
        if dup:
            raise InputError(
                f"{name}: frame names must be unique within split {split!r}, "
                f"got {dup[:5]} more than once"
            )
        self.name = name
        self.split = split
        self.root = Path(root)
        self.table = table
        self.coding: LabelCoding = coding
        self._samples = tuple(s._replace(name=utf8_name(s.name)) for s in samples)

    @property
    def num_classes(self) -> int:
        """Number of the dataset's own (non-void) classes."""
        return self.table.num_classes

    @property
    def class_names(self) -> tuple[str, ...]:
        """Names of the dataset's classes; position = value in ``Frame.classes``."""
        return self.table.class_names

    @property
    def names(self) -> tuple[str, ...]:
        """Frame names in order."""
        return tuple(s.name for s in self._samples)

    def __len__(self) -> int:
        return len(self._samples)

    def _index(self, i: int) -> int:
        n = len(self._samples)
        j = operator.index(i)
        if not -n <= j < n:
            raise IndexError(f"frame index {i} out of range for {n} frames of {self.name}")
        return j % n

    def image_path(self, i: int) -> Path:
        """Image file of frame ``i``."""
        return self._samples[self._index(i)].image

    def label_path(self, i: int) -> Path:
        """Label file of frame ``i``."""
        return self._samples[self._index(i)].label

    def read_labels(self, i: int) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """Levels and classes of frame ``i`` without reading its image.

        Returns:
            ``(levels, classes)``, both ``(H, W)`` uint8.

        Raises:
            ValueError: The label file holds a value the class table does not know.
        """
        path = self.label_path(i)
        return self.table.decode(read_label(path, self.coding), path)

    @overload
    def __getitem__(self, i: int) -> Frame: ...

    @overload
    def __getitem__(self, i: slice) -> list[Frame]: ...

    def __getitem__(self, i: int | slice) -> Frame | list[Frame]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        sample = self._samples[self._index(i)]
        levels, classes = self.read_labels(i)
        image = read_image(sample.image, size=levels.shape)
        return Frame(image=image, levels=levels, name=sample.name, classes=classes)

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        return (
            f"LabelledDataset(name={self.name!r}, split={self.split!r}, root={str(self.root)!r}, "
            f"frames={len(self)}, num_classes={self.num_classes})"
        )
