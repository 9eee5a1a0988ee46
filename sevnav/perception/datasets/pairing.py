"""Finding a split's label files and pairing each with its image.

Readers list the label files of a split (sorted by path, so the order is deterministic), then
look for each label's image among a few candidate paths. A label without an image is an error;
images without a label are ignored (several datasets ship unlabelled frames).
"""

from __future__ import annotations

import errno
from collections.abc import Callable, Sequence
from pathlib import Path, PurePath

from sevnav.errors import InputError

from .frame import Sample
from .reading import IMAGE_SUFFIXES

__all__ = [
    "available_splits",
    "label_name",
    "pair_labels",
    "require_dir",
    "require_split",
    "strip_end",
]


def label_name(relative: PurePath) -> str:
    """Frame name from a label's path inside its split: ``"/"`` → ``"_"``, suffix dropped.

    Example:
        >>> label_name(PurePath("aachen/aachen_000000_000019_gtFine_labelIds.png"))
        'aachen_aachen_000000_000019_gtFine_labelIds'
    """
    return "_".join(relative.with_suffix("").parts)


def strip_end(text: str, end: str) -> str:
    """``text`` without the trailing ``end`` (which the caller's glob guarantees).

    Example:
        >>> strip_end("frame34862_label", "_label")
        'frame34862'
    """
    return text[: len(text) - len(end)] if end and text.endswith(end) else text


def require_dir(path: Path, dataset: str, what: str) -> Path:
    """Return ``path`` if it is a folder.

    Raises:
        FileNotFoundError: It is not; the message names ``what`` was expected there.
    """
    if not path.is_dir():
        raise FileNotFoundError(f"{dataset}: expected {what} at {path}, found no such folder")
    return path


def available_splits(parent: Path) -> list[str]:
    """Names of the sub-folders of ``parent`` (sorted; empty when ``parent`` is no folder)."""
    if not parent.is_dir():
        return []
    return sorted(p.name for p in parent.iterdir() if p.is_dir() and not p.name.startswith("."))


def require_split(parent: Path, split: str, dataset: str, what: str = "split folder") -> Path:
    """Return ``parent / split`` if it is a folder.

    Raises:
        FileNotFoundError: It is not; the message lists the sub-folders that do exist.
    """
    path = parent / split
    if not path.is_dir():
        raise FileNotFoundError(
            f"{dataset}: expected {what} {split!r} at {path}, found no such folder; "
            f"available: {available_splits(parent) or 'none'}"
        )
    return path


def _find_image(bases: Sequence[Path], label: Path, dataset: str) -> Path:
    for base in bases:
        for suffix in IMAGE_SUFFIXES:
            candidate = base.with_name(base.name + suffix)
            if candidate.is_file():
                return candidate
    expected = " or ".join(f"{b}{{{','.join(IMAGE_SUFFIXES)}}}" for b in bases)
    raise FileNotFoundError(f"{dataset}: no image for label {label}; expected {expected}")


def _require_label_file(path: Path, dataset: str) -> None:
    """A label path the glob matched must be a file: a folder or a dangling link is named."""
    if path.is_file():
        return
    if path.is_dir():
        raise IsADirectoryError(
            errno.EISDIR, f"{dataset}: a label must be an image file, found a folder", str(path)
        )
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, f"{dataset}: label is a link to nothing", str(path))
    raise InputError(f"{dataset}: label {path} is not a regular file")


def pair_labels(
    dataset: str,
    label_dir: Path,
    pattern: str,
    image_bases: Callable[[Path], Sequence[Path]],
    name: Callable[[Path], str] | None = None,
) -> list[Sample]:
    """Pair every label under ``label_dir`` matching ``pattern`` with its image.

    Args:
        dataset: Dataset name, for messages.
        label_dir: Folder of the split's labels.
        pattern: Glob of the label files relative to ``label_dir`` (``"*/*_label.png"``).
        image_bases: Label file → candidate image paths without suffix, tried in order, each
            with every suffix of ``IMAGE_SUFFIXES``.
        name: Label file → frame name; default ``label_name`` of the path inside ``label_dir``.

    Returns:
        Samples sorted by the labels' paths inside ``label_dir``.

    Raises:
        ValueError: No label matches ``pattern``, or a match is not a regular file.
        FileNotFoundError: A label has no image, or is a link to nothing.
        IsADirectoryError: A match is a folder (never skipped silently).
    """
    labels = sorted(label_dir.glob(pattern), key=lambda p: p.relative_to(label_dir).as_posix())
    for p in labels:
        _require_label_file(p, dataset)
    if not labels:
        raise InputError(f"{dataset}: no label files match {label_dir / pattern}")
    naming = name or (lambda p: label_name(p.relative_to(label_dir)))
    return [Sample(_find_image(image_bases(p), p, dataset), p, naming(p)) for p in labels]
