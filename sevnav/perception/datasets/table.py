"""Class tables: a dataset's label values → its class index and driveability level.

A table lists the dataset's classes in its official order. Each class has a level (0 void,
1 impossible, 2 possible, 3 preferable) and the value that codes it in the label files: an id
(single-channel or palette-index PNG) and/or an RGB colour (colour-coded PNG).

Decoding uses lookup tables, never sequential in-place replacement:

* ids: two 256-entry uint8 LUTs (level, class) and a 256-entry "known" mask;
* colours: RGB packed into uint32 ``(R << 16) | (G << 8) | B``, looked up with
  ``np.searchsorted`` in the sorted packed colours of the table.

Convention:
    * ``classes`` output: the dataset's own class index ``0..num_classes-1`` counted over the
      non-void classes in table order; every void class decodes to 255.
    * Several classes may share one colour (IDD: pole/polegroup). The colour decodes to the
      first of them. If they disagree on the level, meeting that colour is an error (read the
      palette indices or ids instead).
    * A value the table does not know is a ``ValueError`` naming the value, the dataset and
      the file, never silently a class.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

__all__ = [
    "IMPOSSIBLE",
    "POSSIBLE",
    "PREFERABLE",
    "VOID",
    "RGB",
    "VOID_CLASS",
    "ClassDef",
    "ClassTable",
    "colour_table",
    "id_table",
]

VOID, IMPOSSIBLE, POSSIBLE, PREFERABLE = 0, 1, 2, 3
VOID_CLASS = 255
"""Class index of void pixels in ``Frame.classes``."""

_AMBIGUOUS = 255  # level marker of a colour shared by classes of different levels
_MAX_LISTED = 5  # unknown values named in an error message

RGB = tuple[int, int, int]
# (level per id, class per id, known per id), each (256,)
_IdLut = tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.bool_]]
# (sorted packed colours (K,) uint32, level per colour (K,), class per colour (K,))
_ColourLut = tuple[NDArray[np.uint32], NDArray[np.uint8], NDArray[np.uint8]]


class ClassDef(NamedTuple):
    """One class of a dataset.

    Attributes:
        name: Official class name.
        level: 0 void, 1 impossible, 2 possible, 3 preferable.
        id: Value in id-coded or palette-index label files (0..255), or None.
        colour: ``(R, G, B)`` in colour-coded label files, or None.
    """

    name: str
    level: int
    id: int | None = None
    colour: RGB | None = None


def _pack(rgb: NDArray[np.uint8]) -> NDArray[np.uint32]:
    """Pack ``(..., 3)`` uint8 RGB into ``(...)`` uint32 ``(R << 16) | (G << 8) | B``."""
    c = rgb.astype(np.uint32)
    return np.asarray((c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2], dtype=np.uint32)


def _unpack(key: int) -> RGB:
    return (key >> 16) & 255, (key >> 8) & 255, key & 255


def _ranges(values: Iterable[int]) -> str:
    """Compact text for sorted ints: ``0-33, 255``."""
    out: list[str] = []
    vals = sorted(values)
    start = prev = vals[0]
    for v in [*vals[1:], None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        out.append(str(start) if start == prev else f"{start}-{prev}")
        if v is not None:
            start = prev = v
    return ", ".join(out)


@dataclass(frozen=True, eq=False)
class ClassTable:
    """The classes of one dataset with lookup tables for decoding its label files.

    Attributes:
        dataset: Dataset name, used in error messages.
        classes: The classes in official order.
    """

    dataset: str
    classes: tuple[ClassDef, ...]
    _class_of: tuple[int, ...] = field(init=False, repr=False)
    _id_lut: _IdLut | None = field(init=False, repr=False)
    _colour_lut: _ColourLut | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.classes:
            raise InputError(f"class table of {self.dataset!r} is empty")
        class_of: list[int] = []
        count = 0
        for c in self.classes:
            if c.level not in (VOID, IMPOSSIBLE, POSSIBLE, PREFERABLE):
                raise InputError(
                    f"{self.dataset}: class {c.name!r} has level {c.level!r}, expected 0..3"
                )
            class_of.append(VOID_CLASS if c.level == VOID else count)
            count += c.level != VOID
        if count > 255:
            raise InputError(f"{self.dataset}: {count} non-void classes, at most 255 fit in uint8")
        object.__setattr__(self, "_class_of", tuple(class_of))
        object.__setattr__(self, "_id_lut", self._build_id_lut())
        object.__setattr__(self, "_colour_lut", self._build_colour_lut())

    def _build_id_lut(self) -> _IdLut | None:
        ids = [c.id for c in self.classes if c.id is not None]
        if not ids:
            return None
        if len(ids) != len(self.classes):
            raise InputError(f"{self.dataset}: either every class has an id or none does")
        bad = [i for i in ids if not 0 <= i <= 255]
        if bad:
            raise InputError(f"{self.dataset}: ids must be in 0..255, got {bad}")
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise InputError(f"{self.dataset}: ids {dup} are given to more than one class")
        level = np.zeros(256, np.uint8)
        cls = np.full(256, VOID_CLASS, np.uint8)
        known = np.zeros(256, bool)
        for i, c, k in zip(ids, self.classes, self._class_of, strict=True):
            level[i], cls[i], known[i] = c.level, k, True
        return level, cls, known

    def _build_colour_lut(self) -> _ColourLut | None:
        colours = [c.colour for c in self.classes if c.colour is not None]
        if not colours:
            return None
        if len(colours) != len(self.classes):
            raise InputError(f"{self.dataset}: either every class has a colour or none does")
        bad = [c for c in colours if len(c) != 3 or not all(0 <= v <= 255 for v in c)]
        if bad:
            raise InputError(f"{self.dataset}: colours must be (R, G, B) in 0..255, got {bad}")
        packed = [(r << 16) | (g << 8) | b for r, g, b in colours]
        keys = np.unique(np.array(packed, np.uint32))
        level = np.zeros(len(keys), np.uint8)
        cls = np.full(len(keys), VOID_CLASS, np.uint8)
        for j, key in enumerate(keys.tolist()):
            members = [i for i, p in enumerate(packed) if p == key]
            levels = {self.classes[i].level for i in members}
            level[j] = levels.pop() if len(levels) == 1 else _AMBIGUOUS
            cls[j] = next(
                (self._class_of[i] for i in members if self._class_of[i] != VOID_CLASS), VOID_CLASS
            )
        return keys, level, cls

    @property
    def class_names(self) -> tuple[str, ...]:
        """Names of the non-void classes; position = class index in ``Frame.classes``."""
        return tuple(c.name for c in self.classes if c.level != VOID)

    @property
    def num_classes(self) -> int:
        """Number of non-void classes."""
        return len(self.class_names)

    @property
    def has_ids(self) -> bool:
        """Whether the classes carry ids (id-coded or palette-index labels)."""
        return self._id_lut is not None

    @property
    def has_colours(self) -> bool:
        """Whether the classes carry colours (colour-coded labels)."""
        return self._colour_lut is not None

    def level_of(self, name: str) -> int:
        """Level (0..3) of the class named ``name``.

        Raises:
            KeyError: No class has that name.
        """
        for c in self.classes:
            if c.name == name:
                return c.level
        raise KeyError(
            f"{self.dataset} has no class {name!r}; classes: {[c.name for c in self.classes]}"
        )

    def decode(
        self, label: NDArray[np.uint8], path: str | Path
    ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """Map a label image to levels and class indices.

        Args:
            label: ``(H, W)`` uint8 ids / palette indices, or ``(H, W, 3)`` uint8 RGB colours.
            path: File the label came from, named in error messages.

        Returns:
            ``(levels, classes)``: both ``(H, W)`` uint8; levels 0 void, 1 impossible,
            2 possible, 3 preferable; classes ``0..num_classes-1``, 255 void.

        Raises:
            ValueError: Wrong shape or dtype, a coding the table lacks, or a value (id or
                colour) the table does not know.
        """
        if label.dtype != np.uint8:
            raise InputError(f"{path}: expected a uint8 label image, got dtype {label.dtype}")
        if label.ndim == 2:
            if self._id_lut is None:
                raise InputError(
                    f"{path}: {self.dataset} labels are colour-coded (H, W, 3), "
                    f"got a single-channel image of shape {label.shape}"
                )
            return self._decode_ids(label, path, self._id_lut)
        if label.ndim == 3 and label.shape[2] == 3:
            if self._colour_lut is None:
                raise InputError(
                    f"{path}: {self.dataset} labels are id-coded (H, W), "
                    f"got a colour image of shape {label.shape}"
                )
            return self._decode_colours(label, path, self._colour_lut)
        raise InputError(f"{path}: expected an (H, W) or (H, W, 3) label, got shape {label.shape}")

    def _decode_ids(
        self, label: NDArray[np.uint8], path: str | Path, lut: _IdLut
    ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        level, cls, known = lut
        if not known[label].all():
            unknown = np.unique(label[~known[label]]).tolist()
            raise InputError(
                f"{path}: label {_plural('value', unknown)} {unknown[:_MAX_LISTED]} "
                f"{'is' if len(unknown) == 1 else 'are'} not in the {self.dataset!r} class table "
                f"(known ids: {_ranges(int(i) for i in np.flatnonzero(known))})"
            )
        return level[label], cls[label]

    def _decode_colours(
        self, label: NDArray[np.uint8], path: str | Path, lut: _ColourLut
    ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        keys, level, cls = lut
        packed = _pack(label)
        idx = np.minimum(np.searchsorted(keys, packed), len(keys) - 1)
        found = keys[idx] == packed
        if not found.all():
            unknown = [_unpack(int(k)) for k in np.unique(packed[~found])]
            raise InputError(
                f"{path}: label {_plural('colour', unknown)} {unknown[:_MAX_LISTED]} "
                f"{'is' if len(unknown) == 1 else 'are'} not in the {self.dataset!r} class table "
                f"({len(keys)} known colours)"
            )
        levels = level[idx]
        if (level == _AMBIGUOUS).any() and (levels == _AMBIGUOUS).any():
            key = int(np.unique(keys[idx[levels == _AMBIGUOUS]])[0])
            names = [c.name for c in self.classes if c.colour == _unpack(key)]
            raise InputError(
                f"{path}: colour {_unpack(key)} is shared by {self.dataset} classes {names} of "
                "different levels; read the palette indices (or ids) of these labels instead"
            )
        return levels, cls[idx]


def id_table(dataset: str, rows: list[tuple[int, str, int]]) -> ClassTable:
    """Build a table of an id-coded dataset from ``(id, name, level)`` rows."""
    return ClassTable(dataset, tuple(ClassDef(name, level, id=i) for i, name, level in rows))


def colour_table(dataset: str, rows: list[tuple[str, RGB, int]]) -> ClassTable:
    """Build a table of a colour-coded dataset from ``(name, (R, G, B), level)`` rows."""
    return ClassTable(dataset, tuple(ClassDef(n, level, colour=c) for n, c, level in rows))


def _plural(word: str, items: Sequence[object]) -> str:
    return word if len(items) == 1 else f"{word}s"
