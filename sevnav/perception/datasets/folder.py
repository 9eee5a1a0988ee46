"""The ``folder`` dataset: your own images and labels plus a mapping file.

Layout::

    ROOT/
      mapping.yaml               (or mapping.yml / mapping.json; or pass mapping=PATH)
      images/<split>/**/<stem>.{png,jpg,jpeg,bmp,tif,tiff,webp}
      labels/<split>/**/<stem>.png

A label pairs with the image at the same path inside ``images/<split>`` (any image suffix).
Split ``all`` reads ``images/`` and ``labels/`` whole when there is no ``all`` folder, so a
flat ``images/`` + ``labels/`` pair is split ``all``. Frame names are the label's path inside the
split folder with ``"/"`` → ``"_"`` and the suffix dropped.

Mapping file schema (YAML or JSON): a ``classes`` list with one entry per value that occurs in
the labels; every entry has ``value`` and ``level`` and may have ``name``::

    classes:
      - {value: 0, level: 3, name: road}          # id labels: value is an int 0..255
      - {value: 1, level: 1, name: wall}
      - {value: 255, level: 0}                    # level 0 = void
    # or, for colour-coded labels, value is [R, G, B]:
    #   - {value: [128, 64, 128], level: 3, name: road}

Levels: 0 void, 1 impossible, 2 possible, 3 preferable. Int values make the labels id-coded
(single-channel PNGs, or palette PNGs read by index); ``[R, G, B]`` values make them
colour-coded. Mixing the two kinds is an error, as is any label value the file does not list.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import yaml

from sevnav.errors import InputError

from .frame import Sample
from .pairing import available_splits, label_name, require_dir
from .reading import IMAGE_SUFFIXES
from .table import ClassDef, ClassTable

__all__ = ["MAPPING_FILES", "find_mapping", "folder_samples", "load_mapping"]

MAPPING_FILES = ("mapping.yaml", "mapping.yml", "mapping.json")
_KEYS = {"value", "level", "name"}


def find_mapping(root: Path) -> Path:
    """The mapping file inside ``root``.

    Raises:
        FileNotFoundError: None of ``MAPPING_FILES`` exists there.
    """
    for name in MAPPING_FILES:
        if (root / name).is_file():
            return root / name
    raise FileNotFoundError(
        f"folder: expected a mapping file {' or '.join(MAPPING_FILES)} in {root} "
        "(or pass mapping=PATH), found none"
    )


def _value(raw: Any, where: str) -> int | tuple[int, int, int]:
    if isinstance(raw, int) and not isinstance(raw, bool) and 0 <= raw <= 255:
        return raw
    if (
        isinstance(raw, list)
        and len(raw) == 3
        and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in raw)
    ):
        return (raw[0], raw[1], raw[2])
    raise InputError(f"{where}: value must be an id 0..255 or [R, G, B] in 0..255, got {raw!r}")


def _entry(raw: Any, where: str) -> ClassDef:
    if not isinstance(raw, dict) or not {"value", "level"} <= raw.keys() or raw.keys() - _KEYS:
        raise InputError(
            f"{where}: expected a mapping with keys value, level (and optionally name), got {raw!r}"
        )
    level = raw["level"]
    if not isinstance(level, int) or isinstance(level, bool) or level not in (0, 1, 2, 3):
        raise InputError(f"{where}: level must be 0 (void), 1, 2 or 3, got {level!r}")
    value = _value(raw["value"], where)
    name = str(raw.get("name", value))
    if isinstance(value, int):
        return ClassDef(name, level, id=value)
    return ClassDef(name, level, colour=value)


def load_mapping(path: str | os.PathLike[str]) -> ClassTable:
    """Class table from a mapping file (schema in the module docstring).

    Raises:
        FileNotFoundError: No such file.
        ValueError: Not YAML/JSON, or not of the schema (the message names the entry).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"folder: expected a mapping file at {path}, found none")
    text = path.read_text(encoding="utf-8")
    try:
        doc = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"{path}: not a valid {path.suffix.lstrip('.')} file: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to be a mapping file") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("classes"), list) or not doc["classes"]:
        raise InputError(f"{path}: expected a top-level 'classes' list of value/level entries")
    if doc.keys() - {"classes"}:
        raise InputError(f"{path}: unknown top-level keys {sorted(doc.keys() - {'classes'})}")
    classes = tuple(_entry(raw, f"{path}: classes[{i}]") for i, raw in enumerate(doc["classes"]))
    kinds = {c.id is not None for c in classes}
    if len(kinds) > 1:
        raise InputError(f"{path}: values must be all ids or all [R, G, B] colours, not both")
    try:
        return ClassTable("folder", classes)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def _image_index(image_dir: Path) -> dict[str, Path]:
    index: dict[str, Path] = {}
    for p in image_dir.rglob("*"):
        if p.suffix.lower() not in IMAGE_SUFFIXES or not p.is_file():
            continue
        key = p.relative_to(image_dir).with_suffix("").as_posix()
        if key in index:
            raise InputError(f"folder: two images for one label stem: {index[key]} and {p}")
        index[key] = p
    return index


def folder_samples(root: Path, split: str) -> list[Sample]:
    """Samples of ``images/<split>`` + ``labels/<split>`` (split ``all``: everything)."""
    images = require_dir(root / "images", "folder", "the image folder")
    labels = require_dir(root / "labels", "folder", "the label folder")
    if (labels / split).is_dir():
        label_dir, image_dir = labels / split, images / split
    elif split == "all":
        label_dir, image_dir = labels, images
    else:
        raise FileNotFoundError(
            f"folder: expected split folder {labels / split}, found none; available splits: "
            f"{available_splits(labels) + ['all']}"
        )
    index = _image_index(image_dir) if image_dir.is_dir() else {}
    found = sorted(label_dir.rglob("*.png"), key=lambda p: p.relative_to(label_dir).as_posix())
    if not found:
        raise InputError(f"folder: no label files (*.png) under {label_dir}")
    samples: list[Sample] = []
    for p in found:
        rel = p.relative_to(label_dir)
        image = index.get(rel.with_suffix("").as_posix())
        if image is None:
            raise FileNotFoundError(
                f"folder: no image for label {p}; expected {image_dir / rel.with_suffix('')}"
                f" with one of {IMAGE_SUFFIXES}"
            )
        samples.append(Sample(image, p, label_name(rel)))
    return samples
