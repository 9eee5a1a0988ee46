"""The datasets sevnav reads, and ``open_dataset``.

=============  ========================================================  ======================
name           root and layout                                           splits
=============  ========================================================  ======================
camvid         SegNet CamVid: ``<split>/``, ``<split>annot/`` (ids)      train, val, test
idd-lite       ``leftImg8bit/``, ``gtFine/`` ``<split>/<seq>/`` (ids)    train, val
ycor           ``yamaha_v0``: ``<split>/iid*/rgb.jpg, labels.png``       train, valid
rugd           ``RUGD_frames-with-annotations/``, ``RUGD_annotations/``  train, val, test, all
cityscapes     ``leftImg8bit/``, ``gtFine/`` (labelIds)                  train, val, test
kitti          ``data_semantics``: ``training/image_2, semantic``        training
acdc           ``rgb_anon/``, ``gt/`` ``<cond>/<split>/`` (labelIds)     train, val, test
bdd            ``bdd100k``: ``images/10k/``, ``labels/sem_seg/masks/``   train, val
mapillary      Vistas v2.0: ``<split>/images``, ``<split>/v2.0/labels``  training, validation
idd            ``leftImg8bit/``, ``gtFine/`` (labelColors)               train, val
tas500         ``<split>/``, ``<split>_labels_ids/``                     train, val
freiburg       ``<split>/rgb``, ``<split>/GT_color``                     train, test
wilddash       ``wd_public_02``: ``images/``, ``labels/``                all
rellis         ``Rellis-3D``: ``<split>.lst`` lists                      train, val, test, all
folder         ``images/<split>``, ``labels/<split>``, ``mapping.yaml``  any folder, all
=============  ========================================================  ======================

KITTI semantics and ACDC are in Cityscapes labelId format and share its class table; pick them
by name (``kitti``, ``acdc``). Splits are the datasets' own folder names, except RUGD (the
paper's sequence split), RELLIS-3D (its split lists) and WildDash 2 (one public set, ``all``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from sevnav.errors import InputError

from .folder import find_mapping, folder_samples, load_mapping
from .frame import LabelledDataset, Sample
from .layouts_offroad import (
    freiburg_samples,
    rellis_samples,
    rugd_samples,
    tas500_samples,
    ycor_samples,
)
from .layouts_urban import (
    acdc_samples,
    bdd_samples,
    camvid_samples,
    cityscapes_samples,
    idd_lite_samples,
    idd_samples,
    kitti_samples,
    mapillary_samples,
    wilddash_samples,
)
from .reading import LabelCoding
from .table import ClassTable
from .tables_mapillary import MAPILLARY
from .tables_offroad import FREIBURG, RELLIS, RUGD, TAS500, YCOR, rugd_table
from .tables_urban import BDD, CAMVID, CITYSCAPES, IDD, IDD_LITE, WILDDASH

__all__ = ["DATASETS", "DatasetSpec", "open_dataset"]

RUGD_COLORMAP = "RUGD_annotation-colormap.txt"


@dataclass(frozen=True)
class DatasetSpec:
    """How to read one dataset.

    Attributes:
        name: Dataset name for ``open_dataset``.
        splits: The dataset's usual splits (documentation; the layout decides).
        coding: How label files are read; None = ids if the table has ids, else colours.
        samples: ``(root, split) -> samples`` of the split, sorted.
        table: ``root -> ClassTable`` (RUGD reads its colormap file when the root has one).
    """

    name: str
    splits: tuple[str, ...]
    coding: LabelCoding | None
    samples: Callable[[Path, str], list[Sample]]
    table: Callable[[Path], ClassTable]


def _fixed(table: ClassTable) -> Callable[[Path], ClassTable]:
    return lambda root: table


def _rugd(root: Path) -> ClassTable:
    colormap = root / RUGD_COLORMAP
    return rugd_table(colormap) if colormap.is_file() else RUGD


def _folder(root: Path) -> ClassTable:
    return load_mapping(find_mapping(root))


DATASETS: dict[str, DatasetSpec] = {
    s.name: s
    for s in (
        DatasetSpec("camvid", ("train", "val", "test"), "id", camvid_samples, _fixed(CAMVID)),
        DatasetSpec("idd-lite", ("train", "val"), "id", idd_lite_samples, _fixed(IDD_LITE)),
        DatasetSpec("ycor", ("train", "valid"), "palette", ycor_samples, _fixed(YCOR)),
        DatasetSpec("rugd", ("train", "val", "test", "all"), "colour", rugd_samples, _rugd),
        DatasetSpec(
            "cityscapes", ("train", "val", "test"), "id", cityscapes_samples, _fixed(CITYSCAPES)
        ),
        DatasetSpec("kitti", ("training",), "id", kitti_samples, _fixed(CITYSCAPES)),
        DatasetSpec("acdc", ("train", "val", "test"), "id", acdc_samples, _fixed(CITYSCAPES)),
        DatasetSpec("bdd", ("train", "val"), "id", bdd_samples, _fixed(BDD)),
        DatasetSpec(
            "mapillary", ("training", "validation"), "palette", mapillary_samples, _fixed(MAPILLARY)
        ),
        DatasetSpec("idd", ("train", "val"), "colour", idd_samples, _fixed(IDD)),
        DatasetSpec("tas500", ("train", "val"), "id", tas500_samples, _fixed(TAS500)),
        DatasetSpec("freiburg", ("train", "test"), "colour", freiburg_samples, _fixed(FREIBURG)),
        DatasetSpec("wilddash", ("all",), "id", wilddash_samples, _fixed(WILDDASH)),
        DatasetSpec(
            "rellis", ("train", "val", "test", "all"), "id", rellis_samples, _fixed(RELLIS)
        ),
        DatasetSpec("folder", ("all",), None, folder_samples, _folder),
    )
}
"""Every dataset ``open_dataset`` reads, by name."""


def open_dataset(
    name: str,
    root: str | os.PathLike[str],
    split: str,
    *,
    mapping: str | os.PathLike[str] | None = None,
) -> LabelledDataset:
    """Open one split of a labelled dataset; frames are read lazily on access.

    Args:
        name: A key of ``DATASETS`` (``"camvid"``, ``"idd-lite"``, ``"ycor"``, ...).
        root: The dataset's root folder (layouts in the module docstring).
        split: Split name, usually the dataset's own folder name.
        mapping: ``folder`` only: the mapping file, instead of ``ROOT/mapping.yaml``.

    Returns:
        A ``Sequence[Frame]`` sorted by label path, with ``name``, ``split``, ``root``,
        ``num_classes``, ``class_names``, ``image_path(i)`` and ``label_path(i)``.

    Raises:
        ValueError: Unknown name (the message lists the valid ones), an empty split, a bad
            mapping file, or ``mapping`` given for another dataset.
        FileNotFoundError: Missing root, split folder, label folder or a label's image.
    """
    spec = DATASETS.get(name)
    if spec is None:
        raise InputError(f"unknown dataset {name!r}; valid names: {', '.join(DATASETS)}")
    root = Path(root).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"{name}: expected the dataset root folder at {root}, found none")
    if mapping is not None and name != "folder":
        raise InputError(f"mapping= is for the 'folder' dataset only, got it for {name!r}")
    table = load_mapping(mapping) if mapping is not None else spec.table(root)
    if table.dataset != name:  # KITTI and ACDC share Cityscapes' table; errors name the dataset
        table = replace(table, dataset=name)
    coding: LabelCoding = spec.coding or ("id" if table.has_ids else "colour")
    samples = spec.samples(root, split)
    return LabelledDataset(
        name=name, split=split, root=root, samples=samples, table=table, coding=coding
    )
